//! Error propagation from station positions and ranges to the trilaterated receiver (Ch. 6).
//!
//! `Q_t = H_zt Q_Sigma H_zt^T` (Eq. 6.1) with the block-diagonal `Q_Sigma` of
//! Eq. (6.2)-(6.4), the accuracy indices DOP (Eq. 6.8) and SEP (Eq. 6.9-6.10), and
//! the covariance helpers of the Fig. 6.4 examples.

use nalgebra::{Matrix3, Rotation3, SMatrix, Vector3};

use crate::error::LocalizationError;
use crate::estimator::ensure_finite;
use crate::jacobian::{SINGULAR_DET_TOLERANCE, inverse_columns};
use crate::trilateration::{TrilaterationConfig, ranges_to, solve};

/// The diagonal blocks of `Q_Sigma` (Eq. 6.2): the station position covariances
/// `Sigma_pi` (Eq. 6.3, m^2) and the range variances `sigma_li^2` (Eq. 6.4, m^2).
/// Stations are assumed independent of each other and of the ranges (Eq. 6.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StationCovariances {
    /// `Sigma_p1, Sigma_p2, Sigma_p3`, symmetric positive semi-definite.
    pub stations: [Matrix3<f64>; 3],
    /// `sigma_l1^2, sigma_l2^2, sigma_l3^2`.
    pub range_var_m2: [f64; 3],
}

/// A trilateration fix with its covariance: the measurement `z_t` and `Q_t` of Eq. (6.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// `z_t = p_u` (Eq. 3.2).
    pub position: Vector3<f64>,
    /// `Q_t` (Eq. 6.1), symmetric positive semi-definite.
    pub covariance: Matrix3<f64>,
}

/// Eq. (6.1): `Q_t = H_zt Q_Sigma H_zt^T`, summed block by block
/// (`sum_i H_i Sigma_pi H_i^T + sum_i sigma_li^2 h_li h_li^T`) without forming the
/// 12x12 `Q_Sigma`; the result is symmetrised.
///
/// No validation: non-finite or overflowing inputs give a non-finite matrix. Use
/// [`propagate_covariance_checked`] for a typed error instead.
pub fn propagate_covariance(h_zt: &SMatrix<f64, 3, 12>, q: &StationCovariances) -> Matrix3<f64> {
    let mut out = Matrix3::zeros();
    for i in 0..3 {
        let hi = h_zt.fixed_view::<3, 3>(0, 3 * i);
        out += hi * q.stations[i] * hi.transpose();
        let hl = h_zt.column(9 + i);
        out += hl * hl.transpose() * q.range_var_m2[i];
    }
    symmetrise(&out)
}

/// [`propagate_covariance`] after [`validate`]-ing `q` (finite, non-negative
/// variances) and checking that `H_zt` and the result are finite.
pub fn propagate_covariance_checked(
    h_zt: &SMatrix<f64, 3, 12>,
    q: &StationCovariances,
) -> Result<Matrix3<f64>, LocalizationError> {
    validate(q)?;
    if !h_zt.iter().all(|v| v.is_finite()) {
        return Err(LocalizationError::NonFinite { what: "H_zt" });
    }
    let out = propagate_covariance(h_zt, q);
    finite(out)
}

/// Checks `Q_Sigma`: all entries finite, range variances and the diagonals of the
/// station covariances non-negative. (Semi-definiteness of the station blocks is
/// checked only along each line of sight, `w_i^T Sigma_pi w_i >= 0`, in
/// [`trilaterate_with_covariance`]: only that quadratic form enters `Q_t`, so `Q_t`
/// stays positive semi-definite even for a block indefinite in other directions.)
pub fn validate(q: &StationCovariances) -> Result<(), LocalizationError> {
    if !q.stations.iter().all(|m| m.iter().all(|v| v.is_finite())) {
        return Err(LocalizationError::NonFinite {
            what: "station covariance",
        });
    }
    if !q.range_var_m2.iter().all(|v| v.is_finite()) {
        return Err(LocalizationError::NonFinite {
            what: "range variance",
        });
    }
    if let Some(&v) = q.range_var_m2.iter().find(|&&v| v < 0.0) {
        return Err(LocalizationError::InvalidParameter {
            name: "range_var_m2",
            value: v,
            reason: "a variance must be non-negative",
        });
    }
    for m in &q.stations {
        if let Some(v) = (0..3).map(|k| m[(k, k)]).find(|&v| v < 0.0) {
            return Err(LocalizationError::InvalidParameter {
                name: "station covariance diagonal",
                value: v,
                reason: "a variance must be non-negative",
            });
        }
    }
    Ok(())
}

