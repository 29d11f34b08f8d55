//! The particle filter of the MRL (Ch. 5.3, Alg. 4): particles propagated by
//! the velocity model, weighted by the trilateration fix, systematically
//! resampled and refilled with the optimal covariance `R'_t`.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use nalgebra::{Matrix3, Vector3};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::Deserialize;

use crate::LocalizationError;
use crate::estimator::{
    ChiSquareGate, Estimate, GateConfig, InitialState, PositionEstimator, RangeMeasurement, UpdateReport,
    VelocityModel, check_fix_input, check_predict_input, mahalanobis2, symmetrize3,
};

/// The weights count as degenerate when even the best particle's squared
/// Mahalanobis distance to the measurement exceeds the chi-square quantile at
/// this probability (about 45 for a 3D fix): no particle of the prior could
/// have produced the measurement, and the importance weights (all ~0 in the
/// linear domain) say nothing. Fixed rather than tied to the NIS gate, so it
/// also applies with the gate open.
pub const DEGENERACY_PROBABILITY: f64 = 1.0 - 1e-9;

/// Particles per work unit of an update. The particle loops run chunk by
/// chunk (in parallel on rayon's pool from [`PARALLEL_CHUNKS`] chunks on),
/// each chunk with its own random stream seeded from the filter's stream and
/// its partial sums combined in chunk order, so the result does not depend on
/// the number of threads. 512 rather than 1024: 5000 particles make 10
/// chunks, which two threads share 5/5 instead of 3/2; measured with
/// `examples/pf_cost.rs -- 5000 pool` on the project's 2-core VM, 71.1 us
/// per update with 1024 and 60.5 us with 512 (sequential: the same).
pub const CHUNK: usize = 512;

/// Called from outside a rayon pool, the particle loops go parallel from this
/// many chunks (16384 particles, the threshold of the earlier 16 chunks of
/// 1024) on. Each of the update's parallel passes hands its work to the pool
/// and puts the caller to sleep until it is done, which only pays when the
/// second core is idle. Measured on the project's 2-core VM
/// (`examples/pf_cost.rs -- M [pool] 10`): with another build busy on the
/// machine, 5000 particles took 117 us sequential and 184 us parallel (1024
/// chunks, before the fused weight pass) and 10000 particles 235 us vs
/// 262 us; on a quiet VM 5000 particles take 104 us sequential and 69 us
/// parallel, 10000 particles 209 us vs 122 us. Called from one of the pool's
/// own threads (inside `ThreadPool::install` or `rayon::scope`, as `mrl
/// replay` runs), a pass runs on the caller and the other threads steal
/// chunks, so it goes parallel from two chunks: 54 us instead of 104 us for
/// 5000 particles (quiet VM), as long as the other threads are awake when
/// the update forks (see [`on_awake_pool`]).
pub const PARALLEL_CHUNKS: usize = 32;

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

/// Configuration of the [`ParticleFilter`] (thesis defaults).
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

/// The particle filter of Alg. 4 over the position; the velocity is carried
/// as a Gaussian.
///
/// Only the position is sampled: under the thesis' model (Eq. 5.4, 5.5) the
/// velocity is `v_t = u_t + ε_v`, independent of the particles' positions and
/// never observed, so its posterior is exactly `N(u_t, R_vv)` and sampling it
/// would only add noise.
///
/// Prediction (Alg. 4 step 5) moves every particle by `g` without noise and
/// accumulates the process covariance `R_t` until the next update, so several
/// predictions between two fixes are handled exactly (`R_t` is then the sum).
/// Under Eq. (5.4) `g` shifts every particle by the same `u_t dt`, so the shift
/// is kept as one offset and written into the particles by the next update: a
/// prediction costs O(1), not O(M) (the MRL predicts at 100 Hz and updates at
/// the 5-7 Hz of the fixes).
/// The belief between updates is the particle cloud convolved with
/// `N(0, R_t)`; [`PositionEstimator::estimate`] reports its mean and
/// covariance.
///
/// A fix update weighs the particles in one chunked pass (quadratic forms,
/// `exp`, chunk-local cumulative weights; see `weigh_fix` for why the weights
/// need no max subtraction) and resamples and refills in a second; the range
/// update works in the log domain. Resampling is systematic, and all
/// buffers are allocated at construction, so a step does not allocate. If no
/// particle is compatible with the fix (every particle's Mahalanobis distance
/// under `Q'_t` beyond the [`DEGENERACY_PROBABILITY`] quantile), the weights
/// carry no information:
/// the set is redrawn from `N(z_t, Q_t)` and the report says `recovered`.
///
/// The reported position covariance is the cloud's (plus the pending process
/// noise): it leaves out the Monte Carlo error of the cloud's mean, which
/// shrinks as `1/M`, so the filter is slightly overconfident with few
/// particles. Measured on the consistent hover of
/// `tests/estimator_consistency.rs` over seeds 0..10000: mean NEES 3.108 with
/// 1000 particles, 3.055 with 4000, against the EKF's 3.041 on the same data.
///
/// The random stream is a `Xoshiro256PlusPlus` (rand's portable generator)
/// seeded by the caller, so a run is reproducible bit for bit.
#[derive(Debug, Clone)]
pub struct ParticleFilter {
    config: ParticleFilterConfig,
    gate: ChiSquareGate,
    /// Thresholds beyond which the best particle counts as incompatible
    /// ([`DEGENERACY_PROBABILITY`]).
    degeneracy: ChiSquareGate,
    rng: Xoshiro256PlusPlus,
    /// Particle positions `x^[m]`, less [`Self::offset`].
    particles: Vec<Vector3<f64>>,
    /// The shift `Σ u_t δt` of the predictions since the particles were last
    /// written: prediction moves every particle by the same `g`, so it is
    /// applied once here and folded into the particles by the next update.
    offset: Vector3<f64>,
    /// Resampling output, swapped with `particles`.
    scratch: Vec<Vector3<f64>>,
    /// Log-weights of the range update.
    weights: Vec<f64>,
    /// Chunk-local cumulative weights (systematic resampling): the running
    /// sum of the weights within each [`CHUNK`].
    cumulative: Vec<f64>,
    /// Per chunk the cumulative weight before it (see [`cumulative_at`]).
    chunk_starts: Vec<f64>,
    /// Σw of the current update's weights.
    total_weight: f64,
    /// Standard normal draws of the refill, three per particle, drawn ahead
    /// of the update that uses them (see [`RefillNormals`]).
    normals: RefillNormals,
    /// Per-chunk partial sums of an update (the seeds are in `normals`).
    chunks: Vec<ChunkPartial>,
    /// Accepted ranges of the current update: index and variance.
    accepted_ranges: Vec<(usize, f64)>,
    /// Mean and covariance of the particle cloud.
    cloud_mean: Vector3<f64>,
    cloud_cov: Matrix3<f64>,
    /// Process covariance accumulated since the last update (position block).
    pending_r: Matrix3<f64>,
    velocity: Vector3<f64>,
    velocity_cov: Matrix3<f64>,
}

impl ParticleFilter {
    /// A filter with `config.particles` particles drawn from `initial`
    /// (Eq. 5.10), its random stream seeded with `seed`.
    pub fn new(
        config: ParticleFilterConfig,
        initial: &InitialState,
        seed: u64,
    ) -> Result<Self, LocalizationError> {
        config.process.validate()?;
        if config.particles < 2 {
            return Err(LocalizationError::InvalidParameter {
                name: "particles",
                value: config.particles as f64,
                reason: "need at least 2 particles",
            });
        }
        if config.particles > MAX_PARTICLES {
            return Err(LocalizationError::InvalidParameter {
                name: "particles",
                value: config.particles as f64,
                reason: "at most 10 million particles (about 90 bytes each)",
            });
        }
        let m = config.particles;
        let mut pf = Self {
            gate: ChiSquareGate::new(&config.gate)?,
            degeneracy: ChiSquareGate::new(&GateConfig {
                probability: DEGENERACY_PROBABILITY,
            })?,
            config,
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            particles: vec![Vector3::zeros(); m],
            offset: Vector3::zeros(),
            scratch: vec![Vector3::zeros(); m],
            weights: vec![0.0; m],
            cumulative: vec![0.0; m],
            normals: RefillNormals::new(m),
            chunks: vec![ChunkPartial::default(); m.div_ceil(CHUNK)],
            chunk_starts: vec![0.0; m.div_ceil(CHUNK)],
            total_weight: 0.0,
            accepted_ranges: Vec::with_capacity(8),
            cloud_mean: Vector3::zeros(),
            cloud_cov: Matrix3::zeros(),
            pending_r: Matrix3::zeros(),
            velocity: Vector3::zeros(),
            velocity_cov: Matrix3::zeros(),
        };
        pf.reset(initial)?;
        pf.normals.schedule(&mut pf.rng, false);
        Ok(pf)
    }

