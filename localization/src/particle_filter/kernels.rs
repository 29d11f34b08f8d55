//! The particle filter's vectorised chunk loops, compiled twice: for the
//! build's target and, on x86-64, with AVX2 (four `f64` lanes instead of
//! SSE2's two), the latter chosen at run time when the processor has it.
//! Plain multiplies and adds in both (no fused multiply-add: Rust never
//! contracts `a * b + c`, and FMA is not enabled), so the two give the same
//! results bit for bit (tested) and a run does not depend on the machine's
//! vector width. The one `unsafe` block of the workspace is here: the call of
//! an AVX2 copy after the run-time check.

use nalgebra::Vector3;

use super::resample::Proposal;
use super::weights::{ChunkPartial, QuadForm, quad_of_weight, weight_of_quad};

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
