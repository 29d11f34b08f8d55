//! The MRL node ([`localization::mrl`], re-exported here) as the simulator configures it:
//! [`FromWorld`] maps a world file's `[localization]` table onto [`MrlConfig`].

pub use localization::mrl::*;

use localization::estimator::{GateConfig, VelocityModel};

use crate::SimError;
use crate::rng::{ids, stream_seed};

/// The node configuration from a world file: the one place that knows the world format.
pub trait FromWorld: Sized {
    /// The configuration for `n_robots` robots and the world `seed`.
    fn from_world(loc: &worlds::Localization, n_robots: usize, seed: u64) -> Result<Self, SimError>;
}

impl FromWorld for MrlConfig {
    /// The node configuration of a world's `[localization]` table for
    /// `n_robots` robots and the world `seed` (the PF seed is
    /// `stream_seed(seed, PARTICLE_FILTER)`). The one place that knows the
    /// world format.
    ///
    /// `sigma_r` fills all six `σ_R` components at the thesis' 100 Hz reference
    /// step (Eq. 10.7), whatever `rate_hz` is (the model scales the position
    /// noise with the step length). The triad policy is localization's own
    /// type and is taken as it is.
    fn from_world(loc: &worlds::Localization, n_robots: usize, seed: u64) -> Result<Self, SimError> {
        let config = Self {
            estimators: loc.estimators.clone(),
            active: loc.active,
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
        config.validate().map_err(SimError::Localization)?;
        Ok(config)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use localization::particle_filter::Refill;
    use localization::triad::TriadPolicy;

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
}
