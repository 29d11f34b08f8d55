//! One noisy draw of a triad's six lengths, and the two solvability tests the
//! Monte Carlo methods count.

use nalgebra::Vector3;
use rand_distr::{Distribution, StandardNormal};

use super::noise::{TriadUncertainty, finish};
use crate::cayley_menger::{det3, det4};
use crate::{LocalizationError, Result};

/// Most Monte Carlo samples per point (fresh draws) or per [`super::SampleBank`]:
/// 10 million. The standard error `sqrt(p (1 - p) / n)` is then at most
/// 1.6e-4, 50 times below the accuracy of `exact` (0.009 on the test grid) and
/// below any sensible map threshold step, so more samples buy nothing. It also
/// bounds the work per point and the memory:
/// a bank of 32 bytes per station and sample plus 48 bytes per triad and
/// sample (1.6 GB for 5 stations, 4.8 GB more for their 10 triads at the cap;
/// the allocation itself is fallible, so a machine with less memory gets a
/// typed error too). Without a cap, `vec![..; n * samples]` would panic
/// ("capacity overflow") at 2^62 samples and abort on allocation at 2^40.
pub const MAX_SAMPLES: usize = 10_000_000;

/// Rejects 0 samples and more than [`MAX_SAMPLES`] with
/// [`LocalizationError::InvalidParameter`].
pub(crate) fn check_samples(samples: usize) -> Result<()> {
    if samples == 0 {
        return Err(LocalizationError::InvalidParameter {
            name: "samples",
            value: 0.0,
            reason: "a Monte Carlo solvability needs at least one sample",
        });
    }
    if samples > MAX_SAMPLES {
        return Err(LocalizationError::InvalidParameter {
            name: "samples",
            value: samples as f64,
            reason: "above MAX_SAMPLES (10 million)",
        });
    }
    Ok(())
}

/// The squared range trilateration sees, or NaN for a negative noisy range:
/// [`crate::trilateration::trilaterate`] rejects `l < 0`, and a NaN makes every
/// determinant test below fail, so such a draw counts as a failure instead of
/// as the range `|l|` that squaring would give.
#[inline]
pub(crate) fn range_sq(l: f64) -> f64 {
    if l >= 0.0 { l * l } else { f64::NAN }
}

/// The squared lengths trilateration sees in one noisy draw.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TriadDraw {
    /// Noisy squared base sides `s12, s13, s23`.
    pub(crate) side_sq: [f64; 3],
    /// Noisy squared ranges `l~_1^2, l~_2^2, l~_3^2`, NaN for a negative
    /// noisy range ([`range_sq`]).
    pub(crate) range_sq: [f64; 3],
}

impl TriadDraw {
    /// Draws one noise vector and returns the draw and its mirror image
    /// (antithetic pair: all station and range noises negated). Each member
    /// has the model's distribution, so counting both keeps a Monte Carlo
    /// estimate unbiased, at half the normals per sample; the pair's
    /// outcomes are negatively correlated where the condition is close to
    /// linear in the noise, so the variance is no larger than with
    /// independent draws there. The station noise comes through the factor
    /// of the covariance of `(eta_2 - eta_1, eta_3 - eta_1)`: as many normals
    /// as its rank (4 for planar noise, 6 in 3D), then three range normals.
    #[inline]
    pub(crate) fn antithetic<R: rand::Rng + ?Sized>(
        t: &TriadUncertainty,
        l: &[f64; 3],
        rng: &mut R,
    ) -> [Self; 2] {
        let mut d = [0.0f64; 6];
        for c in 0..t.rel_rank {
            let w: f64 = StandardNormal.sample(rng);
            for (r, dr) in d.iter_mut().enumerate() {
                *dr += t.rel_l[(r, c)] * w;
            }
        }
        let d12 = Vector3::new(d[0], d[1], d[2]);
        let d13 = Vector3::new(d[3], d[4], d[5]);
        let d23 = d13 - d12;
        let z0: f64 = StandardNormal.sample(rng);
        let z1: f64 = StandardNormal.sample(rng);
        let z2: f64 = StandardNormal.sample(rng);
        let e = [t.sigma_l * z0, t.sigma_l * z1, t.sigma_l * z2];
        let (a, b, c) = (l[0] + e[0], l[1] + e[1], l[2] + e[2]);
        let (a2, b2, c2) = (l[0] - e[0], l[1] - e[1], l[2] - e[2]);
        [
            Self {
                side_sq: [
                    (t.v[0] + d12).norm_squared(),
                    (t.v[1] + d13).norm_squared(),
                    (t.v[2] + d23).norm_squared(),
                ],
                range_sq: [range_sq(a), range_sq(b), range_sq(c)],
            },
            Self {
                side_sq: [
                    (t.v[0] - d12).norm_squared(),
                    (t.v[1] - d13).norm_squared(),
                    (t.v[2] - d23).norm_squared(),
                ],
                range_sq: [range_sq(a2), range_sq(b2), range_sq(c2)],
            },
        ]
    }
}

