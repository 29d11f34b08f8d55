//! What one MRL step produced: the chosen triad, the fix and its covariance,
//! the ranges with their station poses, and every estimator's belief and
//! update report. Enough for a recording to replay the filters offline.

use crate::LocalizationError;
use crate::estimator::{Estimate, InitialState, UpdateReport};
use crate::propagation::Fix;
use crate::triad::Triad;
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use super::config::EstimatorKind;

/// One camera range valid at a step, with the station pose that goes with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeUsed {
    /// Robot id (1-based, robot index + 1).
    pub robot: usize,
    /// Time the range was measured, ns.
    pub t_ns: i64,
    /// Step time minus `t_ns`, s (in `[0, range_window_s]`).
    pub age_s: f64,
    /// Measured range `l_iu`, m.
    pub range_m: f64,
    /// Its standard deviation `σ_l`, m.
    pub sigma_m: f64,
    /// The range the filters use: `range_m` moved to the step time by the
    /// commanded displacement along the line of sight (equal to `range_m`
    /// without motion compensation or before initialisation).
    pub range_used_m: f64,
    /// The quadrotor's commanded displacement from the range's time to the
    /// step time, m (zero without motion compensation).
    pub displacement_m: Vector3<f64>,
    /// The robot's station position at the range's time (or its newest pose
    /// with [`StationTiming::Latest`](super::StationTiming::Latest)), m.
    pub station: Vector3<f64>,
    /// Covariance `Σ_pi` of the station position at the range's time, m².
    pub station_cov: Matrix3<f64>,
    /// Not yet given to the range-level estimator. Once the node is
    /// initialised a range is fresh at exactly one step, the first at which it
    /// is valid, and the range-level EKF updates with exactly the fresh ranges
    /// in the order of [`MrlStepOutput::ranges`]. (Before initialisation
    /// ranges stay fresh, so a range valid before it reaches the estimators at
    /// the initialising step; the ranges folded into the initial state, the
    /// three of the initialising fix and those that refine it, never are.)
    pub fresh: bool,
    /// The range is one of the three of this step's fix attempt.
    pub in_fix: bool,
}

/// How the step's triad was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TriadSource {
    /// By the configured policy (Ch. 8.2).
    Policy,
    /// The policy found no usable triad (every score failed); the three
    /// shortest valid ranges were taken instead (Eq. 8.2).
    Fallback,
    /// The triad whose fix initialised the estimators.
    Initialisation,
}

/// A trilateration fix `z_t` with `Q_t` (Alg. 2, Eq. 6.1).
///
/// Timestamp: the fix is taken as a measurement of the quadrotor position at
/// the step time. Its three ranges were measured up to `range_window_s`
/// earlier; with motion compensation each range is moved to the step time by
/// the commanded displacement along its line of sight, so the fix refers to
/// the step time to first order and its residual latency is only the error of
/// that displacement. Without compensation (and for the initialising fix) it
/// is a blend of the positions at the three range times: a latency of about
/// `mean_range_age_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixOutput {
    /// The triad that trilaterated.
    pub triad: Triad,
    /// `z_t` and `Q_t` as trilateration gave them.
    pub fix: Fix,
    /// Mean age of its three ranges at the step time, s.
    pub mean_range_age_s: f64,
    /// Age of its oldest range, s.
    pub max_range_age_s: f64,
    /// True when this fix initialised the estimators (it is their prior, not
    /// an update).
    pub initialisation: bool,
}

/// Why a fix failed, by the kinds the run summary counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FixFailureKind {
    /// Collinear stations (Eq. 3.12).
    Collinear,
    /// Two range spheres do not meet (Eq. 3.13-3.14).
    NoIntersection,
    /// No real height above the base plane (the radicand of Eq. 3.8 negative).
    NoRealHeight,
    /// Anything else (vertical base plane, ill-conditioned Jacobian, bad
    /// covariance, ...).
    Other,
}

impl FixFailureKind {
    /// The kind of a trilateration error.
    pub fn of(error: &LocalizationError) -> Self {
        match error {
            LocalizationError::Collinear { .. } => Self::Collinear,
            LocalizationError::NoIntersection { .. } => Self::NoIntersection,
            LocalizationError::NoRealHeight { .. } => Self::NoRealHeight,
            _ => Self::Other,
        }
    }
}

/// Failed fix attempts counted by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct FixFailures {
    /// Collinear stations.
    pub collinear: u64,
    /// Spheres that do not intersect.
    pub no_intersection: u64,
    /// No real height.
    pub no_real_height: u64,
    /// Other errors.
    pub other: u64,
}

impl FixFailures {
    /// Counts one failure.
    pub fn add(&mut self, kind: FixFailureKind) {
        match kind {
            FixFailureKind::Collinear => self.collinear += 1,
            FixFailureKind::NoIntersection => self.no_intersection += 1,
            FixFailureKind::NoRealHeight => self.no_real_height += 1,
            FixFailureKind::Other => self.other += 1,
        }
    }

