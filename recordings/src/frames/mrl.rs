//! The MRL node's step: its inputs, each estimator's state and outputs, and the step's record.

use super::check::{Checker, finite, finite_belief, finite_m3};
use super::{Frame, Mat3, RunHeader, Vec3};
use crate::RecordingError;
use localization::estimator::{Estimate, InitialState};
use localization::metrics::SolvabilityVerdict;
use localization::mrl::{FixFailures, MrlInput, UpdateOutcome};
use localization::propagation::Fix;

/// The triad `f_abc` chosen at an MRL step (Eq. 8.1, Table 9.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TriadChoice {
    /// The three 1-based robot ids, ascending.
    pub robots: [u32; 3],
    /// The triad's number in Table 9.1 (1-based).
    pub number: u32,
}

/// One camera range valid at an MRL step, as the range-level estimators take it
/// (`RangeMeasurement`): the station at the range's own time and the range moved to the step
/// time (motion compensation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeInput {
    /// 1-based robot id of the station.
    pub robot_id: u32,
    /// Station position `p_i`, m.
    pub station_m: Vec3,
    /// Covariance `Σ_pi` of the station, m².
    pub station_cov_m2: Mat3,
    /// The range the estimators use `l_iu`, m (the measured one moved to the step time).
    pub range_m: f64,
    /// Variance `σ_l²` of the range, m².
    pub range_var_m2: f64,
    /// Offered to the range-level estimators at this step (each range is, once, at the first
    /// step after it was measured); a range that is not fresh was used before and is listed
    /// only because it is still valid (the triad's geometry).
    pub fresh: bool,
    /// When the range was measured, ns (0 when not recorded).
    pub measured_t_ns: i64,
}

/// Which of the step's measurements an estimator was updated with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasurementUsed {
    /// No update this step (prediction only).
    None,
    /// `update_fix(fix.position, fix.covariance)`.
    Fix,
    /// `update_ranges(ranges)`.
    Ranges,
}

/// One estimator at one MRL step: what went in and what came out.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorState {
    /// The estimator's name (one of [`RunHeader::estimators`]).
    pub name: String,
    /// `Some(initial)` when the estimator was reset to `initial` before this step's predict
    /// (absent from the record when `None`); recorded as a belief over `x = [p, v]`
    /// (Eq. 5.3), like [`EstimatorState::belief`].
    pub reset: Option<InitialState>,
    /// Whether `predict(u_t_mps, dt_s)` was called this step.
    pub predicted: bool,
    /// Which measurement the update used.
    pub measurement: MeasurementUsed,
    /// What the update did; `None` when no update was attempted.
    pub outcome: Option<UpdateOutcome>,
    /// The belief after the step (`estimate()`) over `x = [p, v]` (Eq. 5.3); `None` while the
    /// estimators wait for their first fix.
    pub belief: Option<Estimate>,
    /// NEES of the position against the truth, when the covariance is positive definite.
    pub nees: Option<f64>,
}

impl EstimatorState {
    /// The NIS of an accepted or gated update.
    pub fn nis(&self) -> Option<f64> {
        match &self.outcome {
            Some(UpdateOutcome::Accepted(r)) => Some(r.nis),
            Some(UpdateOutcome::Gated { nis, .. }) => Some(*nis),
            _ => None,
        }
    }
}

/// One step of the multi-robot localisation loop (100 Hz), enough to replay every estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct MrlStepFrame {
    /// Simulated time, ns.
    pub t_ns: i64,
    /// Step counter (0 for the first MRL step).
    pub step: u64,
    /// Prediction interval passed to `predict`, s.
    pub dt_s: f64,
    /// Commanded velocity `u_t` passed to `predict` (Eq. 5.2), m/s.
    pub u_t_mps: Vec3,
    /// The chosen triad, if one was chosen.
    pub triad: Option<TriadChoice>,
    /// The trilateration fix of the triad (`z_t` and `Q_t`, Eq. 6.1), if it was solvable.
    pub fix: Option<Fix>,
    /// Every camera range valid at this step, in the node's order (measurement time, then
    /// robot); the range-level estimators take the [`RangeInput::fresh`] ones, in this order.
    pub ranges: Vec<RangeInput>,
    /// Failed trilateration attempts of this step (absent from the record when there were none).
    pub fix_failures: FixFailures,
    /// Every estimator, in the order of [`RunHeader::estimators`].
    pub estimators: Vec<EstimatorState>,
}

