//! Cayley-Menger determinants and bi-determinants from squared distances (App. A).
//!
//! Convention of Eq. (A.1): `D(p1..pn; q1..qn) = 2 (-1/2)^n |CM|`, so that
//! `D(p1,p2) = d^2` (A.3), `D(p1,p2,p3) = 4 A^2` (A.4) and
//! `D(p1,p2,p3,p4) = 36 V^2` (A.5). All inputs are *squared* distances.

use nalgebra::{Matrix4, Matrix5, Vector3};

/// Eq. (A.4): `D(p1,p2,p3) = 4 A^2` of the triangle with squared sides
/// `s12, s13, s23` (Heron's formula in squared distances).
#[inline]
pub fn det3(s12: f64, s13: f64, s23: f64) -> f64 {
    0.25 * (2.0 * (s12 * s13 + s12 * s23 + s13 * s23) - s12 * s12 - s13 * s13 - s23 * s23)
}

/// Eq. (A.5): `D(p1,p2,p3,pu) = 36 V^2` of the tetrahedron with base squared
/// sides `s12, s13, s23` and squared ranges `r1, r2, r3` (`l_iu^2`, Eq. A.6).
///
/// Negative when no point has these distances (the receiver has no real height
/// above the base plane, the failure of Eq. 3.8). Evaluated in closed form
/// (the expansion of the 5x5 bordered determinant), so it costs about 40 flops.
#[inline]
pub fn det4(s12: f64, s13: f64, s23: f64, r1: f64, r2: f64, r3: f64) -> f64 {
    // 36 V^2 = 144 V^2 / 4
    0.25 * det4_times_4(s12, s13, s23, r1, r2, r3)
}

/// `4 D(p1,p2,p3,pu) = 144 V^2`, Eq. (A.5) times 4 ([`det4`]), from the same squared lengths.
#[inline]
pub(crate) fn det4_times_4(s12: f64, s13: f64, s23: f64, r1: f64, r2: f64, r3: f64) -> f64 {
    // 288 V^2 = |CM_5x5| ; D = |CM| / 8. Expansion (Sommerville) written as
    // 144 V^2 = sum of the products below, with a = s23, b = s13, c = s12 the
    // base sides opposite r1, r2, r3.
    let (a, b, c) = (s23, s13, s12);
    let (p, q, r) = (r1, r2, r3);
    a * p * (b + c + q + r - a - p) + b * q * (a + c + p + r - b - q) + c * r * (a + b + p + q - c - r)
        - a * b * c
        - a * q * r
        - b * p * r
        - c * p * q
}

/// Eq. (A.9): `D(p1,p2,p3; p1,p3,pu)`, the numerator of k1 (Eq. 3.6).
#[inline]
pub fn det_123_134(s12: f64, s13: f64, s23: f64, r1: f64, r2: f64, r3: f64) -> f64 {
    let m = Matrix4::new(
        0.0, 1.0, 1.0, 1.0, //
        1.0, 0.0, s13, r1, //
        1.0, s12, s23, r2, //
        1.0, s13, 0.0, r3,
    );
    -0.25 * m.determinant()
}

/// Eq. (A.10): `D(p1,p2,p3; p1,p2,pu)`, the numerator of k2 (Eq. 3.7).
#[inline]
pub fn det_123_124(s12: f64, s13: f64, s23: f64, r1: f64, r2: f64, r3: f64) -> f64 {
    let m = Matrix4::new(
        0.0, 1.0, 1.0, 1.0, //
        1.0, 0.0, s12, r1, //
        1.0, s12, 0.0, r2, //
        1.0, s13, s23, r3,
    );
    -0.25 * m.determinant()
}

/// Eq. (3.6)-(3.8) evaluated literally from the Cayley-Menger determinants of
/// this module: `(k1, k2, |k3|)` for the stations and ranges. `None` when
/// `D(p1,p2,p3) <= 0` (collinear; on near-collinear triads Heron's formula can round
/// it negative), `D(p1,p2,p3,pu) < 0`, or either is NaN (non-finite input).
///
/// Reference for [`crate::trilateration::trilaterate`], which evaluates the same
/// factors in a better-conditioned vector form.
pub fn k_factors(stations: &[Vector3<f64>; 3], ranges_m: &[f64; 3]) -> Option<(f64, f64, f64)> {
    let [p1, p2, p3] = *stations;
    let (s12, s13, s23) = (
        (p2 - p1).norm_squared(),
        (p3 - p1).norm_squared(),
        (p3 - p2).norm_squared(),
    );
    let [r1, r2, r3] = ranges_m.map(|l| l * l);
    let d123 = det3(s12, s13, s23);
    let d123u = det4(s12, s13, s23, r1, r2, r3);
    // Written so that NaN (from a NaN station or range) fails the test, and a base
    // determinant that Heron's formula rounds to zero or below (near-collinear triads)
    // gives None rather than a negative or infinite |k3|.
    if !(d123 > 0.0 && d123u >= 0.0) {
        return None;
    }
    let k1 = -det_123_134(s12, s13, s23, r1, r2, r3) / d123;
    let k2 = det_123_124(s12, s13, s23, r1, r2, r3) / d123;
    let k3 = d123u.sqrt() / d123;
    Some((k1, k2, k3))
}

