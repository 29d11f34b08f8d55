//! Method `exact-mc`: Monte Carlo of the real solvability condition, the
//! fraction of noisy draws for which a real receiver position exists.

use nalgebra::Vector3;

use super::noise::TriadUncertainty;
use super::sampler::{draw_fraction, height_exists};
use crate::Result;

/// `SM_abc(p_u)` as the fraction of `samples` noisy draws (model of
/// [`TriadUncertainty`]) that trilaterate: every pair of spheres intersects
/// (Eq. 3.13) AND `D(p~1,p~2,p~3,p_u) >= 0`, so that `k3` of Eq. (3.8) is real.
///
/// Only the determinant is evaluated: the noisy base is a real, non-degenerate
/// triangle, so `D >= 0` gives the height `h^2 = D(p1,p2,p3,pu) / D(p1,p2,p3) >= 0`
/// of a real point at the noisy ranges from all three stations, and then every
/// pair of spheres meets there. (The test
/// `solvability_methods::height_condition_implies_pairwise_condition` checks the
/// implication on draws.) The thesis' criterion, Eq. (7.2), tests the pairs
/// only, which misses the draws near the base plane where the spheres meet in
/// pairs but not in a common point. Draws come in antithetic pairs (a draw and its mirror image).
///
/// As in [`crate::trilateration::trilaterate`], a draw with a negative noisy
/// range fails (squaring it would count it as the range `|l|`; on a station
/// at z = 0 with sigma_p = sigma_l = 0.1 m that gave 0.119 where counting
/// `trilaterate` successes gives 0.060), and `D` within the rounding slack
/// below zero counts as zero (`TriadUncertainty::height_slack`).
///
/// Errors: `samples` 0 or above [`super::MAX_SAMPLES`]
/// ([`crate::LocalizationError::InvalidParameter`]); receiver non-finite or
/// beyond [`super::FAR_RECEIVER_SIDES`].
pub fn solvability_exact_mc<R: rand::Rng + ?Sized>(
    triad: &TriadUncertainty,
    receiver: &Vector3<f64>,
    samples: usize,
    rng: &mut R,
) -> Result<f64> {
    draw_fraction(triad, receiver, samples, rng, |l| {
        let slack = triad.det4_slack(receiver, l);
        move |s: &[f64; 3], r: &[f64; 3]| height_exists(s, r, slack)
    })
}
