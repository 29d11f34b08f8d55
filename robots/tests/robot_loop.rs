//! The robot's own loop on an ideal plant (each wheel turns at its setpoint): it follows its
//! reference on its odometry, its EKF predicts with the same odometry, and the contact wander's
//! process noise grows the EKF's covariance only while the wheels roll.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Vector3;
use robots::robot_ekf::RobotEkfConfig;
use robots::{
    ContactNoise, Encoder, EncoderParams, OmniGeometry, PathSpec, PidGains, Reference, RobotLoop,
    RobotLoopConfig, UmbCorrection,
};

const DT_S: f64 = 0.01;

fn config(contact_noise: Option<ContactNoise>) -> RobotLoopConfig {
    RobotLoopConfig {
        geometry: OmniGeometry::default(),
        encoder: EncoderParams::default(),
        umb_correction: UmbCorrection::default(),
        pid: PidGains::default(),
        ekf: RobotEkfConfig::default(),
        contact_noise,
    }
}

/// Runs the loop for `seconds` on a plant whose wheels turn exactly at the loop's setpoints.
fn drive(reference: Reference, contact_noise: Option<ContactNoise>, seconds: f64) -> RobotLoop {
    let mut robot = RobotLoop::new(&config(contact_noise), Vector3::zeros(), reference).unwrap();
    let params = EncoderParams::default();
    let mut encoders = [(); 3].map(|_| Encoder::new(&params, 0.0).unwrap());
    let mut angle_rad = [0.0; 3];
    for k in 0..(seconds / DT_S).round() as usize {
        let mut counts = [0; 3];
        for i in 0..3 {
            counts[i] = encoders[i].read(angle_rad[i]).unwrap();
        }
        let out = robot.tick(k as f64 * DT_S, DT_S, counts).unwrap();
        assert!(out.voltage_v.iter().all(|v| v.is_finite()), "{out:?}");
        for i in 0..3 {
            angle_rad[i] += out.wheel_setpoint_rad_s[i] * DT_S;
        }
    }
    robot
}

fn line() -> Reference {
    Reference::from(PathSpec::Line {
        start: [0.0, 0.0, 0.0],
        end: None,
        direction: Some([1.0, 0.0, 0.0]),
        speed_mps: 0.1,
        accel_mps2: None,
        start_time_s: 0.0,
        heading_rad: 0.0,
        yaw_rate_rad_s: 0.0,
    })
}

#[test]
fn the_loop_follows_a_line_on_its_odometry_and_its_ekf_predicts_the_same_pose() {
    let robot = drive(line(), None, 20.0);
    let odometry = robot.odometry_pose;
    // The reference is at x = 0.1 m/s * (20 s - one tick) when the last tick ran.
    let expected_x = 0.1 * (20.0 - DT_S);
    assert!(
        (odometry.x - expected_x).abs() < 0.005 && odometry.y.abs() < 0.005 && odometry.z.abs() < 0.01,
        "odometry {odometry:?}, reference x {expected_x}"
    );
    let ekf = robot.ekf.pose();
    assert!(
        (ekf - odometry).norm() < 1e-9,
        "ekf {ekf:?} odometry {odometry:?}"
    );
    let rolled: f64 = robot.encoder_rim_distance_m.iter().map(|d| d.abs()).sum();
    assert!(rolled > 1.0, "rim distance {:?}", robot.encoder_rim_distance_m);
}

#[test]
fn contact_noise_grows_the_covariance_only_while_the_wheels_roll() {
    let contact = Some(ContactNoise {
        radius_sigma: 0.018,
        correlation_length_m: 0.3,
    });
    let hold = || {
        Reference::from(PathSpec::Hold {
            position: [0.0, 0.0, 0.0],
            heading_rad: 0.0,
        })
    };
    let still_with = drive(hold(), contact, 5.0).ekf.covariance();
    let still_without = drive(hold(), None, 5.0).ekf.covariance();
    assert_eq!(still_with, still_without, "at rest the wander adds nothing");
    let moving_with = drive(line(), contact, 5.0).ekf.covariance()[(0, 0)];
    let moving_without = drive(line(), None, 5.0).ekf.covariance()[(0, 0)];
    assert!(
        moving_with > 1.5 * moving_without,
        "x variance with the wander {moving_with}, without {moving_without}"
    );
}
