//! The importance weights of Alg. 4 step 7: their quadratic forms and
//! exponentials, chunk-local cumulative sums, effective sample size, and the
//! test for weights that carry no information.

use nalgebra::{Matrix3, Vector3};

use super::ParticleFilter;
use super::kernels;
use super::runtime::{for_each_chunk, max_of};

/// The weights count as degenerate when even the best particle's squared
/// Mahalanobis distance to the measurement exceeds the chi-square quantile at
/// this probability (about 45 for a 3D fix): no particle of the prior could
/// have produced the measurement, and the importance weights (all ~0 in the
/// linear domain) say nothing. Fixed rather than tied to the NIS gate, so it
/// also applies with the gate open.
pub const DEGENERACY_PROBABILITY: f64 = 1.0 - 1e-9;

/// One chunk's share of an update: its partial sums.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ChunkPartial {
    /// Σw and Σw² of the chunk's weights.
    pub(super) sum: f64,
    pub(super) sum_sq: f64,
    /// Smallest `quad` of the chunk ([`ParticleFilter::weigh_fix`]).
    pub(super) min_quad: f64,
    /// Σd and Σd dᵀ of the chunk's new particles about the fix.
    pub(super) s1: Vector3<f64>,
    pub(super) s2: Matrix3<f64>,
}

/// The fix's quadratic form `d^T W d`, `d = z - x`, of [`ParticleFilter::weigh_fix`]: `z`
/// and the six distinct entries of the symmetric `W = Q'^{-1}`.
#[derive(Debug, Clone, Copy)]
pub(super) struct QuadForm {
    pub(super) z: Vector3<f64>,
    pub(super) w: [f64; 6],
}

impl QuadForm {
    pub(super) fn new(z: &Vector3<f64>, w: &Matrix3<f64>) -> Self {
        Self {
            z: *z,
            w: [w[(0, 0)], w[(0, 1)], w[(0, 2)], w[(1, 1)], w[(1, 2)], w[(2, 2)]],
        }
    }
}

impl ParticleFilter {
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
    /// subtraction (and `weight_of_quad` stops at `exp(-700)` anyway).
    /// Resampling and the ESS are invariant to the common scale of the
    /// weights, so the result is the max-subtracted one up to rounding. A NaN
    /// `quad` (never expected: the inputs are checked) makes the sums and the
    /// ESS NaN, which the degeneracy test catches.
    pub(super) fn weigh_fix(&mut self, z_rel: &Vector3<f64>, q_prime_inv: &Matrix3<f64>) -> (f64, f64) {
        let form = QuadForm::new(z_rel, q_prime_inv);
        for_each_chunk(
            &mut self.cumulative,
            &self.particles,
            &mut self.chunks,
            |cum, xs, part| {
                kernels::weigh_chunk(&form, cum, xs, part);
            },
        );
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
    pub(super) fn exponentiate_weights(&mut self) -> (f64, f64) {
        let max_lw = max_of(&self.weights);
        for_each_chunk(
            &mut self.cumulative,
            &self.weights,
            &mut self.chunks,
            |cum, lw, part| {
                let (mut sum, mut sum_sq) = (0.0, 0.0);
                for (c, lw) in cum.iter_mut().zip(lw) {
                    let w = (lw - max_lw).exp();
                    sum += w;
                    sum_sq += w * w;
                    *c = sum;
                }
                part.sum = sum;
                part.sum_sq = sum_sq;
            },
        );
        let (sum, sum_sq) = self.set_chunk_starts();
        (sum * sum / sum_sq, max_lw)
    }

    /// Sets every chunk's start offset (the cumulative weight before it) from
    /// the chunk sums, in chunk order, and returns `(Σw, Σw²)` of the set.
    /// The global cumulative weight of particle `i` is then
    /// `resample::cumulative_at(i)` = `start[c] + local[i]`: monotone in `i`, since within a chunk the local
    /// sums are, and the last particle of chunk `c` gives `start[c] + sum[c]`,
    /// which is bit for bit `start[c + 1]`.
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
}

/// The weights are degenerate when even the best particle's squared
/// Mahalanobis distance `min_quad` (`-2 max_lw`) exceeds `threshold`, or when
/// anything is not finite (a NaN `min_quad` or ESS, an ESS of `0/0` when every
/// weight underflowed).
pub(super) fn is_degenerate(min_quad: f64, ess: f64, threshold: f64) -> bool {
    min_quad.is_nan() || min_quad > threshold || !ess.is_finite()
}

/// The particle weight `exp(-quad / 2)` of a quadratic form `quad >= 0`
/// (Alg. 4 step 7), in straight-line code that the compiler vectorises (the
/// library `exp` is a call per particle).
///
/// `exp(x) = 2^k e^r` with `k` the integer nearest `x / ln 2` (by the
/// `1.5 * 2^52` rounding trick), `r = x - k ln 2` in two parts (fdlibm's
/// Cody-Waite constants) and `e^r`, `|r| <= ln 2 / 2`, by its Taylor
/// polynomial to degree 12 (remainder below 1.6e-16 relative): within 1e-15
/// of `f64::exp` (tested). Mul and add only, no fused multiply-add,
/// so the value is the same on every x86-64 and with any vector width.
/// `quad` beyond 1400 (`x < -700`) gives `exp(-700)` ≈ 1e-304 instead of
/// smaller: such a particle is never drawn (its share of `Σw` is below 1e-285
/// whenever the update resamples, see [`ParticleFilter::weigh_fix`]) and its
/// square still underflows to 0 in `Σw²`. A NaN `quad` gives NaN.
#[inline(always)]
pub(super) fn weight_of_quad(quad: f64) -> f64 {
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
pub(super) fn quad_of_weight(w: f64) -> f64 {
    if w > 0.0 { -2.0 * w.ln() } else { f64::INFINITY }
}
