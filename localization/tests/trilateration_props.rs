//! Property tests of trilateration (Ch. 3), its Jacobian and error propagation (Ch. 6):
//! exact round trips on random non-degenerate geometry, and no panic and no NaN on
//! degenerate or hostile input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use localization::LocalizationError;
use localization::jacobian::trilateration_jacobian;
use localization::propagation::{
    StationCovariances, covariance_from_sigmas, dop, propagate_covariance, propagate_covariance_checked,
    rotate_covariance, sep_cholesky, sep_det, trilaterate_with_covariance,
};
use localization::trilateration::{
    Side, TrilaterationConfig, ranges_to, sphere_intersection_radius, trilaterate,
};
use nalgebra::{Matrix3, Rotation3, Vector3};
use proptest::prelude::*;

/// A random non-degenerate triad with a receiver off its base plane.
#[derive(Debug, Clone)]
struct Scene {
    stations: [Vector3<f64>; 3],
    receiver: Vector3<f64>,
    side: Side,
    /// Longest station-to-station or station-to-receiver distance.
    scale: f64,
    /// True `k1, k2` of the receiver's base projection.
    k12: (f64, f64),
}

/// Triangles with angular jitter (never collinear), tilted up to 70 degrees, any
/// yaw, any scale from 1 mm to 1 km, offset up to 100 sizes from the origin, CW or
/// CCW, receiver 0.2..3 sizes off the plane on either side.
fn scene() -> impl Strategy<Value = Scene> {
    (
        (
            -3.0f64..3.0,
            prop::array::uniform3(-0.6f64..0.6),
            prop::array::uniform3(0.3f64..1.0),
        ),
        (
            0.0f64..70f64.to_radians(),
            -3.2f64..3.2,
            -3.2f64..3.2,
            prop::array::uniform3(-100.0f64..100.0),
        ),
        (
            any::<bool>(),
            any::<bool>(),
            -2.0f64..2.0,
            -2.0f64..2.0,
            0.2f64..3.0,
        ),
    )
        .prop_map(
            |((exp, jitter, radii), (tilt, tilt_axis, yaw, offset), (cw, below, u, v, height))| {
                let size = 10f64.powf(exp);
                let local: [Vector3<f64>; 3] = std::array::from_fn(|i| {
                    let angle = (i as f64) * 2.0 * std::f64::consts::PI / 3.0 + jitter[i];
                    let y = radii[i] * angle.sin();
                    Vector3::new(radii[i] * angle.cos(), if cw { -y } else { y }, 0.0) * size
                });
                let plane_side = if below { -1.0 } else { 1.0 };
                let receiver_local = Vector3::new(u, v, plane_side * height) * size;
                let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
                    * Rotation3::from_axis_angle(
                        &nalgebra::Unit::new_normalize(Vector3::new(tilt_axis.cos(), tilt_axis.sin(), 0.0)),
                        tilt,
                    );
                let origin = Vector3::from(offset) * size;
                let stations = local.map(|p| origin + rotation * p);
                let receiver = origin + rotation * receiver_local;
                // True k1, k2 from the in-plane coordinates.
                let (a, b, w) = (
                    local[1] - local[0],
                    local[2] - local[0],
                    receiver_local - local[0],
                );
                let det = a.x * b.y - a.y * b.x;
                let k12 = ((w.x * b.y - w.y * b.x) / det, (a.x * w.y - a.y * w.x) / det);
                let mut scale = 0.0f64;
                for i in 0..3 {
                    scale = scale
                        .max((receiver - stations[i]).norm())
                        .max((stations[(i + 1) % 3] - stations[i]).norm());
                }
                // Tilt < 90 deg keeps the local +z on the world +z side.
                let side = if below { Side::Below } else { Side::Above };
                Scene {
                    stations,
                    receiver,
                    side,
                    scale,
                    k12,
                }
            },
        )
}

/// Values that break naive code: NaN, infinities, overflow-prone and underflow-prone magnitudes.
fn hostile() -> BoxedStrategy<f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(1e300),
        Just(-1e300),
        Just(1e-300),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
    ]
    .boxed()
}

