//! The Jacobian `H_zt` of the trilateration with respect to the measurements (Eq. 6.5-6.7, App. C).
//!
//! `H_zt = d p_u / d q_z` with `q_z = [p1^T p2^T p3^T l1u l2u l3u]^T` (Eq. 6.6), a 3x12
//! matrix with columns `[p1 xyz, p2 xyz, p3 xyz, l1, l2, l3]`.
//!
//! # Derivation (differs in route from App. C, not in value)
//!
//! App. C differentiates the Cayley-Menger closed form term by term (Eq. 6.7, C.9-C.30).
//! Here the same derivative is obtained from the implicit equations (3.1),
//! `|p_u - p_i|^2 = l_i^2`. Differentiating,
//! `(p_u - p_i)^T (dp_u - dp_i) = l_i dl_i`, i.e. `J_u dp_u = [w_i^T dp_i + l_i dl_i]_i`
//! with `J_u` the matrix whose rows are `w_i^T = (p_u - p_i)^T`. Hence
//!
//! - `d p_u / d p_i = J_u^{-1} e_i w_i^T = c_i w_i^T` (rank one), and
//! - `d p_u / d l_i = l_i J_u^{-1} e_i = l_i c_i`,
//!
//! where `c_i` is the i-th column of `J_u^{-1}`, `c_1 = (w_2 x w_3) / det J_u` and cyclic.
//! The closed form satisfies (3.1) identically wherever it has a real solution and
//! its side (the sign of `k3`) is locally constant off the base plane, so by the
//! implicit function theorem this is exactly the derivative of Eq. (3.2)-(3.8) that
//! App. C writes out; the tests compare it with central finite differences of
//! [`crate::trilateration::trilaterate`]. `det J_u = +-|v12 x v13| h` vanishes when the
//! receiver is in the base plane (`h = 0`), where the derivative is infinite; that case
//! is a typed error. App. C's long expansions (C.19-C.21, C.28-C.30) are not used:
//! they cost far more flops than the 3x3 cofactor inverse here.
//!
//! # Errata in App. C
//!
//! C.9-C.13, C.16-C.18, C.21, C.22-C.27 and C.28-C.30 check out against finite
//! differences of the determinants (ranges held fixed, as `q_z` treats them), to 2e-8
//! (checked by hand, not in the test suite: the Jacobian here does not use
//! them). C.19 and C.20 do not: the pure-range
//! terms of both brackets of C.19 and of the `v23` bracket of C.20 carry wrong signs.
//! The coefficient of `v12` in C.19 should read
//! `(-l1^2 l3^2 - l2^2 l3^2 + l1^2 l2^2 + l3^4) + 2 D12 l3^2 + D13 D23 - D13 (l2^2 + l3^2) - D23 (l1^2 + l3^2)`
//! (printed: `(-l1^2 l3^2 + l2^2 l3^2 - l1^2 l2^2 - l3^4) + ...`), that of `v13`
//! `(-l1^2 l2^2 - l2^2 l3^2 + l1^2 l3^2 + l2^4) + ...`, and that of `v23` in C.20
//! `(-l1^2 l2^2 - l1^2 l3^2 + l2^2 l3^2 + l1^4) + ...`; C.21 is right. The test
//! `cayley_menger::tests::app_c_eq_c19_c20_range_terms_are_misprinted` records this.
//! A Jacobian coded from App. C as printed would be wrong in its station columns.

use nalgebra::{SMatrix, Vector3};

use crate::error::LocalizationError;
use crate::estimator::ensure_finite;
use crate::trilateration::{Solved, TrilaterationConfig, solve};

/// Threshold on `|det U|`, the determinant of the unit lines of sight
/// (`U = J_u` with rows scaled to unit length, Eq. 6.8), below which the geometry is
/// singular: receiver (nearly) in the base plane or on a station. `|det U| <= 1` always.
pub const SINGULAR_DET_TOLERANCE: f64 = 1e-10;

