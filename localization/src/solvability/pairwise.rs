//! Method `pairwise`: the thesis' derived-distribution solvability (Eq. 7.4-7.19,
//! Alg. 5), the probability that each pair of range spheres intersects, and
//! the minimum over the three pairs.

use nalgebra::Vector3;

use super::gauss::norm_cdf;
use super::noise::{PAIRS, TriadUncertainty, finish};
use crate::{LocalizationError, Result};

/// Beyond this many sigmas `Phi(-x)` is below 1e-17 and is skipped.
const TAIL_SIGMAS: f64 = 8.5;

/// `P(g(r, R, d) >= 0)` of Eq. (7.4) for independent Gaussian
/// `r ~ N(mu_r, sigma_r^2)`, `R ~ N(mu_big_r, sigma_r^2)`, `d ~ N(mu_d, sigma_d^2)`
/// (Eq. 7.10-7.12): the probability that spheres of radii `r`, `R` whose
/// centres are `d` apart intersect.
///
/// The thesis builds this CDF numerically, from a 50-bin histogram of the
/// derived density (7.13)-(7.18), and leaves the integration over `R` and `d`
/// unstated. Here it is evaluated in closed form: `g` factors as
/// `g = A B C D` with `A = r + R - d`, `B = d - r + R`, `C = d + r - R`,
/// `D = d + r + R`, each Gaussian with variance `2 sigma_r^2 + sigma_d^2`.
/// Two of `A, B, C` can only be negative together if one of `r, R, d` is
/// negative, so while `r, R, d` stay positive the three failures are disjoint
/// and `P = 1 - Phi(-mu_A/s) - Phi(-mu_B/s) - Phi(-mu_C/s)`, exact up to
/// `Phi(-min(mu_r, mu_R, mu_d)/sigma)`.
///
/// Not exact near a station: when a mean range (or `mu_d`) is within a few
/// sigmas of 0, two failures happen together (then `g = A B C D >= 0` again),
/// the sum counts that event twice, and `P` comes out too low, down to 0.
/// Against a 1M-draw Monte Carlo of `g >= 0` (sigma_r = 0.1, sigma_d = 0.1414;
/// the test `pair_probability_undercounts_next_to_a_station`):
/// means `(0, 3, 3)` give 0.000 against 0.333, `(0.05, 3, 3)` 0.197 against
/// 0.366. [`solvability_pairwise`] inherits this within about a sigma of a
/// station.
/// The swap of `r` and `R` in Alg. 5 is not needed: the formula is symmetric.
/// With zero sigmas it is 1 when `g >= 0` and 0 otherwise.
///
/// Errors: [`LocalizationError::NonFinite`] for a NaN or infinite input,
/// [`LocalizationError::InvalidParameter`] for a negative sigma (a NaN mean
/// would otherwise count no failure and read as "certainly solvable").
pub fn pair_probability(mu_r: f64, mu_big_r: f64, mu_d: f64, sigma_r: f64, sigma_d: f64) -> Result<f64> {
    if [mu_r, mu_big_r, mu_d, sigma_r, sigma_d]
        .iter()
        .any(|v| !v.is_finite())
    {
        return Err(LocalizationError::NonFinite {
            what: "pair_probability input",
        });
    }
    for (name, sigma) in [("sigma_r", sigma_r), ("sigma_d", sigma_d)] {
        if sigma < 0.0 {
            return Err(LocalizationError::InvalidParameter {
                name,
                value: sigma,
                reason: "a standard deviation must not be negative",
            });
        }
    }
    let means = [
        mu_r + mu_big_r - mu_d,
        mu_d - mu_r + mu_big_r,
        mu_d + mu_r - mu_big_r,
    ];
    let s = (2.0 * sigma_r * sigma_r + sigma_d * sigma_d).sqrt();
    if s == 0.0 {
        let solvable = means.iter().filter(|m| **m < 0.0).count() % 2 == 0;
        return Ok(if solvable { 1.0 } else { 0.0 });
    }
    let mut fail = 0.0;
    for m in means {
        let x = m / s;
        if x < TAIL_SIGMAS {
            fail += norm_cdf(-x);
        }
    }
    Ok((1.0 - fail).clamp(0.0, 1.0))
}

