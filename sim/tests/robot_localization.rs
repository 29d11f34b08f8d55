//! Each robot's own pose (Sec. 4.1-4.2): odometry fused with map-based LRF
//! localisation stays accurate and consistent; odometry alone drifts (Fig. 10.10).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Vector2;
use sim::Simulation;
use worlds::{World, shipped_world_path};

struct Run {
    worst_m: f64,
    worst_deg: f64,
    inside_3_sigma: f64,
    final_m: f64,
}

/// Drives the square swipe of `rt_square_lrf.toml` for `duration_s` and
/// measures robot 1's pose error every 0.1 s.
fn square_swipe(lrf: bool, duration_s: f64) -> (Run, Simulation) {
    let mut world = World::from_file(shipped_world_path("rt_square_lrf.toml")).unwrap();
    world.sensors.lrf.enabled = lrf;
    world.settings.duration_s = duration_s;
    let mut sim = Simulation::new(&world).unwrap();
    let (mut worst_m, mut worst_deg, mut inside, mut n) = (0.0f64, 0.0f64, 0usize, 0usize);
    let mut final_m = 0.0;
    while sim.now_s() < duration_s {
        sim.run_until(sim.now_s() + 0.1).unwrap();
        let truth = sim.truth().robots[0];
        let robot = &sim.robots[0];
        let est = robot.control.ekf.pose();
        let e = Vector2::new(est.x - truth.position_m.x, est.y - truth.position_m.y);
        let yaw_err = (est.z - truth.yaw_rad + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let cov = robot.control.ekf.covariance();
        let sigma_xy = cov.fixed_view::<2, 2>(0, 0).into_owned();
        let d2 = sigma_xy
            .try_inverse()
            .map(|inv| (e.transpose() * inv * e)[0])
            .unwrap_or(f64::INFINITY);
        worst_m = worst_m.max(e.norm());
        worst_deg = worst_deg.max(yaw_err.abs().to_degrees());
        inside += usize::from(d2 <= 9.0);
        n += 1;
        final_m = e.norm();
    }
    (
        Run {
            worst_m,
            worst_deg,
            inside_3_sigma: inside as f64 / n as f64,
            final_m,
        },
        sim,
    )
}

#[test]
fn lrf_fusion_keeps_the_pose_within_five_centimetres_and_consistent_for_ten_minutes() {
    let (with, sim) = square_swipe(true, 600.0);
    let stats = sim.perception[0].lrf.as_ref().unwrap().stats;
    println!(
        "LRF: worst {:.4} m, {:.3} deg, inside 3 sigma {:.4}, final {:.4} m, scans {:?}",
        with.worst_m, with.worst_deg, with.inside_3_sigma, with.final_m, stats
    );
    assert!(with.worst_m < 0.05, "worst position error {}", with.worst_m);
    assert!(with.worst_deg < 2.0, "worst heading error {}", with.worst_deg);
    assert!(
        with.inside_3_sigma >= 0.97,
        "inside the 3-sigma ellipse {}",
        with.inside_3_sigma
    );
    assert!(
        stats.fused as f64 > 0.9 * stats.scans as f64,
        "most scans must match: {stats:?}"
    );

    let (without, _) = square_swipe(false, 600.0);
    println!(
        "odometry only: worst {:.4} m, {:.3} deg, final {:.4} m",
        without.worst_m, without.worst_deg, without.final_m
    );
    assert!(
        without.final_m > 5.0 * with.worst_m,
        "odometry {} vs LRF {}",
        without.final_m,
        with.worst_m
    );
}

#[test]
fn lrf_fusion_can_be_switched_off_per_robot() {
    let mut world = World::from_file(shipped_world_path("rt_square_lrf.toml")).unwrap();
    world.robots[0].lrf = false;
    let mut sim = Simulation::new(&world).unwrap();
    sim.run_until(120.0).unwrap();
    assert!(sim.perception[0].lrf.is_none() && sim.perception[1].lrf.is_some());
    let sigma = |i: usize| sim.robots[i].control.ekf.covariance()[(0, 0)].sqrt();
    println!(
        "after 120 s: sigma_x robot 1 (no LRF) {:.4} m, robot 2 (LRF) {:.4} m",
        sigma(0),
        sigma(1)
    );
    assert!(
        sigma(0) > 10.0 * sigma(1),
        "robot 1 {} vs robot 2 {}",
        sigma(0),
        sigma(1)
    );
}

/// The MRL node pairs each range with the robot pose at its time from a 64-pose history: a range
/// window longer than that history spans at the robot loop's rate is refused with a message
/// naming the field, instead of old ranges silently taking the oldest pose kept.
#[test]
fn a_range_window_longer_than_the_pose_history_is_refused() {
    let mut world = World::from_file(shipped_world_path("rt_circle.toml")).unwrap();
    world.localization.range_window_s = 0.6;
    assert!(Simulation::new(&world).is_ok(), "0.6 s fits 64 poses at 100 Hz");
    world.localization.range_window_s = 0.7;
    let Err(e) = Simulation::new(&world) else {
        panic!("a 0.7 s window was accepted");
    };
    let message = e.to_string();
    println!("{message}");
    assert!(
        message.contains("range_window_s") && message.contains("0.63 s"),
        "{message}"
    );
}
