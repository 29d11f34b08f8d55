//! Every shipped world parses and validates, and says what its header promises.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::SHIPPED;
use robots::PathSpec;
use worlds::{Estimator, Feedback, World};

fn load(name: &str) -> World {
    World::from_file(worlds::shipped_world_path(name)).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn every_shipped_world_parses_and_validates() {
    for name in SHIPPED {
        let world = load(name);
        assert_eq!(format!("{}.toml", world.settings.name), name);
    }
}

#[test]
fn every_shipped_world_starts_with_a_header_comment() {
    for name in SHIPPED {
        let text = std::fs::read_to_string(worlds::shipped_world_path(name)).unwrap();
        assert!(text.starts_with("# "), "{name} has no header comment");
        assert!(
            text.contains("thesis"),
            "{name}: the header says what is from the thesis"
        );
        assert!(
            text.contains("Chosen here"),
            "{name}: the header says what is chosen"
        );
    }
}

#[test]
fn straight_drive_is_one_robot_at_thesis_speed_for_60_s() {
    let w = load("straight_drive.toml");
    assert_eq!(w.robots.len(), 1);
    assert!(!w.localization.enabled);
    assert_eq!(w.settings.duration_s, 60.0);
    assert!(w.floor.mu >= 0.8, "high-friction floor, mu = {}", w.floor.mu);
    let PathSpec::Line {
        speed_mps,
        end: Some(end),
        ..
    } = w.robots[0].world_path()
    else {
        panic!("a bounded line")
    };
    assert_eq!(speed_mps, 0.1);
    assert!(
        (end[1] / speed_mps - 60.0).abs() < 1e-9,
        "drives for 60 s: {}",
        end[1] / speed_mps
    );
}

#[test]
fn slip_patch_lies_across_the_path() {
    let w = load("slip_patch.toml");
    assert_eq!(w.floor.patches.len(), 1);
    // Sample the straight path every 1 cm: it must enter and leave the low-friction patch.
    let mus: Vec<f64> = (0..=600).map(|k| w.floor.mu_at(0.0, k as f64 * 0.01)).collect();
    let low = w.floor.patches[0].mu;
    assert!(low < w.floor.mu);
    let first = mus.iter().position(|m| *m == low).unwrap();
    let last = mus.iter().rposition(|m| *m == low).unwrap();
    assert!(first > 0 && last < 600, "patch from {first} cm to {last} cm");
    assert_eq!((first, last), (200, 300));
}

#[test]
fn umb_calibration_robot_is_uncalibrated_with_table_4_1_errors() {
    let w = load("umb_calibration.toml");
    let r = &w.robots[0];
    assert_eq!(r.deviations.diameter_factor, [1.01378, 1.01060, 1.00719]);
    assert_eq!(r.deviations.arm_factor, [1.00056, 0.99883, 0.99605]);
    assert_eq!(r.umb_correction.c_umb, [1.0; 3]);
    assert_eq!(r.umb_correction.e_b, [1.0; 3]);
    let PathSpec::Waypoints { points, .. } = r.world_path() else {
        panic!("waypoints")
    };
    assert_eq!(
        points.first(),
        points.last(),
        "the benchmark returns to its start"
    );
    assert_eq!(points.len(), 9, "two squares");
}

#[test]
fn hover_holds_the_quadrotor_at_1_5_m_over_static_robots() {
    let w = load("hover.toml");
    let q = w.quadrotor.as_ref().unwrap();
    assert!(matches!(q.path, PathSpec::Hold { position, .. } if position[2] == 1.5));
    assert_eq!(w.robots.len(), 3);
    for r in &w.robots {
        assert!(matches!(r.path, PathSpec::Hold { .. }), "robot {} static", r.id);
    }
    assert!(w.localization.enabled);
}

#[test]
fn quad_circle_flies_a_1_m_circle_at_half_a_metre_per_second_on_truth() {
    let w = load("quad_circle.toml");
    let q = w.quadrotor.as_ref().unwrap();
    assert_eq!(q.feedback, Feedback::Truth);
    let PathSpec::Circle {
        radius_m, speed_mps, ..
    } = q.path
    else {
        panic!("circle")
    };
    assert_eq!((radius_m, speed_mps), (1.0, 0.5));
    let p = q.path.start_position();
    assert_eq!([p[0], p[1], p[2]], [q.start.x_m, q.start.y_m, q.start.z_m]);
}

// ---------------------------------------------------------------------------------------------
// The worlds of the thesis' experiments (Ch. 9 and 10) and the LRF variant beyond them.

use localization::formation::ControlMode;
use localization::propagation::dop;
use localization::triad::{GeometryScorer, SEC_9_1_ORDER, TriadPolicy, TriadSelector};
use nalgebra::{Matrix3, Vector2, Vector3};
use worlds::WallSegment;

/// The worlds written for the thesis' experiments.
const EXPERIMENTS: [&str; 6] = [
    "linear_five.toml",
    "circle_moving.toml",
    "corridor_turn.toml",
    "rt_circle.toml",
    "rt_square.toml",
    "rt_square_lrf.toml",
];

/// Table 4.1: `c_UMB` and `E_b`.
const TABLE_4_1: ([f64; 3], [f64; 3]) = ([1.01378, 1.01060, 1.00719], [1.00056, 0.99883, 0.99605]);

/// The robots' camera positions at `t_s` (robot `i + 1` at `[i]`).
fn cameras_at(w: &World, t_s: f64) -> Vec<Vector3<f64>> {
    let h = w.sensors.camera.mount_height_m;
    w.robots
        .iter()
        .map(|r| {
            let p = r.world_path().sample(t_s).position;
            Vector3::new(p.x, p.y, h)
        })
        .collect()
}

/// The formation centre p_C (Eq. 8.3) of the world's robots at `t_s`.
fn centre_at(w: &World, t_s: f64) -> Vector2<f64> {
    let c = cameras_at(w, t_s);
    c.iter().map(|p| p.xy()).sum::<Vector2<f64>>() / c.len() as f64
}

/// Whether the camera at `camera` sees the tag at `uav` (inside the cone and the range).
fn sees(w: &World, camera: &Vector3<f64>, uav: &Vector3<f64>) -> bool {
    let cam = &w.sensors.camera;
    let d = uav - camera;
    let off_vertical_deg = d.xy().norm().atan2(d.z).to_degrees();
    off_vertical_deg <= cam.fov_deg / 2.0 && d.norm() <= cam.max_range_m
}

/// Replays the world's triad policy at 100 Hz (the MRL rate) on the reference paths, with DOP
/// (Eq. 6.8) at the true positions. Returns the sequence of triad numbers with the time and
/// the quadrotor position of each switch, after checking that the chosen triad's cameras see
/// the quadrotor at every sample.
fn replay_triads(w: &World) -> Vec<(usize, f64, Vector3<f64>)> {
    let n = w.robots.len();
    let covariances = vec![Matrix3::identity() * 1e-4; n];
    let range_var = vec![w.sensors.camera.range_sigma_m.powi(2); n];
    let scorer = GeometryScorer::new(&covariances, &range_var).unwrap();
    let mut selector = TriadSelector::new(w.localization.triad.clone(), n).unwrap();
    let quad = &w.quadrotor.as_ref().unwrap().path;
    let mut switches: Vec<(usize, f64, Vector3<f64>)> = Vec::new();
    let steps = (w.settings.duration_s * 100.0).round() as usize;
    for k in 0..=steps {
        let t_s = k as f64 / 100.0;
        let cameras = cameras_at(w, t_s);
        let uav = quad.sample(t_s).position;
        let triad = selector.select(&cameras, &uav, &scorer).unwrap();
        for i in triad.indices() {
            assert!(
                sees(w, &cameras[i], &uav),
                "t = {t_s} s: robot {} of {triad} does not see the UAV at {uav:?}",
                i + 1
            );
        }
        if switches.last().map(|s| s.0) != Some(triad.number) {
            switches.push((triad.number, t_s, uav));
        }
    }
    switches
}

/// The arc length at which `p` lies on the polyline `points`, if it is on it (within 1e-9 m).
fn arc_length_on(points: &[[f64; 2]], p: Vector2<f64>) -> Option<f64> {
    let mut before = 0.0;
    for seg in points.windows(2) {
        let a = Vector2::from(seg[0]);
        let ab = Vector2::from(seg[1]) - a;
        let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        if (a + ab * t - p).norm() < 1e-9 {
            return Some(before + t * ab.norm());
        }
        before += ab.norm();
    }
    None
}

#[test]
fn experiment_worlds_share_the_thesis_localisation_and_camera_settings() {
    for name in EXPERIMENTS {
        let w = load(name);
        let l = &w.localization;
        assert!(l.enabled, "{name}");
        assert_eq!(
            l.estimators,
            vec![Estimator::Ekf, Estimator::Pf, Estimator::RangeEkf],
            "{name}"
        );
        assert_eq!(l.active, Estimator::Ekf, "{name}");
        assert_eq!(l.particles, 1000, "{name}");
        if ["rt_circle.toml", "rt_square.toml", "corridor_turn.toml"].contains(&name) {
            assert_eq!(l.sigma_r, 0.05, "{name}: Eq. (10.7)");
        } else {
            // Sec. 9.1 and 9.2 give no sigma_R, and rt_square_lrf is beyond the thesis: the
            // world chooses it by NEES consistency and says so next to the value.
            let text = std::fs::read_to_string(worlds::shipped_world_path(name)).unwrap();
            assert!(
                l.sigma_r > 0.0 && l.sigma_r < 0.05 && text.contains("mean NEES"),
                "{name}: sigma_r {} without its NEES-consistency note",
                l.sigma_r
            );
        }
        let cam = &w.sensors.camera;
        assert!(cam.enabled, "{name}");
        assert_eq!((cam.rate_min_hz, cam.rate_max_hz), (5.0, 7.0), "{name}: 5-7 Hz");
        assert_eq!(cam.range_sigma_m, 0.05, "{name}: Sec. 4.3");
        assert!(w.sensors.encoder.noise, "{name}: Eq. (4.22)");
        assert_eq!(w.quadrotor.as_ref().unwrap().feedback, Feedback::Truth, "{name}");
        let has_walls = !w.wall_segments().is_empty();
        assert_eq!(
            w.sensors.lrf.enabled, has_walls,
            "{name}: the LRF is on exactly where there are walls to scan"
        );
    }
}

#[test]
fn linear_five_carries_eq_9_1_to_9_5_the_sec_9_1_order_and_1_m_per_s() {
    let w = load("linear_five.toml");
    let eq_9 = [
        (-4.4947, -3.4600),
        (0.0, 3.4600),
        (7.4911, -2.5950),
        (14.9822, 1.7300),
        (22.4734, -5.1900),
    ];
    assert_eq!(w.robots.len(), 5);
    for (i, (x, y)) in eq_9.iter().enumerate() {
        let r = w.robot(i as u32 + 1).unwrap();
        assert_eq!(
            (r.start_pose.x_m, r.start_pose.y_m),
            (*x, *y),
            "Eq. (9.{})",
            i + 1
        );
        assert!(
            matches!(r.path, PathSpec::Hold { .. }),
            "robot {} is static",
            r.id
        );
    }
    assert_eq!(w.localization.triad, TriadPolicy::sec_9_1());
    let TriadPolicy::DopThreshold { threshold, order } = &w.localization.triad else {
        panic!("dop-threshold")
    };
    assert_eq!((*threshold, order.as_slice()), (3.0, &SEC_9_1_ORDER[..]));
    let q = w.quadrotor.as_ref().unwrap();
    let PathSpec::Line {
        start,
        end: Some(end),
        speed_mps,
        ..
    } = q.path
    else {
        panic!("a bounded line")
    };
    assert_eq!(speed_mps, 1.0, "1 m/s, Sec. 9.1");
    assert_eq!((start[1], start[2]), (end[1], end[2]), "straight along x");
    assert!(
        start[0] < -4.4947 && end[0] > 23.0,
        "passes all five robots: {start:?} -> {end:?}"
    );
    let p = q.path.start_position();
    assert_eq!([p[0], p[1], p[2]], [q.start.x_m, q.start.y_m, q.start.z_m]);
}

#[test]
fn linear_five_reference_flight_switches_f123_f234_f345() {
    let w = load("linear_five.toml");
    let switches = replay_triads(&w);
    let seq: Vec<usize> = switches.iter().map(|s| s.0).collect();
    let at: Vec<(usize, f64)> = switches.iter().map(|s| (s.0, s.2.x)).collect();
    println!("linear_five switches (triad, x m): {at:?}");
    assert_eq!(
        seq,
        vec![1, 7, 10],
        "measured {at:?}, Fig. 9.4: f123 -> f234 -> f345"
    );
    // Each switch happens at the first 1 cm sample where the old triad's DOP reaches 3 and the
    // new one's is below it (Sec. 8.2).
    let stations = cameras_at(&w, 0.0);
    let dop_at = |number: usize, x: f64| {
        let t = localization::triad::Triad::from_number(number, 5).unwrap();
        dop(&t.stations(&stations).unwrap(), &Vector3::new(x, 0.0, 2.0)).unwrap()
    };
    for pair in at.windows(2) {
        let ((old, _), (new, x)) = (pair[0], pair[1]);
        let (before, now, fresh) = (dop_at(old, x - 0.01), dop_at(old, x), dop_at(new, x));
        println!("x = {x:.2} m: DOP f{old} {before:.4} -> {now:.4}, new f{new} {fresh:.4}");
        assert!(
            before < 3.0 && now >= 3.0 && fresh < 3.0,
            "switch {old} -> {new} at x = {x:.2} m"
        );
    }
    // Base plane on the floor and 2 m, the switches fall at x = 16.06 m and 23.00 m; the
    // cameras 0.15 m up (1.85 m below the UAV) bring them to x = 15.71 m and 22.68 m.
    for ((_, x), want) in at[1..].iter().zip([15.71, 22.68]) {
        assert!(
            (x - want).abs() < 0.005,
            "switch at x = {x:.2} m, expected {want} m"
        );
    }
}

#[test]
fn circle_moving_has_a_hub_robot_and_the_sec_9_2_order() {
    let w = load("circle_moving.toml");
    assert_eq!(
        w.robots.len(),
        5,
        "triad numbers up to 6 need five robots (Table 9.1)"
    );
    let TriadPolicy::DopThreshold { order, .. } = &w.localization.triad else {
        panic!("dop-threshold")
    };
    assert_eq!(order, &vec![4, 6, 3, 1], "Sec. 9.2");
    let hub = w.robot(1).unwrap().start_pose;
    for id in 2..=5 {
        let d = w.robot(id).unwrap().start_pose.distance_m(&hub);
        assert!((d - 1.0).abs() < 1e-12, "robot {id} is {d} m from robot 1");
    }
    // The formation drives along +x at 0.1 m/s for as long as the three laps last.
    for r in &w.robots {
        let PathSpec::Line {
            start,
            end: Some(end),
            speed_mps,
            ..
        } = r.path
        else {
            panic!("robot {} drives a line", r.id)
        };
        assert_eq!(
            (start, end, speed_mps),
            ([0.0; 3], [7.5, 0.0, 0.0], 0.1),
            "robot {}",
            r.id
        );
    }
    let q = &w.quadrotor.as_ref().unwrap().path;
    let PathSpec::Waypoints { points, .. } = q else {
        panic!("waypoints")
    };
    assert_eq!(points.len(), 3 * 36 + 1);
    for (k, p) in points.iter().enumerate() {
        let t = 25.0 * k as f64 / 36.0;
        let th = 135f64.to_radians() + std::f64::consts::TAU * k as f64 / 36.0;
        let want = [0.1 * t + 2.0 * th.cos(), 2.0 * th.sin(), 2.0];
        for (g, e) in p.iter().zip(want) {
            assert!(
                (g - e).abs() <= 5e-7 + 1e-12,
                "point {k}: {p:?} vs the trochoid {want:?}"
            );
        }
    }
    let lap_end = q.duration_s().unwrap();
    assert!((lap_end - 75.0).abs() < 1e-6, "3 laps of 25 s end at {lap_end} s");
    // At every lap boundary the UAV is at 2 m and 135 deg from the moving robot 1.
    for lap in 0..=3 {
        let t = 25.0 * f64::from(lap);
        let rel = q.sample(t).position.xy() - w.robot(1).unwrap().world_path().sample(t).position.xy();
        assert!(
            (rel - Vector2::new(-2f64.sqrt(), 2f64.sqrt())).norm() < 1e-6,
            "lap {lap}: UAV at {rel:?} from robot 1"
        );
    }
}

#[test]
fn circle_moving_reference_flight_cycles_f134_f145_f125_f123_each_lap() {
    let w = load("circle_moving.toml");
    let switches = replay_triads(&w);
    let seq: Vec<usize> = switches.iter().map(|s| s.0).collect();
    let at: Vec<(usize, f64)> = switches.iter().map(|s| (s.0, s.1)).collect();
    println!("circle_moving switches (triad, t s): {at:?}");
    assert_eq!(
        &seq[..12],
        &[4, 6, 3, 1, 4, 6, 3, 1, 4, 6, 3, 1],
        "measured {at:?}: Fig. 9.9 repeats the selection every lap"
    );
    assert!(
        seq.len() <= 13,
        "at most the return to f134 after the third lap: {at:?}"
    );
}

#[test]
fn corridor_turn_formation_is_1_5_to_1_and_fits_the_turning_corridor() {
    let w = load("corridor_turn.toml");
    let f = w.formation.as_ref().unwrap();
    assert!(
        (f.l12_m - 1.5 * f.l13_m).abs() < 1e-12,
        "l12 = {} vs 1.5 l13",
        f.l12_m
    );
    assert!(
        (f.l12_m - 1.5 * f.l23_m).abs() < 1e-12,
        "l12 = {} vs 1.5 l23",
        f.l12_m
    );
    let p = w.start_poses();
    for (a, b, want) in [(0, 1, f.l12_m), (0, 2, f.l13_m), (1, 2, f.l23_m)] {
        let got = p[a].distance_m(&p[b]);
        assert!(
            (got - want).abs() < 1e-9,
            "l{}{} = {got}, expected {want}",
            a + 1,
            b + 1
        );
    }
    // The corridor runs along +y, then turns to +x.
    assert_eq!(w.corridors.len(), 1);
    let c = &w.corridors[0];
    let dirs: Vec<Vector2<f64>> = c
        .centreline_m
        .windows(2)
        .map(|s| (Vector2::from(s[1]) - Vector2::from(s[0])).normalize())
        .collect();
    assert_eq!(dirs, vec![Vector2::new(0.0, 1.0), Vector2::new(1.0, 0.0)]);
    // Wider than the formation in any orientation: the circle about p_C through the farthest
    // chassis edge.
    let centre = centre_at(&w, 0.0);
    let reach = w
        .robots
        .iter()
        .map(|r| (Vector2::new(r.start_pose.x_m, r.start_pose.y_m) - centre).norm() + r.chassis.radius_m)
        .fold(0.0, f64::max);
    assert!(
        c.width_m > 2.0 * reach,
        "corridor {} m vs formation {} m",
        c.width_m,
        2.0 * reach
    );
    // Formation control (the solvability range adjustment, Sec. 9.3) is on, linear + angular.
    let fc = &w.formation_control;
    assert!(fc.enabled);
    assert_eq!(fc.controller.mode, ControlMode::Combined, "Fig. 9.17");
    assert!(w.sensors.lrf.enabled);
}

#[test]
fn corridor_turn_robots_and_uav_follow_the_centreline_uav_ahead() {
    let w = load("corridor_turn.toml");
    let line = &w.corridors[0].centreline_m;
    let q = &w.quadrotor.as_ref().unwrap().path;
    let robots_end = w.robots[0].world_path().duration_s().unwrap();
    assert!(
        (robots_end - 120.0).abs() < 1e-9,
        "12 m at 0.1 m/s, got {robots_end} s"
    );
    for k in 0..=1200 {
        let t = 0.1 * f64::from(k);
        let s_c = arc_length_on(line, centre_at(&w, t))
            .unwrap_or_else(|| panic!("t = {t} s: p_C {:?} is off the centreline", centre_at(&w, t)));
        let uav = q.sample(t).position;
        let s_u = arc_length_on(line, uav.xy())
            .unwrap_or_else(|| panic!("t = {t} s: the UAV {uav:?} is off the centreline"));
        assert!(
            (s_u - s_c - 1.4).abs() < 1e-9,
            "t = {t} s: the UAV leads by {} m",
            s_u - s_c
        );
        assert_eq!(uav.z, 1.0);
    }
}

#[test]
fn rt_circle_sides_reproduce_sec_10_1_and_the_uav_rides_the_formation_circle() {
    let w = load("rt_circle.toml");
    let p = w.start_poses();
    for (a, b, want) in [(0, 1, 0.98), (0, 2, 0.92), (1, 2, 0.95)] {
        let got = p[a].distance_m(&p[b]);
        assert!(
            (got - want).abs() < 1e-9,
            "l{}{} = {got}, Sec. 10.1 gives {want}",
            a + 1,
            b + 1
        );
    }
    for r in &w.robots {
        let PathSpec::Circle {
            radius_m,
            speed_mps,
            laps,
            ..
        } = r.path
        else {
            panic!("robot {} drives a circle", r.id)
        };
        assert_eq!((radius_m, speed_mps, laps), (1.0, 0.1, Some(1.0)), "Sec. 10.2");
        assert_eq!(
            (r.deviations.diameter_factor, r.umb_correction.c_umb),
            (TABLE_4_1.0, TABLE_4_1.0)
        );
        assert_eq!(
            (r.deviations.arm_factor, r.umb_correction.e_b),
            (TABLE_4_1.1, TABLE_4_1.1)
        );
    }
    let lap_s = std::f64::consts::TAU / 0.1;
    assert!(w.settings.duration_s >= lap_s, "one lap of {lap_s} s fits");
    let q = &w.quadrotor.as_ref().unwrap().path;
    for k in 0..=700 {
        let t = 0.1 * f64::from(k);
        let c = centre_at(&w, t);
        let uav = q.sample(t).position;
        assert!(
            (uav.xy() - c).norm() < 1e-9,
            "t = {t} s: UAV {uav:?} vs p_C {c:?}"
        );
        assert!(
            ((c - Vector2::new(-1.0, 0.0)).norm() - 1.0).abs() < 1e-9,
            "1 m circle"
        );
        assert!((1.5..=2.0).contains(&uav.z), "height {}", uav.z);
    }
}

/// The formation-centre path of the square swipe, sampled every 0.1 s over the world.
fn swipe_centres(w: &World) -> Vec<Vector2<f64>> {
    let steps = (w.settings.duration_s * 10.0).round() as usize;
    (0..=steps).map(|k| centre_at(w, k as f64 / 10.0)).collect()
}

#[test]
fn rt_square_swipes_2_by_2_m_on_odometry_for_600_s() {
    let w = load("rt_square.toml");
    assert!(!w.sensors.lrf.enabled, "Sec. 10.3: no SLAM");
    assert!(
        w.settings.duration_s >= 600.0,
        "well past the thesis' three minutes"
    );
    for r in &w.robots {
        assert_eq!(
            (r.deviations.diameter_factor, r.umb_correction.c_umb),
            (TABLE_4_1.0, TABLE_4_1.0)
        );
        assert_eq!(
            (r.deviations.arm_factor, r.umb_correction.e_b),
            (TABLE_4_1.1, TABLE_4_1.1)
        );
        assert!(r.world_path().duration_s().is_none(), "the swipe repeats");
    }
    let p = w.start_poses();
    for (a, b, want) in [(0, 1, 0.98), (0, 2, 0.92), (1, 2, 0.95)] {
        let got = p[a].distance_m(&p[b]);
        assert!((got - want).abs() < 1e-9, "l{}{} = {got}", a + 1, b + 1);
    }
    let centres = swipe_centres(&w);
    let (lo, hi) = centres.iter().fold(
        (Vector2::repeat(f64::MAX), Vector2::repeat(f64::MIN)),
        |(lo, hi), c| (lo.inf(c), hi.sup(c)),
    );
    assert!(
        (lo - Vector2::zeros()).norm() < 1e-9 && (hi - Vector2::new(2.0, 2.0)).norm() < 1e-9,
        "the formation centre covers [{lo:?}, {hi:?}], a 2 x 2 m square"
    );
    let q = &w.quadrotor.as_ref().unwrap().path;
    for (k, c) in centres.iter().enumerate() {
        let uav = q.sample(k as f64 / 10.0).position;
        assert!(
            (uav.xy() - c).norm() < 1e-9 && uav.z == 1.5,
            "t = {} s: UAV {uav:?} vs p_C {c:?}",
            k as f64 / 10.0
        );
    }
}

#[test]
fn rt_square_lrf_is_rt_square_in_a_room_within_lrf_range_for_30_minutes() {
    let w = load("rt_square_lrf.toml");
    let plain = load("rt_square.toml");
    assert!(w.sensors.lrf.enabled);
    assert_eq!(w.settings.duration_s, 1800.0);
    assert_eq!(w.formation, plain.formation);
    for (a, b) in w.robots.iter().zip(&plain.robots) {
        assert_eq!(a.path, b.path, "robot {}: the same swipe", a.id);
        assert_eq!(
            (&a.deviations, &a.umb_correction),
            (&b.deviations, &b.umb_correction)
        );
    }
    assert_eq!(
        w.quadrotor.as_ref().unwrap().path,
        plain.quadrotor.as_ref().unwrap().path
    );
    let walls: Vec<WallSegment> = w.wall_segments();
    assert_eq!(walls.len(), 4);
    let lrf = &w.sensors.lrf;
    let mut nearest_face = f64::MAX;
    let mut farthest_face = 0.0f64;
    let steps = (w.settings.duration_s * 10.0).round() as usize;
    for k in (0..=steps).step_by(5) {
        let t = k as f64 / 10.0;
        for (r, cam) in w.robots.iter().zip(cameras_at(&w, t)) {
            for wall in &walls {
                let face = wall.centreline_distance_m(cam.x, cam.y) - wall.thickness_m / 2.0;
                nearest_face = nearest_face.min(face - r.chassis.radius_m);
                farthest_face = farthest_face.max(face);
            }
        }
    }
    println!("chassis-to-wall clearance {nearest_face:.3} m, farthest wall face {farthest_face:.3} m");
    assert!(nearest_face >= 0.75, "margin to the walls {nearest_face} m");
    assert!(
        farthest_face < lrf.max_range_m,
        "every wall within the LRF range: {farthest_face} m"
    );
    // Closed: the four walls are the sides of one rectangle around the swept square.
    let (lo, hi) = walls.iter().fold(
        (Vector2::repeat(f64::MAX), Vector2::repeat(f64::MIN)),
        |(lo, hi), s| {
            let a = Vector2::from(s.start_m);
            let b = Vector2::from(s.end_m);
            (lo.inf(&a).inf(&b), hi.sup(&a).sup(&b))
        },
    );
    for c in swipe_centres(&w) {
        assert!(
            c.x > lo.x && c.y > lo.y && c.x < hi.x && c.y < hi.y,
            "{c:?} inside the room"
        );
    }
    for s in &walls {
        let horizontal = s.start_m[1] == s.end_m[1];
        let vertical = s.start_m[0] == s.end_m[0];
        assert!(horizontal || vertical, "axis-aligned wall {s:?}");
        let span = if horizontal {
            s.start_m[0].min(s.end_m[0])..=s.start_m[0].max(s.end_m[0])
        } else {
            s.start_m[1].min(s.end_m[1])..=s.start_m[1].max(s.end_m[1])
        };
        let (a, b) = if horizontal { (lo.x, hi.x) } else { (lo.y, hi.y) };
        assert!(
            span.contains(&(a + 0.05)) && span.contains(&(b - 0.05)),
            "{s:?} spans its side"
        );
    }
}
