//! The particle filter's configuration: particle count, refill rule, process
//! model and gate.

use serde::Deserialize;

use crate::estimator::{GateConfig, VelocityModel};

/// Most particles a filter takes: its buffers hold about 90 bytes per
/// particle, so this is about 0.9 GB (more is refused with an error instead
/// of failing to allocate).
pub const MAX_PARTICLES: usize = 10_000_000;

/// How Alg. 4 fills the particle set after resampling.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Refill {
    /// Every resampled particle `x̄^[i]` is redrawn from the optimal proposal
    /// `N(x̄^[i] + K'(z - x̄^[i]), R'_t)`, `K' = R_t Q'^{-1}_t`: the particle
    /// filter with the optimal importance density that Alg. 4 steps 2, 3 and 7
    /// are built from (weights `N(z | h(x̄), Q'_t)`, refill covariance `R'_t`).
    /// For this linear-Gaussian model the particle cloud then has the exact
    /// posterior distribution, so the filter is consistent (its NEES is
    /// chi-square). Default.
    #[default]
    OptimalProposal,
    /// Alg. 4 as printed: keep the distinct resampled particles, compute the
    /// mean `x_t` of the resampled set (step 14), and replace every duplicate
    /// by `x_t + ε'_t`, `ε'_t ~ N(0, R'_t)` (steps 15-18). The printed loop
    /// `for m = M_new + 1 to M` only does something if `SIZE(X_t)` counts
    /// distinct particles, which is how it is read here. The particles are not
    /// moved by the process noise, so the cloud grows too narrow and the
    /// filter is overconfident: mean NEES about 144 instead of 3 in the
    /// hover test of `tests/estimator_consistency.rs`. Kept for comparison
    /// with the thesis.
    ThesisMean,
}

/// Configuration of the [`ParticleFilter`](super::ParticleFilter) (thesis defaults).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ParticleFilterConfig {
    /// Process model and `σ_R` (Eq. 5.1-5.5, 10.7).
    pub process: VelocityModel,
    /// NIS gate on the fixes (3 dof) and on each range (1 dof).
    pub gate: GateConfig,
    /// Number of particles `M` (Eq. 5.9). The thesis does not give `M`;
    /// 1000 is the default.
    pub particles: usize,
    /// How the set is refilled after resampling.
    pub refill: Refill,
}

impl Default for ParticleFilterConfig {
    fn default() -> Self {
        Self {
            process: VelocityModel::default(),
            gate: GateConfig::default(),
            particles: 1000,
            refill: Refill::default(),
        }
    }
}