/// Eq. (A.1) for four points from the full 4x4 table of squared distances,
/// by a 5x5 LU determinant. Slow reference for [`det4`].
pub fn det4_reference(sq: &[[f64; 4]; 4]) -> f64 {
    let mut m = Matrix5::zeros();
    for j in 1..5 {
        m[(0, j)] = 1.0;
        m[(j, 0)] = 1.0;
    }
    for i in 0..4 {
        for j in 0..4 {
            m[(i + 1, j + 1)] = sq[i][j];
        }
    }
    0.125 * m.determinant()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sq(a: Vector3<f64>, b: Vector3<f64>) -> f64 {
        (a - b).norm_squared()
    }

    #[test]
    fn det3_is_four_area_squared() {
        let (p1, p2, p3) = (
            Vector3::zeros(),
            Vector3::new(3.0, 0.0, 0.0),
            Vector3::new(0.0, 4.0, 0.0),
        );
        let area = 6.0;
        let d = det3(sq(p1, p2), sq(p1, p3), sq(p2, p3));
        assert!((d - 4.0 * area * area).abs() < 1e-12, "det3 = {d}");
    }

    #[test]
    fn det4_closed_form_matches_reference_and_volume() {
        let p = [
            Vector3::new(0.1, -0.2, 0.0),
            Vector3::new(2.0, 0.3, 0.1),
            Vector3::new(0.4, 1.7, -0.2),
            Vector3::new(0.7, 0.5, 1.3),
        ];
        let mut t = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                t[i][j] = sq(p[i], p[j]);
            }
        }
        let closed = det4(t[0][1], t[0][2], t[1][2], t[0][3], t[1][3], t[2][3]);
        let reference = det4_reference(&t);
        let volume = (p[1] - p[0]).cross(&(p[2] - p[0])).dot(&(p[3] - p[0])).abs() / 6.0;
        assert!(
            (closed - reference).abs() < 1e-9,
            "closed {closed} reference {reference}"
        );
        assert!(
            (closed - 36.0 * volume * volume).abs() < 1e-9,
            "closed {closed} 36V^2 {}",
            36.0 * volume * volume
        );
    }

    /// App. C, Eq. (C.19)-(C.21) write `dD(p1,p2,p3,pu)/dp_i` as `1/2 (X v + Y v')`,
    /// where `X = -4 dD/ds12` etc. (ranges held fixed, as `q_z` treats them). This
    /// checks the coefficients against [`det4`] and records that the pure-range terms
    /// of C.19 (both brackets) and of the second bracket of C.20 are printed with wrong
    /// signs; C.21 and the Cayley-Menger terms are right.
    #[test]
    fn app_c_eq_c19_c20_range_terms_are_misprinted() {
        let (s12, s13, s23, r1, r2, r3) = (1.3, 0.8, 1.7, 2.1, 1.4, 0.9);
        let h = 1e-6;
        let d = |ds12: f64, ds13: f64, ds23: f64| det4(s12 + ds12, s13 + ds13, s23 + ds23, r1, r2, r3);
        let d_ds12 = (d(h, 0.0, 0.0) - d(-h, 0.0, 0.0)) / (2.0 * h);
        let d_ds13 = (d(0.0, h, 0.0) - d(0.0, -h, 0.0)) / (2.0 * h);
        let d_ds23 = (d(0.0, 0.0, h) - d(0.0, 0.0, -h)) / (2.0 * h);
        let (d12, d13, d23) = (s12, s13, s23);
        // Cayley-Menger part common to the printed and the corrected forms.
        let cm12 = 2.0 * d12 * r3 + d13 * d23 - d13 * (r2 + r3) - d23 * (r1 + r3);
        let cm13 = 2.0 * d13 * r2 + d12 * d23 - d12 * (r2 + r3) - d23 * (r1 + r2);
        let cm23 = 2.0 * d23 * r1 + d12 * d13 - d12 * (r1 + r3) - d13 * (r2 + r1);
        // C.19, coefficient of v12 (= -4 dD/ds12) and of v13 (= -4 dD/ds13).
        let printed_12 = (-r1 * r3 + r2 * r3 - r1 * r2 - r3 * r3) + cm12;
        let right_12 = (-r1 * r3 - r2 * r3 + r1 * r2 + r3 * r3) + cm12;
        let printed_13 = (-r1 * r2 + r2 * r3 - r1 * r3 - r2 * r2) + cm13;
        let right_13 = (-r1 * r2 - r2 * r3 + r1 * r3 + r2 * r2) + cm13;
        // C.20, coefficient of v23 (= -4 dD/ds23).
        let printed_23 = (-r2 * r1 + r1 * r3 - r2 * r3 - r1 * r1) + cm23;
        let right_23 = (-r2 * r1 - r1 * r3 + r2 * r3 + r1 * r1) + cm23;
        for (name, printed, right, fd) in [
            ("C.19 v12", printed_12, right_12, -4.0 * d_ds12),
            ("C.19 v13", printed_13, right_13, -4.0 * d_ds13),
            ("C.20 v23", printed_23, right_23, -4.0 * d_ds23),
        ] {
            assert!(
                (right - fd).abs() < 1e-7,
                "{name}: corrected {right} vs finite difference {fd}"
            );
            assert!(
                (printed - fd).abs() > 0.1,
                "{name}: printed {printed} vs finite difference {fd}"
            );
        }
    }
}
