//! The run summary (JSON and a terminal table).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;

use super::{Axes, FormationTurn, TriadOrderSummary, TriadSwitch};
use crate::mrl::{EstimatorKind, FixFailures};

/// What the summary needs besides the metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// World name.
    pub world: String,
    /// World seed.
    pub seed: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
    /// The active estimator.
    pub active_estimator: EstimatorKind,
}

/// One estimator in the summary (see [`ErrorStats`](super::ErrorStats) for the definitions).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EstimatorSummary {
    /// RMSE per axis and 3D, m.
    pub rmse_m: Axes,
    /// Largest 3D error, m.
    pub max_error_m: f64,
    /// Largest absolute error per axis and in 3D before the first lost stretch, m.
    pub max_error_before_lost_m: Axes,
    /// Share of steps with 3D error <= 0.5 m.
    pub tracked_fraction: f64,
    /// Start of the first 2 s stretch above 0.5 m, s.
    pub lost_at_s: Option<f64>,
    /// Mean NEES (3 when consistent).
    pub nees_mean: Option<f64>,
    /// `rmse_m.xyz / matched_crlb_rms_m.xyz`: about 1 or a little above for an efficient,
    /// well-tuned estimator (NaN, so null, without either).
    pub rmse_over_matched_crlb: f64,
    /// Steps with a fix update.
    pub fix_updates: u64,
    /// Steps with a range update.
    pub range_updates: u64,
    /// Updates rejected whole by the gate.
    pub gated_updates: u64,
    /// `rmse_m.xyz` over the bound's `crlb_rms_m.xyz` (null without either).
    pub rmse_over_crlb: f64,
}

/// One robot in the summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RobotSummary {
    /// Robot id (1-based).
    pub id: usize,
    /// RMS of its pose error samples, m.
    pub pose_rmse_m: Option<f64>,
}

/// The quadrotor in the summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct UavSummary {
    /// RMS distance from its reference point at each step (the path's time-indexed
    /// setpoint, so lagging along the path counts), m.
    pub path_rmse_m: Option<f64>,
}

/// The `summary.json` of a run without localisation (no quadrotor, fewer than three robots,
/// or `[localization] enabled = false`): the fields of [`Summary`] that apply to it, and
/// `localization: false`. The estimator, bound, fix, triad, solvability, quadrotor and MRL
/// step fields have nothing to describe and are absent.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlainSummary {
    /// World name.
    pub world: String,
    /// World seed.
    pub seed: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time, s.
    pub wall_time_s: f64,
    /// `sim_time_s / wall_time_s`.
    pub real_time_factor: f64,
    /// Always `false`: the run had no MRL node.
    pub localization: bool,
    /// The `--set KEY=VALUE` overrides the world was run with, as in [`Summary::overrides`].
    pub overrides: Vec<String>,
}

/// The run summary written as JSON at the end of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// World name.
    pub world: String,
    /// World seed.
    pub seed: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time, s.
    pub wall_time_s: f64,
    /// `sim_time_s / wall_time_s`.
    pub real_time_factor: f64,
    /// `"ekf"`, `"pf"` or `"range_ekf"`.
    pub active_estimator: String,
    /// Per estimator, sorted by name.
    pub estimators: BTreeMap<String, EstimatorSummary>,
    /// RMS of the position bound ([`PositionCrlb::rms`](super::PositionCrlb::rms)), m.
    pub crlb_rms_m: Axes,
    /// The same bound with the process noise fitted to this run's own truth instead of the
    /// estimators' `sigma_R` ([`MatchedBound`](super::MatchedBound)), m.
    pub matched_crlb_rms_m: Axes,
    /// That fitted noise: the standard deviation per axis of the truth's one-step motion
    /// about `u_t dt`, scaled to one second (`sqrt(Σ e² / Σ dt)`; `xyz` their root sum of
    /// squares), m/√s.
    pub fitted_process_noise_m_per_sqrt_s: Axes,
    /// Share of steps whose triad is solvable (>= 0.97) at the truth.
    pub solvable_fraction: f64,
    /// Failed fixes by kind.
    pub fix_failures: FixFailures,
    /// Triad switches.
    pub triads: Vec<TriadSwitch>,
    /// How the switches follow the DOP-threshold policy's order (absent for other policies).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub triad_order: Option<TriadOrderSummary>,
    /// How far the formation (robot 1 -> robot 2) turned (absent with fewer than two robots).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub formation_turn: Option<FormationTurn>,
    /// Robots, by id.
    pub robots: Vec<RobotSummary>,
    /// The quadrotor.
    pub uav: UavSummary,
    /// MRL steps observed.
    pub mrl_steps: u64,
    /// Time of the first MRL step with an estimate, s (null: never initialised).
    pub initialised_at_s: Option<f64>,
    /// Fixes computed.
    pub fixes: u64,
    /// The `--set KEY=VALUE` overrides the world was run with, in order (see
    /// `worlds::Override::as_arg`); empty for the world as written.
    pub overrides: Vec<String>,
}

impl Summary {
    /// The per-estimator table for the terminal (the active estimator marked
    /// with `*`, the bound as the last row).
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:<11} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8} {:>8} {:>7}",
            "estimator", "rmse_x", "rmse_y", "rmse_z", "rmse_3d", "max", "tracked", "lost_at", "nees"
        );
        for (name, e) in &self.estimators {
            let mark = if *name == self.active_estimator { "*" } else { "" };
            let lost = e.lost_at_s.map_or("-".to_string(), |t| format!("{t:.2}"));
            let nees = e.nees_mean.map_or("-".to_string(), |n| format!("{n:.2}"));
            let _ = writeln!(
                s,
                "{:<11} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>7.1}% {:>8} {:>7}",
                format!("{name}{mark}"),
                e.rmse_m.x,
                e.rmse_m.y,
                e.rmse_m.z,
                e.rmse_m.xyz,
                e.max_error_m,
                100.0 * e.tracked_fraction,
                lost,
                nees
            );
        }
        let c = &self.crlb_rms_m;
        let _ = writeln!(
            s,
            "{:<11} {:>7.3} {:>7.3} {:>7.3} {:>7.3}",
            "crlb", c.x, c.y, c.z, c.xyz
        );
        let f = &self.fix_failures;
        let _ = writeln!(
            s,
            "fixes {} (failed: collinear {}, no intersection {}, no real height {}, other {}), \
             solvable {:.1}%, {} triad switch(es), {:.1}x real time",
            self.fixes,
            f.collinear,
            f.no_intersection,
            f.no_real_height,
            f.other,
            100.0 * self.solvable_fraction,
            self.triads.len(),
            self.real_time_factor
        );
        s
    }

    /// Prints [`Summary::table`] to standard output.
    pub fn print_table(&self) {
        print!("{}", self.table());
    }
}
