//! The physical half of the co-simulation: omni robots that slip, odometry that
//! drifts as the UMB factors predict, a quadrotor on its rotors, determinism.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Vector2, Vector3};
use robots::{OmniKinematics, UmbCorrection, WheelDeviations, integrate_body_increment};
use sim::Simulation;
use worlds::{World, shipped_world_path};

fn shipped(name: &str) -> World {
    World::from_file(shipped_world_path(name)).expect("shipped world parses")
}

/// Runs and returns (true start, true end, odometry start, odometry end) of robot 1.
fn drive(world: &World) -> (Simulation, Vector2<f64>, Vector2<f64>, Vector2<f64>, Vector2<f64>) {
    let mut sim = Simulation::new(world).unwrap();
    let t0 = sim.truth().robots[0].position_m;
    let o0 = sim.robots[0].control.odometry_pose.xy();
    sim.run_until(world.settings.duration_s).unwrap();
    let t1 = sim.truth().robots[0].position_m;
    let o1 = sim.robots[0].control.odometry_pose.xy();
    (sim, t0, t1, o0, o1)
}

#[test]
fn straight_drive_odometry_ends_within_two_percent_with_nominal_wheels() {
    let mut world = shipped("straight_drive.toml");
    world.robots[0].deviations = WheelDeviations::none();
    world.robots[0].umb_correction = UmbCorrection::identity();
    let (_, t0, t1, o0, o1) = drive(&world);
    let true_m = (t1 - t0).norm();
    let odo_m = (o1 - o0).norm();
    let rel = (odo_m - true_m).abs() / true_m;
    println!("true {true_m:.4} m, odometry {odo_m:.4} m, relative {rel:.5}");
    assert!(true_m > 5.9, "the robot must drive its 6 m: {true_m}");
    assert!(rel < 0.02, "odometry {odo_m} vs true {true_m}: {rel}");
}

/// Pure kinematics of the same drive: wheel angles from the nominal model, motion
/// from the true one, in small steps (what UMB says odometry errors are).
fn kinematic_prediction(world: &World, believed_local: Vector3<f64>, steps: usize) -> Vector3<f64> {
    let spec = &world.robots[0];
    let nominal = OmniKinematics::nominal(&spec.geometry).unwrap();
    let truth = OmniKinematics::with_deviations(&spec.geometry, &spec.deviations).unwrap();
    let start = Vector3::new(spec.start_pose.x_m, spec.start_pose.y_m, spec.start_pose.yaw_rad);
    (0..steps).fold(start, |pose, _| {
        let wheel_angles = nominal.wheel_rates_from_local(&(believed_local / steps as f64));
        integrate_body_increment(&pose, &truth.local_from_wheel_rates(&wheel_angles))
    })
}

#[test]
fn uncalibrated_odometry_drifts_the_way_the_umb_factors_predict() {
    let mut world = shipped("straight_drive.toml");
    world.sensors.encoder.noise = false;
    world.robots[0].deviations = WheelDeviations::default(); // Table 4.1
    world.robots[0].umb_correction = UmbCorrection::identity();
    let (sim, _, t1, o0, o1) = drive(&world);
    // The robot believes it drove its path (odometry); truth is where the
    // wheels really took it.
    let believed = o1 - o0;
    let predicted = kinematic_prediction(&world, Vector3::new(believed.x, believed.y, 0.0), 600);
    let drift = t1 - o1;
    let predicted_drift = predicted.xy() - o1;
    println!(
        "drift {drift:?}, predicted {predicted_drift:?}, heading {}",
        sim.truth().robots[0].yaw_rad
    );
    assert!(
        drift.norm() > 0.03,
        "Table 4.1 errors must show: drift {}",
        drift.norm()
    );
    assert!(
        (drift - predicted_drift).norm() < 0.1 * drift.norm(),
        "drift {drift:?} vs UMB prediction {predicted_drift:?}"
    );
    // With the Table 4.1 correction applied, the same robot's odometry is right.
    world.robots[0].umb_correction = UmbCorrection::default();
    let (_, _, t1c, _, o1c) = drive(&world);
    println!("calibrated residual {:.4} m", (t1c - o1c).norm());
    assert!(
        (t1c - o1c).norm() < 0.2 * drift.norm(),
        "calibrated {} vs uncalibrated {}",
        (t1c - o1c).norm(),
        drift.norm()
    );
}

