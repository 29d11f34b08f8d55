//! The uncertainty model of one triad: station position covariances, the range
//! sigma, and what follows from them for the base triangle.
//!
//! Model (all methods): the stations are estimated at `p~_i = p_i + eta_i`,
//! `eta_i ~ N(0, Sigma_i)` (3x3, a zero z variance is allowed), and measure
//! the range from their true position, `l~_i = |p_u - p_i| + eps_i`,
//! `eps_i ~ N(0, sigma_l^2)`; all noises independent. Trilateration then sees
//! only the six lengths `|p~_i - p~_j|` and `l~_i`, so every solvability is a
//! function of those six.

use nalgebra::{Matrix3, SMatrix, Vector3};
use serde::Deserialize;

use super::gauss::psd_cholesky;
use crate::{LocalizationError, Result};

/// Collinearity threshold of Eq. (3.12), relative: a triad whose base area
/// divided by its squared longest side is at or below this is rejected with
/// [`LocalizationError::Collinear`] (the equilateral triangle has 0.433). The
/// same value as the default of the trilateration module.
pub const COLLINEAR_TOLERANCE: f64 = 1e-6;

/// Farthest accepted receiver, in multiples of the triad's longest side, from
/// the centroid of its stations: 1e5. Every method works with squared lengths,
/// and `h^2` (or `D(p1,p2,p3,pu)`) is a difference of terms of size `R^2`
/// (`R` the receiver distance) that cancel to the scale of the base, so its
/// rounding is about `eps R^2`; at `R = 1e5 L` that is `2e-6 L^2`, still small
/// against the base, and it grows with `R^2` beyond. Measured with the 3 m
/// equilateral triad, receiver `s (1, 0.3, 0.1)`, true solvability ~0.51: `exact`
/// gave 0.51 up to s = 1e7 and 0.99 at 1e8, `pairwise` 0 and `pairwise-mc` 1
/// from 1e20, and the Monte Carlo methods 0 at 1e80 (NaN determinants); past
/// this limit every method returns [`LocalizationError::IllConditioned`]
/// instead of such numbers. No formation of the thesis comes near it (its maps
/// span a few side lengths).
pub const FAR_RECEIVER_SIDES: f64 = 1e5;

/// Largest accepted standard deviation (m). Above it squared lengths of the
/// noisy draws approach overflow; such a sigma is an input error anyway.
pub const MAX_SIGMA_M: f64 = 1e6;

/// Isotropic noise of a formation, as the thesis states it (Ch. 7: "standard
/// deviation in positions p_i and distances l_iu of 0.1 m and 0.1 m").
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseParams {
    /// Standard deviation of each station's x and y estimate (m).
    pub sigma_p_m: f64,
    /// Standard deviation of each station's z estimate (m). The thesis draws
    /// the stations "by their 2D distributions" (Fig. 7.8): default 0.
    pub sigma_pz_m: f64,
    /// Standard deviation of each range `l_iu` (m).
    pub sigma_l_m: f64,
}

impl Default for NoiseParams {
    /// The values of Fig. 7.5-7.11: 0.1 m in positions (x, y) and ranges.
    fn default() -> Self {
        Self {
            sigma_p_m: 0.1,
            sigma_pz_m: 0.0,
            sigma_l_m: 0.1,
        }
    }
}

impl NoiseParams {
    /// The station covariance `diag(sigma_p^2, sigma_p^2, sigma_pz^2)`.
    /// Errors if a sigma is negative, non-finite or above [`MAX_SIGMA_M`].
    pub fn station_cov(&self) -> Result<Matrix3<f64>> {
        check_sigma("sigma_p_m", self.sigma_p_m)?;
        check_sigma("sigma_pz_m", self.sigma_pz_m)?;
        let (s, sz) = (self.sigma_p_m * self.sigma_p_m, self.sigma_pz_m * self.sigma_pz_m);
        Ok(Matrix3::from_diagonal(&Vector3::new(s, s, sz)))
    }
}

/// Rejects a sigma that is NaN, infinite, negative or above [`MAX_SIGMA_M`].
pub(crate) fn check_sigma(name: &'static str, value: f64) -> Result<()> {
    if !value.is_finite() {
        return Err(LocalizationError::NonFinite { what: name });
    }
    if value < 0.0 {
        return Err(LocalizationError::InvalidParameter {
            name,
            value,
            reason: "a standard deviation cannot be negative",
        });
    }
    if value > MAX_SIGMA_M {
        return Err(LocalizationError::InvalidParameter {
            name,
            value,
            reason: "above MAX_SIGMA_M (1e6 m)",
        });
    }
    Ok(())
}

