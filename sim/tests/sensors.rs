//! The simulated LRF and upward camera against tiny Rapier worlds with known geometry.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Vector2, Vector3};
use rapier3d::prelude::{ColliderBuilder, RigidBodyBuilder, RigidBodyHandle, Vector};
use robots::scan_match::{ScanMatchConfig, ScanMatcher, Segment};
use sim::physics::{ChassisShape, Physics, PlanarState};
use sim::rng::{self, SimRng};
use sim::sensors::{Camera, CameraEvent, CameraOutcome, LaserScan, Lrf, SystematicErrors, wall_faces};
use worlds::{CameraSensor, LrfSensor, World};

const DT_S: f64 = 0.002;
const DT_NS: i64 = 2_000_000;

/// The default chassis (0.12 m tall: its top at 0.13 m, below the 0.2 m scan plane).
const LOW_CHASSIS: ChassisShape = ChassisShape {
    mass_kg: 3.0,
    radius_m: 0.2,
    height_m: 0.12,
};

/// A chassis tall enough to cross the scan plane and the camera's height.
const TALL_CHASSIS: ChassisShape = ChassisShape {
    mass_kg: 3.0,
    radius_m: 0.2,
    height_m: 1.0,
};

fn pose(x: f64, y: f64, yaw: f64) -> PlanarState {
    PlanarState {
        position_m: Vector2::new(x, y),
        yaw_rad: yaw,
        ..PlanarState::default()
    }
}

/// Refreshes Rapier's broad phase so scene queries see every collider, without moving anything.
fn ready(physics: &mut Physics) {
    physics.world.detect_collisions(&(), &());
}

/// A corridor along x, 2 m between the inner faces: walls 0.1 m thick centred on y = +-1.05,
/// their centrelines from x = -3 to 3 (the boxes reach x = +-3.05).
fn corridor() -> Physics {
    let mut physics = Physics::new(DT_S);
    physics.add_floor(50.0, 0.8);
    for y in [-1.05, 1.05] {
        physics.add_wall(Vector2::new(-3.0, y), Vector2::new(3.0, y), 0.1, 1.0);
    }
    physics
}