    /// The configuration.
    pub fn config(&self) -> &ParticleFilterConfig {
        &self.config
    }

    /// The particle positions (for plots; the belief also has the pending
    /// process noise, see the type's doc).
    pub fn particles(&self) -> impl ExactSizeIterator<Item = Vector3<f64>> + '_ {
        self.particles.iter().map(|x| x + self.offset)
    }

    /// Writes the pending prediction shift into the particles.
    fn fold_offset(&mut self) {
        if self.offset != Vector3::zeros() {
            let o = self.offset;
            for x in &mut self.particles {
                *x += o;
            }
            self.offset = Vector3::zeros();
        }
    }

    /// Draws every particle from `N(mean, cov)`.
    fn redraw(&mut self, mean: &Vector3<f64>, cov: &Matrix3<f64>) {
        let l = psd_factor(cov);
        for x in &mut self.particles {
            *x = mean + l * standard_normal3(&mut self.rng);
        }
        self.offset = Vector3::zeros();
    }

    /// Recomputes the cached cloud mean and covariance (`1/(M-1)`).
    fn refresh_cloud_stats(&mut self) {
        let m = self.particles.len() as f64;
        let mean = self.particles.iter().sum::<Vector3<f64>>() / m;
        let mut cov = Matrix3::zeros();
        for x in &self.particles {
            let d = x - mean;
            cov += d * d.transpose();
        }
        self.cloud_mean = mean + self.offset;
        self.cloud_cov = symmetrize3(&(cov / (m - 1.0)));
    }

    /// The predicted position covariance: cloud plus pending process noise.
    fn predicted_cov(&self) -> Matrix3<f64> {
        self.cloud_cov + self.pending_r
    }

    /// Step 7 of Alg. 4 fused into one chunked pass over the particles (three
    /// loops per chunk over data in L1, `kernels::weigh_chunk`): for
    /// particle `i` the quadratic form `quad_i = d^T Q'^{-1} d`,
    /// `d = z_rel - x^[i]` (`z_rel` is the fix less the pending shift), its
    /// weight `w_i = exp(-quad_i / 2)` ([`weight_of_quad`]), written as the
    /// chunk-local running sum into `self.cumulative`, and per chunk `Σw`,
    /// `Σw²` and the smallest `quad` (from the largest weight,
    /// [`quad_of_weight`]); then the chunk start offsets. Returns the
    /// effective sample size `(Σw)²/Σw²` and the smallest `quad` of the set.
    ///
    /// The weights are not divided by the largest one (no max pass). This is
    /// exact enough because `w_i = exp(-quad_i / 2) <= 1` cannot overflow,
    /// and the caller declares the update degenerate (and redraws) unless the
    /// best particle has `quad <= ` the [`DEGENERACY_PROBABILITY`] quantile
    /// (about 45 for 3 dof): in every update that resamples, the best weight
    /// is at least `exp(-22.5)` ≈ 1.7e-10 and its square 2.9e-20, far from
    /// underflow (`exp` underflows to subnormals below `exp(-708)` ≈ 2.2e-308).
    /// A particle whose weight does lose precision to underflow weighs less
    /// than 1.3e-298 of the best one: its chance to be drawn
    /// (`M w_i / Σw` < 1e-288 for `M` < 1e9) is nil, with or without the max
    /// subtraction (and `weight_of_quad` stops at `exp(-700)` anyway). Resampling and the ESS are invariant to the common scale
    /// of the weights, so the result is the max-subtracted one up to
    /// rounding. A NaN `quad` (never expected: the inputs are checked) makes
    /// the sums and the ESS NaN, which the degeneracy test catches.
    fn weigh_fix(&mut self, z_rel: &Vector3<f64>, q_prime_inv: &Matrix3<f64>) -> (f64, f64) {
        let form = QuadForm::new(z_rel, q_prime_inv);
        let weigh = |((cum, xs), part): ((&mut [f64], &[Vector3<f64>]), &mut ChunkPartial)| {
            kernels::weigh_chunk(&form, cum, xs, part);
        };
        if in_parallel(self.particles.len()) {
            self.cumulative
                .par_chunks_mut(CHUNK)
                .zip(self.particles.par_chunks(CHUNK))
                .zip(self.chunks.par_iter_mut())
                .for_each(weigh);
        } else {
            self.cumulative
                .chunks_mut(CHUNK)
                .zip(self.particles.chunks(CHUNK))
                .zip(self.chunks.iter_mut())
                .for_each(weigh);
        }
        let (sum, sum_sq) = self.set_chunk_starts();
        let min_quad = self
            .chunks
            .iter()
            .map(|c| c.min_quad)
            .fold(f64::INFINITY, f64::min);
        (sum * sum / sum_sq, min_quad)
    }

    /// Turns the log-weights in `self.weights` into weights (max-subtracted
    /// exponentials), written as chunk-local running sums into
    /// `self.cumulative` with the chunk sums and start offsets, and returns
    /// their effective sample size `(Σw)²/Σw²` and the largest log-weight.
    fn exponentiate_weights(&mut self) -> (f64, f64) {
        let max_lw = if in_parallel(self.weights.len()) {
            self.weights
                .par_chunks(CHUNK)
                .map(|c| c.iter().copied().fold(f64::NEG_INFINITY, f64::max))
                .reduce(|| f64::NEG_INFINITY, f64::max)
        } else {
            self.weights.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        };
        let exp_chunk = |((cum, lw), part): ((&mut [f64], &[f64]), &mut ChunkPartial)| {
            let (mut sum, mut sum_sq) = (0.0, 0.0);
            for (c, lw) in cum.iter_mut().zip(lw) {
                let w = (lw - max_lw).exp();
                sum += w;
                sum_sq += w * w;
                *c = sum;
            }
            part.sum = sum;
            part.sum_sq = sum_sq;
        };
        if in_parallel(self.weights.len()) {
            self.cumulative
                .par_chunks_mut(CHUNK)
                .zip(self.weights.par_chunks(CHUNK))
                .zip(self.chunks.par_iter_mut())
                .for_each(exp_chunk);
        } else {
            self.cumulative
                .chunks_mut(CHUNK)
                .zip(self.weights.chunks(CHUNK))
                .zip(self.chunks.iter_mut())
                .for_each(exp_chunk);
        }
        let (sum, sum_sq) = self.set_chunk_starts();
        (sum * sum / sum_sq, max_lw)
    }

    /// Sets every chunk's start offset (the cumulative weight before it) from
    /// the chunk sums, in chunk order, and returns `(Σw, Σw²)` of the set.
    /// The global cumulative weight of particle `i` is then
    /// [`cumulative_at`]`(i)` = `start[c] + local[i]`: monotone in `i`, since
    /// within a chunk the local sums are, and the last particle of chunk `c`
    /// gives `start[c] + sum[c]`, which is bit for bit `start[c + 1]`.
    fn set_chunk_starts(&mut self) -> (f64, f64) {
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        for (start, c) in self.chunk_starts.iter_mut().zip(&self.chunks) {
            *start = sum;
            sum += c.sum;
            sum_sq += c.sum_sq;
        }
        self.total_weight = sum;
        (sum, sum_sq)
    }

    /// Systematic resampling (Alg. 4 steps 10-13) of `particles` with the
    /// cumulative weights left by [`Self::exponentiate_weights`] or
    /// [`Self::weigh_fix`] (not normalised): one uniform offset, `M` evenly
    /// spaced pointers into the cumulative weights. The copies of a particle
    /// come out adjacent.
    fn resample_systematic(&mut self) {
        let m = self.particles.len();
        let (starts, local) = (&self.chunk_starts, &self.cumulative);
        let step = self.total_weight / m as f64;
        let mut target = self.rng.random::<f64>() * step;
        // `start + local[i]` is `cumulative_at(i)`, with the chunk's start
        // offset kept while `i` stays in its chunk.
        let (mut i, mut start) = (0, starts.first().copied().unwrap_or(0.0));
        for slot in &mut self.scratch {
            while target > start + local[i] && i + 1 < m {
                i += 1;
                if i % CHUNK == 0 {
                    start = starts[i / CHUNK];
                }
            }
            *slot = self.particles[i];
            target += step;
        }
        std::mem::swap(&mut self.particles, &mut self.scratch);
    }

    /// Systematic resampling (Alg. 4 steps 10-13) fused with the optimal
    /// proposal refill of [`Refill::OptimalProposal`] and the cloud statistics:
    /// output particle `k` is drawn from `N(x̄^[i] + K'(z - x̄^[i]), R'_t)`
    /// where `i` is the source of the `k`-th systematic pointer `(u + k) Σw/M`
    /// into the cumulative weights left by [`Self::weigh_fix`] and `x̄^[i]`
    /// includes the pending prediction shift. Runs in [`CHUNK`]s of output
    /// particles, each in four tight loops over data in L1 (the chunk's
    /// normals; the systematic walk, copying each slot's source; the proposal
    /// draw, without branches; the statistics): measured with
    /// `examples/pf_cost.rs -- 5000 40` (min per update), 117 us with walk and
    /// draw in one loop on the buffered normals, 109 us with the normals drawn
    /// inside that loop, 107 us split as here, and 117 us with the statistics
    /// folded into the draw loop (fewer live registers per loop pay more than
    /// the extra passes over L1 cost). Per particle on the quiet VM: normals
    /// 7.0 ns (three ziggurat draws), walk 3.3, draw 2.1, statistics 1.4.
    /// The normals come from [`RefillNormals`] (drawn ahead on the pool,
    /// otherwise here): `examples/pf_cost.rs -- 5000 awake 10` with
    /// `GAP_US=25` (other work between updates, as in `mrl replay`), 57.5-59.7
    /// us per update before, 52.9-53.2 us with the draws ahead (back to back,
    /// `GAP_US=0`, there is no idle thread and it changes nothing measurable:
    /// 58-91 vs 65-67 us on the noisy VM).
    fn resample_into_optimal_proposal(
        &mut self,
        z: &Vector3<f64>,
        k_prime: &Matrix3<f64>,
        l_prime: &Matrix3<f64>,
    ) {
        let m = self.particles.len();
        let step = self.total_weight / m as f64;
        let u = self.rng.random::<f64>();
        // x' = (I - K') (x + o) + K' z + L' n = A x + c + L' n.
        let a = Matrix3::identity() - k_prime;
        let c = a * self.offset + k_prime * z;
        let (particles, local, starts) = (&self.particles, &self.cumulative, &self.chunk_starts);
        let proposal = Proposal {
            a,
            c,
            l: *l_prime,
            z: *z,
        };
        let all_normals = &self.normals.chunks;
        type Work<'a> = (usize, (&'a mut [Vector3<f64>], &'a mut ChunkPartial));
        let refill = |(chunk_index, (out, part)): Work<'_>| {
            // The chunk's standard normals, drawn ahead by an idle thread of
            // the pool, or now, in one tight loop.
            let mut drawn = lock(&all_normals[chunk_index]);
            if !drawn.ready {
                drawn.fill();
            }
            let normals = &drawn.values;
            let k0 = chunk_index * CHUNK;
            systematic_walk(out, k0, u, step, particles, starts, local);
            kernels::draw_chunk(&proposal, out, normals, part);
        };
        let parallel = in_parallel(m);
        if parallel {
            self.scratch
                .par_chunks_mut(CHUNK)
                .zip(self.chunks.par_iter_mut())
                .enumerate()
                .for_each(refill);
        } else {
            self.scratch
                .chunks_mut(CHUNK)
                .zip(self.chunks.iter_mut())
                .enumerate()
                .for_each(refill);
        }
        self.normals.schedule(&mut self.rng, parallel);
        std::mem::swap(&mut self.particles, &mut self.scratch);
        self.offset = Vector3::zeros();
        let (s1, s2) = self
            .chunks
            .iter()
            .fold((Vector3::zeros(), Matrix3::zeros()), |(s1, s2), p| {
                (s1 + p.s1, s2 + p.s2)
            });
        let mf = m as f64;
        let mean_d = s1 / mf;
        self.cloud_mean = z + mean_d;
        self.cloud_cov = symmetrize3(&((s2 - s1 * mean_d.transpose()) / (mf - 1.0)));
    }

    /// Empty report with the particle filter's fields.
    fn report(nis: f64, dof: usize, accepted: usize, rejected: usize, ess: f64) -> UpdateReport {
        UpdateReport {
            nis,
            dof,
            accepted,
            rejected,
            ess: Some(ess),
            recovered: false,
        }
    }
}