    /// Adds another tally.
    pub fn merge(&mut self, other: &FixFailures) {
        self.collinear += other.collinear;
        self.no_intersection += other.no_intersection;
        self.no_real_height += other.no_real_height;
        self.other += other.other;
    }

    /// All failures.
    pub fn total(&self) -> u64 {
        self.collinear + self.no_intersection + self.no_real_height + self.other
    }
}

/// What a measurement update did to one estimator.
#[derive(Debug, Clone, PartialEq)]
pub enum UpdateOutcome {
    /// Accepted (for ranges: at least one), with the estimator's report
    /// (NIS, dof, accepted/rejected counts, PF effective sample size).
    Accepted(UpdateReport),
    /// Rejected by the NIS gate (for ranges: every range); belief unchanged.
    Gated {
        /// The NIS (for ranges: the smallest).
        nis: f64,
        /// The gate's threshold.
        threshold: f64,
    },
    /// Refused for another reason; belief unchanged.
    Failed(LocalizationError),
}

impl UpdateOutcome {
    /// From an estimator's update result.
    pub fn from_result(result: Result<UpdateReport, LocalizationError>) -> Self {
        match result {
            Ok(report) => Self::Accepted(report),
            Err(LocalizationError::Gated { nis, threshold }) => Self::Gated { nis, threshold },
            Err(e) => Self::Failed(e),
        }
    }

    /// True when the whole update was gated out.
    pub fn is_gated(&self) -> bool {
        matches!(self, Self::Gated { .. })
    }
}

/// One estimator after a step.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorOutput {
    /// Which estimator.
    pub kind: EstimatorKind,
    /// Its belief after the step (mean, velocity, covariances); `None` before
    /// initialisation.
    pub estimate: Option<Estimate>,
    /// The fix update of this step (EKF and PF), if there was a fix.
    pub fix_update: Option<UpdateOutcome>,
    /// The range update of this step (range EKF), if there were fresh ranges.
    pub range_update: Option<UpdateOutcome>,
}

/// Everything one MRL step did.
#[derive(Debug, Clone, PartialEq)]
pub struct MrlStepOutput {
    /// Step time, ns.
    pub t_ns: i64,
    /// Prediction length since the previous step, s (0 at the first step).
    pub dt_s: f64,
    /// Commanded quadrotor velocity `u_t` (Eq. 5.2), m/s.
    pub u_t: Vector3<f64>,
    /// The estimators have been initialised (now or earlier).
    pub initialised: bool,
    /// The state the estimators were (re)started from at this step, if any:
    /// the configured initial state at the first step, or the first fix.
    pub initial: Option<InitialState>,
    /// The triad chosen at this step, if at least three robots had a valid
    /// range.
    pub triad: Option<Triad>,
    /// How `triad` was chosen.
    pub triad_source: Option<TriadSource>,
    /// The fix of this step, if one was computed.
    pub fix: Option<FixOutput>,
    /// Failed fix attempts of this step by kind (more than one only while
    /// initialising, when several triads are tried).
    pub fix_failures: FixFailures,
    /// The error of the last failed attempt of this step.
    pub fix_error: Option<LocalizationError>,
    /// Every range valid at this step, ordered by measurement time, then robot.
    pub ranges: Vec<RangeUsed>,
    /// Every configured estimator, in configuration order.
    pub estimators: Vec<EstimatorOutput>,
    /// Index into `estimators` of the active one.
    pub active: usize,
}

impl MrlStepOutput {
    /// The output before any step: nothing chosen, nothing computed, each of `kinds` without a
    /// belief, `active` the index of the one that drives the controllers.
    pub fn before_first_step(kinds: &[EstimatorKind], active: usize) -> Self {
        Self {
            t_ns: 0,
            dt_s: 0.0,
            u_t: Vector3::zeros(),
            initialised: false,
            initial: None,
            triad: None,
            triad_source: None,
            fix: None,
            fix_failures: FixFailures::default(),
            fix_error: None,
            ranges: Vec::new(),
            estimators: kinds
                .iter()
                .map(|&kind| EstimatorOutput {
                    kind,
                    estimate: None,
                    fix_update: None,
                    range_update: None,
                })
                .collect(),
            active,
        }
    }

    /// The active estimator's estimate.
    pub fn active_estimate(&self) -> Option<&Estimate> {
        self.estimators.get(self.active)?.estimate.as_ref()
    }

    /// The range of robot `robot` (1-based id) valid at this step.
    pub fn range_of(&self, robot: usize) -> Option<&RangeUsed> {
        self.ranges.iter().find(|r| r.robot == robot)
    }
}