fn sample_mean_sigma(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// Index of the beam nearest to `angle_deg` in the sensor frame.
fn beam_at(scan: &LaserScan, angle_deg: f64) -> usize {
    ((angle_deg.to_radians() - scan.first_angle_rad) / scan.angle_step_rad).round() as usize
}

#[test]
fn lrf_fan_is_symmetric_with_beams_on_the_lateral_axes() {
    let lrf = Lrf::new(&LrfSensor::default(), Vector3::zeros()).unwrap();
    let scan = lrf.empty_scan(1);
    assert_eq!(lrf.beam_count(), 667);
    assert_eq!(scan.ranges_m.len(), 667);
    let last = scan.beam_angle_rad(666);
    assert!(
        (scan.first_angle_rad + last).abs() < 1e-12,
        "first {} last {} rad",
        scan.first_angle_rad,
        last
    );
    for (deg, k) in [(-90.0, 83), (0.0, 333), (90.0, 583)] {
        assert_eq!(beam_at(&scan, deg), k);
        assert!((scan.beam_angle_rad(k).to_degrees() - deg).abs() < 1e-9);
    }
}

#[test]
fn lrf_on_corridor_centreline_sees_both_inner_faces_at_one_metre() {
    let mut physics = corridor();
    let robot = physics.add_robot(&pose(0.0, 0.0, 0.0), &LOW_CHASSIS);
    ready(&mut physics);
    let config = LrfSensor::default();
    let sigma = config.range_sigma_m;
    let lrf = Lrf::new(&config, Vector3::zeros()).unwrap();
    let mut scan = lrf.empty_scan(1);
    let mut rng = rng::stream(7, rng::ids::LRF);
    let state = physics.planar_state(robot);

    let (left, right) = (beam_at(&scan, 90.0), beam_at(&scan, -90.0));
    let scans = 200;
    let (mut lefts, mut rights, mut errors) = (Vec::new(), Vec::new(), Vec::new());
    // Per-beam sum of errors, for each beam's mean over the scans.
    let mut error_sums = vec![0.0; lrf.beam_count()];
    let mut hit_beams = 0;
    for _ in 0..scans {
        lrf.scan(&physics, robot, &state, &mut rng, &mut scan);
        lefts.push(scan.ranges_m[left].unwrap());
        rights.push(scan.ranges_m[right].unwrap());
        hit_beams = 0;
        for (k, range) in scan.ranges_m.iter().enumerate() {
            let a = scan.beam_angle_rad(k);
            // A beam meets the inner face y = +-1 at x = cos(a) / |sin(a)|, 1 / |sin(a)| away;
            // past the wall ends (|x| > 3.05) it leaves the corridor and has no return.
            let x_hit = a.cos() / a.sin().abs();
            let truth = 1.0 / a.sin().abs();
            if (x_hit.abs() - 3.05).abs() < 0.01 {
                continue; // grazing the wall's end: either outcome is right
            }
            if x_hit.abs() < 3.05 {
                hit_beams += 1;
                let got =
                    range.unwrap_or_else(|| panic!("beam {k} at {a} rad: no return, expected {truth} m"));
                errors.push(got - truth);
                error_sums[k] += got - truth;
                // 80 000 Gaussian draws: 5.5 sigma is exceeded by chance with probability 0.3 %.
                assert!(
                    (got - truth).abs() < 5.5 * sigma,
                    "beam {k} at {:.2} deg: {got} m, expected {truth} m +- 5.5 sigma",
                    a.to_degrees()
                );
            } else {
                assert_eq!(
                    *range,
                    None,
                    "beam {k} at {:.2} deg runs out of the corridor",
                    a.to_degrees()
                );
            }
        }
    }
    // Each beam's mean over the scans has sigma 0.01 / sqrt(200) = 0.7 mm; 3.5 mm is 5 of those.
    for (k, sum) in error_sums.iter().enumerate() {
        let mean = sum / f64::from(scans);
        assert!(
            mean.abs() < 3.5e-3,
            "beam {k}: mean error {mean} m over {scans} scans"
        );
    }
    let (mean_l, _) = sample_mean_sigma(&lefts);
    let (mean_r, _) = sample_mean_sigma(&rights);
    let (bias, spread) = sample_mean_sigma(&errors);
    println!(
        "{hit_beams} beams on the faces; +90 deg mean {mean_l} m, -90 deg mean {mean_r} m, all beams bias {bias} m sigma {spread} m"
    );
    assert!(
        (mean_l - 1.0).abs() < 0.005,
        "+90 deg: mean {mean_l} m, expected 1.0 m"
    );
    assert!(
        (mean_r - 1.0).abs() < 0.005,
        "-90 deg: mean {mean_r} m, expected 1.0 m"
    );
    assert!(bias.abs() < 5e-4, "bias over all beams {bias} m, expected 0");
    assert!(
        (spread / sigma - 1.0).abs() < 0.05,
        "sample sigma {spread} m, configured {sigma} m"
    );
}

#[test]
fn lrf_forward_beam_along_the_corridor_has_no_return_past_the_wall_ends() {
    let mut physics = corridor();
    let robot = physics.add_robot(&pose(0.0, 0.0, 0.0), &LOW_CHASSIS);
    ready(&mut physics);
    let lrf = Lrf::new(&LrfSensor::default(), Vector3::zeros()).unwrap();
    let mut scan = lrf.empty_scan(1);
    let mut rng = rng::stream(7, rng::ids::LRF);
    lrf.scan(&physics, robot, &physics.planar_state(robot), &mut rng, &mut scan);
    // Beams within atan(1 / 3.05) = 18.2 deg of +x leave the corridor; none reaches anything.
    let open = (1.0f64 / 3.05).atan().to_degrees();
    let centre = beam_at(&scan, 0.0);
    let half = (open / 0.36).floor() as usize - 1;
    let misses = (centre - half..=centre + half)
        .filter(|&k| scan.ranges_m[k].is_none())
        .count();
    assert_eq!(misses, 2 * half + 1, "beams within +-{open:.1} deg of +x");
    // Beams are 0.36 deg apart: of the 667, those within 18.2 deg of +x and beyond 180 - 18.2 deg
    // (outside the 240 deg fan) are the only misses. Here: 2 * 50 + 1 forward misses.
    let expected_returns = 667 - (2 * 50 + 1);
    assert!(
        scan.return_count.abs_diff(expected_returns) <= 2,
        "{} returns, expected {expected_returns} +- 2 grazing beams",
        scan.return_count
    );
}

#[test]
fn lrf_follows_the_robot_yaw_and_the_sensor_offset() {
    let mut physics = corridor();
    // Facing +y, 0.3 m left of the centreline; the LRF 0.1 m ahead of the centre: at y = 0.4.
    let robot = physics.add_robot(&pose(0.5, 0.3, std::f64::consts::FRAC_PI_2), &LOW_CHASSIS);
    ready(&mut physics);
    let config = LrfSensor {
        range_sigma_m: 0.0,
        ..LrfSensor::default()
    };
    let lrf = Lrf::new(&config, Vector3::new(0.1, 0.0, 0.0)).unwrap();
    let mut scan = lrf.empty_scan(2);
    let mut rng = rng::stream(7, rng::ids::LRF + 1);
    let state = physics.planar_state(robot);
    lrf.scan(&physics, robot, &state, &mut rng, &mut scan);
    let sensor = scan.sensor_in_world;
    assert!(
        (sensor.x - 0.5).abs() < 1e-6 && (sensor.y - 0.4).abs() < 1e-6,
        "sensor at {sensor:?}"
    );
    let ahead = scan.ranges_m[beam_at(&scan, 0.0)].unwrap();
    // Ahead is +y: the face y = 1 is 0.6 m away. Sensor -90 deg is world +x and +90 deg world -x:
    // along the corridor to nothing. 45 deg right of ahead meets y = 1 after 0.6 * sqrt(2).
    assert!((ahead - 0.6).abs() < 1e-5, "ahead {ahead} m, expected 0.6 m");
    assert_eq!(scan.ranges_m[beam_at(&scan, 90.0)], None);
    assert_eq!(scan.ranges_m[beam_at(&scan, -90.0)], None);
    let diagonal = scan.ranges_m[beam_at(&scan, -45.0)].unwrap();
    assert!(
        (diagonal - 0.6 * 2f64.sqrt()).abs() < 1e-5,
        "-45 deg: {diagonal} m, expected {} m",
        0.6 * 2f64.sqrt()
    );
}

#[test]
fn lrf_beam_toward_another_robot_returns_the_distance_to_its_surface() {
    let mut physics = Physics::new(DT_S);
    physics.add_floor(50.0, 0.8);
    let robot = physics.add_robot(&pose(0.0, 0.0, 0.0), &LOW_CHASSIS);
    physics.add_robot(&pose(2.0, 0.0, 0.0), &TALL_CHASSIS);
    ready(&mut physics);
    let config = LrfSensor::default();
    let lrf = Lrf::new(&config, Vector3::zeros()).unwrap();
    let mut scan = lrf.empty_scan(1);
    let mut rng = rng::stream(3, rng::ids::LRF);
    let state = physics.planar_state(robot);
    let centre = beam_at(&scan, 0.0);
    let mut ranges = Vec::new();
    for _ in 0..400 {
        lrf.scan(&physics, robot, &state, &mut rng, &mut scan);
        ranges.push(scan.ranges_m[centre].unwrap());
        // The other robot subtends asin(0.2 / 2) = 5.74 deg: 31 beams of 0.36 deg each side at
        // most; nothing else is in the world.
        assert!(scan.return_count <= 2 * 16 + 1, "{} returns", scan.return_count);
        assert!(scan.return_count > 2 * 15, "{} returns", scan.return_count);
    }
    let (mean, _) = sample_mean_sigma(&ranges);
    // Rapier's cylinder is exact; the centre distance minus the radius is 1.8 m.
    assert!(
        (mean - 1.8).abs() < 0.002,
        "beam at 0 deg: mean {mean} m, expected 1.8 m"
    );
    // Off-centre beam: ray-circle intersection at angle a: d cos a - sqrt(r^2 - d^2 sin^2 a).
    let k = beam_at(&scan, 3.6);
    let a = scan.beam_angle_rad(k);
    let truth = 2.0 * a.cos() - (0.04 - 4.0 * a.sin().powi(2)).sqrt();
    let got = scan.ranges_m[k].unwrap();
    assert!(
        (got - truth).abs() < 4.0 * config.range_sigma_m,
        "beam at 3.6 deg: {got} m, expected {truth} m"
    );
}

#[test]
fn lrf_scan_equals_one_rapier_cast_ray_per_beam() {
    // Clutter: a room, two diagonal walls, four tall robots; scanners of 240 and 360 deg at
    // poses whose yaw crosses +-pi, next to walls and between robots.
    let mut physics = Physics::new(DT_S);
    physics.add_floor(50.0, 0.8);
    let corners = [[-3.0, -2.0], [3.0, -2.0], [3.0, 2.0], [-3.0, 2.0]];
    for i in 0..4 {
        let (a, b) = (corners[i], corners[(i + 1) % 4]);
        physics.add_wall(Vector2::new(a[0], a[1]), Vector2::new(b[0], b[1]), 0.1, 1.0);
    }
    physics.add_wall(Vector2::new(-2.0, -1.0), Vector2::new(-0.5, 0.5), 0.1, 1.0);
    physics.add_wall(Vector2::new(1.0, 1.5), Vector2::new(2.5, -0.5), 0.2, 1.0);
    let robot = physics.add_robot(&pose(0.0, 0.0, 0.0), &TALL_CHASSIS);
    for (x, y) in [(0.8, 0.2), (-0.7, 1.2), (0.3, -1.1), (-2.2, -1.5)] {
        physics.add_robot(&pose(x, y, 0.0), &TALL_CHASSIS);
    }
    ready(&mut physics);
    let query = physics
        .world
        .query_pipeline_with_filter(rapier3d::prelude::QueryFilter::default().exclude_rigid_body(robot));
    // Each box in the scan plane as its centre, half extents and yaw in f64, from the
    // collider's own (f32) pose.
    let boxes: Vec<(Vector2<f64>, Vector2<f64>, f64)> = physics
        .world
        .colliders
        .iter()
        .filter_map(|(_, c)| {
            let cuboid = c.shape().as_cuboid()?;
            let aabb = c.compute_aabb();
            let z = LrfSensor::default().mount_height_m as f32;
            if aabb.mins.z > z || aabb.maxs.z < z {
                return None;
            }
            let at = c.position();
            let x_axis = at.rotation * Vector::X;
            Some((
                Vector2::new(f64::from(at.translation.x), f64::from(at.translation.y)),
                Vector2::new(f64::from(cuboid.half_extents.x), f64::from(cuboid.half_extents.y)),
                f64::from(x_axis.y).atan2(f64::from(x_axis.x)),
            ))
        })
        .collect();
    let faces: Vec<Segment> = boxes
        .iter()
        .flat_map(|&(centre, half, yaw)| Segment::box_faces(centre, half, yaw))
        .collect();
    let inside_a_box = |p: Vector2<f64>| {
        boxes.iter().any(|&(centre, half, yaw)| {
            let (s, c) = yaw.sin_cos();
            let d = p - centre;
            (c * d.x + s * d.y).abs() <= half.x && (-s * d.x + c * d.y).abs() <= half.y
        })
    };
    let (mut compared, mut on_boxes) = (0, 0);
    for fov_deg in [240.0, 360.0] {
        let config = LrfSensor {
            fov_deg,
            range_sigma_m: 0.0,
            min_range_m: 0.0,
            ..LrfSensor::default()
        };
        let lrf = Lrf::new(&config, Vector3::new(0.05, -0.02, 0.1)).unwrap();
        let mut scan = lrf.empty_scan(1);
        let mut rng = rng::stream(1, rng::ids::LRF);
        // The robot body is excluded, so the pose passed in need not be the body's.
        for state in [
            pose(0.0, 0.0, 0.0),
            pose(0.2, 0.3, 3.1),
            pose(-0.1, 0.4, -3.1),
            pose(2.7, 1.7, 2.0),
            pose(-1.3, -0.2, -0.8),
            pose(1.6, 0.5, 1.57),
        ] {
            lrf.scan(&physics, robot, &state, &mut rng, &mut scan);
            let sensor = scan.sensor_in_world;
            let origin = Vector::new(sensor.x as f32, sensor.y as f32, config.mount_height_m as f32);
            for (k, got) in scan.ranges_m.iter().enumerate() {
                let a = sensor.z + scan.beam_angle_rad(k);
                let ray =
                    rapier3d::prelude::Ray::new(origin, Vector::new(a.cos() as f32, a.sin() as f32, 0.0));
                let hit = query.cast_ray(&ray, config.max_range_m as f32, true);
                let expected = hit.map(|(_, toi)| f64::from(toi));
                // Parry casts on cylinders by GJK in f32, within about 1e-4 m; the scan solves
                // the ray-circle problem exactly. On boxes parry's slab test in f32 is within a
                // few 1e-6 m at these ranges (an f32 ulp at 4 m is 4.8e-7 m), and the scan's in
                // f64 is exact: it is held to the f64 crossing of the box faces below.
                let shape = |h: rapier3d::prelude::ColliderHandle| physics.world.colliders[h].shape();
                let on_cylinder = hit.is_some_and(|(h, _)| shape(h).as_cylinder().is_some());
                let on_box = hit.is_some_and(|(h, _)| shape(h).as_cuboid().is_some());
                let tolerance = if on_cylinder { 3e-4 } else { 1e-5 };
                if on_box {
                    let dir = Vector2::new(a.cos(), a.sin());
                    let exact = if inside_a_box(sensor.xy()) {
                        0.0
                    } else {
                        faces
                            .iter()
                            .filter_map(|f| f.ray_hit(&sensor.xy(), &dir))
                            .fold(f64::INFINITY, f64::min)
                    };
                    let g = got.unwrap_or(f64::NAN);
                    assert!(
                        (g - exact).abs() < 1e-9,
                        "fov {fov_deg} {state:?} beam {k}: {g} vs the faces' {exact}"
                    );
                    on_boxes += 1;
                }
                match (got, expected) {
                    (Some(g), Some(e)) => assert!(
                        (g - e).abs() < tolerance,
                        "fov {fov_deg} {state:?} beam {k}: {g} vs {e} (cylinder: {on_cylinder})"
                    ),
                    (None, None) => {}
                    _ => panic!("fov {fov_deg} {state:?} beam {k}: {got:?}, Rapier says {expected:?}"),
                }
                compared += usize::from(expected.is_some());
            }
        }
    }
    assert!(compared > 5000, "{compared} hits compared");
    assert!(on_boxes > 3000, "{on_boxes} box hits compared with the faces");
}

#[test]
fn lrf_passes_over_a_chassis_lower_than_the_scan_plane_and_ignores_its_own() {
    let mut physics = Physics::new(DT_S);
    physics.add_floor(50.0, 0.8);
    // Own chassis tall (it would block every beam at toi 0 unless excluded), the other low.
    let robot = physics.add_robot(&pose(0.0, 0.0, 0.0), &TALL_CHASSIS);
    physics.add_robot(&pose(1.0, 0.0, 0.0), &LOW_CHASSIS);
    ready(&mut physics);
    let lrf = Lrf::new(&LrfSensor::default(), Vector3::zeros()).unwrap();
    let mut scan = lrf.empty_scan(1);
    let mut rng = rng::stream(3, rng::ids::LRF);
    lrf.scan(&physics, robot, &physics.planar_state(robot), &mut rng, &mut scan);
    assert_eq!(
        scan.return_count,
        0,
        "ranges: {:?}",
        scan.ranges_m.iter().flatten().collect::<Vec<_>>()
    );
}

#[test]
fn lrf_scan_reuses_its_buffer() {
    let mut physics = corridor();
    let robot = physics.add_robot(&pose(0.0, 0.0, 0.0), &LOW_CHASSIS);
    ready(&mut physics);
    let lrf = Lrf::new(&LrfSensor::default(), Vector3::zeros()).unwrap();
    let mut scan = lrf.empty_scan(1);
    let (ptr, cap) = (scan.ranges_m.as_ptr(), scan.ranges_m.capacity());
    let mut rng = rng::stream(3, rng::ids::LRF);
    for _ in 0..5 {
        lrf.scan(&physics, robot, &physics.planar_state(robot), &mut rng, &mut scan);
    }
    assert_eq!((scan.ranges_m.as_ptr(), scan.ranges_m.capacity()), (ptr, cap));
}

#[test]
fn lrf_rejects_a_range_window_that_is_empty() {
    let config = LrfSensor {
        min_range_m: 6.0,
        ..LrfSensor::default()
    };
    let err = Lrf::new(&config, Vector3::zeros()).unwrap_err().to_string();
    assert!(err.contains("min_range_m"), "{err}");
    let config = LrfSensor {
        resolution_deg: f64::NAN,
        ..LrfSensor::default()
    };
    let err = Lrf::new(&config, Vector3::zeros()).unwrap_err().to_string();
    assert!(err.contains("resolution_deg"), "{err}");
}

/// A 4 m x 3 m room closed by four walls, as a world file.
const ROOM: &str = r#"
[world]
name = "room"
[localization]
enabled = false
[[wall]]
start_m = [-2.0, -1.5]
end_m = [2.0, -1.5]
[[wall]]
start_m = [2.0, -1.5]
end_m = [2.0, 1.5]
[[wall]]
start_m = [2.0, 1.5]
end_m = [-2.0, 1.5]
[[wall]]
start_m = [-2.0, 1.5]
end_m = [-2.0, -1.5]
"#;

#[test]
fn wall_faces_are_the_faces_of_the_rapier_wall_boxes() {
    let world = World::from_str(ROOM, "room.toml").unwrap();
    let faces = wall_faces(&world);
    assert_eq!(faces.len(), 16);
    // The first wall, centreline y = -1.5 from x = -2 to 2, 0.1 thick: its box spans
    // x in [-2.05, 2.05], y in [-1.55, -1.45]. Its inner face is y = -1.45.
    let inner = faces[..4]
        .iter()
        .find(|s| (s.start.y + 1.45).abs() < 1e-12 && (s.end.y + 1.45).abs() < 1e-12)
        .expect("a face on y = -1.45");
    let (x0, x1) = (inner.start.x.min(inner.end.x), inner.start.x.max(inner.end.x));
    assert!(
        (x0 + 2.05).abs() < 1e-12 && (x1 - 2.05).abs() < 1e-12,
        "{inner:?}"
    );
}

#[test]
fn scan_in_a_room_matches_back_to_the_true_pose() {
    let world = World::from_str(ROOM, "room.toml").unwrap();
    let mut physics = Physics::new(DT_S);
    physics.add_floor(50.0, 0.8);
    physics.add_walls(&world.wall_segments());
    let truth = pose(0.7, -0.4, 0.3);
    let robot = physics.add_robot(&truth, &LOW_CHASSIS);
    ready(&mut physics);
    let lrf = Lrf::new(&LrfSensor::default(), Vector3::new(0.05, 0.0, 0.0)).unwrap();
    let mut scan = lrf.empty_scan(1);
    let mut rng = rng::stream(11, rng::ids::LRF);
    lrf.scan(&physics, robot, &physics.planar_state(robot), &mut rng, &mut scan);
    let mut matcher = ScanMatcher::new(ScanMatchConfig::default(), &wall_faces(&world)).unwrap();
    let seed = Vector3::new(0.75, -0.43, 0.32);
    let m = matcher.match_scan(&(&scan).into(), &seed).unwrap();
    let err = m.pose - Vector3::new(0.7, -0.4, 0.3);
    println!("matched {:?}, error {err:?}, inliers {}", m.pose, m.inliers);
    assert!(err.xy().norm() < 0.005, "position error {} m", err.xy().norm());
    assert!(err.z.abs() < 0.002, "yaw error {} rad", err.z);
}

// ---------------------------------------------------------------- camera

/// Open floor, the observing robot at the origin, the quadrotor at `tag`.
fn open_floor(tag: Vector3<f64>) -> (Physics, RigidBodyHandle, RigidBodyHandle) {
    let mut physics = Physics::new(DT_S);
    physics.add_floor(50.0, 0.8);
    let robot = physics.add_robot(&pose(0.0, 0.0, 0.0), &LOW_CHASSIS);
    let quad = physics.add_quadrotor(&tag, 1.0, [0.01, 0.01, 0.02], 0.2);
    (physics, robot, quad)
}

/// Polls every physics step from 0 until `count` events (of any outcome) were returned.
fn run_camera(
    physics: &Physics,
    robot: RigidBodyHandle,
    quad: RigidBodyHandle,
    config: &CameraSensor,
    seed: u64,
    count: usize,
) -> Vec<CameraEvent> {
    run_camera_with(
        physics,
        (robot, quad),
        config,
        seed,
        count,
        SystematicErrors::default(),
    )
}

/// [`run_camera`] with the camera's constant errors set to `systematic`.
fn run_camera_with(
    physics: &Physics,
    (robot, quad): (RigidBodyHandle, RigidBodyHandle),
    config: &CameraSensor,
    seed: u64,
    count: usize,
    systematic: SystematicErrors,
) -> Vec<CameraEvent> {
    let mut rng: SimRng = rng::stream(seed, rng::ids::CAMERA);
    let mut camera = Camera::new(config, 1, 0, &mut rng)
        .unwrap()
        .with_systematic_errors(systematic);
    let state = physics.planar_state(robot);
    let mut events = Vec::with_capacity(count);
    let mut now_ns = 0;
    while events.len() < count {
        if let Some(e) = camera.poll(now_ns, physics, robot, &state, quad, &mut rng) {
            events.push(e);
        }
        now_ns += DT_NS;
    }
    events
}

#[test]
fn camera_reads_a_tag_straight_above_at_its_range() {
    // Lens at 0.15 m, tag centre at 1.65 m: 1.5 m, inside the quadrotor's own collider.
    let (mut physics, robot, quad) = open_floor(Vector3::new(0.0, 0.0, 1.65));
    ready(&mut physics);
    let config = CameraSensor::default();
    let events = run_camera(&physics, robot, quad, &config, 5, 1000);
    let ranges: Vec<f64> = events.iter().map(|e| e.range_m().unwrap()).collect();
    let (mean, sigma) = sample_mean_sigma(&ranges);
    println!("mean {mean} m sigma {sigma} m over {} readings", ranges.len());
    assert!(
        (events[0].true_range_m - 1.5).abs() < 1e-6,
        "true {}",
        events[0].true_range_m
    );
    assert!((mean - 1.5).abs() < 0.005, "mean {mean} m, expected 1.5 m");
    assert!(
        (sigma / config.range_sigma_m - 1.0).abs() < 0.1,
        "sample sigma {sigma} m, configured {} m",
        config.range_sigma_m
    );
}

#[test]
fn camera_systematic_errors_shift_every_reading_by_the_drawn_bias_scale_and_geometry() {
    // Lens at 0.15 m, quadrotor centre at 1.65 m, the tag 0.05 m below it in the body frame
    // (the quadrotor starts level): the true lens-to-tag range is 1.45 m. With a lens height
    // error h, scale s and bias b the camera reads (1 + s)(1.45 - h) + b on average.
    let (mut physics, robot, quad) = open_floor(Vector3::new(0.0, 0.0, 1.65));
    ready(&mut physics);
    let config = CameraSensor {
        range_sigma_m: 0.002,
        range_bias_sigma_m: 0.03,
        range_scale_sigma: 0.02,
        height_bias_sigma_m: 0.02,
        tag_offset_m: [0.0, 0.0, -0.05],
        ..CameraSensor::default()
    };
    let systematic = SystematicErrors::draw(&config, &mut rng::stream(9, rng::ids::CAMERA_BIAS));
    assert!(systematic.bias_m != 0.0 && systematic.scale != 0.0 && systematic.height_error_m != 0.0);
    let events = run_camera_with(&physics, (robot, quad), &config, 9, 500, systematic);
    let true_range_m = 1.45 - systematic.height_error_m;
    for e in &events {
        assert!(
            (e.true_range_m - true_range_m).abs() < 1e-6,
            "true range {} m, expected {true_range_m} m (tag offset and lens height)",
            e.true_range_m
        );
    }
    let ranges: Vec<f64> = events.iter().map(|e| e.range_m().unwrap()).collect();
    let (mean, _) = sample_mean_sigma(&ranges);
    let expected = (1.0 + systematic.scale) * true_range_m + systematic.bias_m;
    println!("{systematic:?}: mean {mean} m, expected {expected} m");
    assert!(
        (mean - expected).abs() < 0.0005,
        "mean {mean} m, expected {expected} m"
    );
}

#[test]
fn camera_systematic_errors_are_exactly_zero_when_off_and_independent_of_the_noise_stream() {
    let off = SystematicErrors::draw(
        &CameraSensor::default(),
        &mut rng::stream(3, rng::ids::CAMERA_BIAS),
    );
    assert_eq!(off, SystematicErrors::default());
    // The same range-noise stream gives the same noise with and without the terms: the readings
    // differ by exactly the bias.
    let (mut physics, robot, quad) = open_floor(Vector3::new(0.0, 0.0, 1.65));
    ready(&mut physics);
    let biased = CameraSensor {
        range_bias_sigma_m: 0.05,
        ..CameraSensor::default()
    };
    let systematic = SystematicErrors::draw(&biased, &mut rng::stream(3, rng::ids::CAMERA_BIAS));
    let plain = run_camera(&physics, robot, quad, &CameraSensor::default(), 3, 50);
    let shifted = run_camera_with(&physics, (robot, quad), &biased, 3, 50, systematic);
    for (i, (e, p)) in shifted.iter().zip(&plain).enumerate() {
        let d = e.range_m().unwrap() - p.range_m().unwrap();
        assert!(
            (d - systematic.bias_m).abs() < 1e-12,
            "reading {i}: differs by {d} m, bias {} m",
            systematic.bias_m
        );
        assert_eq!(e.t_ns, p.t_ns);
    }
}

#[test]
fn camera_noise_grows_with_range() {
    let (mut physics, robot, quad) = open_floor(Vector3::new(0.0, 0.0, 3.15));
    ready(&mut physics);
    let config = CameraSensor {
        range_sigma_m: 0.01,
        sigma_growth_per_m: 0.02,
        ..CameraSensor::default()
    };
    let events = run_camera(&physics, robot, quad, &config, 6, 2000);
    let ranges: Vec<f64> = events.iter().map(|e| e.range_m().unwrap()).collect();
    let (mean, sigma) = sample_mean_sigma(&ranges);
    let expected = 0.01 + 0.02 * 3.0;
    assert!((mean - 3.0).abs() < 0.006, "mean {mean} m, expected 3.0 m");
    assert!(
        (sigma / expected - 1.0).abs() < 0.1,
        "sigma {sigma} m, expected {expected} m"
    );
    assert!(
        matches!(events[0].outcome, CameraOutcome::Range { sigma_m, .. } if (sigma_m - expected).abs() < 1e-6)
    );
}

#[test]
fn camera_wall_between_lens_and_tag_gives_no_reading() {
    // Tag 2 m to the side and 1.35 m up: 56 deg off the zenith, inside the 60 deg half-cone.
    // A wall at x = 1 crosses the line of sight at z = 0.825.
    for (wall_height_m, blocked) in [(1.0, true), (0.5, false)] {
        let (mut physics, robot, quad) = open_floor(Vector3::new(2.0, 0.0, 1.5));
        physics.add_wall(
            Vector2::new(1.0, -1.0),
            Vector2::new(1.0, 1.0),
            0.1,
            wall_height_m,
        );
        ready(&mut physics);
        let events = run_camera(&physics, robot, quad, &CameraSensor::default(), 8, 50);
        let occluded = events
            .iter()
            .filter(|e| matches!(e.outcome, CameraOutcome::Occluded { at_m, .. } if (at_m - 0.95 / (2.0 / 1.35f64.hypot(2.0))).abs() < 1e-3))
            .count();
        let readings = events.iter().filter(|e| e.range_m().is_some()).count();
        if blocked {
            assert_eq!(
                (occluded, readings),
                (50, 0),
                "wall {wall_height_m} m high: {:?}",
                events[0]
            );
        } else {
            assert_eq!(
                (occluded, readings),
                (0, 50),
                "wall {wall_height_m} m high: {:?}",
                events[0]
            );
        }
    }
}

#[test]
fn camera_ceiling_slab_between_lens_and_tag_gives_no_reading() {
    let (mut physics, robot, quad) = open_floor(Vector3::new(0.0, 0.0, 1.65));
    let slab = physics
        .world
        .insert_body(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, 1.2)));
    physics
        .world
        .insert_collider(ColliderBuilder::cuboid(2.0, 2.0, 0.05), Some(slab));
    ready(&mut physics);
    let events = run_camera(&physics, robot, quad, &CameraSensor::default(), 8, 50);
    for e in &events {
        let CameraOutcome::Occluded { at_m, .. } = e.outcome else {
            panic!("expected occluded, got {e:?}");
        };
        assert!(
            (at_m - 1.0).abs() < 1e-4,
            "slab underside at 1.15 m: hit at {at_m} m from the lens"
        );
    }
}