impl PositionEstimator for ParticleFilter {
    fn name(&self) -> &'static str {
        "pf"
    }

    /// Redraws the particles from the initial position belief (Eq. 5.10) and
    /// takes its velocity; the random stream continues.
    fn reset(&mut self, initial: &InitialState) -> Result<(), LocalizationError> {
        initial.validate()?;
        let cov = symmetrize3(&initial.position_cov);
        self.redraw(&initial.position, &cov);
        self.refresh_cloud_stats();
        self.pending_r = Matrix3::zeros();
        self.velocity = initial.velocity;
        self.velocity_cov = symmetrize3(&initial.velocity_cov);
        Ok(())
    }

    /// Alg. 4 step 5: `x̄^[m] = g(u_t, x^[m])` for every particle (no noise:
    /// the process noise enters through `Q'_t` and `R'_t` at the update), as
    /// the common offset of the type's doc.
    fn predict(&mut self, u_velocity: &Vector3<f64>, dt_s: f64) -> Result<(), LocalizationError> {
        check_predict_input(u_velocity, dt_s)?;
        let shift = u_velocity * dt_s;
        self.offset += shift; // applied lazily: the same shift for every particle
        self.cloud_mean += shift;
        self.pending_r += self.config.process.r_position(dt_s);
        self.velocity = *u_velocity;
        self.velocity_cov = self.config.process.r_velocity();
        Ok(())
    }

    /// Alg. 4 steps 2-18 with `H_t = [I 0]`: `Q'_t = Q_t + R_t`,
    /// `R'_t = (R_t^{-1} + Q_t^{-1})^{-1}` (computed as `R - R Q'^{-1} R`,
    /// which also holds for a zero `R_t`), log-weights
    /// `-½ (z - x̄)^T Q'^{-1} (z - x̄)`, systematic resampling, refill per
    /// [`Refill`]. Gated first on the NIS of the cloud mean against the
    /// predicted covariance plus `Q_t` (3 dof); the report carries the ESS.
    fn update_fix(
        &mut self,
        z: &Vector3<f64>,
        q_t: &Matrix3<f64>,
    ) -> Result<UpdateReport, LocalizationError> {
        let q = check_fix_input(z, q_t)?;
        let nis = mahalanobis2(&(z - self.cloud_mean), &(self.predicted_cov() + q))?;
        if !nis.is_finite() {
            return Err(LocalizationError::NonFinite { what: "NIS" });
        }
        self.gate.check(nis, 3)?;

        let r = self.pending_r;
        let q_prime = symmetrize3(&(q + r)); // step 3
        let q_prime_chol = q_prime
            .cholesky()
            .ok_or(LocalizationError::NotPositiveDefinite { what: "Q'_t" })?;
        let q_prime_inv = q_prime_chol.inverse();
        let r_q_inv = r * q_prime_inv; // K' = R Q'^{-1}
        let r_prime = symmetrize3(&(r - r_q_inv * r)); // step 2

        // Step 7 with the pending shift: d = z - (x + o).
        let (ess, min_quad) = self.weigh_fix(&(z - self.offset), &q_prime_inv);
        self.pending_r = Matrix3::zeros();
        let mut report = Self::report(nis, 3, 1, 0, ess);

        if is_degenerate(min_quad, ess, self.degeneracy.threshold(3)) {
            // No particle explains the fix: the prior cloud is useless.
            self.redraw(z, &q);
            self.refresh_cloud_stats();
            report.recovered = true;
            return Ok(report);
        }

        let l_prime = psd_factor(&r_prime);
        match self.config.refill {
            Refill::OptimalProposal => self.resample_into_optimal_proposal(z, &r_q_inv, &l_prime),
            Refill::ThesisMean => {
                self.fold_offset();
                self.resample_systematic();
                let m = self.particles.len() as f64;
                let mean = self.particles.iter().sum::<Vector3<f64>>() / m; // step 14
                // Resampled copies are adjacent; keep the first of each run.
                let mut previous = None;
                for x in &mut self.particles {
                    let original = *x;
                    if previous == Some(original) {
                        *x = mean + l_prime * standard_normal3(&mut self.rng); // step 17
                    }
                    previous = Some(original);
                }
                self.refresh_cloud_stats();
            }
        }
        Ok(report)
    }

    /// Bootstrap update on the camera ranges: the ranges are nonlinear in the
    /// position, so the optimal proposal of [`Refill`] does not apply (nor does
    /// the thesis' refill). Each range is first gated (1 dof) against the
    /// predicted belief at its mean; the pending process noise is then sampled
    /// into the particles, which are weighted by
    /// `Π N(l_i | |x - p_i|, σ_l² + u^T Σ_pi u)` (the variance taken along the
    /// line of sight of the cloud mean; it varies negligibly over the cloud)
    /// and systematically resampled. If no particle is compatible with the
    /// ranges the set is redrawn around the best one with the predicted
    /// covariance (`recovered`). The report's `nis` sums the accepted ranges'
    /// NIS, each against the predicted belief.
    ///
    /// Errors (belief unchanged): [`LocalizationError::TooFewStations`] for an
    /// empty slice, invalid ranges, [`LocalizationError::Gated`] (smallest NIS)
    /// when no range passes the gate.
    fn update_ranges(&mut self, ranges: &[RangeMeasurement]) -> Result<UpdateReport, LocalizationError> {
        if ranges.is_empty() {
            return Err(LocalizationError::TooFewStations { needed: 1, got: 0 });
        }
        for m in ranges {
            m.validate()?;
        }
        let predicted = self.predicted_cov();
        self.accepted_ranges.clear();
        let (mut nis_sum, mut rejected) = (0.0, 0);
        let mut smallest_gated: Option<(f64, f64)> = None;
        for (j, m) in ranges.iter().enumerate() {
            let Some((r, u)) = m.predict(&self.cloud_mean) else {
                rejected += 1;
                continue;
            };
            let var = m.variance_along(&u);
            let s = (u.transpose() * predicted * u)[(0, 0)] + var;
            let nis = (m.range_m - r).powi(2) / s;
            match self.gate.check(nis, 1) {
                Ok(()) if var > 0.0 => {
                    nis_sum += nis;
                    self.accepted_ranges.push((j, var));
                }
                Ok(()) => rejected += 1, // zero variance: a Dirac likelihood
                Err(LocalizationError::Gated { nis, threshold }) => {
                    rejected += 1;
                    if smallest_gated.is_none_or(|(n, _)| nis < n) {
                        smallest_gated = Some((nis, threshold));
                    }
                }
                Err(e) => return Err(e),
            }
        }
        let accepted = self.accepted_ranges.len();
        if accepted == 0 {
            return Err(match smallest_gated {
                Some((nis, threshold)) => LocalizationError::Gated { nis, threshold },
                None => LocalizationError::IllConditioned {
                    what: "usable ranges (estimate on a station or zero variance)",
                    value: 0.0,
                },
            });
        }

        let l_r = psd_factor(&self.pending_r);
        let o = self.offset;
        for x in &mut self.particles {
            *x += o + l_r * standard_normal3(&mut self.rng);
        }
        self.offset = Vector3::zeros();
        self.pending_r = Matrix3::zeros();
        let mut best = (f64::NEG_INFINITY, 0);
        for (k, (lw, x)) in self.weights.iter_mut().zip(&self.particles).enumerate() {
            let mut acc = 0.0;
            for &(j, var) in &self.accepted_ranges {
                let m = &ranges[j];
                let e = m.range_m - (x - m.station).norm();
                acc -= 0.5 * e * e / var;
            }
            *lw = acc;
            if acc > best.0 {
                best = (acc, k);
            }
        }
        let (ess, max_lw) = self.exponentiate_weights();
        let mut report = Self::report(nis_sum, accepted, accepted, rejected, ess);
        if is_degenerate(-2.0 * max_lw, ess, self.degeneracy.threshold(accepted)) {
            let centre = self.particles[best.1];
            self.redraw(&centre, &predicted);
            report.recovered = true;
        } else {
            self.resample_systematic();
        }
        self.refresh_cloud_stats();
        Ok(report)
    }

    fn estimate(&self) -> Estimate {
        Estimate {
            position: self.cloud_mean,
            velocity: self.velocity,
            position_cov: self.predicted_cov(),
            velocity_cov: self.velocity_cov,
        }
    }
}

