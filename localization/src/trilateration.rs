//! Closed-form trilateration of one receiver from a triad of stations (Ch. 3, Alg. 2).
//!
//! The receiver `p_u` is the intersection of three spheres centred on the stations
//! `p_1, p_2, p_3` with radii `l_1u, l_2u, l_3u` (Eq. 3.1). The solution is
//! `p_u = p_ub + k3 (v12 x v13)` (Eq. 3.2) with the base projection
//! `p_ub = p_1 + k1 v12 + k2 v13` (Eq. 3.5) and the Cayley-Menger factors
//! `k1, k2, k3` of Eq. (3.6)-(3.8).
//!
//! # Numerics
//!
//! `k1` and `k2` are evaluated in vector form: they solve the 2x2 Gram system
//! `[v12.v12 v12.v13; v12.v13 v13.v13] [k1 k2]^T = [(l1^2-l2^2+D12)/2, (l1^2-l3^2+D13)/2]^T`,
//! whose determinant is `|v12 x v13|^2 = D(p1,p2,p3)` and whose Cramer numerators are
//! `-D(p1,p2,p3;p1,p3,pu)` and `D(p1,p2,p3;p1,p2,pu)`. This is mathematically Eq.
//! (3.6)-(3.7) (the test `vector_form_equals_cayley_menger_form` checks it against
//! [`crate::cayley_menger`]), but the cross product gives `D(p1,p2,p3)` without the
//! cancellation of Heron's formula on thin triangles. Likewise
//! `D(p1,p2,p3,pu) = D(p1,p2,p3) h^2` (Eq. A.4-A.5, `36 V^2 = 4 A^2 h^2`), and the
//! squared height `h^2 = l_i^2 - |p_ub - p_i|^2` is taken from the station nearest to
//! the base projection, where the subtraction cancels least. Then `|k3| = h / |v12 x v13|`,
//! which is Eq. (3.8).

use nalgebra::Vector3;

use crate::error::LocalizationError;

/// Relative tolerance below which `|p_n . z|` counts as zero: the base plane is
/// vertical and Above/Below (Alg. 1) is undefined.
pub const VERTICAL_BASE_TOLERANCE: f64 = 1e-9;

/// Ulps of `(1 + |k1| + |k2|)^2 (l_min^2 + L^2)` up to which a negative squared height
/// counts as rounding in [`trilaterate`]. `h^2 = l_min^2 - |p_ub - p_i|^2` loses about
/// `2 |p_ub - p_i| |delta p_ub|`, and `p_ub = p_1 + k1 v12 + k2 v13` is built from a
/// handful of rounded products and sums of size `(1 + |k1| + |k2|) (l^2 + L^2)`;
/// 64 covers those operation counts with margin. Measured on the 20000 exactly
/// in-plane receivers of the test `in_plane_receivers_are_found_with_zero_height`:
/// 4 ulps already accept all of them, 1 ulp rejects 47; 64 leaves a factor 16.
pub const HEIGHT_ULPS: f64 = 64.0;

/// Gap, in ulps of `d + r_i + r_j`, up to which two spheres that miss tangency
/// count as tangent in [`sphere_intersection_radius`]. Each of `d`, `r_i`, `r_j` is
/// a norm of a rounded difference, good to a couple of ulps of itself. Measured on
/// the 20000 receivers on a station line of the test
/// `receivers_on_a_station_line_are_found`: 1 ulp accepts all of them, 0.5 ulp
/// rejects 29 (the former exact test rejected 5336); 8 leaves a factor 8, and a
/// real gap of more than `8 eps (d + r_i + r_j)`, about `4e-15 d`, is still a miss.
pub const TANGENCY_ULPS: f64 = 8.0;

/// Which side of the base plane `A_b` the receiver is on, relative to world +z
/// (Alg. 1 and Eq. 3.11).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Side {
    /// The receiver is on the side of the base plane that world +z points into
    /// (the UAV above the ground robots, Alg. 1).
    #[default]
    Above,
    /// The receiver is on the side that world -z points into (Eq. 3.11, e.g. a submarine).
    Below,
}