/// The MRL node's input stream of one step: what the simulator pushed since the previous step
/// (robot poses, camera ranges), in order, then the step itself at `t_ns` with `u_t_mps`.
/// Feeding these to a node built with the run's settings reproduces every step bit for bit,
/// with no physics and no sensors (`mrl replay`).
#[derive(Debug, Clone, PartialEq)]
pub struct MrlInputsFrame {
    /// Time of the step, ns.
    pub t_ns: i64,
    /// Step counter, as in [`MrlStepFrame::step`].
    pub step: u64,
    /// Commanded quadrotor velocity `u_t` given to the step, m/s.
    pub u_t_mps: Vec3,
    /// The robot poses and camera ranges given before the step, in order, as the node logged
    /// them (robot indices as the node counts them, 0-based in [`RunHeader::robots`]); the step
    /// itself is `t_ns` and `u_t_mps`, so an [`MrlInput::Step`] here is an invalid frame.
    pub inputs: Vec<MrlInput>,
    /// A fingerprint of every estimator's belief after the step, so that a replay can check
    /// that it reproduced the run bit for bit without reading the step records: FNV-1a (64
    /// bit, offset basis `0xcbf29ce484222325`, prime `0x100000001b3`) over 64-bit words: for
    /// each estimator in header order the word 1 followed by the IEEE-754 bits of position,
    /// velocity, position covariance and velocity covariance (row-major), or the word 0 when
    /// it has no belief yet.
    pub beliefs_fnv1a: u64,
    /// The run's solvability check of this step (the chosen triad's `exact` solvability at
    /// the true quadrotor position, the run's `solvable_fraction`), when the step had one:
    /// a replay whose own check has the same inputs (the same fingerprint) takes its result
    /// instead of evaluating it again.
    pub solvability: Option<SolvabilityVerdict>,
}

impl Frame for MrlStepFrame {
    const NAME: &'static str = "MrlStepFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        c.f("dt_s", self.dt_s)?;
        c.all("u_t_mps", &self.u_t_mps)?;
        if let Some(t) = &self.triad {
            for id in t.robots {
                c.robot(header, id)?;
            }
        }
        if let Some(fix) = &self.fix {
            c.all("fix.z_m", fix.position.as_slice())?;
            c.na_m3("fix.q_t_m2", &fix.covariance)?;
        }
        for (i, r) in self.ranges.iter().enumerate() {
            c.robot(header, r.robot_id)?;
            if finite(&r.station_m) && finite_m3(&r.station_cov_m2) && finite(&[r.range_m, r.range_var_m2]) {
                continue;
            }
            c.all(&format!("ranges[{i}].station_m"), &r.station_m)?;
            c.m3(&format!("ranges[{i}].station_cov_m2"), &r.station_cov_m2)?;
            c.all(&format!("ranges[{i}].range"), &[r.range_m, r.range_var_m2])?;
        }
        let same_names = self.estimators.len() == header.estimators.len()
            && self
                .estimators
                .iter()
                .zip(&header.estimators)
                .all(|(e, h)| e.name == *h);
        if !same_names {
            let names: Vec<&str> = self.estimators.iter().map(|e| e.name.as_str()).collect();
            return Err(c.invalid(format!(
                "estimators {names:?} differ from the header's {:?}",
                header.estimators
            )));
        }
        for e in &self.estimators {
            if let Some(reset) = e.reset.filter(|b| !finite_belief(b)) {
                c.belief(&format!("{}.reset", e.name), &reset)?;
            }
            if let Some(belief) = e.belief.as_ref().filter(|b| !finite_belief(b)) {
                c.belief(&format!("{}.belief", e.name), belief)?;
            }
            if e.nees.is_some_and(|v| !v.is_finite()) {
                c.opt(&format!("{}.nees", e.name), e.nees)?;
            }
            match (&e.measurement, &self.fix) {
                (MeasurementUsed::Fix, None) => {
                    return Err(c.invalid(format!("{} used the fix but the step has none", e.name)));
                }
                (MeasurementUsed::Ranges, _) if !self.ranges.iter().any(|r| r.fresh) => {
                    return Err(c.invalid(format!("{} used ranges but the step has none", e.name)));
                }
                _ => {}
            }
            if let Some(UpdateOutcome::Accepted(r)) = &e.outcome
                && (!r.nis.is_finite() || r.ess.is_some_and(|v| !v.is_finite()))
            {
                c.f(&format!("{}.outcome.nis", e.name), r.nis)?;
                c.opt(&format!("{}.outcome.ess", e.name), r.ess)?;
            }
        }
        Ok(())
    }
}

impl Frame for MrlInputsFrame {
    const NAME: &'static str = "MrlInputsFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        c.all("u_t_mps", &self.u_t_mps)?;
        for (i, input) in self.inputs.iter().enumerate() {
            let index = match input {
                MrlInput::RobotPose {
                    robot_index,
                    position,
                    covariance,
                    ..
                } => {
                    if !(finite(position.as_slice()) && finite(covariance.as_slice())) {
                        c.all(&format!("inputs[{i}].station_m"), position.as_slice())?;
                        c.na_m3(&format!("inputs[{i}].station_cov_m2"), covariance)?;
                    }
                    *robot_index
                }
                MrlInput::Range {
                    robot_index,
                    range_m,
                    sigma_m,
                    ..
                } => {
                    if !(range_m.is_finite() && sigma_m.is_finite()) {
                        c.all(&format!("inputs[{i}].range"), &[*range_m, *sigma_m])?;
                    }
                    *robot_index
                }
                MrlInput::Step { .. } => {
                    return Err(c.invalid(format!(
                        "inputs[{i}] is a step; a frame holds the inputs before its own step"
                    )));
                }
            };
            if index >= header.robots.len() {
                return Err(c.invalid(format!(
                    "inputs[{i}].robot_index {index} for {} robots in the header",
                    header.robots.len()
                )));
            }
        }
        Ok(())
    }
}