/// Trilateration (Alg. 2) with its covariance `Q_t` (Eq. 6.1) in one pass.
///
/// Fast path: with the Jacobian of [`crate::jacobian`], `H_i = c_i w_i^T` is rank one
/// and `h_li = l_i c_i`, so Eq. (6.1) collapses to
/// `Q_t = sum_i (w_i^T Sigma_pi w_i + l_i^2 sigma_li^2) c_i c_i^T`, with `c_i` the
/// columns of `J_u^{-1}` and `w_i = p_u - p_i`. That is the same matrix as
/// [`propagate_covariance`] of [`crate::jacobian::trilateration_jacobian`] (tested),
/// in a few dozen flops. The weights `w_i^T Sigma_pi w_i` double as a semi-definiteness
/// check of the station blocks along the line of sight.
///
/// Errors: those of [`crate::jacobian::trilateration_jacobian`], of [`validate`],
/// [`LocalizationError::NotPositiveDefinite`] when a station covariance has negative
/// variance along its line of sight, and [`LocalizationError::NonFinite`] on overflow.
pub fn trilaterate_with_covariance(
    stations: &[Vector3<f64>; 3],
    ranges_m: &[f64; 3],
    q: &StationCovariances,
    config: &TrilaterationConfig,
) -> Result<Fix, LocalizationError> {
    validate(q)?;
    let solved = solve(stations, ranges_m, config)?;
    let (c, _) = inverse_columns(&solved.w)?;
    let mut covariance = Matrix3::zeros();
    for i in 0..3 {
        let w = &solved.w[i];
        let along = w.dot(&(q.stations[i] * w));
        if along < 0.0 {
            return Err(LocalizationError::NotPositiveDefinite {
                what: "station covariance along the line of sight",
            });
        }
        let weight = along + ranges_m[i] * ranges_m[i] * q.range_var_m2[i];
        covariance += c[i] * c[i].transpose() * weight;
    }
    let covariance = finite(symmetrise(&covariance))?;
    Ok(Fix {
        position: solved.out.position,
        covariance,
    })
}

/// Eq. (6.8): `DOP = log(1 / |det U|)` with `U` the matrix whose rows are the unit
/// lines of sight `(p_u - p_i) / l_iu`. The thesis writes `log`; this is the natural
/// logarithm, as `log` is in the Matlab its simulations ran in (Sec. 9), and the base
/// matters: the DOP threshold 3 of Sec. 9.1 means `|det U| < 0.050` in base e but
/// `< 0.001` in base 10. `|det U| <= 1`, so `DOP >= 0`; it is 0 for three orthogonal lines of sight.
///
/// Errors: [`LocalizationError::NonFinite`] on non-finite input,
/// [`LocalizationError::IllConditioned`] when the receiver sits on a station or
/// `|det U| < SINGULAR_DET_TOLERANCE` (receiver in the base plane, collinear stations).
pub fn dop(stations: &[Vector3<f64>; 3], receiver: &Vector3<f64>) -> Result<f64, LocalizationError> {
    if !stations
        .iter()
        .chain(std::iter::once(receiver))
        .all(|p| p.iter().all(|v| v.is_finite()))
    {
        return Err(LocalizationError::NonFinite {
            what: "DOP input position",
        });
    }
    let w: [Vector3<f64>; 3] = std::array::from_fn(|i| receiver - stations[i]);
    let norms = w.map(|v| v.norm());
    let longest = norms.iter().fold(0.0f64, |a, &b| a.max(b));
    if !longest.is_finite() {
        return Err(LocalizationError::NonFinite {
            what: "DOP distances overflow",
        });
    }
    if let Some(&shortest) = norms.iter().find(|&&n| n.is_nan() || n <= 1e-12 * longest) {
        return Err(LocalizationError::IllConditioned {
            what: "range to a station (receiver on a station)",
            value: shortest,
        });
    }
    let u: [Vector3<f64>; 3] = std::array::from_fn(|i| w[i] / norms[i]);
    let det_u = u[0].dot(&u[1].cross(&u[2])).abs();
    if det_u.is_nan() || det_u < SINGULAR_DET_TOLERANCE {
        return Err(LocalizationError::IllConditioned {
            what: "|det U| of the lines of sight",
            value: det_u,
        });
    }
    Ok(-det_u.ln())
}