/// Coordinates drawn from a tiny grid (so stations coincide or line up often),
/// ordinary values and hostile values.
fn coordinate() -> BoxedStrategy<f64> {
    prop_oneof![4 => (-1i32..=1).prop_map(f64::from), 4 => -10.0f64..10.0, 1 => hostile()].boxed()
}

fn range_value() -> BoxedStrategy<f64> {
    prop_oneof![3 => (0i32..=3).prop_map(f64::from), 4 => 0.0f64..20.0, 1 => hostile(), 1 => -5.0f64..0.0]
        .boxed()
}

/// Sigmas from zero to "huge" (1e150: the variance 1e300 is still finite).
fn sigma() -> BoxedStrategy<f64> {
    prop_oneof![Just(0.0), Just(1e-150), Just(1e150), 0.0f64..1.0].boxed()
}

fn vec3(c: BoxedStrategy<f64>) -> impl Strategy<Value = Vector3<f64>> {
    (c.clone(), c.clone(), c).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

fn all_finite<'a>(values: impl IntoIterator<Item = &'a f64>) -> bool {
    values.into_iter().all(|v| v.is_finite())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn round_trip_recovers_receiver_to_1e9_of_scale(s in scene()) {
        let l = ranges_to(&s.stations, &s.receiver);
        let cfg = TrilaterationConfig { side: s.side, ..Default::default() };
        let t = trilaterate(&s.stations, &l, &cfg).unwrap();
        let err = (t.position - s.receiver).norm();
        prop_assert!(err < 1e-9 * s.scale, "error {:.3e} m, scale {:.3e} m: {:?} vs {:?}", err, s.scale, t.position, s.receiver);
        let (k1, k2) = s.k12;
        prop_assert!((t.k1 - k1).abs() < 1e-9 * (1.0 + k1.abs()), "k1 {} vs {}", t.k1, k1);
        prop_assert!((t.k2 - k2).abs() < 1e-9 * (1.0 + k2.abs()), "k2 {} vs {}", t.k2, k2);
        // Eq. (3.2) with the reported signed k3 reproduces the position.
        let n = (s.stations[1] - s.stations[0]).cross(&(s.stations[2] - s.stations[0]));
        let rebuilt = t.base_projection + n * t.k3;
        prop_assert!((rebuilt - t.position).norm() < 1e-9 * s.scale);
        // The other side gives the mirror image, at the same height from the plane.
        let other = TrilaterationConfig { side: if s.side == Side::Above { Side::Below } else { Side::Above }, ..cfg };
        let m = trilaterate(&s.stations, &l, &other).unwrap();
        let unit = n.normalize();
        let (h, hm) = (unit.dot(&(t.position - s.stations[0])), unit.dot(&(m.position - s.stations[0])));
        prop_assert!((h + hm).abs() < 1e-9 * s.scale, "heights {} and {}", h, hm);
    }

    #[test]
    fn covariance_fast_path_is_symmetric_psd_on_random_scenes(s in scene(), sig in prop::array::uniform3(0.0f64..0.2), yaw in -3.2f64..3.2) {
        let l = ranges_to(&s.stations, &s.receiver);
        let cfg = TrilaterationConfig { side: s.side, ..Default::default() };
        let q = StationCovariances {
            stations: [
                covariance_from_sigmas(&Vector3::new(sig[0], sig[1], 0.0), yaw),
                covariance_from_sigmas(&Vector3::new(sig[1], sig[2], sig[0]), -yaw),
                covariance_from_sigmas(&Vector3::new(sig[2], sig[0], 0.0), 2.0 * yaw),
            ],
            range_var_m2: [sig[0] * sig[0], 0.0, sig[2] * sig[2]],
        };
        let fix = trilaterate_with_covariance(&s.stations, &l, &q, &cfg).unwrap();
        let h = trilateration_jacobian(&s.stations, &l, &cfg).unwrap();
        let full = propagate_covariance(&h, &q);
        let c = fix.covariance;
        prop_assert_eq!(c, c.transpose());
        let tol = 1e-9 * full.amax().max(f64::MIN_POSITIVE);
        prop_assert!((c - full).amax() <= tol, "fast {} full {}", c, full);
        let eig = c.symmetric_eigenvalues();
        prop_assert!(eig.min() >= -1e-12 * eig.max().abs(), "eigenvalues {}", eig);
    }

    #[test]
    fn hostile_input_never_panics_nor_returns_nan(
        stations in prop::array::uniform3(vec3(coordinate())),
        l in prop::array::uniform3(range_value()),
        receiver in vec3(coordinate()),
        sigmas in prop::array::uniform3(vec3(sigma())),
        range_sigma in prop::array::uniform3(sigma()),
        yaw in -3.2f64..3.2,
        poison in prop::option::of(hostile()),
        tol in prop_oneof![Just(1e-6), Just(0.0), Just(-1.0), Just(f64::NAN), 0.0f64..0.5],
        below in any::<bool>(),
    ) {
        let cfg = TrilaterationConfig { side: if below { Side::Below } else { Side::Above }, collinear_tolerance: tol };
        let mut q = StationCovariances {
            stations: std::array::from_fn(|i| covariance_from_sigmas(&sigmas[i], yaw)),
            range_var_m2: range_sigma.map(|s| s * s),
        };
        // The helpers themselves stay finite for finite sigmas up to 1e150.
        for m in &q.stations {
            prop_assert!(all_finite(m.iter()), "covariance_from_sigmas {}", m);
            let r = rotate_covariance(m, &Rotation3::from_euler_angles(yaw, 0.5, -yaw));
            prop_assert!(all_finite(r.iter()), "rotate_covariance {}", r);
        }
        if let Some(p) = poison {
            q.range_var_m2[1] = p;
            q.stations[2][(1, 1)] = p;
        }

        if let Ok(t) = trilaterate(&stations, &l, &cfg) {
            prop_assert!(all_finite(t.position.iter().chain(t.base_projection.iter()).chain(t.normal.iter())));
            prop_assert!(t.k1.is_finite() && t.k2.is_finite() && t.k3.is_finite(), "{:?}", t);
        }
        if let Ok(h) = trilateration_jacobian(&stations, &l, &cfg) {
            prop_assert!(all_finite(h.iter()), "H {}", h);
            if let Ok(c) = propagate_covariance_checked(&h, &q) {
                prop_assert!(all_finite(c.iter()), "Q_t {}", c);
            }
        }
        if let Ok(fix) = trilaterate_with_covariance(&stations, &l, &q, &cfg) {
            prop_assert!(all_finite(fix.position.iter().chain(fix.covariance.iter())), "{:?}", fix);
            for sep in [sep_cholesky(&fix.covariance), sep_det(&fix.covariance)] {
                match sep {
                    Ok(v) => prop_assert!(v.is_finite() && v >= 0.0, "SEP {}", v),
                    Err(e) => prop_assert!(matches!(e, LocalizationError::NonFinite { .. } | LocalizationError::NotPositiveDefinite { .. }), "{:?}", e),
                }
            }
        }
        match dop(&stations, &receiver) {
            Ok(d) => prop_assert!(d.is_finite() && d >= 0.0, "DOP {}", d),
            Err(e) => prop_assert!(matches!(e, LocalizationError::NonFinite { .. } | LocalizationError::IllConditioned { .. }), "{:?}", e),
        }
        let d = (stations[1] - stations[0]).norm();
        if let Some(a) = sphere_intersection_radius(d, l[0], l[1]) {
            prop_assert!(a.is_finite() && a >= 0.0, "a = {}", a);
        }
        // SEP of an arbitrary (possibly hostile, indefinite) matrix.
        let m = Matrix3::new(stations[0].x, stations[0].y, stations[0].z, stations[0].y, receiver.x, receiver.y, stations[0].z, receiver.y, receiver.z);
        for v in [sep_cholesky(&m), sep_det(&m)].into_iter().flatten() {
            prop_assert!(v.is_finite() && v >= 0.0, "SEP {} of {}", v, m);
        }
    }
}