/// Whether the particle loops over `m` particles run on rayon's pool: with
/// more than one thread and at least two chunks when called from a thread of
/// the pool, [`PARALLEL_CHUNKS`] from elsewhere (the chunks and their order
/// are the same either way, so the result is too).
fn in_parallel(m: usize) -> bool {
    let chunks = m.div_ceil(CHUNK);
    let needed = if rayon::current_thread_index().is_some() {
        2
    } else {
        PARALLEL_CHUNKS
    };
    chunks >= needed && rayon::current_num_threads() > 1
}

/// Runs `f` on a thread of rayon's global pool (the caller waits; on the
/// calling thread if it is one of the pool's) with every other thread of the
/// pool kept awake until `f` returns, so that the particle loops of an
/// update called from `f` are shared without waking a sleeping worker first.
///
/// Each other thread runs a spinner task that executes whatever it can steal
/// (`rayon::yield_now`) until `f` is done. Worth it when `f` calls a
/// parallel update every few tens of microseconds, as `mrl replay` does: an
/// idle rayon worker falls asleep within that time, and its wake-up costs
/// the update most of what the second core saves (measured with
/// `examples/pf_cost.rs -- 5000 pool 10` on the project's 2-core VM: 62 us
/// per update back to back, 90 us with `GAP_US=20`, 101 us with 50-100 us
/// gaps; sequential 104 us). The spinners take the other cores for the
/// duration of `f`, which only pays while those cores are otherwise idle:
/// with another build running on the 2-core VM, `cargo bench -p sim --bench
/// replay` gave `replay_pf_5000` 115-139 ms with them against 71-80 ms
/// without (a spinner preempted while holding a stolen chunk stalls the
/// update; yielding to the OS when idle did not reliably help: 78-122 ms),
/// and 38 ms against 64 ms on the quieter VM. The results do not depend on
/// them (see [`CHUNK`]).
///
/// This cannot hang. A spinner that runs on `f`'s own thread (which happens
/// only once `f` has returned and the scope waits for its tasks) returns at
/// once. And a spinner never runs beneath work that `f` waits for: rayon's
/// thieves take the oldest task of a queue, and the spinners are queued
/// before any of `f`'s parallel work, so no piece of it leaves `f`'s thread
/// before the spinners have; that also holds with several such calls in the
/// pool at once, so their spinners cannot wait on each other in a cycle. A
/// panic in `f` stops the spinners too.
pub fn on_awake_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let done = &AtomicBool::new(false);
    rayon::scope(|s| {
        let caller = rayon::current_thread_index();
        for _ in 1..rayon::current_num_threads() {
            s.spawn(move |_| {
                if rayon::current_thread_index() == caller {
                    return;
                }
                while !done.load(Ordering::Acquire) {
                    if rayon::yield_now() != Some(rayon::Yield::Executed) {
                        std::hint::spin_loop();
                    }
                }
            });
        }
        let _done = SetOnDrop(done);
        f()
    })
}

/// The standard normals of the next optimal-proposal refill, three per
/// particle, chunk by chunk ([`CHUNK`]), each chunk drawn from its own seed.
///
/// The seeds are taken from the filter's stream as soon as a refill has used
/// the previous draws (and at construction), so the next update's normals
/// are known before its fix arrives. On rayon's pool (when the update's
/// passes run in parallel, as in `mrl replay`) a background task then draws
/// them on a thread that would otherwise idle until the next update (about
/// 17 MRL steps later); the refill draws any chunk the task has not reached
/// (or waits for the one it is drawing). The normals are about half of the
/// refill's work (7.0 of 13.8 ns per particle, see
/// `resample_into_optimal_proposal`). Who draws a chunk changes nothing: its
/// values depend on its seed alone, so the filter's results are the same
/// with or without the task, on any number of threads.
#[derive(Debug)]
struct RefillNormals {
    chunks: Arc<[Mutex<NormalChunk>]>,
}

/// One chunk of [`RefillNormals`].
#[derive(Debug, Clone)]
struct NormalChunk {
    seed: u64,
    /// Whether `values` hold the draws of `seed`.
    ready: bool,
    values: Vec<f64>,
}

impl NormalChunk {
    /// Draws the chunk's standard normals from its seed, four per loop
    /// iteration (the same values in the same order as one at a time): the
    /// ziggurat's rare branch calls `exp`, so a one-draw loop kept its
    /// pointers on the stack; `examples/pf_cost.rs -- 5000 20`, three
    /// interleaved rounds, 94.3-94.9 us per update against 97.2-98.5 us.
    fn fill(&mut self) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(self.seed);
        let mut quads = self.values.chunks_exact_mut(4);
        for q in &mut quads {
            let a: f64 = StandardNormal.sample(&mut rng);
            let b: f64 = StandardNormal.sample(&mut rng);
            let c: f64 = StandardNormal.sample(&mut rng);
            let d: f64 = StandardNormal.sample(&mut rng);
            q.copy_from_slice(&[a, b, c, d]);
        }
        for v in quads.into_remainder() {
            *v = StandardNormal.sample(&mut rng);
        }
        self.ready = true;
    }
}

impl RefillNormals {
    /// Room for the normals of `m` particles, not yet seeded.
    fn new(m: usize) -> Self {
        let chunks = (0..m.div_ceil(CHUNK))
            .map(|c| {
                Mutex::new(NormalChunk {
                    seed: 0,
                    ready: false,
                    values: vec![0.0; 3 * CHUNK.min(m - c * CHUNK)],
                })
            })
            .collect();
        Self { chunks }
    }