/// One triad `f_abc` with its uncertainty, validated, and the quantities every
/// method needs precomputed (they do not depend on the receiver).
///
/// Base sides are indexed `0 = (1,2)`, `1 = (1,3)`, `2 = (2,3)`.
#[derive(Debug, Clone, PartialEq)]
pub struct TriadUncertainty {
    /// True station positions.
    pub(crate) p: [Vector3<f64>; 3],
    /// Station covariances.
    pub(crate) cov: [Matrix3<f64>; 3],
    /// Range sigma (m).
    pub(crate) sigma_l: f64,
    /// `p2 - p1`, `p3 - p1`, `p3 - p2`.
    pub(crate) v: [Vector3<f64>; 3],
    /// Side lengths `d12, d13, d23` (m).
    pub(crate) side: [f64; 3],
    /// Squared side lengths `s12, s13, s23` (m^2).
    pub(crate) side_sq: [f64; 3],
    /// `D(p1,p2,p3) = 4 A^2` of the true base (Eq. A.4).
    pub(crate) d3: f64,
    /// First-order covariance of the noisy side lengths.
    pub(crate) side_cov: Matrix3<f64>,
    /// Lower-triangular factor of `side_cov`.
    pub(crate) side_l: Matrix3<f64>,
    /// Second-order mean shift `E[d~_ij] - d_ij = tr(P_perp (Sigma_i + Sigma_j)) / (2 d_ij)`.
    pub(crate) side_shift: [f64; 3],
    /// `side_l` as an array (row-major), for the hot loop of `exact`.
    pub(crate) side_w: [[f64; 3]; 3],
    /// `2 diag(d) side_l`: whitened side noise to squared-side deviations.
    pub(crate) side_v: [[f64; 3]; 3],
    /// `2 d_ij side_shift`: the mean shift of the squared sides' first-order part.
    pub(crate) side_shift_sq: [f64; 3],
    /// Lower-triangular factor of the covariance of `(eta_2 - eta_1, eta_3 - eta_1)`,
    /// the only station noise the side lengths see; its non-zero columns
    /// first, `rel_rank` of them.
    pub(crate) rel_l: SMatrix<f64, 6, 6>,
    /// Number of non-zero columns of `rel_l`.
    pub(crate) rel_rank: usize,
}

/// Side index -> (station i, station j), i < j.
pub(crate) const PAIRS: [(usize, usize); 3] = [(0, 1), (0, 2), (1, 2)];