/// Counts the draws among `samples` (taken as antithetic pairs, the last one
/// alone when `samples` is odd) for which `test` holds. `samples` must have
/// passed [`check_samples`].
pub(crate) fn count_draws<R: rand::Rng + ?Sized>(
    t: &TriadUncertainty,
    l: &[f64; 3],
    samples: usize,
    rng: &mut R,
    test: impl Fn(&[f64; 3], &[f64; 3]) -> bool,
) -> usize {
    let mut ok = 0;
    for _ in 0..samples / 2 {
        let [x, y] = TriadDraw::antithetic(t, l, rng);
        ok += usize::from(test(&x.side_sq, &x.range_sq)) + usize::from(test(&y.side_sq, &y.range_sq));
    }
    if samples % 2 == 1 {
        let [x, _] = TriadDraw::antithetic(t, l, rng);
        ok += usize::from(test(&x.side_sq, &x.range_sq));
    }
    ok
}

/// The fraction of `samples` fresh draws at `receiver` ([`count_draws`]) for which the test
/// holds that `test_at` makes from the exact ranges: the Monte Carlo solvability `SM_abc(p_u)`
/// of Ch. 7. Errors: `samples` 0 or above [`MAX_SAMPLES`]; receiver non-finite or beyond
/// [`super::FAR_RECEIVER_SIDES`].
pub(crate) fn draw_fraction<R: rand::Rng + ?Sized, T: Fn(&[f64; 3], &[f64; 3]) -> bool>(
    t: &TriadUncertainty,
    receiver: &Vector3<f64>,
    samples: usize,
    rng: &mut R,
    test_at: impl FnOnce(&[f64; 3]) -> T,
) -> Result<f64> {
    check_samples(samples)?;
    let l = t.ranges(receiver)?;
    let ok = count_draws(t, &l, samples, rng, test_at(&l));
    finish(ok as f64 / samples as f64)
}

/// Eq. (7.2)/(3.14): every pair of spheres intersects, `D(p_i, p_j, p_u) >= 0`
/// from the squared lengths (`g_ij = 4 D`). False when a squared range is NaN
/// (negative noisy range).
#[inline]
pub(crate) fn pairs_intersect(side_sq: &[f64; 3], range_sq: &[f64; 3]) -> bool {
    // `&`, not `&&`: three cheap tests without branches.
    (det3(side_sq[0], range_sq[0], range_sq[1]) >= 0.0)
        & (det3(side_sq[1], range_sq[0], range_sq[2]) >= 0.0)
        & (det3(side_sq[2], range_sq[1], range_sq[2]) >= 0.0)
}

/// A real receiver exists: `D(p1,p2,p3,pu) >= -det4_slack` (Eq. 3.8, k3
/// real), with `det4_slack` the rounding slack of
/// [`TriadUncertainty::det4_slack`]. False when a squared range is NaN
/// (negative noisy range).
#[inline]
pub(crate) fn height_exists(side_sq: &[f64; 3], range_sq: &[f64; 3], det4_slack: f64) -> bool {
    det4(
        side_sq[0],
        side_sq[1],
        side_sq[2],
        range_sq[0],
        range_sq[1],
        range_sq[2],
    ) >= -det4_slack
}
