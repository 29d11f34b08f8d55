//! Criterion benches of the per-step robot math: one odometry step with both Jacobians, the
//! wheel-speed loop, and one quadrotor cascade step.

#![allow(clippy::expect_used)]
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use robots::{
    EncoderParams, Odometry, OmniGeometry, PathSpec, PidGains, QuadrotorController, QuadrotorGains,
    QuadrotorParams, QuadrotorSetpoint, QuadrotorState, UmbCorrection, WheelSpeedLoop,
};
use std::hint::black_box;

fn odometry_step(c: &mut Criterion) {
    let odo = Odometry::new(
        &OmniGeometry::default(),
        &EncoderParams::default(),
        &UmbCorrection::default(),
    )
    .expect("default odometry");
    let pose = Vector3::new(0.3, -0.2, 0.9);
    let counts = Vector3::new(350.0, -120.0, 410.0);
    c.bench_function("odometry step + G_t + V_t", |b| {
        b.iter(|| {
            let p = odo.step(black_box(&pose), black_box(&counts));
            let g = odo.jacobian_pose(&pose, &counts);
            let v = odo.jacobian_wheel_speeds(&pose, &counts, 0.01);
            (p, g, v)
        })
    });
    let mut drive =
        WheelSpeedLoop::new(&OmniGeometry::default(), &PidGains::default()).expect("default drive loop");
    c.bench_function("wheel-speed loop (setpoints + 3 PIDs)", |b| {
        b.iter(|| {
            let sp = drive.setpoints_from_world(black_box(0.4), &Vector3::new(0.1, 0.05, 0.0));
            drive.update(&sp, black_box(&Vector3::new(3.0, -1.0, -2.0)), 0.01)
        })
    });
}

fn quadrotor_step(c: &mut Criterion) {
    let mut ctrl = QuadrotorController::new(QuadrotorParams::default(), QuadrotorGains::default())
        .expect("default controller");
    let path = PathSpec::Circle {
        center: [0.0, 0.0, 1.5],
        radius_m: 1.0,
        speed_mps: 0.5,
        accel_mps2: None,
        start_angle_rad: 0.0,
        clockwise: false,
        laps: None,
        start_time_s: 0.0,
        heading_rad: 0.0,
        yaw_rate_rad_s: 0.0,
    };
    let state = QuadrotorState::at_rest(Vector3::new(0.9, 0.1, 1.4));
    c.bench_function("path sample + quadrotor cascade step", |b| {
        b.iter(|| {
            let sp = QuadrotorSetpoint::from(&path.sample(black_box(3.7)));
            ctrl.update(black_box(&state), &sp, 0.002)
        })
    });
}

criterion_group!(benches, odometry_step, quadrotor_step);
criterion_main!(benches);