#[test]
fn camera_sees_through_its_own_chassis_but_not_through_another_robot() {
    let mut physics = Physics::new(DT_S);
    physics.add_floor(50.0, 0.8);
    // The lens (0.15 m) is inside the own 1 m tall chassis, which must not count.
    let robot = physics.add_robot(&pose(0.0, 0.0, 0.0), &TALL_CHASSIS);
    let quad = physics.add_quadrotor(&Vector3::new(2.0, 0.0, 1.65), 1.0, [0.01, 0.01, 0.02], 0.2);
    ready(&mut physics);
    let clear = run_camera(&physics, robot, quad, &CameraSensor::default(), 9, 20);
    assert!(clear.iter().all(|e| e.range_m().is_some()), "{:?}", clear[0]);
    // Another tall robot at x = 1: the line of sight crosses it at z = 0.9 < 1.01.
    physics.add_robot(&pose(1.0, 0.0, 0.0), &TALL_CHASSIS);
    ready(&mut physics);
    let blocked = run_camera(&physics, robot, quad, &CameraSensor::default(), 9, 20);
    assert!(
        blocked
            .iter()
            .all(|e| matches!(e.outcome, CameraOutcome::Occluded { .. })),
        "{:?}",
        blocked[0]
    );
}

#[test]
fn camera_reports_tags_outside_its_cone_or_range() {
    let config = CameraSensor::default();
    // 70 deg off the zenith (half-cone 60 deg).
    let off = 70f64.to_radians();
    let (mut physics, robot, quad) = open_floor(Vector3::new(off.sin(), 0.0, 0.15 + off.cos()));
    ready(&mut physics);
    let events = run_camera(&physics, robot, quad, &config, 4, 5);
    for e in &events {
        let CameraOutcome::OutOfView { off_axis_rad } = e.outcome else {
            panic!("expected out of view, got {e:?}");
        };
        assert!(
            (off_axis_rad - off).abs() < 1e-6,
            "off axis {off_axis_rad} rad, expected {off}"
        );
    }
    // Straight up, 4.2 m away (max 4 m).
    let (mut physics, robot, quad) = open_floor(Vector3::new(0.0, 0.0, 4.35));
    ready(&mut physics);
    let events = run_camera(&physics, robot, quad, &config, 4, 5);
    assert!(
        events.iter().all(|e| e.outcome == CameraOutcome::OutOfRange),
        "{:?}",
        events[0]
    );
    assert!((events[0].true_range_m - 4.2).abs() < 1e-6);
}

