//! The particle filter of Alg. 4: the particle set, its prediction and its
//! fix and range updates, step by step.

use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};

use super::runtime::{CHUNK, RefillNormals};
use super::weights::{ChunkPartial, DEGENERACY_PROBABILITY, is_degenerate};
use super::{MAX_PARTICLES, ParticleFilterConfig, Refill};
use crate::LocalizationError;
use crate::estimator::{
    ChiSquareGate, Estimate, GateConfig, InitialState, PositionEstimator, RangeMeasurement, UpdateReport,
    check_fix_input, mahalanobis2, symmetrize3,
};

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
/// carry no information: the set is redrawn from `N(z_t, Q_t)` and the report
/// says `recovered`.
///
/// The reported position covariance is the cloud's (plus the pending process
/// noise): it leaves out the Monte Carlo error of the cloud's mean, which
/// shrinks as `1/M`, so the filter is slightly overconfident with few
/// particles (its mean NEES a little above the EKF's on the same data).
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
    pub(super) rng: Xoshiro256PlusPlus,
    /// Particle positions `x^[m]`, less [`Self::offset`].
    pub(super) particles: Vec<Vector3<f64>>,
    /// The shift `Σ u_t δt` of the predictions since the particles were last
    /// written: prediction moves every particle by the same `g`, so it is
    /// applied once here and folded into the particles by the next update.
    pub(super) offset: Vector3<f64>,
    /// Resampling output, swapped with `particles`.
    pub(super) scratch: Vec<Vector3<f64>>,
    /// Log-weights of the range update.
    pub(super) weights: Vec<f64>,
    /// Chunk-local cumulative weights (systematic resampling): the running
    /// sum of the weights within each [`CHUNK`].
    pub(super) cumulative: Vec<f64>,
    /// Per chunk the cumulative weight before it (see `resample::cumulative_at`).
    pub(super) chunk_starts: Vec<f64>,
    /// Σw of the current update's weights.
    pub(super) total_weight: f64,
    /// Standard normal draws of the refill, three per particle, drawn ahead
    /// of the update that uses them (see [`RefillNormals`]).
    pub(super) normals: RefillNormals,
    /// Per-chunk partial sums of an update (the seeds are in `normals`).
    pub(super) chunks: Vec<ChunkPartial>,
    /// Accepted ranges of the current update: index and variance.
    pub(super) accepted_ranges: Vec<(usize, f64)>,
    /// Mean and covariance of the particle cloud.
    pub(super) cloud_mean: Vector3<f64>,
    pub(super) cloud_cov: Matrix3<f64>,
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
        let step = self.config.process.step(u_velocity, dt_s)?;
        self.offset += step.shift; // applied lazily: the same shift for every particle
        self.cloud_mean += step.shift;
        self.pending_r += step.r_position;
        self.velocity = step.velocity;
        self.velocity_cov = step.r_velocity;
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

        // Steps 10-13 (systematic resampling) and the refill.
        let l_prime = psd_factor(&r_prime);
        match self.config.refill {
            Refill::OptimalProposal => self.resample_into_optimal_proposal(z, &r_q_inv, &l_prime),
            Refill::ThesisMean => {
                self.fold_offset();
                self.resample_systematic();
                let m = self.particles.len() as f64;
                let mean = self.particles.iter().sum::<Vector3<f64>>() / m; // step 14
                // Steps 15-18: resampled copies are adjacent; keep the first of
                // each run.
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

/// Three independent standard normal draws.
pub(super) fn standard_normal3(rng: &mut Xoshiro256PlusPlus) -> Vector3<f64> {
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