/// The columns `c_i` of `J_u^{-1}` for the rows `w_i = p_u - p_i`, and `|det U|`.
#[inline]
pub(crate) fn inverse_columns(w: &[Vector3<f64>; 3]) -> Result<([Vector3<f64>; 3], f64), LocalizationError> {
    let x23 = w[1].cross(&w[2]);
    let x31 = w[2].cross(&w[0]);
    let x12 = w[0].cross(&w[1]);
    let det = w[0].dot(&x23);
    let norms = w[0].norm() * w[1].norm() * w[2].norm();
    let det_u = if norms > 0.0 { det / norms } else { 0.0 };
    if det_u.is_nan() || det_u.abs() < SINGULAR_DET_TOLERANCE {
        return Err(LocalizationError::IllConditioned {
            what: "|det U| of the lines of sight (receiver in the base plane or on a station)",
            value: det_u.abs(),
        });
    }
    let inv = 1.0 / det;
    Ok(([x23 * inv, x31 * inv, x12 * inv], det_u.abs()))
}

/// Eq. (6.5)-(6.7): `H_zt` at the shared intermediates of a solved trilateration.
#[inline]
pub(crate) fn jacobian_of(
    solved: &Solved,
    ranges_m: &[f64; 3],
) -> Result<SMatrix<f64, 3, 12>, LocalizationError> {
    let (c, _) = inverse_columns(&solved.w)?;
    let mut h = SMatrix::<f64, 3, 12>::zeros();
    for i in 0..3 {
        // d p_u / d p_i = c_i w_i^T, d p_u / d l_i = l_i c_i.
        for k in 0..3 {
            h.set_column(3 * i + k, &(c[i] * solved.w[i][k]));
        }
        h.set_column(9 + i, &(c[i] * ranges_m[i]));
    }
    Ok(h)
}