/// Parameters of [`trilaterate`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrilaterationConfig {
    /// Which side of the base plane the receiver is on (Alg. 1).
    pub side: Side,
    /// Collinearity threshold of Eq. (3.12), relative and dimensionless:
    /// the stations are collinear when `area / longest_side^2` is below it.
    /// (The equilateral triangle has `sqrt(3)/4 = 0.433`.)
    pub collinear_tolerance: f64,
}

impl Default for TrilaterationConfig {
    fn default() -> Self {
        Self {
            side: Side::Above,
            collinear_tolerance: 1e-6,
        }
    }
}

/// The result of [`trilaterate`], with the intermediates of Eq. (3.2)-(3.9).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trilateration {
    /// The receiver `p_u` (Eq. 3.2).
    pub position: Vector3<f64>,
    /// Its projection `p_ub` on the base plane (Eq. 3.5).
    pub base_projection: Vector3<f64>,
    /// `k1` of Eq. (3.6): coefficient of `v12` in `p_ub`.
    pub k1: f64,
    /// `k2` of Eq. (3.7): coefficient of `v13` in `p_ub`.
    pub k2: f64,
    /// `k3` of Eq. (3.8) with the sign of Alg. 1 applied, so that
    /// `position = base_projection + k3 (v12 x v13)` exactly as Eq. (3.2) reads.
    pub k3: f64,
    /// The unit normal `p_n = v12 x v13 / |v12 x v13|` of Eq. (3.9), as printed
    /// (not flipped towards +z; the side lives in the sign of `k3`).
    pub normal: Vector3<f64>,
}

/// Intermediates shared by the trilateration, its Jacobian and the covariance
/// fast path. All vectors are relative to the stations, so large world offsets
/// do not cost precision.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Solved {
    /// The public result.
    pub out: Trilateration,
    /// `p_u - p_i`, i = 1..3 (the rows of the implicit-function Jacobian).
    pub w: [Vector3<f64>; 3],
}

/// Eq. (3.14): the radius `a_ij` of the circle in which two spheres of radii `r_i`,
/// `r_j` whose centres are `d_m` apart intersect; `None` when they do not (one far
/// from the other, Fig. 3.5, or one inside the other, Fig. 3.6).
///
/// The printed formula names the radii `r_j` and `R_i`; it is the standard
/// sphere-sphere formula `a = sqrt((d^2-(r_i-r_j)^2)((r_i+r_j)^2-d^2)) / (2d)`,
/// symmetric in the radii, and gives 3.118 for the example of Fig. 3.7. It is
/// evaluated here as the product of the four linear factors
/// `(d-|r_i-r_j|)(d+|r_i-r_j|)(r_i+r_j-d)(r_i+r_j+d)`, which keeps tangent spheres
/// (`a = 0`) exact. Spheres that miss tangency by no more than rounding
/// (`TANGENCY_ULPS eps (d + r_i + r_j)`, e.g. a receiver on the line through two
/// stations with ranges computed in floating point) count as tangent, `a = 0`.
/// Coincident centres (`d = 0`), negative radii and non-finite inputs or results give
/// `None`.
pub fn sphere_intersection_radius(d_m: f64, r_i: f64, r_j: f64) -> Option<f64> {
    if !(d_m.is_finite() && r_i.is_finite() && r_j.is_finite()) || d_m <= 0.0 || r_i < 0.0 || r_j < 0.0 {
        return None;
    }
    let diff = (r_i - r_j).abs();
    let sum = r_i + r_j;
    // Tangency within rounding: d, r_i and r_j each carry a few ulps (d is the norm
    // of a difference of positions, the ranges are norms), so a gap of up to
    // TANGENCY_ULPS eps (d + r_i + r_j) is rounding, not a miss, and counts as a = 0.
    let slack = TANGENCY_ULPS * f64::EPSILON * (d_m + sum);
    let inner = d_m - diff;
    let outer = sum - d_m;
    if inner < -slack || outer < -slack {
        return None;
    }
    let a = (inner.max(0.0) * (d_m + diff) * outer.max(0.0) * (sum + d_m)).sqrt() / (2.0 * d_m);
    a.is_finite().then_some(a)
}