    /// Seeds every chunk for the next refill from `rng`, in chunk order; with
    /// `ahead`, hands their drawing to a task on rayon's pool.
    fn schedule(&self, rng: &mut Xoshiro256PlusPlus, ahead: bool) {
        for chunk in self.chunks.iter() {
            let mut chunk = lock(chunk);
            chunk.seed = rng.random::<u64>();
            chunk.ready = false;
        }
        if ahead {
            let chunks = Arc::clone(&self.chunks);
            rayon::spawn(move || {
                for chunk in chunks.iter() {
                    // A chunk the refill holds is its own to draw.
                    if let Ok(mut chunk) = chunk.try_lock()
                        && !chunk.ready
                    {
                        chunk.fill();
                    }
                }
            });
        }
    }
}

impl Clone for RefillNormals {
    /// A copy of its own: a clone of the filter must not share (and reseed)
    /// the original's draws.
    fn clone(&self) -> Self {
        Self {
            chunks: self.chunks.iter().map(|c| Mutex::new(lock(c).clone())).collect(),
        }
    }
}

/// Locks `m`; a panic while it was held leaves at worst a chunk not `ready`
/// (redrawn when used), so a poisoned lock is taken as it is.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Sets its flag when dropped (on return and on a panic alike).
struct SetOnDrop<'a>(&'a AtomicBool);

impl Drop for SetOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

/// One chunk's share of an update: its partial sums.
#[derive(Debug, Clone, Copy, Default)]
struct ChunkPartial {
    /// Σw and Σw² of the chunk's weights.
    sum: f64,
    sum_sq: f64,
    /// Smallest `quad` of the chunk ([`ParticleFilter::weigh_fix`]).
    min_quad: f64,
    /// Σd and Σd dᵀ of the chunk's new particles about the fix.
    s1: Vector3<f64>,
    s2: Matrix3<f64>,
}

/// The fix's quadratic form `d^T W d`, `d = z - x`, of [`ParticleFilter::weigh_fix`]: `z`
/// and the six distinct entries of the symmetric `W = Q'^{-1}`.
#[derive(Debug, Clone, Copy)]
struct QuadForm {
    z: Vector3<f64>,
    w: [f64; 6],
}

impl QuadForm {
    fn new(z: &Vector3<f64>, w: &Matrix3<f64>) -> Self {
        Self {
            z: *z,
            w: [w[(0, 0)], w[(0, 1)], w[(0, 2)], w[(1, 1)], w[(1, 2)], w[(2, 2)]],
        }
    }
}

/// The optimal-proposal draw of [`ParticleFilter::resample_into_optimal_proposal`]:
/// `x' = A x + c + L n` for a resampled `x` and standard normals `n`; the statistics are
/// taken about the fix `z`.
#[derive(Debug, Clone, Copy)]
struct Proposal {
    a: Matrix3<f64>,
    c: Vector3<f64>,
    l: Matrix3<f64>,
    z: Vector3<f64>,
}

/// The particle filter's vectorised chunk loops, compiled twice: for the build's target
/// and, on x86-64, with AVX2 (four `f64` lanes instead of SSE2's two), the latter chosen at
/// run time when the processor has it. Plain multiplies and adds in both (no fused
/// multiply-add: Rust never contracts `a * b + c`, and FMA is not enabled), so the two give
/// the same results bit for bit (tested) and a run does not depend on the machine's
/// vector width. Measured with `examples/pf_cost.rs -- 5000 20` (sequential, min per
/// update) on the 2-core VM: 91-95 us with the SSE2 loops, 78-82 us with the whole crate
/// built for `x86-64-v3`; the weights and the proposal draws are the loops that gain (a
/// fourth each), the ziggurat normals and the systematic walk are scalar code.
mod kernels {
    use nalgebra::Vector3;

    use super::{ChunkPartial, Proposal, QuadForm, quad_of_weight, weight_of_quad};

    /// Whether the AVX2 versions run (checked once; `MRL_NO_AVX2` set in the environment
    /// forces the portable ones, for comparisons).
    #[cfg(target_arch = "x86_64")]
    fn use_avx2() -> bool {
        use std::sync::OnceLock;
        static AVX2: OnceLock<bool> = OnceLock::new();
        *AVX2.get_or_init(|| {
            std::arch::is_x86_feature_detected!("avx2") && std::env::var_os("MRL_NO_AVX2").is_none()
        })
    }

