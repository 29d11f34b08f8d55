//! The particle filter of the MRL (Ch. 5.3, Alg. 4): particles propagated by
//! the velocity model, weighted by the trilateration fix, systematically
//! resampled and refilled with the optimal covariance `R'_t`.
//!
//! The algorithm is in `filter` (its steps), `weights` and `resample`; its
//! parallel runtime in `runtime` and its SIMD kernels in `kernels` change no
//! result. Measured figures behind its choices: `docs/particle-filter.md`.

mod config;
mod filter;
mod kernels;
mod resample;
mod runtime;
mod weights;

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests;

pub use config::{MAX_PARTICLES, ParticleFilterConfig, Refill};
pub use filter::ParticleFilter;
pub use runtime::{CHUNK, PARALLEL_CHUNKS, on_awake_pool};
pub use weights::DEGENERACY_PROBABILITY;