/// Alg. 2: trilaterate the receiver from three stations and three ranges.
///
/// Checks, in this order: non-finite input ([`LocalizationError::NonFinite`]),
/// negative ranges or tolerance ([`LocalizationError::InvalidParameter`]),
/// collinear stations with the relative tolerance of the config (Eq. 3.12,
/// [`LocalizationError::Collinear`]), the pairwise sphere intersections
/// (Eq. 3.13-3.14, [`LocalizationError::NoIntersection`] naming the first failing
/// pair in the order (0,1), (0,2), (1,2)), a vertical base plane
/// ([`LocalizationError::VerticalBasePlane`]) and finally
/// `D(p1,p2,p3,pu) < 0` ([`LocalizationError::NoRealHeight`]).
///
/// The side of Alg. 1 is chosen by the sign of `p_n . z`, so it is right for tilted
/// base planes and for CW and CCW triads alike. (Alg. 1 as printed compares
/// `z_i - z_aux` with a threshold `n_err`, which is the same test `p_n . z >= -n_err`;
/// here a vertical plane is an error instead of an arbitrary side.)
///
/// A squared height that is negative only by rounding is taken as zero: the receiver
/// lies in the base plane. The rounding bound is
/// `64 eps (1 + |k1| + |k2|)^2 (l_min^2 + L^2)` (`L` the longest side): `h^2` is the
/// difference of `l_min^2` and `|p_ub - p_i|^2`, and the error of `p_ub` grows with
/// its distance from the stations, `(1 + |k1| + |k2|)` sizes. (Without that factor,
/// `16 eps (l_min^2 + L^2)` rejects some exactly in-plane receivers far from the
/// stations as `NoRealHeight`: 7 of the 20000 of the test
/// `in_plane_receivers_are_found_with_zero_height`.)
pub fn trilaterate(
    stations: &[Vector3<f64>; 3],
    ranges_m: &[f64; 3],
    config: &TrilaterationConfig,
) -> Result<Trilateration, LocalizationError> {
    solve(stations, ranges_m, config).map(|s| s.out)
}