    /// Defines `$name` (dispatching) over the portable body `$body`, with an AVX2 copy.
    macro_rules! dispatched {
        ($(#[$doc:meta])* fn $name:ident($($arg:ident: $ty:ty),*) => $body:ident, $avx2:ident) => {
            $(#[$doc])*
            pub(super) fn $name($($arg: $ty),*) {
                #[cfg(target_arch = "x86_64")]
                if use_avx2() {
                    // SAFETY: `$avx2` only differs from `$body` in being compiled with AVX2
                    // enabled, and `use_avx2` has checked that this processor has it.
                    #[allow(unsafe_code)]
                    unsafe {
                        return $avx2($($arg),*);
                    }
                }
                $body($($arg),*)
            }

            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            fn $avx2($($arg: $ty),*) {
                $body($($arg),*)
            }
        };
    }

    dispatched! {
        /// Step 7 of Alg. 4 for one chunk ([`super::ParticleFilter::weigh_fix`]): the
        /// quadratic forms, the weights as their running sum in `cum`, and the chunk's `Σw`,
        /// `Σw²` and smallest `quad` in `part`.
        fn weigh_chunk(form: &QuadForm, cum: &mut [f64], xs: &[Vector3<f64>], part: &mut ChunkPartial)
            => weigh_chunk_body, weigh_chunk_avx2
    }

    dispatched! {
        /// The proposal draw and the statistics for one chunk of resampled particles `out`
        /// ([`super::ParticleFilter::resample_into_optimal_proposal`]), three normals per
        /// particle.
        fn draw_chunk(p: &Proposal, out: &mut [Vector3<f64>], normals: &[f64], part: &mut ChunkPartial)
            => draw_chunk_body, draw_chunk_avx2
    }

    /// The portable body of [`weigh_chunk`].
    #[inline(always)]
    pub(super) fn weigh_chunk_body(
        form: &QuadForm,
        cum: &mut [f64],
        xs: &[Vector3<f64>],
        part: &mut ChunkPartial,
    ) {
        let [w00, w01, w02, w11, w12, w22] = form.w;
        let z = form.z;
        // The quadratic forms first, in a loop of its own that the compiler vectorises (no
        // calls, no reduction), then the weights (vectorised too) and their running sum
        // over the chunk, still in L1.
        for (c, x) in cum.iter_mut().zip(xs) {
            let (dx, dy, dz) = (z.x - x.x, z.y - x.y, z.z - x.z);
            *c = w00 * dx * dx
                + w11 * dy * dy
                + w22 * dz * dz
                + 2.0 * (w01 * dx * dy + w02 * dx * dz + w12 * dy * dz);
        }
        for c in cum.iter_mut() {
            *c = weight_of_quad(*c);
        }
        // The largest weight rides along the running sum (its chain is as long as the
        // sum's, so it costs nothing); not `f64::max`, whose NaN handling lengthens it. A
        // NaN weight is skipped here and makes the sums NaN.
        let (mut sum, mut sum_sq, mut max_w) = (0.0, 0.0, 0.0);
        for c in cum.iter_mut() {
            let w = *c;
            sum += w;
            sum_sq += w * w;
            if w > max_w {
                max_w = w;
            }
            *c = sum;
        }
        part.sum = sum;
        part.sum_sq = sum_sq;
        part.min_quad = quad_of_weight(max_w);
    }

    /// The portable body of [`draw_chunk`].
    #[inline(always)]
    pub(super) fn draw_chunk_body(
        p: &Proposal,
        out: &mut [Vector3<f64>],
        normals: &[f64],
        part: &mut ChunkPartial,
    ) {
        let (a, c, l, z) = (p.a, p.c, p.l, p.z);
        let (l00, l01, l02, l10, l11, l12, l20, l21, l22) = (
            l[(0, 0)],
            l[(0, 1)],
            l[(0, 2)],
            l[(1, 0)],
            l[(1, 1)],
            l[(1, 2)],
            l[(2, 0)],
            l[(2, 1)],
            l[(2, 2)],
        );
        // The proposal draw for every slot, without branches.
        for (slot, n) in out.iter_mut().zip(normals.chunks_exact(3)) {
            let x = a * *slot + c;
            let (n0, n1, n2) = (n[0], n[1], n[2]);
            let x0 = x.x + l00 * n0 + l01 * n1 + l02 * n2;
            let x1 = x.y + l10 * n0 + l11 * n1 + l12 * n2;
            let x2 = x.z + l20 * n0 + l21 * n1 + l22 * n2;
            *slot = Vector3::new(x0, x1, x2);
        }
        // Statistics about the fix z (close to the cloud: no cancellation), in a loop of
        // their own over the chunk (in L1): fewer live registers in the loop above.
        let (mut s1, mut s2) = ([0.0f64; 3], [0.0f64; 6]);
        for x in out.iter() {
            let (d0, d1, d2) = (x.x - z.x, x.y - z.y, x.z - z.z);
            s1[0] += d0;
            s1[1] += d1;
            s1[2] += d2;
            s2[0] += d0 * d0;
            s2[1] += d0 * d1;
            s2[2] += d0 * d2;
            s2[3] += d1 * d1;
            s2[4] += d1 * d2;
            s2[5] += d2 * d2;
        }
        part.s1 = Vector3::from(s1);
        part.s2 = nalgebra::Matrix3::new(s2[0], s2[1], s2[2], s2[1], s2[3], s2[4], s2[2], s2[4], s2[5]);
    }
}

/// The walk of systematic resampling for the output slots `out`, the first
/// of them slot `k0`: each slot `k` gets the first source particle whose
/// cumulative weight ([`cumulative_at`]) reaches the pointer `(u + k) step`.
/// A function of its own, not inlined into the refill: in the refill's body
/// the draw loop's constants took the registers and the walk kept its state
/// on the stack.
#[inline(never)]
fn systematic_walk(
    out: &mut [Vector3<f64>],
    k0: usize,
    u: f64,
    step: f64,
    particles: &[Vector3<f64>],
    starts: &[f64],
    local: &[f64],
) {
    let m = particles.len();
    // The first source whose cumulative weight reaches the target; its
    // chunk's start offset.
    let mut i = first_reaching(m, (u + k0 as f64) * step, |i| cumulative_at(starts, local, i));
    let mut start = starts[i / CHUNK];
    let mut source = particles[i];
    let mut next_cumulative = start + local[i];
    // The output index as a float, counted up by 1.0: exact (below 2^53), so
    // bit for bit `(k0 + j) as f64`, without the conversion.
    let mut k_f = k0 as f64;
    for slot in out.iter_mut() {
        let target = (u + k_f) * step;
        k_f += 1.0;
        if target > next_cumulative && i + 1 < m {
            // Walk to the next source that reaches the target, `start +
            // local[i]` as in `cumulative_at`.
            loop {
                i += 1;
                if i % CHUNK == 0 {
                    start = starts[i / CHUNK];
                }
                next_cumulative = start + local[i];
                if target > next_cumulative && i + 1 < m {
                    continue;
                }
                break;
            }
            source = particles[i];
        }
        *slot = source;
    }
}

/// The weights are degenerate when even the best particle's squared
/// Mahalanobis distance `min_quad` (`-2 max_lw`) exceeds `threshold`, or when
/// anything is not finite (a NaN `min_quad` or ESS, an ESS of `0/0` when every
/// weight underflowed).
fn is_degenerate(min_quad: f64, ess: f64, threshold: f64) -> bool {
    min_quad.is_nan() || min_quad > threshold || !ess.is_finite()
}

/// The global cumulative weight of particle `i` from the chunk start offsets
/// and the chunk-local running sums ([`ParticleFilter::set_chunk_starts`]).
fn cumulative_at(starts: &[f64], local: &[f64], i: usize) -> f64 {
    starts[i / CHUNK] + local[i]
}

/// The first `i < m` with `cum(i) >= target` for a monotone `cum` (binary
/// search), or `m - 1` if there is none.
fn first_reaching(m: usize, target: f64, cum: impl Fn(usize) -> f64) -> usize {
    let (mut lo, mut hi) = (0, m);
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if cum(mid) < target {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo.min(m - 1)
}

/// The particle weight `exp(-quad / 2)` of a quadratic form `quad >= 0`
/// (Alg. 4 step 7), in straight-line code that the compiler vectorises (the
/// library `exp` is a call per particle). Measured with
/// `examples/pf_cost.rs -- 5000 20` (min per update, three interleaved
/// rounds): 96.9-100.0 us against 99.8-101.2 us with `f64::exp`; a
/// single-precision version was no faster (94.7-96.8 us) and, its argument
/// rounded to `f32`, 4e-6 off.
///
/// `exp(x) = 2^k e^r` with `k` the integer nearest `x / ln 2` (by the
/// `1.5 * 2^52` rounding trick), `r = x - k ln 2` in two parts (fdlibm's
/// Cody-Waite constants) and `e^r`, `|r| <= ln 2 / 2`, by its Taylor
/// polynomial to degree 12 (remainder below 1.6e-16 relative): within 1e-15
/// of `f64::exp` (the test below). Mul and add only, no fused multiply-add,
/// so the value is the same on every x86-64 and with any vector width.
/// `quad` beyond 1400 (`x < -700`) gives `exp(-700)` ≈ 1e-304 instead of
/// smaller: such a particle is never drawn (its share of `Σw` is below 1e-285
/// whenever the update resamples, see [`ParticleFilter::weigh_fix`]) and its
/// square still underflows to 0 in `Σw²`. A NaN `quad` gives NaN.
#[inline(always)]
fn weight_of_quad(quad: f64) -> f64 {
    const LOG2_E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 0.693_147_180_369_123_8; // 0x1.62e42feep-1: 32 bits, so k * LN2_HI is exact
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const ROUND: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
    /// `1/j!` for `j` = 11 down to 0 (Horner's order after `1/12!`).
    const INV_FACTORIALS: [f64; 12] = [
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        1.0 / 2.0,
        1.0,
        1.0,
    ];
    let x = -0.5 * quad;
    // Not `f64::max`, which would turn a NaN into -700.
    let x = if x < -700.0 { -700.0 } else { x };
    let t = x * LOG2_E + ROUND;
    let k = t - ROUND;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let mut p = 1.0 / 479_001_600.0; // 1/12!
    for c in INV_FACTORIALS {
        p = p * r + c;
    }
    // `t`'s low mantissa bits hold `k` (two's complement, |k| <= 1010).
    let k_bits = t.to_bits().wrapping_sub(ROUND.to_bits());
    let scale = f64::from_bits(k_bits.wrapping_add(1023).wrapping_shl(52));
    p * scale
}

/// The quadratic form whose [`weight_of_quad`] is `w`: `-2 ln w` (to
/// rounding), infinite for `w = 0`. For the smallest `quad` of a chunk from
/// its largest weight; below the clamp of `weight_of_quad` (`quad` beyond
/// 1400) it gives 1400, which is as degenerate as the true value (the
/// threshold is the [`DEGENERACY_PROBABILITY`] quantile, about 45).
fn quad_of_weight(w: f64) -> f64 {
    if w > 0.0 { -2.0 * w.ln() } else { f64::INFINITY }
}

/// Three independent standard normal draws.
fn standard_normal3(rng: &mut Xoshiro256PlusPlus) -> Vector3<f64> {
    Vector3::new(
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
    )
}

/// A factor `L` with `L L^T = m` for a symmetric positive semi-definite `m`:
/// Cholesky when it exists, otherwise the eigen square root with negative
/// (rounding) eigenvalues clamped to zero, so a zero or singular `R_t` is fine.
fn psd_factor(m: &Matrix3<f64>) -> Matrix3<f64> {
    if let Some(chol) = m.cholesky() {
        return chol.l();
    }
    let eig = m.symmetric_eigen();
    let sqrt_vals = eig.eigenvalues.map(|v| v.max(0.0).sqrt());
    eig.eigenvectors * Matrix3::from_diagonal(&sqrt_vals)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn start() -> InitialState {
        InitialState {
            position: Vector3::new(0.0, 0.0, 1.5),
            velocity: Vector3::zeros(),
            position_cov: Matrix3::identity() * 0.01,
            velocity_cov: Matrix3::identity() * 0.0025,
        }
    }

    #[test]
    fn weight_of_quad_matches_exp_within_1e_15() {
        assert_eq!(weight_of_quad(0.0), 1.0);
        assert!(weight_of_quad(f64::NAN).is_nan());
        let floor = weight_of_quad(f64::INFINITY);
        assert!(((floor - (-700.0f64).exp()) / floor).abs() < 1e-15);
        let mut worst = 0.0f64;
        for i in 0..200_000 {
            let quad = i as f64 * 0.007; // 0 to 1400
            let (got, want) = (weight_of_quad(quad), (-0.5 * quad).exp());
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(worst < 1e-15, "largest relative error {worst:e}");
    }

    /// `n` particles spread so that their weights under `form` run from 1 to the clamp of
    /// `weight_of_quad`, and `3 n` standard normals.
    fn kernel_inputs(n: usize, seed: u64) -> (Vec<Vector3<f64>>, Vec<f64>) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let xs = (0..n)
            .map(|i| standard_normal3(&mut rng) * (0.05 + 2.0 * i as f64 / n as f64))
            .collect();
        let normals = (0..3 * n).map(|_| StandardNormal.sample(&mut rng)).collect();
        (xs, normals)
    }

    #[test]
    fn the_dispatched_kernels_give_the_portable_results_bit_for_bit() {
        // `kernels::*` take the AVX2 copies on a processor that has AVX2 (as every
        // x86-64 the project runs on does); the `_body` functions called here are compiled
        // for the build's baseline target.
        let w = Matrix3::new(40.0, 3.0, -1.0, 3.0, 25.0, 2.0, -1.0, 2.0, 90.0);
        let form = QuadForm::new(&Vector3::new(0.02, -0.01, 0.03), &w);
        let a = Matrix3::new(0.7, 0.01, 0.0, 0.02, 0.65, -0.01, 0.0, 0.03, 0.8);
        let l = Matrix3::new(0.01, 0.0, 0.0, 0.002, 0.012, 0.0, -0.001, 0.003, 0.02);
        let proposal = Proposal {
            a,
            c: Vector3::new(0.001, -0.002, 0.01),
            l,
            z: form.z,
        };
        let bits = |p: &ChunkPartial| {
            let mut b = vec![p.sum.to_bits(), p.sum_sq.to_bits(), p.min_quad.to_bits()];
            b.extend(p.s1.iter().chain(p.s2.iter()).map(|v| v.to_bits()));
            b
        };
        let mut saw_clamp = false;
        for (n, seed) in [(CHUNK, 1), (CHUNK - 3, 2), (7, 3), (1, 4)] {
            let (xs, normals) = kernel_inputs(n, seed);
            let (mut cum_d, mut cum_p) = (vec![0.0; n], vec![0.0; n]);
            let (mut part_d, mut part_p) = (ChunkPartial::default(), ChunkPartial::default());
            kernels::weigh_chunk(&form, &mut cum_d, &xs, &mut part_d);
            kernels::weigh_chunk_body(&form, &mut cum_p, &xs, &mut part_p);
            assert!(
                cum_d.iter().zip(&cum_p).all(|(d, p)| d.to_bits() == p.to_bits()),
                "weights differ ({n} particles)"
            );
            assert_eq!(bits(&part_d), bits(&part_p), "chunk sums differ ({n} particles)");
            saw_clamp |= xs.iter().any(|x| {
                let d = form.z - x;
                (d.transpose() * w * d)[(0, 0)] > 1400.0
            });

            let (mut out_d, mut out_p) = (xs.clone(), xs);
            kernels::draw_chunk(&proposal, &mut out_d, &normals, &mut part_d);
            kernels::draw_chunk_body(&proposal, &mut out_p, &normals, &mut part_p);
            assert!(
                out_d
                    .iter()
                    .flatten()
                    .zip(out_p.iter().flatten())
                    .all(|(d, p)| d.to_bits() == p.to_bits()),
                "proposal draws differ ({n} particles)"
            );
            assert_eq!(bits(&part_d), bits(&part_p), "statistics differ ({n} particles)");
        }
        assert!(saw_clamp, "the inputs do not reach the clamp of weight_of_quad");
    }

    #[test]
    fn particle_counts_outside_2_to_max_are_refused() {
        for particles in [0, 1, MAX_PARTICLES + 1, usize::MAX] {
            let config = ParticleFilterConfig {
                particles,
                ..Default::default()
            };
            assert!(
                matches!(
                    ParticleFilter::new(config, &start(), 1),
                    Err(LocalizationError::InvalidParameter {
                        name: "particles",
                        ..
                    })
                ),
                "{particles} particles accepted"
            );
        }
    }

    #[test]
    fn ess_is_reported_within_zero_and_m() {
        let config = ParticleFilterConfig::default();
        let mut pf = ParticleFilter::new(config, &start(), 7).unwrap();
        pf.predict(&Vector3::zeros(), 0.01).unwrap();
        let q = Matrix3::identity() * 0.01;
        let report = pf.update_fix(&Vector3::new(0.05, 0.0, 1.5), &q).unwrap();
        let ess = report.ess.unwrap();
        assert!(ess > 0.0 && ess <= 1000.0, "ESS {ess}");
        // Gaussian prior N(m, P I) and weights N(z | x, Q' I): per axis
        // E[w]^2 / E[w^2] = Q' sqrt(2P + Q') / ((P + Q') sqrt(Q'))
        //                   * exp(-d^2/(P+Q') + d^2/(2P+Q')), d = z - m.
        let (p, qp): (f64, f64) = (0.01, 0.01 + 0.0025);
        let axis = |d: f64| {
            qp * (2.0 * p + qp).sqrt() / ((p + qp) * qp.sqrt())
                * (-d * d / (p + qp) + d * d / (2.0 * p + qp)).exp()
        };
        let expected = 1000.0 * axis(0.05) * axis(0.0) * axis(0.0);
        assert!(
            (ess - expected).abs() < 0.1 * expected,
            "ESS {ess}, expected about {expected}"
        );
        assert!(!report.recovered);
    }

    #[test]
    fn same_seed_gives_bit_identical_estimates_and_other_seed_differs() {
        let run = |seed| {
            let mut pf = ParticleFilter::new(ParticleFilterConfig::default(), &start(), seed).unwrap();
            let q = Matrix3::identity() * 0.01;
            for k in 0..50 {
                pf.predict(&Vector3::new(0.1, 0.0, 0.0), 0.01).unwrap();
                let z = Vector3::new(0.001 * k as f64, 0.01, 1.5);
                pf.update_fix(&z, &q).unwrap();
            }
            pf.estimate()
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3).position, run(4).position);
    }

    #[test]
    fn degenerate_weights_recover_around_the_fix_without_nan() {
        // Open gate, prior 100 sigma away from the fix: every weight underflows
        // to 0 in the linear domain.
        let config = ParticleFilterConfig {
            gate: GateConfig { probability: 1.0 },
            ..Default::default()
        };
        let mut pf = ParticleFilter::new(config, &start(), 11).unwrap();
        let q = Matrix3::identity() * 1e-4;
        let z = Vector3::new(10.0, 0.0, 1.5);
        let report = pf.update_fix(&z, &q).unwrap();
        assert!(report.recovered, "{report:?}");
        let est = pf.estimate();
        assert!(est.position.iter().all(|v| v.is_finite()));
        let err = (est.position - z).norm();
        assert!(
            err < 0.01,
            "recovered mean {:?} is {err} m from the fix",
            est.position
        );
        let var = est.position_cov[(0, 0)];
        assert!((var - 1e-4).abs() < 2e-5, "recovered variance {var}, Q 1e-4");
    }

    #[test]
    fn thesis_refill_keeps_distinct_survivors_and_particle_count() {
        let config = ParticleFilterConfig {
            refill: Refill::ThesisMean,
            ..Default::default()
        };
        let mut pf = ParticleFilter::new(config, &start(), 5).unwrap();
        pf.predict(&Vector3::zeros(), 0.01).unwrap();
        let before: Vec<_> = pf.particles().collect();
        pf.update_fix(&Vector3::new(0.05, 0.0, 1.5), &(Matrix3::identity() * 0.01))
            .unwrap();
        let after: Vec<_> = pf.particles().collect();
        assert_eq!(after.len(), 1000);
        let survivors = after.iter().filter(|x| before.contains(x)).count();
        assert!(
            survivors > 100 && survivors < 1000,
            "{survivors} distinct survivors of 1000"
        );
        let mut sorted: Vec<_> = after.iter().map(|x| (x.x, x.y, x.z)).collect();
        sorted.sort_by(|a, b| a.partial_cmp(b).unwrap());
        sorted.dedup();
        assert_eq!(sorted.len(), 1000, "duplicates left after the refill");
    }

    #[test]
    fn range_update_converges_and_reuses_its_buffers() {
        let mut pf = ParticleFilter::new(ParticleFilterConfig::default(), &start(), 9).unwrap();
        let truth = Vector3::new(0.02, -0.03, 1.52);
        let stations = [
            Vector3::new(0.5, 0.0, 0.0),
            Vector3::new(-0.25, 0.43, 0.0),
            Vector3::new(-0.25, -0.43, 0.0),
        ];
        let ranges: Vec<_> = stations
            .iter()
            .map(|s| RangeMeasurement {
                station: *s,
                station_cov: Matrix3::zeros(),
                range_m: (truth - s).norm(),
                range_var_m2: 1e-4,
            })
            .collect();
        let cap = pf.accepted_ranges.capacity();
        for _ in 0..20 {
            pf.predict(&Vector3::zeros(), 0.01).unwrap();
            let report = pf.update_ranges(&ranges).unwrap();
            assert_eq!(report.accepted, 3);
        }
        assert_eq!(pf.accepted_ranges.capacity(), cap);
        let err = (pf.estimate().position - truth).norm();
        assert!(err < 0.03, "error {err} m after 20 range updates");
    }

    /// 30 predict + fix steps on the calling thread; the estimate.
    fn run_inner(particles: usize) -> Estimate {
        let config = ParticleFilterConfig {
            particles,
            ..Default::default()
        };
        let mut pf = ParticleFilter::new(config, &start(), 21).unwrap();
        let q = Matrix3::new(0.01, 0.002, 0.0, 0.002, 0.012, 0.0, 0.0, 0.0, 0.003);
        for k in 0..30 {
            pf.predict(&Vector3::new(0.1, -0.05, 0.0), 0.01).unwrap();
            let z = Vector3::new(0.001 * k as f64, -0.0005 * k as f64, 1.5 + 0.01 * (k % 3) as f64);
            pf.update_fix(&z, &q).unwrap();
        }
        pf.estimate()
    }

    /// [`run_inner`] on a pool of `threads` (within [`on_awake_pool`] if `awake`).
    fn run_chunked(threads: usize, particles: usize, awake: bool) -> Estimate {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            if awake {
                on_awake_pool(|| run_inner(particles))
            } else {
                run_inner(particles)
            }
        })
    }