#[test]
fn slip_stays_below_one_percent_on_a_normal_floor_at_thesis_speed() {
    let mut world = shipped("straight_drive.toml");
    world.sensors.encoder.noise = false;
    let (sim, t0, t1, o0, o1) = drive(&world);
    let slip = ((o1 - o0).norm() - (t1 - t0).norm()) / (t1 - t0).norm();
    let max_slip = sim.robots[0]
        .telemetry
        .traction
        .slip_mps
        .iter()
        .fold(0.0f64, |m, s| m.max(s.abs()));
    println!("distance slip {slip:.5}, final slip speeds {max_slip:.2e} m/s");
    assert!(slip.abs() < 0.01, "slip {slip}");
}

#[test]
fn low_friction_patch_makes_the_encoders_overcount() {
    let mut world = shipped("slip_patch.toml");
    world.sensors.encoder.noise = false;
    let (_, t0, t1, o0, o1) = drive(&world);
    let true_m = (t1 - t0).norm();
    let odo_m = (o1 - o0).norm();
    println!("slip patch: odometry {odo_m:.4} m, true {true_m:.4} m");
    // On the patch (mu = 0.05) the traction cannot overcome the wheels' rolling
    // resistance (c_rr = 0.03): the wheels spin and the robot stalls on the patch
    // while the encoders count on: the odometry believes it finished the 6 m.
    assert!(odo_m - true_m > 1.0, "excess {}", odo_m - true_m);
    assert!(
        true_m > 2.0 && true_m < 3.0,
        "the robot stalls on the patch (y in [2, 3]): {true_m}"
    );
    // Same drive without the patch: the excess is an order of magnitude smaller.
    world.floor.patches.clear();
    let (_, t0, t1, o0, o1) = drive(&world);
    let excess = (o1 - o0).norm() - (t1 - t0).norm();
    println!("no patch: excess {excess:.5} m");
    assert!(
        excess.abs() < 0.1 * (odo_m - true_m),
        "excess without patch {excess}"
    );
}

#[test]
fn acceleration_above_mu_g_makes_the_wheels_slip() {
    // 1 m/s commanded from standstill on mu = 0.1: the wheel PIDs ask for far
    // more than 0.1 g of acceleration.
    let text = r#"
[world]
name = "hard_start"
seed = 9
duration_s = 3.0
[floor]
mu = 0.1
[localization]
enabled = false
[sensors.encoder]
noise = false
[sensors.camera]
enabled = false
[[robot]]
id = 1
pose = { x_m = 0.0, y_m = 0.0, yaw_rad = 0.0 }
path = { kind = "line", start = [0.0, 0.0, 0.0], end = [0.0, 2.5, 0.0], speed_mps = 1.0 }
"#;
    let mut world = World::from_str(text, "hard_start.toml").unwrap();
    let mut sim = Simulation::new(&world).unwrap();
    let mut saturated_steps = 0;
    let mut max_accel = 0.0f64;
    let mut last_v = 0.0;
    for _ in 0..500 {
        sim.step().unwrap();
        if sim.robots[0].telemetry.traction.saturated.iter().any(|s| *s) {
            saturated_steps += 1;
        }
        let v = sim.truth().robots[0].velocity_mps.norm();
        max_accel = max_accel.max((v - last_v) / sim.dt_s());
        last_v = v;
    }
    let distance = sim.truth().robots[0].position_m.norm();
    let odo = sim.robots[0].control.odometry_pose.xy().norm();
    println!(
        "after 1 s: true {distance:.3} m, odometry {odo:.3} m, saturated steps {saturated_steps}, max accel {max_accel:.3}"
    );
    assert!(
        saturated_steps > 50,
        "traction must saturate: {saturated_steps} steps"
    );
    // No chassis acceleration above mu g (plus the solver's tolerance).
    assert!(
        max_accel <= 0.1 * 9.81 * 1.02,
        "acceleration {max_accel} above mu g"
    );
    let overcount = odo - distance;
    assert!(
        overcount > 0.2,
        "encoders must overcount: odometry {odo} true {distance}"
    );
    // The same step command on mu = 1 also slips while the motors are at their
    // limit (a step to 1 m/s asks for more than 1 g), but an order of magnitude less.
    world.floor.mu = 1.0;
    let mut sim = Simulation::new(&world).unwrap();
    sim.run_until(1.0).unwrap();
    let distance = sim.truth().robots[0].position_m.norm();
    let odo = sim.robots[0].control.odometry_pose.xy().norm();
    println!("mu = 1: true {distance:.3} m, odometry {odo:.3} m");
    assert!(
        (odo - distance).abs() < 0.1 * overcount,
        "mu = 1 overcount {} vs mu = 0.1 {overcount}",
        odo - distance
    );
}

