//! Configuration of the MRL node (the simulator builds it from the world file's
//! `[localization]` table: `sim::mrl::FromWorld`).

use crate::LocalizationError;
use crate::estimator::{GateConfig, InitialState, VelocityModel};
use crate::particle_filter::Refill;
use crate::triad::TriadPolicy;
use crate::trilateration::TrilaterationConfig;
use serde::{Deserialize, Serialize};

/// One MRL position estimator (world files name it `"ekf"`, `"pf"` or `"range_ekf"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// The EKF on trilateration fixes (Alg. 3).
    Ekf,
    /// The particle filter on trilateration fixes (Alg. 4).
    Pf,
    /// The range-level EKF on every camera range (not in the thesis).
    RangeEkf,
}

impl EstimatorKind {
    /// The name in world files, recordings and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ekf => "ekf",
            Self::Pf => "pf",
            Self::RangeEkf => "range_ekf",
        }
    }

    /// True for the estimators updated with trilateration fixes.
    pub fn uses_fixes(self) -> bool {
        matches!(self, Self::Ekf | Self::Pf)
    }
}

/// Which station pose goes with a camera range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StationTiming {
    /// The robot's pose interpolated at the range's own timestamp (default).
    #[default]
    AtRangeTime,
    /// The newest pose the robot has pushed, whatever the range's age: the
    /// naive alignment, kept to measure what the default buys.
    Latest,
}

/// Everything the [`MrlNode`](super::MrlNode) needs; [`MrlConfig::new`] gives
/// the thesis' defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct MrlConfig {
    /// Number of robots `n` (stations); robot `i + 1` has index `i`.
    pub n_robots: usize,
    /// Estimators run side by side, each at most once, in this order.
    pub estimators: Vec<EstimatorKind>,
    /// The estimator whose estimate feeds the controllers; one of `estimators`.
    pub active: EstimatorKind,
    /// Nominal MRL rate (Hz), 100 in the thesis. Only sizes the displacement
    /// history; the step length comes from the step timestamps.
    pub rate_hz: f64,
    /// Particles of the particle filter.
    pub particles: usize,
    /// How the particle filter refills after resampling.
    pub refill: Refill,
    /// Process model and `σ_R` (Eq. 5.1-5.5, 10.7), shared by all estimators.
    pub process: VelocityModel,
    /// NIS gate of every estimator.
    pub gate: GateConfig,
    /// Ranges older than this at a step are ignored (s).
    pub range_window_s: f64,
    /// Triad choice (Ch. 8.2).
    pub triad: TriadPolicy,
    /// Side and collinearity tolerance of the trilateration (Alg. 1-2).
    pub trilateration: TrilaterationConfig,
    /// Seed of the particle filter's random stream.
    pub pf_seed: u64,
    /// Initial state of every estimator; `None` starts them at the first
    /// successful fix.
    pub initial: Option<InitialState>,
    /// Poses kept per robot (ring buffer). Must span `range_window_s` at the
    /// robot-loop rate: the default 64 is 0.63 s at 100 Hz. The node does not
    /// know that rate, so the caller checks it (the world check does, for every
    /// world); a range older than the history takes the oldest pose.
    pub pose_history_len: usize,
    /// Which station pose goes with a range.
    pub station_timing: StationTiming,
    /// Move each range along its line of sight by the quadrotor's commanded
    /// displacement between the range's time and the step time, `l' = l + u^T D`
    /// (the stations stay where the robots were; see the node's docs).
    pub compensate_motion: bool,
}

/// Default poses kept per robot: `range_window_s` may span at most this less one robot-loop
/// period (0.63 s at 100 Hz).
pub const DEFAULT_POSE_HISTORY_LEN: usize = 64;

impl MrlConfig {
    /// Thesis defaults for `n_robots` robots: all three estimators, the EKF
    /// active, 100 Hz, 1000 particles, `σ_R = 0.05` (Eq. 10.7), a 99.9 % gate,
    /// a 0.2 s range window, the nearest triad (Eq. 8.2), PF seed 0.
    pub fn new(n_robots: usize) -> Self {
        Self {
            n_robots,
            estimators: vec![EstimatorKind::Ekf, EstimatorKind::Pf, EstimatorKind::RangeEkf],
            active: EstimatorKind::Ekf,
            rate_hz: 100.0,
            particles: 1000,
            refill: Refill::default(),
            process: VelocityModel::default(),
            gate: GateConfig::default(),
            range_window_s: 0.2,
            triad: TriadPolicy::Nearest,
            trilateration: TrilaterationConfig::default(),
            pf_seed: 0,
            initial: None,
            pose_history_len: DEFAULT_POSE_HISTORY_LEN,
            station_timing: StationTiming::AtRangeTime,
            compensate_motion: true,
        }
    }

    /// Checks what the node relies on: at least one robot, estimators listed
    /// once with the active one among them, finite positive rate and window.
    /// (The estimators and the triad selector check their own parameters.)
    pub fn validate(&self) -> Result<(), LocalizationError> {
        let invalid = |name: &'static str, value: f64, reason: &'static str| {
            Err(LocalizationError::InvalidParameter { name, value, reason })
        };
        if self.n_robots == 0 {
            return invalid("n_robots", 0.0, "needs at least one robot");
        }
        if self.estimators.is_empty() {
            return invalid("estimators", 0.0, "needs at least one estimator");
        }
        for (i, e) in self.estimators.iter().enumerate() {
            if self.estimators[..i].contains(e) {
                return invalid("estimators", i as f64, "an estimator is listed twice");
            }
        }
        if !self.estimators.contains(&self.active) {
            return invalid("active", 0.0, "the active estimator is not among the estimators");
        }
        if !self.rate_hz.is_finite() || self.rate_hz <= 0.0 {
            return invalid("rate_hz", self.rate_hz, "must be finite and > 0");
        }
        if !self.range_window_s.is_finite() || self.range_window_s <= 0.0 {
            return invalid("range_window_s", self.range_window_s, "must be finite and > 0");
        }
        if self.pose_history_len < 2 {
            return invalid(
                "pose_history_len",
                self.pose_history_len as f64,
                "must be at least 2",
            );
        }
        self.process.validate()?;
        if let Some(initial) = &self.initial {
            initial.validate()?;
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn rejects_an_active_estimator_that_does_not_run() {
        let mut c = MrlConfig::new(3);
        c.estimators = vec![EstimatorKind::Pf];
        assert!(c.validate().is_err());
        c.active = EstimatorKind::Pf;
        assert!(c.validate().is_ok());
        c.range_window_s = 0.0;
        assert!(c.validate().is_err());
    }
}