/// Eq. (7.19): `SM_abc(p_u) = min(F_ab, F_ac, F_bc)`, the thesis' closed-form
/// solvability (the text writes "argmin"; the value taken is the minimum, as
/// the sentence after Eq. 7.20 explains).
///
/// Each `F_ij` is [`pair_probability`] with the true ranges `|p_u - p_i|` as
/// the means of `r` and `R`, range sigma `sigma_l`, the true station distance
/// as the mean of `d`, and `sigma_d = sqrt(u_ij^T (Sigma_i + Sigma_j) u_ij)`
/// (the first-order sigma of the distance of two noisy stations; the thesis
/// does not say how it set `sigma_d`).
///
/// Assumptions, as in the thesis: `r`, `R`, `d` independent and Gaussian, and
/// the three pairs treated separately. The real joint probability that all
/// three pairs intersect is at most this minimum, and the criterion itself
/// misses the height condition `D(p1,p2,p3,pu) >= 0` (see
/// [`super::solvability_exact`]).
pub fn solvability_pairwise(triad: &TriadUncertainty, receiver: &Vector3<f64>) -> Result<f64> {
    let l = triad.ranges(receiver)?;
    let sd = triad.side_sigma_m();
    let mut sm = 1.0f64;
    for (a, &(i, j)) in PAIRS.iter().enumerate() {
        sm = sm.min(pair_probability(l[i], l[j], triad.side[a], triad.sigma_l, sd[a])?);
    }
    finish(sm)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::Xoshiro256PlusPlus;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn pair_probability_matches_monte_carlo_of_g() {
        // Nearly tangent spheres (mu_A = 0.1) and one well inside.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        for (mu_r, mu_big_r, mu_d) in [(1.0, 1.5, 2.4), (2.0, 0.5, 1.4), (3.0, 3.0, 2.0)] {
            let (sr, sd) = (0.1, 0.14);
            let n = 200_000;
            let (nr, nbig, nd) = (
                Normal::new(mu_r, sr).unwrap(),
                Normal::new(mu_big_r, sr).unwrap(),
                Normal::new(mu_d, sd).unwrap(),
            );
            let mut ok = 0;
            for _ in 0..n {
                let (r, big, d): (f64, f64, f64) =
                    (nr.sample(&mut rng), nbig.sample(&mut rng), nd.sample(&mut rng));
                let g = (-d + r - big) * (-d - r + big) * (-d + r + big) * (d + r + big);
                if g >= 0.0 {
                    ok += 1;
                }
            }
            let mc = ok as f64 / n as f64;
            let closed = pair_probability(mu_r, mu_big_r, mu_d, sr, sd).unwrap();
            assert!(
                (mc - closed).abs() < 0.004,
                "({mu_r},{mu_big_r},{mu_d}): mc {mc}, closed {closed}"
            );
        }
    }

    #[test]
    fn pair_probability_undercounts_next_to_a_station() {
        // The bias documented on `pair_probability`: r's mean 0 (receiver on
        // station i), where A and C fail together.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let (sr, sd) = (0.1, 0.1414);
        for (mu_r, closed_want) in [(0.0, 0.0), (0.05, 0.197)] {
            let (nr, nbig, nd) = (
                Normal::new(mu_r, sr).unwrap(),
                Normal::new(3.0, sr).unwrap(),
                Normal::new(3.0, sd).unwrap(),
            );
            let n = 200_000;
            let mut ok = 0;
            for _ in 0..n {
                let (r, big, d): (f64, f64, f64) =
                    (nr.sample(&mut rng), nbig.sample(&mut rng), nd.sample(&mut rng));
                let g = (-d + r - big) * (-d - r + big) * (-d + r + big) * (d + r + big);
                ok += usize::from(g >= 0.0);
            }
            let mc = ok as f64 / n as f64;
            let closed = pair_probability(mu_r, 3.0, 3.0, sr, sd).unwrap();
            eprintln!("mu_r {mu_r}: closed {closed:.4}, mc {mc:.4}");
            assert!((closed - closed_want).abs() < 0.002, "closed {closed}");
            assert!(mc > closed + 0.15, "mu_r {mu_r}: mc {mc} closed {closed}");
        }
    }

    #[test]
    fn pair_probability_is_one_half_for_tangent_spheres() {
        let p = pair_probability(1.0, 2.0, 3.0, 0.1, 0.1).unwrap();
        assert!((p - 0.5).abs() < 1e-7, "tangent: {p}");
    }

    #[test]
    fn pair_probability_rejects_non_finite_means_and_negative_sigmas() {
        assert!(matches!(
            pair_probability(f64::NAN, 1.0, 1.0, 0.1, 0.1),
            Err(LocalizationError::NonFinite { .. })
        ));
        assert!(matches!(
            pair_probability(1.0, 1.0, f64::INFINITY, 0.1, 0.1),
            Err(LocalizationError::NonFinite { .. })
        ));
        assert!(matches!(
            pair_probability(1.0, 1.0, 1.5, -0.1, 0.1),
            Err(LocalizationError::InvalidParameter { name: "sigma_r", .. })
        ));
        assert!(matches!(
            pair_probability(1.0, 1.0, 1.5, 0.1, -0.1),
            Err(LocalizationError::InvalidParameter { name: "sigma_d", .. })
        ));
    }

    #[test]
    fn zero_noise_pair_probability_is_the_deterministic_test() {
        assert_eq!(pair_probability(1.0, 1.0, 1.5, 0.0, 0.0).unwrap(), 1.0);
        assert_eq!(pair_probability(1.0, 1.0, 2.5, 0.0, 0.0).unwrap(), 0.0);
        assert_eq!(pair_probability(3.0, 1.0, 1.5, 0.0, 0.0).unwrap(), 0.0);
    }
}