#[test]
fn camera_rate_lies_between_min_and_max_rate() {
    let (mut physics, robot, quad) = open_floor(Vector3::new(0.0, 0.0, 1.65));
    ready(&mut physics);
    let config = CameraSensor::default();
    let events = run_camera(&physics, robot, quad, &config, 12, 3000);
    let first_ns = events[0].t_ns;
    let span_s = (events[events.len() - 1].t_ns - first_ns) as f64 * 1e-9;
    let rate_hz = (events.len() - 1) as f64 / span_s;
    // Intervals uniform on [1/7, 1/5] s: mean 0.171429 s, i.e. 5.833 Hz.
    let expected_hz = 1.0 / (0.5 * (1.0 / 7.0 + 1.0 / 5.0));
    println!(
        "{} readings over {span_s} s: {rate_hz} Hz, expected {expected_hz} Hz",
        events.len()
    );
    assert!((5.0..=7.0).contains(&rate_hz), "rate {rate_hz} Hz");
    assert!(
        (rate_hz / expected_hz - 1.0).abs() < 0.01,
        "rate {rate_hz} Hz, expected {expected_hz}"
    );
    // Each interval is within [1/7, 1/5] s up to the 2 ms poll granularity.
    let (lo, hi) = (1e9 / 7.0 - 2e6, 1e9 / 5.0 + 2e6);
    let mut shortest = i64::MAX;
    let mut longest = 0;
    for w in events.windows(2) {
        let dt = w[1].t_ns - w[0].t_ns;
        shortest = shortest.min(dt);
        longest = longest.max(dt);
        assert!((lo..=hi).contains(&(dt as f64)), "interval {dt} ns");
    }
    // The jitter spans the whole range.
    assert!(
        shortest < 146_000_000 && longest > 196_000_000,
        "intervals {shortest}..{longest} ns"
    );
    assert!(
        events[0].t_ns <= 200_000_000,
        "first reading at {} ns",
        events[0].t_ns
    );
}