/// [`trilaterate`] keeping the intermediates for the Jacobian and the covariance.
#[inline]
pub(crate) fn solve(
    stations: &[Vector3<f64>; 3],
    ranges_m: &[f64; 3],
    config: &TrilaterationConfig,
) -> Result<Solved, LocalizationError> {
    if !stations.iter().all(|p| p.iter().all(|c| c.is_finite())) {
        return Err(LocalizationError::NonFinite {
            what: "station position",
        });
    }
    if !ranges_m.iter().all(|l| l.is_finite()) {
        return Err(LocalizationError::NonFinite { what: "range" });
    }
    if let Some(&l) = ranges_m.iter().find(|&&l| l < 0.0) {
        return Err(LocalizationError::InvalidParameter {
            name: "ranges_m",
            value: l,
            reason: "a range must be non-negative",
        });
    }
    let tol = config.collinear_tolerance;
    if !(tol.is_finite() && tol >= 0.0) {
        return Err(LocalizationError::InvalidParameter {
            name: "collinear_tolerance",
            value: tol,
            reason: "must be finite and non-negative",
        });
    }

    let [p1, p2, p3] = *stations;
    let [l1, l2, l3] = *ranges_m;
    let a = p2 - p1; // v12, Eq. (3.3)
    let b = p3 - p1; // v13, Eq. (3.4)
    let c = p3 - p2; // v23
    let (aa, bb, cc) = (a.norm_squared(), b.norm_squared(), c.norm_squared());
    let n = a.cross(&b);
    let nn = n.norm_squared(); // D(p1,p2,p3) = 4 A^2, Eq. (A.4)
    let (l1s, l2s, l3s) = (l1 * l1, l2 * l2, l3 * l3);
    if ![aa, bb, cc, nn, l1s, l2s, l3s].iter().all(|v| v.is_finite()) {
        return Err(LocalizationError::NonFinite {
            what: "squared distances overflow",
        });
    }

    // Eq. (3.12) with a relative threshold: area / longest_side^2.
    let area_m2 = 0.5 * nn.sqrt();
    let longest_sq = aa.max(bb).max(cc);
    let relative = if longest_sq > 0.0 {
        area_m2 / longest_sq
    } else {
        0.0
    };
    if relative.is_nan() || relative <= tol || nn == 0.0 {
        return Err(LocalizationError::Collinear { area_m2, relative });
    }

    // Eq. (3.13)-(3.14): every pair of spheres must intersect.
    let pairs = [((0, 1), aa), ((0, 2), bb), ((1, 2), cc)];
    for ((i, j), dsq) in pairs {
        if sphere_intersection_radius(dsq.sqrt(), ranges_m[i], ranges_m[j]).is_none() {
            return Err(LocalizationError::NoIntersection { pair: (i, j) });
        }
    }

    // Alg. 1 / Eq. (3.11): the side sign from p_n . z.
    let n_norm = nn.sqrt();
    let normal = n / n_norm; // p_n, Eq. (3.9)
    if normal.z.abs() < VERTICAL_BASE_TOLERANCE {
        return Err(LocalizationError::VerticalBasePlane { normal_z: normal.z });
    }
    let towards_z = if normal.z > 0.0 { 1.0 } else { -1.0 };
    let sign = match config.side {
        Side::Above => towards_z,
        Side::Below => -towards_z,
    };

    // Eq. (3.6)-(3.7) in vector form (see the module doc).
    let ab = a.dot(&b);
    let ra = 0.5 * (l1s - l2s + aa);
    let rb = 0.5 * (l1s - l3s + bb);
    let k1 = (ra * bb - rb * ab) / nn;
    let k2 = (rb * aa - ra * ab) / nn;
    let w_b = a * k1 + b * k2; // p_ub - p1

    // Eq. (3.8): h^2 from the station nearest the projection; D(p1,p2,p3,pu) = nn h^2.
    let (h2, l_min_sq) = if l1s <= l2s && l1s <= l3s {
        (l1s - w_b.norm_squared(), l1s)
    } else if l2s <= l3s {
        (l2s - (w_b - a).norm_squared(), l2s)
    } else {
        (l3s - (w_b - b).norm_squared(), l3s)
    };
    let amplification = 1.0 + k1.abs() + k2.abs();
    let rounding = HEIGHT_ULPS * f64::EPSILON * amplification * amplification * (l_min_sq + longest_sq);
    if h2.is_nan() || h2 < -rounding {
        return Err(LocalizationError::NoRealHeight { cm_det: nn * h2 });
    }
    let h = h2.max(0.0).sqrt();
    let k3 = sign * h / n_norm;
    let w1 = w_b + normal * (sign * h); // p_u - p1

    let out = Trilateration {
        position: p1 + w1,
        base_projection: p1 + w_b,
        k1,
        k2,
        k3,
        normal,
    };
    if !(out.position.iter().all(|v| v.is_finite()) && k1.is_finite() && k2.is_finite() && k3.is_finite()) {
        return Err(LocalizationError::NonFinite {
            what: "trilateration result overflows",
        });
    }
    Ok(Solved {
        out,
        w: [w1, w1 - a, w1 - b],
    })
}

/// The exact ranges `|p_u - p_i|` from the three stations to the receiver `p_u`: the
/// measurements that trilateration (Alg. 2) inverts.
pub fn ranges_to(stations: &[Vector3<f64>; 3], receiver: &Vector3<f64>) -> [f64; 3] {
    stations.map(|p| (receiver - p).norm())
}

/// What the unit tests of trilateration and of its solvability share.
#[cfg(test)]
pub(crate) mod test_support {
    use nalgebra::Vector3;