/// Eq. (6.5)-(6.7) / App. C: the Jacobian `H_zt` of [`crate::trilateration::trilaterate`]
/// with respect to `[p1 xyz, p2 xyz, p3 xyz, l1, l2, l3]`, by the implicit-function
/// route of the module doc (exact, equal to differentiating the closed form).
///
/// Errors: those of [`crate::trilateration::trilaterate`], and
/// [`LocalizationError::IllConditioned`] when `|det U| < SINGULAR_DET_TOLERANCE`
/// (receiver in the base plane, where the derivative is unbounded).
pub fn trilateration_jacobian(
    stations: &[Vector3<f64>; 3],
    ranges_m: &[f64; 3],
    config: &TrilaterationConfig,
) -> Result<SMatrix<f64, 3, 12>, LocalizationError> {
    let solved = solve(stations, ranges_m, config)?;
    let h = jacobian_of(&solved, ranges_m)?;
    ensure_finite(&h, "Jacobian overflows")?;
    Ok(h)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::trilateration::{Side, ranges_to, trilaterate};
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    /// `q_z` of Eq. (6.6) -> `p_u`.
    fn f(q: &[f64; 12], cfg: &TrilaterationConfig) -> Vector3<f64> {
        let s = [
            Vector3::new(q[0], q[1], q[2]),
            Vector3::new(q[3], q[4], q[5]),
            Vector3::new(q[6], q[7], q[8]),
        ];
        trilaterate(&s, &[q[9], q[10], q[11]], cfg).unwrap().position
    }

    /// Five-point central difference (truncation error O(step^4)).
    fn central_difference(q: &[f64; 12], step: f64, cfg: &TrilaterationConfig) -> SMatrix<f64, 3, 12> {
        let mut h = SMatrix::<f64, 3, 12>::zeros();
        let at = |j: usize, t: f64| {
            let mut x = *q;
            x[j] += t;
            f(&x, cfg)
        };
        for j in 0..12 {
            let d1 = at(j, step) - at(j, -step);
            let d2 = at(j, 2.0 * step) - at(j, -2.0 * step);
            h.set_column(j, &((d1 * 8.0 - d2) / (12.0 * step)));
        }
        h
    }

    #[test]
    fn jacobian_matches_central_differences_at_1000_random_configurations() {
        let mut rng = StdRng::seed_from_u64(7);
        let mut worst = 0.0f64;
        let mut done = 0;
        while done < 1000 {
            let scale: f64 = 10f64.powf(rng.random_range(-1.0..1.5));
            let s: [Vector3<f64>; 3] = std::array::from_fn(|_| {
                Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-0.3..0.3),
                ) * scale
            });
            let n = (s[1] - s[0]).cross(&(s[2] - s[0]));
            let longest = [(s[1] - s[0]), (s[2] - s[0]), (s[2] - s[1])]
                .iter()
                .map(|v| v.norm_squared())
                .fold(0.0, f64::max);
            if 0.5 * n.norm() / longest < 0.05 || (n.z / n.norm()).abs() < 0.3 {
                continue;
            }
            let side = if rng.random_bool(0.5) {
                Side::Above
            } else {
                Side::Below
            };
            let nz = n.normalize() * n.z.signum() * if side == Side::Above { 1.0 } else { -1.0 };
            let centroid = (s[0] + s[1] + s[2]) / 3.0;
            let in_plane =
                Vector3::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0), 0.0) * scale;
            let in_plane = in_plane - n.normalize() * n.normalize().dot(&in_plane);
            let p = centroid + in_plane + nz * (rng.random_range(0.3..3.0) * scale);
            let l = ranges_to(&s, &p);
            let cfg = TrilaterationConfig {
                side,
                ..Default::default()
            };
            let h = trilateration_jacobian(&s, &l, &cfg).unwrap();
            let q: [f64; 12] = [
                s[0].x, s[0].y, s[0].z, s[1].x, s[1].y, s[1].z, s[2].x, s[2].y, s[2].z, l[0], l[1], l[2],
            ];
            let fd = central_difference(&q, 3e-5 * scale, &cfg);
            let rel = (h - fd).amax() / h.amax();
            assert!(
                rel < 1e-6,
                "config {done}: relative error {rel:.3e}\nH = {h}\nFD = {fd}"
            );
            worst = worst.max(rel);
            done += 1;
        }
        eprintln!("worst relative Jacobian error over 1000 configurations: {worst:.3e}");
    }

    #[test]
    fn range_columns_and_station_blocks_follow_the_implicit_equations() {
        // Symmetric case: receiver above the centroid of an equilateral triad at z = 0.
        let r = 3f64.sqrt(); // circumradius of side 3
        let s = [
            Vector3::new(-1.5, -0.5 * r, 0.0),
            Vector3::new(1.5, -0.5 * r, 0.0),
            Vector3::new(0.0, r, 0.0),
        ];
        let p = Vector3::new(0.0, 0.0, 2.0);
        let l = ranges_to(&s, &p);
        let h = trilateration_jacobian(&s, &l, &TrilaterationConfig::default()).unwrap();
        // Moving all stations together moves the receiver with them: sum of blocks = I.
        let sum = h.fixed_view::<3, 3>(0, 0) + h.fixed_view::<3, 3>(0, 3) + h.fixed_view::<3, 3>(0, 6);
        assert!(
            (sum - nalgebra::Matrix3::identity()).amax() < 1e-12,
            "sum of station blocks {sum}"
        );
        // Lengthening all ranges equally lifts the receiver straight up: l dl = z dz, z = 2.
        let dz: f64 = (0..3).map(|i| h[(2, 9 + i)]).sum();
        let expected = l[0] / 2.0;
        assert!(
            (dz - expected).abs() < 1e-12,
            "dz/dl summed {dz} expected {expected}"
        );
    }

    #[test]
    fn receiver_in_base_plane_is_ill_conditioned() {
        let s = [
            Vector3::new(-1.5, -0.866, 0.0),
            Vector3::new(1.5, -0.866, 0.0),
            Vector3::new(0.0, 1.732, 0.0),
        ];
        let p = Vector3::new(0.2, 0.1, 0.0);
        match trilateration_jacobian(&s, &ranges_to(&s, &p), &TrilaterationConfig::default()) {
            Err(LocalizationError::IllConditioned { value, .. }) => {
                assert!(value < SINGULAR_DET_TOLERANCE, "{value}")
            }
            other => panic!("expected IllConditioned, got {other:?}"),
        }
    }
}