impl TriadUncertainty {
    /// Validates a triad: finite stations that are not collinear (Eq. 3.12,
    /// [`COLLINEAR_TOLERANCE`]), symmetric positive semidefinite station
    /// covariances and a range sigma in `[0, MAX_SIGMA_M]`.
    pub fn new(stations: [Vector3<f64>; 3], station_cov: [Matrix3<f64>; 3], sigma_l_m: f64) -> Result<Self> {
        check_sigma("sigma_l_m", sigma_l_m)?;
        if stations.iter().any(|s| s.iter().any(|c| !c.is_finite())) {
            return Err(LocalizationError::NonFinite {
                what: "station position",
            });
        }
        for c in &station_cov {
            psd_cholesky(c, "station covariance")?;
            if (0..3).any(|i| c[(i, i)] > MAX_SIGMA_M * MAX_SIGMA_M) {
                return Err(LocalizationError::InvalidParameter {
                    name: "station covariance",
                    value: c.diagonal().max(),
                    reason: "variance above MAX_SIGMA_M^2",
                });
            }
        }
        let [p1, p2, p3] = stations;
        let v = [p2 - p1, p3 - p1, p3 - p2];
        let side_sq = v.map(|x| x.norm_squared());
        let d3 = v[0].cross(&v[1]).norm_squared();
        if side_sq.iter().chain(std::iter::once(&d3)).any(|x| !x.is_finite()) {
            return Err(LocalizationError::NonFinite {
                what: "squared station distances overflow",
            });
        }
        // Eq. (3.12) with a relative threshold, as in the trilateration module.
        let area_m2 = 0.5 * d3.sqrt();
        let longest_sq = side_sq[0].max(side_sq[1]).max(side_sq[2]);
        let relative = if longest_sq > 0.0 {
            area_m2 / longest_sq
        } else {
            0.0
        };
        if relative <= COLLINEAR_TOLERANCE || relative.is_nan() {
            return Err(LocalizationError::Collinear { area_m2, relative });
        }
        let side = side_sq.map(f64::sqrt);
        let u = [v[0] / side[0], v[1] / side[1], v[2] / side[2]];

        // delta d_a = u_a . (eta_j - eta_i) to first order.
        let sign = |a: usize, k: usize| -> f64 {
            let (i, j) = PAIRS[a];
            if k == j {
                1.0
            } else if k == i {
                -1.0
            } else {
                0.0
            }
        };
        let mut side_cov = Matrix3::zeros();
        for a in 0..3 {
            for b in 0..3 {
                side_cov[(a, b)] = (0..3)
                    .map(|k| sign(a, k) * sign(b, k) * (u[a].transpose() * station_cov[k] * u[b])[0])
                    .sum();
            }
        }
        let side_l = psd_cholesky(&side_cov, "side covariance")?;
        let mut side_shift = [0.0; 3];
        for (a, &(i, j)) in PAIRS.iter().enumerate() {
            let s = station_cov[i] + station_cov[j];
            let perp = Matrix3::identity() - u[a] * u[a].transpose();
            side_shift[a] = (perp * s).trace() / (2.0 * side[a]);
        }

        let mut rel_cov = SMatrix::<f64, 6, 6>::zeros();
        let (s1, s2, s3) = (station_cov[0], station_cov[1], station_cov[2]);
        rel_cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&(s1 + s2));
        rel_cov.fixed_view_mut::<3, 3>(0, 3).copy_from(&s1);
        rel_cov.fixed_view_mut::<3, 3>(3, 0).copy_from(&s1);
        rel_cov.fixed_view_mut::<3, 3>(3, 3).copy_from(&(s1 + s3));
        let full = psd_cholesky(&rel_cov, "station covariance")?;
        let mut rel_l = SMatrix::<f64, 6, 6>::zeros();
        let mut rel_rank = 0;
        for c in 0..6 {
            if full.column(c).iter().any(|x| *x != 0.0) {
                rel_l.set_column(rel_rank, &full.column(c));
                rel_rank += 1;
            }
        }
        let side_w: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| side_l[(i, j)]));
        let side_v: [[f64; 3]; 3] = std::array::from_fn(|i| side_w[i].map(|x| 2.0 * side[i] * x));
        let side_shift_sq = std::array::from_fn(|i| 2.0 * side[i] * side_shift[i]);
        Ok(Self {
            side_w,
            side_v,
            side_shift_sq,
            p: stations,
            cov: station_cov,
            sigma_l: sigma_l_m,
            v,
            side,
            side_sq,
            d3,
            side_cov,
            side_l,
            side_shift,
            rel_l,
            rel_rank,
        })
    }

    /// [`TriadUncertainty::new`] with the same isotropic noise on every station.
    pub fn isotropic(stations: [Vector3<f64>; 3], noise: &NoiseParams) -> Result<Self> {
        let cov = noise.station_cov()?;
        Self::new(stations, [cov; 3], noise.sigma_l_m)
    }

    /// The true station positions.
    pub fn stations(&self) -> &[Vector3<f64>; 3] {
        &self.p
    }

    /// The station covariances.
    pub fn station_cov(&self) -> &[Matrix3<f64>; 3] {
        &self.cov
    }

    /// The range sigma (m).
    pub fn sigma_l_m(&self) -> f64 {
        self.sigma_l
    }

    /// First-order standard deviations of the noisy base sides `d12, d13, d23`
    /// (m): `sqrt(u_ij^T (Sigma_i + Sigma_j) u_ij)`. This is `sigma_d` of
    /// Eq. (7.12), which the thesis leaves unstated.
    pub fn side_sigma_m(&self) -> [f64; 3] {
        [0, 1, 2].map(|a| self.side_cov[(a, a)].sqrt())
    }

    /// The true ranges `|p_u - p_i|` to a receiver; errors if it is non-finite
    /// ([`LocalizationError::NonFinite`]) or farther from the stations'
    /// centroid than [`FAR_RECEIVER_SIDES`] longest sides
    /// ([`LocalizationError::IllConditioned`], the value is the ratio).
    pub(crate) fn ranges(&self, receiver: &Vector3<f64>) -> Result<[f64; 3]> {
        if receiver.iter().any(|c| !c.is_finite()) {
            return Err(LocalizationError::NonFinite {
                what: "receiver position",
            });
        }
        let centroid = (self.p[0] + self.p[1] + self.p[2]) / 3.0;
        let longest = self.side[0].max(self.side[1]).max(self.side[2]);
        let (distance_sq, limit) = ((receiver - centroid).norm_squared(), FAR_RECEIVER_SIDES * longest);
        if distance_sq.is_nan() || distance_sq > limit * limit {
            return Err(LocalizationError::IllConditioned {
                what: "receiver distance from the triad / its longest side",
                value: distance_sq.sqrt() / longest,
            });
        }
        let l = self.p.map(|p| (receiver - p).norm());
        if l.iter().any(|x| !(x * x).is_finite()) {
            return Err(LocalizationError::NonFinite {
                what: "receiver position",
            });
        }
        Ok(l)
    }

    /// Rounding slack of the squared height at a receiver with true ranges
    /// `l`: a computed `h^2` at or above minus this counts as zero (a receiver
    /// in the base plane). The same rule as [`crate::trilateration::trilaterate`],
    /// `HEIGHT_ULPS eps (1 + |k1| + |k2|)^2 (l_min^2 + L^2)`
    /// ([`crate::trilateration::HEIGHT_ULPS`]), with `k1, k2` the base
    /// coordinates of the true receiver's projection and `L` the longest true
    /// side. Evaluated once per receiver from the true geometry, not per noisy
    /// draw: it is a rounding allowance only, and with any noise the draws
    /// within it have vanishing probability. Without it, zero noise in the
    /// base plane gave `exact` and `exact-mc` 0 at 3920 of the 6561 points of
    /// the 81x81 grid over [-8, 8]^2 m where `trilaterate` succeeds everywhere
    /// (`h^2 ~ -1e-16`; test `solvability_edges::zero_noise_in_the_base_plane_*`).
    pub(crate) fn height_slack(&self, receiver: &Vector3<f64>, l: &[f64; 3]) -> f64 {
        let [a, b, _] = self.v;
        let w = receiver - self.p[0];
        let (wa, wb, ab) = (w.dot(&a), w.dot(&b), a.dot(&b));
        let k1 = (wa * self.side_sq[1] - wb * ab) / self.d3;
        let k2 = (wb * self.side_sq[0] - wa * ab) / self.d3;
        let amplification = 1.0 + k1.abs() + k2.abs();
        let l_min = l[0].min(l[1]).min(l[2]);
        let longest_sq = self.side_sq[0].max(self.side_sq[1]).max(self.side_sq[2]);
        crate::trilateration::HEIGHT_ULPS
            * f64::EPSILON
            * amplification
            * amplification
            * (l_min * l_min + longest_sq)
    }

    /// [`Self::height_slack`] on the scale of `D(p1,p2,p3,pu) = D(p1,p2,p3) h^2`
    /// (Eq. 3.8), with the true base's `D(p1,p2,p3)`.
    pub(crate) fn det4_slack(&self, receiver: &Vector3<f64>, l: &[f64; 3]) -> f64 {
        self.height_slack(receiver, l) * self.d3
    }
}