/// Relative tolerance of the semi-definiteness test of [`sep_cholesky`] and
/// [`sep_det`]: a symmetric matrix is accepted when
/// `lambda_min >= -PSD_EIGEN_ULPS eps lambda_max`. The symmetric eigensolver's
/// eigenvalues are exact to a small multiple of `eps ||Q||` (backward stable), and
/// `Q_t` itself is a sum of a few rounded products; 64 ulps covers both with margin
/// while an eigenvalue of `-1e-13` of the largest is already rejected. The same
/// number of ulps is the margin above zero from which a pivot of the unit-diagonal
/// correlation matrix counts as clearly positive (fast path, no eigenvalues needed).
pub const PSD_EIGEN_ULPS: f64 = 64.0;

/// Cholesky factor `L` (lower) of a symmetric positive semi-definite 3x3 matrix,
/// allowing zero pivots (e.g. zero z-variance). Uses the symmetric part of `q`.
///
/// The factor is the Jacobi-scaled Cholesky `L = D^1/2 chol(C)` with `D = diag(q)`
/// and the correlation matrix `C = D^-1/2 q D^-1/2`: the pivots of a unit-diagonal
/// matrix are O(1), so small variances keep their relative accuracy. (The former
/// pivot test with one absolute tolerance `64 eps max q_ii` rejected about 2 % of
/// valid rotated rank-2 matrices and zeroed the coupling of a small but real variance:
/// a `1e-15` variance correlated 0.99 with a unit one gave SEP 1.180 instead of 0.673.)
///
/// When every variance is positive and every pivot of `C` exceeds
/// `PSD_EIGEN_ULPS eps`, `C` is numerically positive definite and that is the answer.
/// Otherwise (a zero variance, a correlation beyond +-1, a pivot at or below rounding)
/// semi-definiteness is decided by the eigenvalues, `lambda_min >= -PSD_EIGEN_ULPS
/// eps lambda_max`, and the factor keeps correlations clamped to `[-1, 1]`, pivots that
/// round below zero as zero with a zero column under them, and a zero row for a
/// non-positive variance.
fn semidefinite_cholesky(q: &Matrix3<f64>) -> Result<Matrix3<f64>, LocalizationError> {
    if !q.iter().all(|v| v.is_finite()) {
        return Err(LocalizationError::NonFinite { what: "Q_t" });
    }
    let a = symmetrise(q);
    let clear = PSD_EIGEN_ULPS * f64::EPSILON;
    // D^1/2; a non-positive variance is a zero row of a PSD matrix.
    let sd: [f64; 3] = std::array::from_fn(|k| if a[(k, k)] > 0.0 { a[(k, k)].sqrt() } else { 0.0 });
    let mut definite = sd.iter().all(|&v| v > 0.0);
    let mut c = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            if sd[i] > 0.0 && sd[j] > 0.0 {
                c[(i, j)] = if i == j {
                    1.0
                } else {
                    // Divided one factor at a time: no 0/0, at worst +-inf, clamped.
                    let r = a[(i, j)] / sd[i] / sd[j];
                    if r.abs() > 1.0 {
                        definite = false;
                    }
                    r.clamp(-1.0, 1.0)
                };
            }
        }
    }
    let mut l = Matrix3::zeros();
    for j in 0..3 {
        if sd[j] == 0.0 {
            continue;
        }
        let mut d = c[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if d.is_nan() || d <= clear {
            definite = false;
        }
        let ljj = d.max(0.0).sqrt();
        l[(j, j)] = ljj;
        if ljj == 0.0 {
            continue;
        }
        for i in (j + 1)..3 {
            let mut s = c[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / ljj;
        }
    }
    if !definite {
        let eig = a.symmetric_eigenvalues();
        let (lambda_min, lambda_max) = (eig.min(), eig.max());
        if !(lambda_min.is_finite() && lambda_max.is_finite()) {
            return Err(LocalizationError::NonFinite {
                what: "Q_t eigenvalues overflow",
            });
        }
        if lambda_min < -clear * lambda_max.max(0.0) {
            return Err(LocalizationError::NotPositiveDefinite {
                what: "Q_t (negative eigenvalue)",
            });
        }
    }
    // L = D^1/2 L_C: row i scaled by sqrt(q_ii).
    for i in 0..3 {
        for j in 0..3 {
            l[(i, j)] *= sd[i];
        }
    }
    Ok(l)
}

/// Eq. (6.9): `SEP = 0.59 tr(Cholesky(Q_t))`, with the lower Cholesky factor of the
/// semi-definite `Q_t` (zero pivots allowed). Note that this trace depends on the
/// axis order, as the thesis' definition does.
///
/// The factor 0.59 is the thesis' value, kept as printed. It is the 2-D circular
/// error probable factor (CEP ~ 0.589 (sigma_x + sigma_y)); the usual 50 % spherical
/// error probable in 3-D is about 0.51 (sigma_x + sigma_y + sigma_z). So this SEP is
/// a relative accuracy index for comparing triads and positions, not a calibrated
/// radius of the sphere holding 50 % of the fixes.
///
/// Errors: [`LocalizationError::NonFinite`], [`LocalizationError::NotPositiveDefinite`]
/// (an eigenvalue below `-PSD_EIGEN_ULPS eps lambda_max`).
pub fn sep_cholesky(q_t: &Matrix3<f64>) -> Result<f64, LocalizationError> {
    let l = semidefinite_cholesky(q_t)?;
    finite_scalar(0.59 * l.trace())
}

/// Eq. (6.10): `SEP = 0.59 sqrt(det Q_t)`, evaluated as `0.59 prod(diag L)` from the
/// Cholesky factor, which is the same value and validates semi-definiteness (a
/// positive determinant alone does not). As printed, the unit is m^3, not m; the
/// thesis uses it as a relative index only (and 0.59 is the 2-D CEP factor, see
/// [`sep_cholesky`]).
///
/// The product of the Jacobi-scaled Cholesky pivots keeps small variances to
/// relative accuracy (`0.59 sqrt(prod lambda_i)` from the eigenvalues would not: a
/// small eigenvalue is only good to `eps lambda_max` absolute).
///
/// Errors: [`LocalizationError::NonFinite`], [`LocalizationError::NotPositiveDefinite`].
pub fn sep_det(q_t: &Matrix3<f64>) -> Result<f64, LocalizationError> {
    let l = semidefinite_cholesky(q_t)?;
    finite_scalar(0.59 * l[(0, 0)] * l[(1, 1)] * l[(2, 2)])
}

/// Eq. (6.10) ([`sep_det`]) of the `Q_t` that [`trilaterate_with_covariance`] propagates
/// (Eq. 6.1) for the exact ranges from `stations` to `receiver`: the SEP of a triad at a
/// receiver estimate.
///
/// Errors: those of the trilateration and of [`sep_det`].
pub fn sep_at(
    stations: &[Vector3<f64>; 3],
    receiver: &Vector3<f64>,
    q: &StationCovariances,
    config: &TrilaterationConfig,
) -> Result<f64, LocalizationError> {
    let ranges_m = ranges_to(stations, receiver);
    let fix = trilaterate_with_covariance(stations, &ranges_m, q, config)?;
    sep_det(&fix.covariance)
}

/// `R Q R^T` (footnote 1 of Fig. 6.4), symmetrised.
pub fn rotate_covariance(q: &Matrix3<f64>, rotation: &Rotation3<f64>) -> Matrix3<f64> {
    let r = rotation.matrix();
    symmetrise(&(r * q * r.transpose()))
}

/// `R_z(yaw) diag(sigma^2) R_z(yaw)^T`: the covariance written `[sx, sy, sz]^T @ yaw`
/// in Fig. 6.4 (standard deviations in m, as Fig. 6.5 makes explicit with
/// `[0.08^2, 0.02^2, 0]`).
pub fn covariance_from_sigmas(sigmas: &Vector3<f64>, yaw_rad: f64) -> Matrix3<f64> {
    let diag = Matrix3::from_diagonal(&sigmas.component_mul(sigmas));
    rotate_covariance(&diag, &Rotation3::from_axis_angle(&Vector3::z_axis(), yaw_rad))
}

#[inline]
fn symmetrise(m: &Matrix3<f64>) -> Matrix3<f64> {
    (m + m.transpose()) * 0.5
}

#[inline]
fn finite_scalar(v: f64) -> Result<f64, LocalizationError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(LocalizationError::NonFinite {
            what: "SEP overflows",
        })
    }
}