    /// Equilateral triangle of side 3 m centred at the origin (Fig. 3.8, Fig. 6.4), CCW from above.
    pub(crate) fn equilateral() -> [Vector3<f64>; 3] {
        [
            Vector3::new(-1.4982, -0.8650, 0.0),
            Vector3::new(1.4982, -0.8650, 0.0),
            Vector3::new(0.0, 1.7300, 0.0),
        ]
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::test_support::equilateral;
    use super::*;
    use crate::cayley_menger::k_factors;

    fn tilted() -> [Vector3<f64>; 3] {
        // Eq. (3.18)-(3.20)
        [
            Vector3::new(-1.4982, -0.8650, 0.2114),
            Vector3::new(1.4982, -0.8650, -0.8351),
            Vector3::new(0.0, 1.7300, 0.2358),
        ]
    }

    fn mirror(stations: &[Vector3<f64>; 3], p: &Vector3<f64>) -> Vector3<f64> {
        let n = (stations[1] - stations[0])
            .cross(&(stations[2] - stations[0]))
            .normalize();
        p - n * (2.0 * n.dot(&(p - stations[0])))
    }

    #[test]
    fn sphere_intersection_radius_matches_fig_3_7() {
        let p1 = Vector3::new(-1.4982, -0.8650, 0.0);
        let p2 = Vector3::new(0.0, 1.7300, 0.0);
        let a = sphere_intersection_radius((p2 - p1).norm(), 3.46, 3.46).unwrap();
        // The thesis prints 3.118 (three decimals, truncated).
        assert!((3.118..3.119).contains(&a), "a_12 = {a}, thesis 3.118");
        // Standard formula with unequal radii: d = 5, radii 4 and 3 -> a = 12/5.
        let a = sphere_intersection_radius(5.0, 4.0, 3.0).unwrap();
        assert!((a - 2.4).abs() < 1e-14, "a = {a}, expected 2.4");
        assert_eq!(
            sphere_intersection_radius(5.0, 3.0, 4.0),
            Some(a),
            "symmetric in the radii"
        );
    }

    #[test]
    fn sphere_intersection_radius_rejects_disjoint_and_nested_spheres() {
        assert_eq!(
            sphere_intersection_radius(10.0, 3.0, 4.0),
            None,
            "far apart (Fig. 3.5)"
        );
        assert_eq!(
            sphere_intersection_radius(1.0, 5.0, 3.0),
            None,
            "nested (Fig. 3.6)"
        );
        assert_eq!(
            sphere_intersection_radius(7.0, 3.0, 4.0),
            Some(0.0),
            "externally tangent"
        );
        assert_eq!(
            sphere_intersection_radius(1.0, 4.0, 3.0),
            Some(0.0),
            "internally tangent"
        );
        assert_eq!(
            sphere_intersection_radius(0.0, 1.0, 1.0),
            None,
            "coincident centres"
        );
        assert_eq!(sphere_intersection_radius(f64::NAN, 1.0, 1.0), None);
        assert_eq!(sphere_intersection_radius(1.0, -1.0, 1.0), None);
    }

    #[test]
    fn recovers_receiver_above_ccw_and_cw_triads() {
        let s = equilateral();
        let p = Vector3::new(0.2, -0.3, 2.0);
        let cfg = TrilaterationConfig::default();
        let ccw = trilaterate(&s, &ranges_to(&s, &p), &cfg).unwrap();
        let cw_s = [s[0], s[2], s[1]];
        let cw = trilaterate(&cw_s, &ranges_to(&cw_s, &p), &cfg).unwrap();
        assert!(
            (ccw.position - p).norm() < 1e-12,
            "CCW {:?} vs {p:?}",
            ccw.position
        );
        assert!((cw.position - p).norm() < 1e-12, "CW {:?} vs {p:?}", cw.position);
        // Alg. 1: CCW seen from above -> k3 > 0, CW -> k3 < 0.
        assert!(ccw.k3 > 0.0 && cw.k3 < 0.0, "k3 CCW {} CW {}", ccw.k3, cw.k3);
        assert!((ccw.normal.z - 1.0).abs() < 1e-12 && (cw.normal.z + 1.0).abs() < 1e-12);
        // Eq. (3.2) and (3.5) hold with the reported factors.
        let n = (s[1] - s[0]).cross(&(s[2] - s[0]));
        let pub_ = s[0] + (s[1] - s[0]) * ccw.k1 + (s[2] - s[0]) * ccw.k2;
        assert!((pub_ - ccw.base_projection).norm() < 1e-12);
        assert!((ccw.base_projection + n * ccw.k3 - ccw.position).norm() < 1e-12);
        assert!((ccw.base_projection - Vector3::new(0.2, -0.3, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn tilted_base_of_eq_3_18_picks_the_requested_side() {
        let s = tilted();
        let above = Vector3::new(0.3, 0.2, 2.0);
        let below = mirror(&s, &above);
        assert!(below.z < -1.0, "mirror image is below: {below:?}");
        for order in [[0, 1, 2], [0, 2, 1], [2, 1, 0]] {
            let t = [s[order[0]], s[order[1]], s[order[2]]];
            let r = ranges_to(&t, &above);
            let up = trilaterate(
                &t,
                &r,
                &TrilaterationConfig {
                    side: Side::Above,
                    ..Default::default()
                },
            )
            .unwrap();
            let down = trilaterate(
                &t,
                &r,
                &TrilaterationConfig {
                    side: Side::Below,
                    ..Default::default()
                },
            )
            .unwrap();
            assert!(
                (up.position - above).norm() < 1e-12,
                "{order:?}: above {:?} vs {above:?}",
                up.position
            );
            assert!(
                (down.position - below).norm() < 1e-12,
                "{order:?}: below {:?} vs {below:?}",
                down.position
            );
        }
        // A receiver truly below the tilted plane is found with Side::Below.
        let deep = Vector3::new(-0.4, 0.5, -3.0);
        let got = trilaterate(
            &s,
            &ranges_to(&s, &deep),
            &TrilaterationConfig {
                side: Side::Below,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(
            (got.position - deep).norm() < 1e-12,
            "{:?} vs {deep:?}",
            got.position
        );
    }

    #[test]
    fn recovers_receivers_outside_the_base_triangle() {
        let s = equilateral();
        for p in [
            Vector3::new(6.0, 4.0, 1.5),
            Vector3::new(-8.0, 0.5, 3.0),
            Vector3::new(0.0, -20.0, 0.7),
        ] {
            let t = trilaterate(&s, &ranges_to(&s, &p), &TrilaterationConfig::default()).unwrap();
            assert!((t.position - p).norm() < 1e-10, "{:?} vs {p:?}", t.position);
            assert!(
                t.k1 + t.k2 > 1.0 || t.k1 < 0.0 || t.k2 < 0.0,
                "outside: k1 {} k2 {}",
                t.k1,
                t.k2
            );
        }
    }

    #[test]
    fn vector_form_equals_cayley_menger_form() {
        let s = tilted();
        let p = Vector3::new(0.7, -0.4, 1.8);
        let r = ranges_to(&s, &p);
        let t = trilaterate(&s, &r, &TrilaterationConfig::default()).unwrap();
        let (k1, k2, k3_abs) = k_factors(&s, &r).unwrap();
        assert!((t.k1 - k1).abs() < 1e-12, "k1 vector {} CM {}", t.k1, k1);
        assert!((t.k2 - k2).abs() < 1e-12, "k2 vector {} CM {}", t.k2, k2);
        assert!(
            (t.k3.abs() - k3_abs).abs() < 1e-12,
            "k3 vector {} CM {}",
            t.k3,
            k3_abs
        );
    }

    #[test]
    fn rejects_collinear_stations_with_relative_tolerance() {
        let cfg = TrilaterationConfig::default();
        let s = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(2.0, 1e-9, 0.0),
        ];
        match trilaterate(&s, &[1.0, 1.0, 1.5], &cfg) {
            Err(LocalizationError::Collinear { area_m2, relative }) => {
                assert!((area_m2 - 0.5e-9).abs() < 1e-15, "area {area_m2}");
                assert!((relative - 0.5e-9 / 4.0).abs() < 1e-15, "relative {relative}");
            }
            other => panic!("expected Collinear, got {other:?}"),
        }
        // A micrometre triangle has the same shape as a metre one: not collinear.
        let scale = 1e-6;
        let tiny = equilateral().map(|p| p * scale);
        let p = Vector3::new(0.1, 0.2, 1.0) * scale;
        let t = trilaterate(&tiny, &ranges_to(&tiny, &p), &cfg).unwrap();
        assert!(
            (t.position - p).norm() < 1e-12 * scale,
            "{:?} vs {p:?}",
            t.position
        );
        let coincident = [Vector3::zeros(), Vector3::zeros(), Vector3::zeros()];
        assert!(matches!(
            trilaterate(&coincident, &[1.0; 3], &cfg),
            Err(LocalizationError::Collinear { .. })
        ));
    }

    #[test]
    fn non_intersecting_pair_is_named() {
        let s = equilateral();
        let cfg = TrilaterationConfig::default();
        // Spheres 0 and 1 (centres 2.996 m apart) too small to meet; 2 large enough for both.
        let e = trilaterate(&s, &[1.0, 1.0, 3.0], &cfg).unwrap_err();
        assert_eq!(e, LocalizationError::NoIntersection { pair: (0, 1) });
        // Sphere 2 inside sphere 0, so (0,2) fails; (0,1) meets.
        let e = trilaterate(&s, &[8.0, 6.0, 0.5], &cfg).unwrap_err();
        assert_eq!(e, LocalizationError::NoIntersection { pair: (0, 2) });
        let e = trilaterate(&s, &[3.0, 1.0, 1.0], &cfg).unwrap_err();
        assert_eq!(e, LocalizationError::NoIntersection { pair: (1, 2) });
    }

    #[test]
    fn pairwise_intersecting_spheres_without_common_point_have_no_real_height() {
        let s = equilateral();
        // All pairs intersect (radius 1.6 > half side 1.498) but the three circles
        // miss each other above the centroid (circumradius 1.73 > 1.6).
        let r = [1.6, 1.6, 1.6];
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            assert!(sphere_intersection_radius((s[i] - s[j]).norm(), r[i], r[j]).is_some());
        }
        match trilaterate(&s, &r, &TrilaterationConfig::default()) {
            Err(LocalizationError::NoRealHeight { cm_det }) => {
                // D = 4A^2 h^2 with h^2 = 1.6^2 - R^2 (R circumradius of the triad).
                let a = s[1] - s[0];
                let b = s[2] - s[0];
                let nn = a.cross(&b).norm_squared();
                let circ = (s[0] - (s[0] + s[1] + s[2]) / 3.0).norm();
                let expected = nn * (1.6f64.powi(2) - circ * circ);
                assert!(
                    cm_det < 0.0 && (cm_det - expected).abs() < 1e-3 * expected.abs(),
                    "{cm_det} vs {expected}"
                );
            }
            other => panic!("expected NoRealHeight, got {other:?}"),
        }
    }

    #[test]
    fn rejects_non_finite_negative_and_vertical_inputs() {
        let s = equilateral();
        let cfg = TrilaterationConfig::default();
        let mut bad = s;
        bad[1].y = f64::NAN;
        assert!(matches!(
            trilaterate(&bad, &[2.0; 3], &cfg),
            Err(LocalizationError::NonFinite { .. })
        ));
        bad[1].y = f64::INFINITY;
        assert!(matches!(
            trilaterate(&bad, &[2.0; 3], &cfg),
            Err(LocalizationError::NonFinite { .. })
        ));
        assert!(matches!(
            trilaterate(&s, &[2.0, f64::NAN, 2.0], &cfg),
            Err(LocalizationError::NonFinite { .. })
        ));
        assert!(matches!(
            trilaterate(&s, &[2.0, -2.0, 2.0], &cfg),
            Err(LocalizationError::InvalidParameter { name: "ranges_m", .. })
        ));
        let huge = s.map(|p| p * 1e200);
        assert!(matches!(
            trilaterate(&huge, &[1e200; 3], &cfg),
            Err(LocalizationError::NonFinite { .. })
        ));
        let vertical = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 0.0, 1.0),
        ];
        let p = Vector3::new(0.3, 1.0, 0.3);
        match trilaterate(&vertical, &ranges_to(&vertical, &p), &cfg) {
            Err(LocalizationError::VerticalBasePlane { normal_z }) => assert!(normal_z.abs() < 1e-15),
            other => panic!("expected VerticalBasePlane, got {other:?}"),
        }
    }

    #[test]
    fn receiver_in_base_plane_has_zero_height() {
        let s = equilateral();
        let p = Vector3::new(0.3, 0.1, 0.0);
        let t = trilaterate(&s, &ranges_to(&s, &p), &TrilaterationConfig::default()).unwrap();
        assert!((t.position - p).norm() < 1e-7, "{:?} vs {p:?}", t.position);
        assert!(t.k3.abs() < 1e-7, "k3 {}", t.k3);
    }
}