#[test]
fn cameras_of_different_robots_are_out_of_phase() {
    let config = CameraSensor::default();
    let firsts: Vec<i64> = (0..5)
        .map(|i| {
            let mut rng = rng::stream(1, rng::ids::CAMERA + i);
            Camera::new(&config, i as u32 + 1, 0, &mut rng)
                .unwrap()
                .next_due_ns()
        })
        .collect();
    let mut sorted = firsts.clone();
    sorted.sort_unstable();
    sorted.dedup();
    assert_eq!(sorted.len(), 5, "first due times {firsts:?}");
    assert!(
        firsts.iter().all(|&t| (0..=200_000_000).contains(&t)),
        "{firsts:?}"
    );
}

#[test]
fn camera_dropout_probability_is_honoured() {
    let (mut physics, robot, quad) = open_floor(Vector3::new(0.0, 0.0, 1.65));
    ready(&mut physics);
    let p = 0.2;
    let config = CameraSensor {
        dropout_probability: p,
        ..CameraSensor::default()
    };
    let n = 5000;
    let events = run_camera(&physics, robot, quad, &config, 13, n);
    let dropouts = events
        .iter()
        .filter(|e| e.outcome == CameraOutcome::Dropout)
        .count();
    let readings = events.iter().filter(|e| e.range_m().is_some()).count();
    assert_eq!(dropouts + readings, n);
    let expected = p * n as f64;
    let bound = 4.0 * (n as f64 * p * (1.0 - p)).sqrt();
    println!("{dropouts} dropouts of {n}, expected {expected} +- {bound}");
    assert!(
        (dropouts as f64 - expected).abs() < bound,
        "{dropouts} dropouts, expected {expected} +- {bound}"
    );
}

