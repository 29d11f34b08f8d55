//! Configuration of the MRL node, and its one conversion from the world file's
//! `[localization]` table.

use localization::LocalizationError;
use localization::estimator::{GateConfig, InitialState, VelocityModel};
use localization::particle_filter::Refill;
use localization::triad::TriadPolicy;
use localization::trilateration::TrilaterationConfig;
use serde::Serialize;

use crate::SimError;
use crate::rng::{ids, stream_seed};

/// One MRL position estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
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

/// Default poses kept per robot.
pub const DEFAULT_POSE_HISTORY_LEN: usize = worlds::MRL_POSE_HISTORY_LEN;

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

    /// The node configuration of a world's `[localization]` table for
    /// `n_robots` robots and the world `seed` (the PF seed is
    /// `stream_seed(seed, PARTICLE_FILTER)`). The one place that knows the
    /// world format.
    ///
    /// `sigma_r` fills all six `σ_R` components at the thesis' 100 Hz reference
    /// step (Eq. 10.7), whatever `rate_hz` is (the model scales the position
    /// noise with the step length). The triad policy is localization's own
    /// type and is taken as it is.
    pub fn from_world(loc: &worlds::Localization, n_robots: usize, seed: u64) -> Result<Self, SimError> {
        let kind = |e: &worlds::Estimator| match e {
            worlds::Estimator::Ekf => EstimatorKind::Ekf,
            worlds::Estimator::Pf => EstimatorKind::Pf,
            worlds::Estimator::RangeEkf => EstimatorKind::RangeEkf,
        };
        let config = Self {
            estimators: loc.estimators.iter().map(kind).collect(),
            active: kind(&loc.active),
            rate_hz: loc.rate_hz,
            particles: loc.particles as usize,
            refill: loc.pf_refill,
            process: VelocityModel {
                sigma_r: [loc.sigma_r; 6],
                ..VelocityModel::default()
            },
            gate: GateConfig {
                probability: loc.gate_probability,
            },
            range_window_s: loc.range_window_s,
            triad: loc.triad.clone(),
            pf_seed: stream_seed(seed, ids::PARTICLE_FILTER),
            ..Self::new(n_robots)
        };
        config.validate()?;
        Ok(config)
    }

    /// Checks what the node relies on: at least one robot, estimators listed
    /// once with the active one among them, finite positive rate and window.
    /// (The estimators and the triad selector check their own parameters.)
    pub fn validate(&self) -> Result<(), SimError> {
        let invalid = |name: &'static str, value: f64, reason: &'static str| {
            Err(SimError::Localization(LocalizationError::InvalidParameter {
                name,
                value,
                reason,
            }))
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
        self.process.validate().map_err(SimError::Localization)?;
        if let Some(initial) = &self.initial {
            initial.validate().map_err(SimError::Localization)?;
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn world_defaults_map_onto_the_node_config() {
        let loc = worlds::Localization::default();
        let c = MrlConfig::from_world(&loc, 3, 42).unwrap();
        assert_eq!(
            c.estimators,
            vec![EstimatorKind::Ekf, EstimatorKind::Pf, EstimatorKind::RangeEkf]
        );
        assert_eq!(c.active, EstimatorKind::Ekf);
        assert_eq!(c.particles, 1000);
        assert_eq!(c.process.sigma_r, [0.05; 6]);
        assert_eq!(c.gate.probability, loc.gate_probability);
        assert_eq!(c.range_window_s, 0.2);
        assert_eq!(c.triad, TriadPolicy::Nearest);
        assert_eq!(c.pf_seed, stream_seed(42, ids::PARTICLE_FILTER));
    }

    #[test]
    fn world_pf_refill_is_taken_as_it_is() {
        assert_eq!(
            MrlConfig::from_world(&worlds::Localization::default(), 3, 0)
                .unwrap()
                .refill,
            Refill::OptimalProposal
        );
        let loc = worlds::Localization {
            pf_refill: Refill::ThesisMean,
            ..worlds::Localization::default()
        };
        assert_eq!(
            MrlConfig::from_world(&loc, 3, 0).unwrap().refill,
            Refill::ThesisMean
        );
    }

    #[test]
    fn world_triad_policy_is_taken_as_it_is() {
        let loc = worlds::Localization {
            triad: TriadPolicy::sec_9_1(),
            ..worlds::Localization::default()
        };
        let c = MrlConfig::from_world(&loc, 5, 0).unwrap();
        assert_eq!(c.triad, TriadPolicy::sec_9_1());
    }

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