    #[test]
    fn chunked_update_does_not_depend_on_the_thread_count() {
        // Run on the pool's threads, parallel from two chunks on; each set has a partial last
        // chunk.
        for m in [2 * CHUNK + CHUNK / 2, PARALLEL_CHUNKS * CHUNK + CHUNK / 2] {
            let one = run_chunked(1, m, false);
            for (threads, awake) in [(2, false), (3, false), (1, true), (2, true), (3, true)] {
                let other = run_chunked(threads, m, awake);
                assert_eq!(one, other, "{m} particles, {threads} threads, awake {awake}");
            }
        }
    }

    #[test]
    fn a_clone_draws_its_own_refill_normals() {
        // On a pool of two threads the refill normals are drawn ahead by a task: a clone
        // that takes its stream elsewhere (a range update draws from it, and the next
        // refill's seeds follow) must not reseed or use the original's draws.
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        pool.install(|| {
            let config = ParticleFilterConfig {
                particles: 3 * CHUNK,
                ..Default::default()
            };
            let q = Matrix3::identity() * 0.01;
            let z = Vector3::new(0.01, -0.02, 1.5);
            let mut original = ParticleFilter::new(config, &start(), 5).unwrap();
            let mut reference = original.clone();
            let mut other = original.clone();
            let ranges = [RangeMeasurement {
                station: Vector3::new(0.5, 0.0, 0.0),
                station_cov: Matrix3::zeros(),
                range_m: (z - Vector3::new(0.5, 0.0, 0.0)).norm(),
                range_var_m2: 1e-4,
            }];
            for _ in 0..5 {
                for pf in [&mut original, &mut other, &mut reference] {
                    pf.predict(&Vector3::new(0.1, 0.0, 0.0), 0.01).unwrap();
                }
                other.update_ranges(&ranges).unwrap();
                other.update_fix(&z, &q).unwrap();
                original.update_fix(&z, &q).unwrap();
                reference.update_fix(&z, &q).unwrap();
            }
            assert_eq!(original.estimate(), reference.estimate());
            assert_ne!(original.estimate(), other.estimate());
        });
    }