/// Maps a computed probability to `[0, 1]`, or to an error if it is NaN
/// (an overflow deep inside; never expected for validated inputs).
pub(crate) fn finish(p: f64) -> Result<f64> {
    if p.is_nan() {
        return Err(LocalizationError::NonFinite {
            what: "solvability (overflow)",
        });
    }
    Ok(p.clamp(0.0, 1.0))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::trilateration::test_support::equilateral;

    #[test]
    fn side_sigma_is_sqrt2_sigma_p_for_planar_isotropic_noise() {
        let t = TriadUncertainty::isotropic(equilateral(), &NoiseParams::default()).unwrap();
        for s in t.side_sigma_m() {
            assert!((s - 0.1 * 2f64.sqrt()).abs() < 1e-12, "sigma_d {s}");
        }
        // Sides sharing station 1 (d12, d13) correlate with u12.u13 * sigma^2 = 0.5 * 0.01.
        assert!(
            (t.side_cov[(0, 1)] - 0.005).abs() < 1e-4,
            "cov {}",
            t.side_cov[(0, 1)]
        );
        // Planar noise: (eta2-eta1, eta3-eta1) has rank 4.
        assert_eq!(t.rel_rank, 4);
    }

    #[test]
    fn rejects_collinear_and_coincident_stations() {
        let c = NoiseParams::default();
        let line = [
            Vector3::zeros(),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(2.0, 0.0, 0.0),
        ];
        assert!(matches!(
            TriadUncertainty::isotropic(line, &c),
            Err(LocalizationError::Collinear { .. })
        ));
        let same = [Vector3::zeros(); 3];
        assert!(matches!(
            TriadUncertainty::isotropic(same, &c),
            Err(LocalizationError::Collinear { .. })
        ));
    }

    #[test]
    fn rejects_negative_and_nan_sigmas() {
        let bad = NoiseParams {
            sigma_l_m: -0.1,
            ..NoiseParams::default()
        };
        assert!(matches!(
            TriadUncertainty::isotropic(equilateral(), &bad),
            Err(LocalizationError::InvalidParameter { .. })
        ));
        let nan = NoiseParams {
            sigma_p_m: f64::NAN,
            ..NoiseParams::default()
        };
        assert!(matches!(
            TriadUncertainty::isotropic(equilateral(), &nan),
            Err(LocalizationError::NonFinite { .. })
        ));
    }
}