#[test]
fn quadrotor_hovers_at_one_and_a_half_metres_within_two_centimetres() {
    for start_z in [1.5, 0.04] {
        let mut world = shipped("hover.toml");
        world.quadrotor.as_mut().unwrap().start.z_m = start_z;
        let mut sim = Simulation::new(&world).unwrap();
        sim.run_until(3.0).unwrap();
        let mut worst = 0.0f64;
        while sim.now_s() < 10.0 {
            sim.step().unwrap();
            let p = sim.truth().quadrotor.unwrap().position_m;
            worst = worst.max((p - Vector3::new(0.0, 0.0, 1.5)).norm());
        }
        println!("start z {start_z}: worst error after 3 s {worst:.4} m");
        assert!(worst < 0.02, "start z {start_z}: hover error {worst}");
    }
}

#[test]
fn quadrotor_follows_a_one_metre_circle_within_five_centimetres_rms() {
    let world = shipped("quad_circle.toml");
    let path = world.quadrotor.as_ref().unwrap().path.clone();
    let mut sim = Simulation::new(&world).unwrap();
    let (mut sum_sq, mut n) = (0.0, 0usize);
    while sim.now_s() < 30.0 {
        sim.step().unwrap();
        let p = sim.truth().quadrotor.unwrap().position_m;
        let reference = path.sample(sim.now_s()).position;
        sum_sq += (p - reference).norm_squared();
        n += 1;
    }
    let rms = (sum_sq / n as f64).sqrt();
    println!("circle RMS {rms:.4} m over {n} steps");
    assert!(rms < 0.05, "circle RMS {rms}");
}

#[test]
fn same_world_and_seed_give_identical_state_hashes_after_sixty_seconds() {
    let world = shipped("quad_circle.toml");
    let hash = |w: &World| {
        let mut sim = Simulation::new(w).unwrap();
        sim.run_until(60.0).unwrap();
        sim.state_hash()
    };
    let (a, b) = (hash(&world), hash(&world));
    assert_eq!(a, b, "two runs of the same world and seed differ");
    let mut other = world.clone();
    other.settings.seed += 1;
    let c = hash(&other);
    assert_ne!(a, c, "the seed must matter (encoder noise)");
}

#[test]
fn wheel_setpoints_come_from_the_nominal_geometry_not_the_calibration() {
    // Sec. 4.1: the UMB correction enters the odometry only ("an inverted calibration"). A
    // robot with the Table 4.1 calibration (rt_square's robots) driving its path: each
    // control tick's setpoints are the nominal kinematics' wheel rates of its command.
    let world = shipped("rt_square.toml");
    let spec = &world.robots[0];
    let mut sim = Simulation::new(&world).unwrap();
    let nominal = OmniKinematics::nominal(&spec.geometry).unwrap();
    let calibrated = robots::Odometry::new(&spec.geometry, &spec.encoder, &spec.umb_correction)
        .unwrap()
        .kinematics()
        .clone();
    let mut largest_difference = 0.0f64;
    for _ in 0..200 {
        sim.step().unwrap();
        let robot = &sim.robots[0];
        let (command, setpoint) = (robot.telemetry.command, robot.telemetry.wheel_setpoint_rad_s);
        if command.norm() < 1e-3 {
            continue;
        }
        let heading = robot.control.ekf.pose().z;
        let rates = |k: &OmniKinematics| k.wheel_rates_from_rim(&k.rim_from_world(heading, &command));
        let (want, calibrated_rates) = (rates(&nominal), rates(&calibrated));
        for i in 0..3 {
            assert!(
                (setpoint[i] - want[i]).abs() <= 1e-9 * want[i].abs().max(1.0),
                "wheel {i}: setpoint {} against nominal {}",
                setpoint[i],
                want[i]
            );
            largest_difference =
                largest_difference.max((calibrated_rates[i] - want[i]).abs() / want[i].abs().max(1e-3));
        }
    }
    // The calibration does change the rates, so the comparison tells the two apart.
    assert!(
        largest_difference > 1e-3,
        "calibrated and nominal rates differ by {largest_difference}"
    );
}