    #[test]
    fn awake_pool_returns_and_stops_its_spinners_on_a_panic() {
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            assert_eq!(pool.install(|| on_awake_pool(|| 7)), 7);
            let panicked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                pool.install(|| on_awake_pool(|| panic!("inside")))
            }));
            assert!(panicked.is_err(), "{threads} threads");
            // Two at once from outside the pool: neither waits on the other's spinners.
            let (a, b) = std::thread::scope(|s| {
                let a = s.spawn(|| pool.install(|| on_awake_pool(|| run_inner(2 * CHUNK + 1))));
                let b = s.spawn(|| pool.install(|| on_awake_pool(|| run_inner(3 * CHUNK + 1))));
                (a.join().unwrap(), b.join().unwrap())
            });
            assert_eq!(a, run_inner(2 * CHUNK + 1), "{threads} threads");
            assert_eq!(b, run_inner(3 * CHUNK + 1), "{threads} threads");
        }
    }

    #[test]
    fn far_but_compatible_fix_resamples_on_tiny_unnormalised_weights() {
        // The weights are exp(-quad/2) without max subtraction (`weigh_fix`). A fix
        // 6 sigma of Q' away from a tight cloud (sd 0.05 m): the best particle has
        // quad ~ 34 (< the ~45 degeneracy threshold), every weight is ~4e-8 or
        // smaller, and the update must still resample by them: not recovered, the
        // ESS of the Gaussian formula, the Kalman posterior mean (shifted 30 mm
        // towards the fix, 9 times the Monte Carlo tolerance).
        let config = ParticleFilterConfig {
            gate: GateConfig { probability: 1.0 },
            particles: 8000,
            ..Default::default()
        };
        let initial = InitialState {
            position_cov: Matrix3::identity() * 0.0025,
            ..start()
        };
        let mut pf = ParticleFilter::new(config, &initial, 41).unwrap();
        pf.predict(&Vector3::zeros(), 0.01).unwrap();
        let prior = pf.estimate();
        let q = Matrix3::identity();
        let z = prior.position + Vector3::new(6.0, 0.0, 0.0);
        let report = pf.update_fix(&z, &q).unwrap();
        assert!(!report.recovered, "{report:?}");
        // ESS as in `ess_is_reported_within_zero_and_m`: cloud P I, weights N(z | x, Q' I).
        let p = 0.0025;
        let qp = 1.0 + (prior.position_cov[(0, 0)] - p);
        let axis = |d: f64| {
            qp * (2.0 * p + qp).sqrt() / ((p + qp) * qp.sqrt())
                * (-d * d / (p + qp) + d * d / (2.0 * p + qp)).exp()
        };
        let expected_ess = 8000.0 * axis(6.0) * axis(0.0) * axis(0.0);
        let ess = report.ess.unwrap();
        assert!(
            (ess - expected_ess).abs() < 0.1 * expected_ess,
            "ESS {ess}, expected about {expected_ess}"
        );
        let post = pf.estimate();
        let pc = prior.position_cov;
        let k = pc * (pc + q).try_inverse().unwrap();
        let mean = prior.position + k * (z - prior.position);
        let cov = (Matrix3::identity() - k) * pc;
        for a in 0..3 {
            let tol = 4.0 * cov[(a, a)].sqrt() / 8000f64.sqrt();
            assert!(
                (post.position[a] - mean[a]).abs() < tol,
                "axis {a}: mean {} vs Kalman {} (tolerance {tol})",
                post.position[a],
                mean[a]
            );
        }
    }

    #[test]
    fn many_particles_carry_the_exact_linear_gaussian_posterior() {
        // One fix on the Gaussian prior N(m, P): the optimal proposal makes the
        // cloud a sample of the Kalman posterior, so its mean and covariance
        // match within the Monte Carlo error of 8000 particles.
        let config = ParticleFilterConfig {
            particles: 8000,
            ..Default::default()
        };
        let mut pf = ParticleFilter::new(config, &start(), 33).unwrap();
        let u = Vector3::new(0.2, 0.0, -0.1);
        pf.predict(&u, 0.01).unwrap();
        let prior = pf.estimate();
        let q = Matrix3::new(0.02, 0.004, 0.0, 0.004, 0.015, 0.0, 0.0, 0.0, 0.005);
        let z = Vector3::new(0.08, -0.05, 1.45);
        pf.update_fix(&z, &q).unwrap();
        let post = pf.estimate();
        let p = prior.position_cov;
        let k = p * (p + q).try_inverse().unwrap();
        let mean = prior.position + k * (z - prior.position);
        let cov = (Matrix3::identity() - k) * p;
        for a in 0..3 {
            let sd = cov[(a, a)].sqrt();
            let tol = 4.0 * sd / (8000f64).sqrt();
            assert!(
                (post.position[a] - mean[a]).abs() < tol,
                "axis {a}: mean {} vs Kalman {} (tolerance {tol})",
                post.position[a],
                mean[a]
            );
            let rel = (post.position_cov[(a, a)] - cov[(a, a)]).abs() / cov[(a, a)];
            assert!(
                rel < 0.08,
                "axis {a}: variance {} vs Kalman {}",
                post.position_cov[(a, a)],
                cov[(a, a)]
            );
        }
        assert_eq!(pf.particles().len(), 8000);
    }
}
