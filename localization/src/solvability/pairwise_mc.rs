//! Method `pairwise-mc`: Monte Carlo of Eq. (7.2), the fraction of noisy draws
//! in which every pair of range spheres intersects.

use nalgebra::Vector3;

use super::noise::TriadUncertainty;
use super::sampler::{draw_fraction, pairs_intersect};
use crate::Result;

/// Eq. (7.2): `SM_abc(p_u)` as the fraction of `samples` draws of noisy
/// stations and ranges (model of [`TriadUncertainty`]) in which all three
/// pairs of spheres intersect, `g(x)_ij >= 0` of Eq. (7.4) (equivalently
/// `D(p~_i, p~_j, p_u) >= 0` with the noisy lengths, [`crate::cayley_menger::det3`]).
///
/// The thesis adds Gaussian noise to the intersection radii `a_ij`; drawing
/// the stations and ranges themselves is what that noise stands for, and it
/// keeps the three pairs correlated as they are (they share stations and
/// ranges). Like the thesis' criterion it ignores the height condition, see
/// [`super::solvability_exact_mc`]. Draws come in antithetic pairs (a draw and its mirror image).
/// A draw with a negative noisy range fails (a sphere needs
/// a radius `>= 0`, and [`crate::trilateration::trilaterate`] rejects it).
///
/// Errors: `samples` 0 or above [`super::MAX_SAMPLES`]; receiver non-finite
/// or beyond [`super::FAR_RECEIVER_SIDES`].
pub fn solvability_pairwise_mc<R: rand::Rng + ?Sized>(
    triad: &TriadUncertainty,
    receiver: &Vector3<f64>,
    samples: usize,
    rng: &mut R,
) -> Result<f64> {
    draw_fraction(triad, receiver, samples, rng, |_| pairs_intersect)
}