#[inline]
fn finite(m: Matrix3<f64>) -> Result<Matrix3<f64>, LocalizationError> {
    ensure_finite(&m, "Q_t overflows")?;
    Ok(m)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::jacobian::trilateration_jacobian;
    use rand::rngs::Xoshiro256PlusPlus;
    use rand::{RngExt, SeedableRng};

    /// Fig. 6.4: equilateral triangle of side 3 m centred at the origin.
    fn fig_6_4() -> ([Vector3<f64>; 3], StationCovariances) {
        let r = 3.0 / 3f64.sqrt(); // circumradius
        let s = [
            Vector3::new(-1.5, -0.5 * r, 0.0),
            Vector3::new(1.5, -0.5 * r, 0.0),
            Vector3::new(0.0, r, 0.0),
        ];
        let q = StationCovariances {
            stations: [
                covariance_from_sigmas(&Vector3::new(0.08, 0.02, 0.0), 75f64.to_radians()),
                covariance_from_sigmas(&Vector3::new(0.06, 0.06, 0.0), 120f64.to_radians()),
                covariance_from_sigmas(&Vector3::new(0.08, 0.06, 0.0), 30f64.to_radians()),
            ],
            // Fig. 6.5 lists Sigma_l = [0.025, 0.045, 0.02] without squaring it (it squares
            // the station sigmas): read as standard deviations, as the camera error of
            // about 0.05 m (Ch. 4.3) suggests.
            range_var_m2: [0.025f64.powi(2), 0.045f64.powi(2), 0.02f64.powi(2)],
        };
        (s, q)
    }

    #[test]
    fn fast_path_equals_full_propagation() {
        let (s, q) = fig_6_4();
        let cfg = TrilaterationConfig::default();
        for p in [
            Vector3::new(0.0, 0.0, 2.0),
            Vector3::new(3.0, -2.0, 2.0),
            Vector3::new(-6.0, 1.0, 2.0),
        ] {
            let l = ranges_to(&s, &p);
            let h = trilateration_jacobian(&s, &l, &cfg).unwrap();
            let full = propagate_covariance(&h, &q);
            // Reference with the explicit 12x12 Q_Sigma.
            let mut q_sigma = SMatrix::<f64, 12, 12>::zeros();
            for i in 0..3 {
                q_sigma
                    .fixed_view_mut::<3, 3>(3 * i, 3 * i)
                    .copy_from(&q.stations[i]);
                q_sigma[(9 + i, 9 + i)] = q.range_var_m2[i];
            }
            let dense = h * q_sigma * h.transpose();
            let fix = trilaterate_with_covariance(&s, &l, &q, &cfg).unwrap();
            let scale = dense.amax();
            assert!(
                (full - dense).amax() < 1e-12 * scale,
                "block {full} dense {dense}"
            );
            assert!(
                (fix.covariance - dense).amax() < 1e-12 * scale,
                "fast {} dense {dense}",
                fix.covariance
            );
            assert!((fix.position - p).norm() < 1e-12);
        }
    }

    #[test]
    fn q_t_is_symmetric_psd_and_grows_away_from_the_formation() {
        let (s, q) = fig_6_4();
        let cfg = TrilaterationConfig::default();
        let mut last_trace = 0.0;
        for x in [0.0, 2.0, 4.0, 8.0] {
            let p = Vector3::new(x, 0.0, 2.0);
            let fix = trilaterate_with_covariance(&s, &ranges_to(&s, &p), &q, &cfg).unwrap();
            let c = fix.covariance;
            assert_eq!(c, c.transpose(), "symmetric");
            let eig = c.symmetric_eigenvalues();
            assert!(eig.min() >= -1e-15 * eig.max(), "eigenvalues {eig}");
            assert!(
                c.trace() > last_trace,
                "trace at x = {x}: {} after {last_trace}",
                c.trace()
            );
            last_trace = c.trace();
        }
    }

    #[test]
    fn zero_z_variance_and_zero_range_noise_give_psd_q_t() {
        let (s, mut q) = fig_6_4();
        q.range_var_m2 = [0.0; 3];
        let p = Vector3::new(0.4, 0.3, 2.0);
        let fix =
            trilaterate_with_covariance(&s, &ranges_to(&s, &p), &q, &TrilaterationConfig::default()).unwrap();
        let eig = fix.covariance.symmetric_eigenvalues();
        assert!(
            eig.min() >= -1e-15 * eig.max() && eig.max() > 0.0,
            "eigenvalues {eig}"
        );
        // Only station noise in the plane z = 0 of a horizontal base: weights are the
        // in-plane variances along each line of sight.
        let sep = sep_cholesky(&fix.covariance).unwrap();
        assert!(sep > 0.0 && sep.is_finite(), "SEP {sep}");
        // All-zero Q_Sigma gives Q_t = 0 exactly.
        let zero = StationCovariances {
            stations: [Matrix3::zeros(); 3],
            range_var_m2: [0.0; 3],
        };
        let fix = trilaterate_with_covariance(&s, &ranges_to(&s, &p), &zero, &TrilaterationConfig::default())
            .unwrap();
        assert_eq!(fix.covariance, Matrix3::zeros());
        assert_eq!(sep_cholesky(&fix.covariance).unwrap(), 0.0);
    }

    #[test]
    fn isotropic_noise_gives_weights_l_squared_sigma_squared() {
        // Sigma_pi = s^2 I, sigma_li^2 = r^2 -> Q_t = sum l_i^2 (s^2 + r^2) c_i c_i^T = (s^2+r^2) J^-1 diag(l^2) J^-T.
        let (s, _) = fig_6_4();
        let (sp, sr) = (0.03f64, 0.05f64);
        let q = StationCovariances {
            stations: [Matrix3::identity() * sp * sp; 3],
            range_var_m2: [sr * sr; 3],
        };
        let p = Vector3::new(0.5, -0.2, 1.5);
        let l = ranges_to(&s, &p);
        let fix = trilaterate_with_covariance(&s, &l, &q, &TrilaterationConfig::default()).unwrap();
        let j = Matrix3::from_rows(&[
            (p - s[0]).transpose(),
            (p - s[1]).transpose(),
            (p - s[2]).transpose(),
        ]);
        let ji = j.try_inverse().unwrap();
        let expected = ji
            * Matrix3::from_diagonal(&Vector3::new(l[0] * l[0], l[1] * l[1], l[2] * l[2]))
            * ji.transpose()
            * (sp * sp + sr * sr);
        assert!(
            (fix.covariance - expected).amax() < 1e-12 * expected.amax(),
            "{} vs {expected}",
            fix.covariance
        );
    }

    #[test]
    fn dop_grows_moving_away_from_the_formation() {
        let (s, _) = fig_6_4();
        let mut last = -1.0;
        for x in [0.0, 1.0, 2.0, 4.0, 8.0, 16.0] {
            let d = dop(&s, &Vector3::new(x, 0.0, 2.0)).unwrap();
            assert!(d > last, "DOP at x = {x}: {d} after {last}");
            last = d;
        }
        // Three orthogonal lines of sight: |det U| = 1, DOP = 0.
        let ortho = [
            Vector3::new(-1.0, 0.0, 0.0),
            Vector3::new(0.0, -1.0, 0.0),
            Vector3::new(0.0, 0.0, -1.0),
        ];
        let d = dop(&ortho, &Vector3::zeros()).unwrap();
        assert!(d.abs() < 1e-15, "DOP {d}");
    }

    #[test]
    fn dop_rejects_receiver_on_station_in_plane_and_non_finite() {
        let (s, _) = fig_6_4();
        assert!(matches!(
            dop(&s, &s[1]),
            Err(LocalizationError::IllConditioned { .. })
        ));
        assert!(matches!(
            dop(&s, &Vector3::new(0.1, 0.2, 0.0)),
            Err(LocalizationError::IllConditioned { .. })
        ));
        assert!(matches!(
            dop(&s, &Vector3::new(f64::NAN, 0.0, 1.0)),
            Err(LocalizationError::NonFinite { .. })
        ));
    }

    #[test]
    fn sep_forms_on_a_diagonal_covariance() {
        let q = Matrix3::from_diagonal(&Vector3::new(0.04, 0.09, 0.25));
        let chol = sep_cholesky(&q).unwrap();
        let det = sep_det(&q).unwrap();
        assert!((chol - 0.59 * (0.2 + 0.3 + 0.5)).abs() < 1e-15, "SEP chol {chol}");
        assert!(
            (det - 0.59 * (0.04f64 * 0.09 * 0.25).sqrt()).abs() < 1e-15,
            "SEP det {det}"
        );
        // Zero z-variance: Cholesky SEP still defined, det SEP zero.
        let flat = Matrix3::from_diagonal(&Vector3::new(0.04, 0.09, 0.0));
        assert!((sep_cholesky(&flat).unwrap() - 0.59 * 0.5).abs() < 1e-15);
        assert_eq!(sep_det(&flat).unwrap(), 0.0);
    }

    #[test]
    fn sep_of_rotated_covariance_keeps_det_and_rejects_indefinite() {
        let q = covariance_from_sigmas(&Vector3::new(0.08, 0.02, 0.1), 75f64.to_radians());
        let det = sep_det(&q).unwrap();
        assert!((det - 0.59 * 0.08 * 0.02 * 0.1).abs() < 1e-15, "SEP det {det}");
        let rotated = rotate_covariance(&q, &Rotation3::from_euler_angles(0.3, -0.2, 1.1));
        assert!((sep_det(&rotated).unwrap() - det).abs() < 1e-15);
        let indefinite = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(matches!(
            sep_cholesky(&indefinite),
            Err(LocalizationError::NotPositiveDefinite { .. })
        ));
        assert!(matches!(
            sep_det(&indefinite),
            Err(LocalizationError::NotPositiveDefinite { .. })
        ));
        let coupled_zero = Matrix3::new(0.0, 0.1, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(matches!(
            sep_det(&coupled_zero),
            Err(LocalizationError::NotPositiveDefinite { .. })
        ));
        assert!(matches!(
            sep_det(&Matrix3::from_element(f64::NAN)),
            Err(LocalizationError::NonFinite { .. })
        ));
    }

    /// `R diag(lambda) R^T` for a rotation from three uniform Euler angles.
    fn rotated(rng: &mut Xoshiro256PlusPlus, lambda: [f64; 3]) -> Matrix3<f64> {
        let r = Rotation3::from_euler_angles(
            rng.random_range(-3.2..3.2),
            rng.random_range(-1.6..1.6),
            rng.random_range(-3.2..3.2),
        );
        rotate_covariance(&Matrix3::from_diagonal(&Vector3::from(lambda)), &r)
    }

    /// Rank-2 PSD matrices (eigenvalues 1, 10^U(-4,0), 0) in random orientations are
    /// valid covariances (a station with zero z-variance, a flat Q_t): none may be
    /// rejected, and the factor must reproduce the matrix to rounding (amplified by the
    /// conditioning of the leading 2x2 block, which a triangular factor in fixed axis
    /// order cannot avoid).
    #[test]
    fn rotated_rank_two_psd_matrices_are_accepted() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let (mut rejected, mut worst, mut worst_abs) = (0usize, 0.0f64, 0.0f64);
        for _ in 0..20_000 {
            let mid = 10f64.powf(rng.random_range(-4.0..0.0));
            let q = rotated(&mut rng, [1.0, mid, 0.0]);
            match semidefinite_cholesky(&q) {
                Ok(l) => {
                    // Rounding of the last pivot is amplified by the conditioning of
                    // the leading 2x2 block, 1 / (1 - c12^2) with c12 its correlation.
                    let c12 = q[(0, 1)] / (q[(0, 0)] * q[(1, 1)]).sqrt();
                    let bound = f64::EPSILON * (1.0 + 1.0 / (1.0 - c12 * c12)) * q.diagonal().amax();
                    let e = (l * l.transpose() - q).amax();
                    worst = worst.max(e / bound);
                    worst_abs = worst_abs.max(e);
                }
                Err(_) => rejected += 1,
            }
            assert!(sep_det(&q).is_ok() == sep_cholesky(&q).is_ok());
        }
        assert_eq!(rejected, 0, "{rejected} of 20000 rank-2 PSD matrices rejected");
        assert!(
            worst < 16.0,
            "worst |L L^T - Q| {worst} eps (1 + 1/(1 - c12^2)) max q_ii ({worst_abs:e} absolute)"
        );
    }

    /// A tiny variance strongly correlated (0.99) with a unit one: the exact factor is
    /// `diag(sqrt(1e-15), sqrt(1 - 0.99^2), 1)` below a unit lower triangle, so
    /// `SEP_chol = 0.59 (sqrt(1e-15) + sqrt(0.0199) + 1) = 0.673230` and
    /// `SEP_det = 0.59 sqrt(1e-15) sqrt(0.0199) = 2.6320e-9`, in either axis order.
    #[test]
    fn small_correlated_variance_gives_exact_sep() {
        let v = 1e-15f64;
        let c = 0.99 * v.sqrt();
        let first = Matrix3::new(v, c, 0.0, c, 1.0, 0.0, 0.0, 0.0, 1.0);
        let chol_expected = 0.59 * (v.sqrt() + 0.0199f64.sqrt() + 1.0);
        let det_expected = 0.59 * v.sqrt() * 0.0199f64.sqrt();
        let chol = sep_cholesky(&first).unwrap();
        let det = sep_det(&first).unwrap();
        assert!(
            (chol - chol_expected).abs() < 1e-9 * chol_expected,
            "SEP chol {chol} vs {chol_expected}"
        );
        assert!(
            (det - det_expected).abs() < 1e-9 * det_expected,
            "SEP det {det:e} vs {det_expected:e}"
        );
        // Small variance last: the determinant is the same; the Cholesky trace is
        // 0.59 (1 + 1 + sqrt(1e-15 (1 - 0.99^2))) (axis-order dependent, Eq. 6.9).
        let last = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, c, 0.0, c, v);
        let det_last = sep_det(&last).unwrap();
        assert!(
            (det_last - det_expected).abs() < 1e-9 * det_expected,
            "SEP det {det_last:e}"
        );
        let chol_last = sep_cholesky(&last).unwrap();
        let chol_last_expected = 0.59 * (2.0 + (v * 0.0199).sqrt());
        assert!(
            (chol_last - chol_last_expected).abs() < 1e-9 * chol_last_expected,
            "{chol_last}"
        );
    }

    /// On full-rank matrices with eigenvalues down to 1e-6 the factor is nalgebra's
    /// Cholesky factor (the Cholesky factor with positive diagonal is unique).
    #[test]
    fn full_rank_factor_equals_nalgebra_cholesky() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(12);
        let mut worst = 0.0f64;
        for _ in 0..5_000 {
            let lambda = std::array::from_fn(|_| 10f64.powf(rng.random_range(-6.0..0.0)));
            let q = rotated(&mut rng, lambda);
            let reference = q.cholesky().unwrap().l();
            let l = semidefinite_cholesky(&q).unwrap();
            worst = worst.max((l - reference).amax() / reference.amax());
        }
        assert!(worst < 1e-9, "worst relative difference {worst:e}");
    }

    /// Indefinite matrices stay typed errors, however the negative eigenvalue hides:
    /// a rotated `diag(1, 0.5, -1e-6)` (negative eigenvalue far above rounding).
    #[test]
    fn rotated_indefinite_matrices_are_rejected() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(13);
        for _ in 0..2_000 {
            let q = rotated(&mut rng, [1.0, 0.5, -1e-6]);
            assert!(matches!(
                sep_cholesky(&q),
                Err(LocalizationError::NotPositiveDefinite { .. })
            ));
            assert!(matches!(
                sep_det(&q),
                Err(LocalizationError::NotPositiveDefinite { .. })
            ));
        }
    }

    #[test]
    fn covariance_from_sigmas_rotates_about_z() {
        let q = covariance_from_sigmas(&Vector3::new(0.08, 0.02, 0.0), std::f64::consts::FRAC_PI_2);
        assert!(
            (q[(0, 0)] - 0.02f64.powi(2)).abs() < 1e-15 && (q[(1, 1)] - 0.08f64.powi(2)).abs() < 1e-15,
            "{q}"
        );
        assert!(q[(0, 1)].abs() < 1e-15 && q[(2, 2)] == 0.0);
        let q45 = covariance_from_sigmas(&Vector3::new(0.08, 0.02, 0.0), std::f64::consts::FRAC_PI_4);
        let expected_xy = 0.5 * (0.08f64.powi(2) - 0.02f64.powi(2));
        assert!(
            (q45[(0, 1)] - expected_xy).abs() < 1e-15,
            "{} vs {expected_xy}",
            q45[(0, 1)]
        );
    }

    #[test]
    fn invalid_covariances_are_typed_errors() {
        let (s, q) = fig_6_4();
        let p = Vector3::new(0.0, 0.0, 2.0);
        let l = ranges_to(&s, &p);
        let cfg = TrilaterationConfig::default();
        let mut bad = q;
        bad.range_var_m2[1] = -1.0;
        assert!(matches!(
            trilaterate_with_covariance(&s, &l, &bad, &cfg),
            Err(LocalizationError::InvalidParameter { .. })
        ));
        let mut bad = q;
        bad.stations[2][(0, 1)] = f64::INFINITY;
        assert!(matches!(
            trilaterate_with_covariance(&s, &l, &bad, &cfg),
            Err(LocalizationError::NonFinite { .. })
        ));
        let mut bad = q;
        // Indefinite (eigenvalues 1, 1 +- 3): negative variance along the line of sight of station 0.
        bad.stations[0] = Matrix3::new(1.0, 0.0, -3.0, 0.0, 1.0, 0.0, -3.0, 0.0, 1.0);
        // Line of sight from station 0 has a large z component: w^T S w can go negative.
        let along = (p - s[0]).dot(&(bad.stations[0] * (p - s[0])));
        assert!(along < 0.0, "test setup: {along}");
        assert!(matches!(
            trilaterate_with_covariance(&s, &l, &bad, &cfg),
            Err(LocalizationError::NotPositiveDefinite { .. })
        ));
        let mut huge = q;
        huge.range_var_m2 = [f64::MAX; 3];
        assert!(matches!(
            trilaterate_with_covariance(&s, &l, &huge, &cfg),
            Err(LocalizationError::NonFinite { .. })
        ));
    }
}