#[test]
fn camera_rejects_a_dropout_probability_of_one() {
    let config = CameraSensor {
        dropout_probability: 1.0,
        ..CameraSensor::default()
    };
    let mut rng = rng::stream(1, rng::ids::CAMERA);
    let err = Camera::new(&config, 1, 0, &mut rng).unwrap_err().to_string();
    assert!(err.contains("dropout_probability"), "{err}");
}

#[test]
fn same_seed_gives_the_same_readings_and_another_seed_does_not() {
    let (mut physics, robot, quad) = open_floor(Vector3::new(0.5, 0.3, 1.65));
    physics.add_wall(Vector2::new(-3.0, 1.05), Vector2::new(3.0, 1.05), 0.1, 1.0);
    ready(&mut physics);
    let config = CameraSensor {
        dropout_probability: 0.1,
        ..CameraSensor::default()
    };
    let a = run_camera(&physics, robot, quad, &config, 21, 200);
    let b = run_camera(&physics, robot, quad, &config, 21, 200);
    let c = run_camera(&physics, robot, quad, &config, 22, 200);
    assert_eq!(a, b);
    assert_ne!(a, c);

    let lrf = Lrf::new(&LrfSensor::default(), Vector3::zeros()).unwrap();
    let scans = |seed: u64| {
        let mut rng = rng::stream(seed, rng::ids::LRF);
        let mut scan = lrf.empty_scan(1);
        lrf.scan(&physics, robot, &physics.planar_state(robot), &mut rng, &mut scan);
        scan
    };
    assert_eq!(scans(21), scans(21));
    assert_ne!(scans(21).ranges_m, scans(22).ranges_m);
}
