//! Robot pose EKF (Eq. 4.24-4.34): consistency on a 10 minute square drive with LRF poses, yaw
//! wrap-around, covariance growth without LRF, and the closed-form update.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Matrix3, Vector3};
use robots::RobotsError;
use robots::robot_ekf::{LrfUpdate, OdometryInput, OdometryModel, OdometryStep, RobotEkf, RobotEkfConfig};
use robots::{EncoderParams, Odometry, OdometryNoise, OmniGeometry, UmbCorrection, wrap_angle};
use std::f64::consts::PI;

mod common;
use common::TestRng;

const DT: f64 = 0.01;
const ARM_M: f64 = 0.15;

/// Pure-kinematics omni robot of Eq. (4.8)-(4.9), (4.21): input = three rim speeds [m/s] and dt.
struct OmniEuler {
    /// G of Eq. (4.8): rim speeds -> body twist [v, v_n, psi_dot].
    g_wheels: Matrix3<f64>,
}

impl OmniEuler {
    fn new() -> Self {
        let s = 3f64.sqrt() / 3.0;
        let l3 = 1.0 / (3.0 * ARM_M);
        Self {
            g_wheels: Matrix3::new(0.0, -s, s, 2.0 / 3.0, -1.0 / 3.0, -1.0 / 3.0, l3, l3, l3),
        }
    }
    fn rim_speeds_for(&self, twist: &Vector3<f64>) -> Vector3<f64> {
        self.g_wheels.try_inverse().unwrap() * twist
    }
}

impl OdometryModel for OmniEuler {
    type Input = (Vector3<f64>, f64);
    fn odometry_step(&self, pose: &Vector3<f64>, input: &Self::Input) -> Result<OdometryStep, RobotsError> {
        let (rim, dt) = input;
        let twist = self.g_wheels * rim;
        let (s, c) = pose.z.sin_cos();
        let b = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        let mut g = Matrix3::identity();
        g[(0, 2)] = (-s * twist.x - c * twist.y) * dt;
        g[(1, 2)] = (c * twist.x - s * twist.y) * dt;
        Ok(OdometryStep {
            pose: pose + b * twist * *dt,
            g,
            v: b * self.g_wheels * *dt,
        })
    }
}

fn wheel_sigma() -> Vector3<f64> {
    let s = RobotEkfConfig::default().wheel_speed_sigma_mps;
    Vector3::new(s[0], s[1], s[2])
}

/// Body twist of the square drive at time `t`: 2 m sides at 0.1 m/s, then a 90 deg turn in place.
fn square_twist(t: f64) -> Vector3<f64> {
    let side_s = 20.0;
    let turn_s = 4.0;
    let phase = t % (side_s + turn_s);
    if phase < side_s {
        Vector3::new(0.1, 0.0, 0.0)
    } else {
        Vector3::new(0.0, 0.0, (PI / 2.0) / turn_s)
    }
}

fn error(truth: &Vector3<f64>, est: &Vector3<f64>) -> Vector3<f64> {
    let mut e = est - truth;
    e.z = wrap_angle(e.z);
    e
}

/// Per-component 3-sigma test and NEES.
fn within_3_sigma(e: &Vector3<f64>, cov: &Matrix3<f64>) -> bool {
    (0..3).all(|i| e[i].abs() <= 3.0 * cov[(i, i)].sqrt())
}

fn nees(e: &Vector3<f64>, cov: &Matrix3<f64>) -> f64 {
    e.dot(&(cov.try_inverse().unwrap() * e))
}

#[test]
fn square_drive_with_lrf_is_consistent_and_beats_odometry_after_10_min() {
    let model = OmniEuler::new();
    let sigma_w = wheel_sigma();
    // LRF pose noise with correlation between x and y and between y and yaw.
    let q_r = Matrix3::new(4e-4, 1e-4, 0.0, 1e-4, 2.5e-4, 2e-5, 0.0, 2e-5, 1e-4);
    let q_r_chol = q_r.cholesky().unwrap().l();
    let start = Vector3::new(1.0, -0.5, 0.3);
    let mut ekf = RobotEkf::new(RobotEkfConfig::default(), start).unwrap();
    let mut odo = RobotEkf::new(
        RobotEkfConfig {
            lrf_enabled: false,
            ..RobotEkfConfig::default()
        },
        start,
    )
    .unwrap();
    let mut rng = TestRng::new(42);
    // The true pose starts inside the initial covariance.
    let init_sigma = RobotEkfConfig::default().initial_pose_sigma;
    let mut truth =
        start + Vector3::new(init_sigma[0], init_sigma[1], init_sigma[2]).component_mul(&rng.normal3());
    let steps = 60_000; // 10 minutes at 100 Hz
    let (mut ok_ekf, mut ok_odo, mut nees_sum, mut gated, mut min_eig) =
        (0usize, 0usize, 0.0, 0, f64::INFINITY);
    let (mut ekf_sq, mut odo_sq, mut tail) = (0.0, 0.0, 0usize);
    for k in 0..steps {
        let t = k as f64 * DT;
        let rim_true = model.rim_speeds_for(&square_twist(t));
        truth = model.odometry_step(&truth, &(rim_true, DT)).unwrap().pose;
        truth.z = wrap_angle(truth.z);
        let rim_measured = rim_true + sigma_w.component_mul(&rng.normal3());
        ekf.predict_with(&model, &(rim_measured, DT)).unwrap();
        odo.predict_with(&model, &(rim_measured, DT)).unwrap();
        if k % 10 == 9 {
            let mut z = truth + q_r_chol * rng.normal3();
            z.z = wrap_angle(z.z);
            match ekf.update_lrf(&z, &q_r).unwrap() {
                LrfUpdate::Applied { .. } => {}
                LrfUpdate::Gated { .. } => gated += 1,
                LrfUpdate::Disabled => panic!("LRF update disabled"),
            }
            assert_eq!(odo.update_lrf(&z, &q_r).unwrap(), LrfUpdate::Disabled);
        }
        let e = error(&truth, &ekf.pose());
        let e_odo = error(&truth, &odo.pose());
        ok_ekf += usize::from(within_3_sigma(&e, &ekf.covariance()));
        ok_odo += usize::from(within_3_sigma(&e_odo, &odo.covariance()));
        nees_sum += nees(&e, &ekf.covariance());
        min_eig = min_eig.min(ekf.covariance().symmetric_eigenvalues().min());
        if k >= steps - 6000 {
            ekf_sq += e.xy().norm_squared();
            odo_sq += e_odo.xy().norm_squared();
            tail += 1;
        }
    }
    let frac_ekf = ok_ekf as f64 / steps as f64;
    let frac_odo = ok_odo as f64 / steps as f64;
    let mean_nees = nees_sum / steps as f64;
    let rms_ekf = (ekf_sq / tail as f64).sqrt();
    let rms_odo = (odo_sq / tail as f64).sqrt();
    let sigma_odo = odo.position_covariance_xyz().trace().sqrt();
    let sigma_ekf = ekf.position_covariance_xyz().trace().sqrt();
    println!(
        "EKF: {:.2} % of steps within 3 sigma, mean NEES {mean_nees:.3} (3 expected), {gated} gated, min eig {min_eig:e}",
        100.0 * frac_ekf
    );
    println!("odometry alone: {:.2} % within 3 sigma", 100.0 * frac_odo);
    println!(
        "last minute RMS position error: EKF {rms_ekf:.4} m, odometry {rms_odo:.4} m; final sigma EKF {sigma_ekf:.4} m, odometry {sigma_odo:.4} m"
    );
    assert!(
        frac_ekf >= 0.97,
        "EKF within 3 sigma on {frac_ekf} of steps, expected >= 0.97"
    );
    assert!(
        (2.5..=3.5).contains(&mean_nees),
        "mean NEES {mean_nees}, expected about 3"
    );
    assert!(min_eig > 0.0, "covariance lost positive definiteness: {min_eig}");
    assert!(
        rms_ekf < 0.2 * rms_odo,
        "EKF RMS error {rms_ekf} m should be < 0.2 x odometry {rms_odo} m"
    );
    assert!(
        sigma_ekf < 0.2 * sigma_odo,
        "EKF sigma {sigma_ekf} m should be < 0.2 x odometry sigma {sigma_odo} m"
    );
}

#[test]
fn yaw_crossing_pi_does_not_jump() {
    let model = OmniEuler::new();
    let sigma_w = wheel_sigma();
    let q_r = Matrix3::from_diagonal(&Vector3::new(4e-4, 4e-4, 1e-4));
    let q_r_chol = q_r.cholesky().unwrap().l();
    let start = Vector3::new(0.0, 0.0, 3.0);
    let mut ekf = RobotEkf::new(RobotEkfConfig::default(), start).unwrap();
    let mut truth = start;
    let mut rng = TestRng::new(8);
    let twist = Vector3::new(0.05, 0.02, 0.6); // spins through +-pi every ~10 s
    let rim_true = model.rim_speeds_for(&twist);
    let (mut max_err, mut max_correction, mut opposite_sides) = (0.0_f64, 0.0_f64, 0);
    for k in 0..6000 {
        truth = model.odometry_step(&truth, &(rim_true, DT)).unwrap().pose;
        truth.z = wrap_angle(truth.z);
        let rim_measured = rim_true + sigma_w.component_mul(&rng.normal3());
        ekf.predict_with(&model, &(rim_measured, DT)).unwrap();
        if k % 10 == 9 {
            let mut z = truth + q_r_chol * rng.normal3();
            z.z = wrap_angle(z.z);
            let before = ekf.pose().z;
            if (before > 0.0) != (z.z > 0.0) && before.abs() > 3.0 {
                opposite_sides += 1;
            }
            ekf.update_lrf(&z, &q_r).unwrap();
            max_correction = max_correction.max(wrap_angle(ekf.pose().z - before).abs());
        }
        let yaw = ekf.pose().z;
        assert!(yaw > -PI && yaw <= PI, "yaw {yaw} outside (-pi, pi]");
        max_err = max_err.max(error(&truth, &ekf.pose()).z.abs());
    }
    println!(
        "max yaw error {max_err:.4} rad, max yaw correction {max_correction:.4} rad, {opposite_sides} updates across +-pi"
    );
    assert!(
        opposite_sides > 0,
        "the test never had estimate and measurement on opposite sides of pi"
    );
    assert!(max_err < 0.05, "yaw error {max_err} rad, expected < 0.05");
    assert!(
        max_correction < 0.05,
        "yaw correction {max_correction} rad, expected < 0.05"
    );
}

#[test]
fn update_across_pi_averages_on_the_circle() {
    let config = RobotEkfConfig::default();
    let cov = Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.01));
    let mut ekf = RobotEkf::with_covariance(config, Vector3::new(0.0, 0.0, PI - 0.02), cov).unwrap();
    let outcome = ekf.update_lrf(&Vector3::new(0.0, 0.0, -PI + 0.02), &cov).unwrap();
    let yaw = ekf.pose().z;
    println!("{outcome:?}, yaw {yaw}");
    assert!(matches!(outcome, LrfUpdate::Applied { .. }));
    assert!(wrap_angle(yaw - PI).abs() < 1e-9, "yaw {yaw}, expected +-pi");
}

#[test]
fn covariance_grows_monotonically_with_lrf_disabled() {
    let model = OmniEuler::new();
    let config = RobotEkfConfig {
        lrf_enabled: false,
        ..RobotEkfConfig::default()
    };
    let mut ekf = RobotEkf::new(config, Vector3::new(0.0, 0.0, 0.0)).unwrap();
    let initial = ekf.covariance();
    let mut prev = initial;
    for k in 0..30_000 {
        let rim = model.rim_speeds_for(&square_twist(k as f64 * DT));
        ekf.predict_with(&model, &(rim, DT)).unwrap();
        if k % 10 == 9 {
            let before = (ekf.pose(), ekf.covariance());
            let outcome = ekf
                .update_lrf(&Vector3::new(0.0, 0.0, 0.0), &Matrix3::identity())
                .unwrap();
            assert_eq!(outcome, LrfUpdate::Disabled);
            assert_eq!(
                (ekf.pose(), ekf.covariance()),
                before,
                "disabled update changed the state"
            );
        }
        let c = ekf.covariance();
        // det(G S G^T + V M V^T) > det(S) since det G = 1; the yaw variance cannot shrink. (The x or y
        // variance alone may shrink briefly when the robot drives back, undoing a yaw-induced error.)
        assert!(
            c.determinant() > prev.determinant(),
            "step {k}: det {} <= {}",
            c.determinant(),
            prev.determinant()
        );
        assert!(c[(2, 2)] >= prev[(2, 2)], "step {k}: yaw variance shrank");
        prev = c;
    }
    let c = ekf.covariance();
    println!(
        "initial diag {:?}, after 5 min {:?}",
        initial.diagonal(),
        c.diagonal()
    );
    for i in 0..3 {
        assert!(
            c[(i, i)] > 4.0 * initial[(i, i)],
            "axis {i}: {} vs initial {}",
            c[(i, i)],
            initial[(i, i)]
        );
    }
}

/// Gain with the inverse, not the transpose of Eq. (4.26): for diagonal covariances each axis is the
/// scalar Kalman update.
#[test]
fn lrf_update_matches_the_closed_form() {
    let prior = Vector3::new(0.01_f64, 0.04, 0.0025);
    let q = Vector3::new(0.01_f64, 0.01, 0.01);
    let mut ekf = RobotEkf::with_covariance(
        RobotEkfConfig::default(),
        Vector3::new(1.0, 2.0, 0.5),
        Matrix3::from_diagonal(&prior),
    )
    .unwrap();
    let z = Vector3::new(1.1, 1.9, 0.45);
    ekf.update_lrf(&z, &Matrix3::from_diagonal(&q)).unwrap();
    let start = [1.0, 2.0, 0.5];
    for i in 0..3 {
        let k = prior[i] / (prior[i] + q[i]);
        let mean = start[i] + k * (z[i] - start[i]);
        let var = prior[i] * q[i] / (prior[i] + q[i]);
        assert!(
            (ekf.pose()[i] - mean).abs() < 1e-12,
            "axis {i}: mean {} vs {mean}",
            ekf.pose()[i]
        );
        assert!(
            (ekf.covariance()[(i, i)] - var).abs() < 1e-15,
            "axis {i}: var {} vs {var}",
            ekf.covariance()[(i, i)]
        );
    }
}

#[test]
fn odometry_pose_update_is_off_by_default_and_uses_q_n_when_on() {
    let cov = Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.01));
    let mut ekf = RobotEkf::with_covariance(RobotEkfConfig::default(), Vector3::zeros(), cov).unwrap();
    assert_eq!(
        ekf.update_odometry_pose(&Vector3::new(0.1, 0.0, 0.0)).unwrap(),
        LrfUpdate::Disabled
    );
    assert_eq!(ekf.pose(), Vector3::zeros());
    let config = RobotEkfConfig {
        fuse_odometry_pose: true,
        ..RobotEkfConfig::default()
    };
    let mut ekf = RobotEkf::with_covariance(config, Vector3::zeros(), cov).unwrap();
    ekf.update_odometry_pose(&Vector3::new(0.1, 0.0, 0.0)).unwrap();
    let qn = 0.095_f64 * 0.095; // Eq. (4.23)
    let expected = 0.1 * 0.01 / (0.01 + qn);
    assert!(
        (ekf.pose().x - expected).abs() < 1e-12,
        "x {} vs {expected}",
        ekf.pose().x
    );
}

#[test]
fn outliers_are_gated_and_bad_covariances_rejected() {
    let mut ekf = RobotEkf::new(RobotEkfConfig::default(), Vector3::new(0.0, 0.0, 0.0)).unwrap();
    let before = (ekf.pose(), ekf.covariance());
    let small = Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 1e-4));
    let outcome = ekf.update_lrf(&Vector3::new(1.0, 0.0, 0.0), &small).unwrap();
    assert!(
        matches!(outcome, LrfUpdate::Gated { nis } if nis > 16.27),
        "{outcome:?}"
    );
    assert_eq!((ekf.pose(), ekf.covariance()), before);
    let indefinite = Matrix3::from_diagonal(&Vector3::new(1e-4, -1e-4, 1e-4));
    assert!(matches!(
        ekf.update_lrf(&Vector3::zeros(), &indefinite),
        Err(RobotsError::NotPositiveDefinite { .. })
    ));
    let mut nan = small;
    nan[(0, 1)] = f64::NAN;
    assert!(ekf.update_lrf(&Vector3::zeros(), &nan).is_err());
    assert!(ekf.update_lrf(&Vector3::new(f64::NAN, 0.0, 0.0), &small).is_err());
    assert_eq!((ekf.pose(), ekf.covariance()), before);
    // An indefinite input covariance M_t is refused at the prediction, the belief unchanged.
    let step = OdometryStep {
        pose: Vector3::new(0.01, 0.0, 0.0),
        g: Matrix3::identity(),
        v: Matrix3::identity() * 0.01,
    };
    assert!(matches!(
        ekf.predict_with_input_covariance(&step, &-Matrix3::identity()),
        Err(RobotsError::NotPositiveDefinite { .. })
    ));
    assert_eq!((ekf.pose(), ekf.covariance()), before);
}

#[test]
fn position_covariance_xyz_is_the_xy_block_with_zero_z() {
    let cov = Matrix3::new(0.04, 0.01, 0.002, 0.01, 0.09, 0.003, 0.002, 0.003, 0.01);
    let ekf = RobotEkf::with_covariance(RobotEkfConfig::default(), Vector3::zeros(), cov).unwrap();
    let p = ekf.position_covariance_xyz();
    let expected = Matrix3::new(0.04, 0.01, 0.0, 0.01, 0.09, 0.0, 0.0, 0.0, 0.0);
    assert_eq!(p, expected);
}

#[test]
fn wrap_angle_maps_to_half_open_interval() {
    for (a, expected) in [
        (PI, PI),
        (-PI, PI),
        (3.0 * PI, PI),
        (0.5, 0.5),
        (-0.5, -0.5),
        (2.0 * PI + 0.25, 0.25),
        (-7.0, -7.0 + 2.0 * PI),
    ] {
        let w = wrap_angle(a);
        assert!(
            (w - expected).abs() < 1e-12,
            "wrap({a}) = {w}, expected {expected}"
        );
    }
}

/// The crate's `Odometry` plugs in as the model: the prediction is its step, and the covariance is
/// `G Sigma G^T + V R^n V^T` with its Jacobians.
#[test]
fn predicts_with_the_crate_odometry_model() {
    let odometry = Odometry::new(
        &OmniGeometry::default(),
        &EncoderParams::default(),
        &UmbCorrection::default(),
    )
    .unwrap();
    let noise = OdometryNoise::default();
    let pose = Vector3::new(0.5, -0.2, 2.0);
    let cov = Matrix3::new(1e-4, 2e-5, 1e-5, 2e-5, 2e-4, -1e-5, 1e-5, -1e-5, 5e-5);
    let mut ekf = RobotEkf::with_covariance(RobotEkfConfig::with_odometry_noise(&noise), pose, cov).unwrap();
    let input = OdometryInput {
        delta_counts: Vector3::new(12.0, -30.0, 17.0),
        dt_s: 0.01,
    };
    ekf.predict_with(&odometry, &input).unwrap();
    let expected_pose = odometry.step(&pose, &input.delta_counts);
    let g = odometry.jacobian_pose(&pose, &input.delta_counts);
    let v = odometry
        .jacobian_wheel_speeds(&pose, &input.delta_counts, 0.01)
        .unwrap();
    let expected_cov = g * cov * g.transpose() + noise.process_covariance(&v);
    println!("pose {:?} vs {expected_pose:?}", ekf.pose());
    assert!((ekf.pose() - expected_pose).norm() < 1e-12);
    assert!(
        (ekf.covariance() - expected_cov).amax() < 1e-15,
        "{} vs {expected_cov}",
        ekf.covariance()
    );
    assert!(
        ekf.predict_with(&odometry, &OdometryInput { dt_s: 0.0, ..input })
            .is_err()
    );
}

/// A straight-corridor scan match (huge variance along the corridor) corrects only the across and yaw
/// components: the along-corridor variance of the filter is left as it was.
#[test]
fn corridor_scan_match_leaves_the_along_corridor_variance_alone() {
    let prior = Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.001));
    let mut ekf =
        RobotEkf::with_covariance(RobotEkfConfig::default(), Vector3::new(2.0, 0.1, 0.2), prior).unwrap();
    let scan_match = robots::scan_match::ScanMatch {
        pose: Vector3::new(2.0, 0.12, 0.21),
        covariance: Matrix3::new(1e4, 0.0, 0.0, 0.0, 2.6e-7, -1.0e-7, 0.0, -1.0e-7, 1.1e-7),
        inliers: 600,
        rms_residual_m: 0.009,
        iterations: 8,
    };
    ekf.update_scan_match(&scan_match).unwrap();
    let c = ekf.covariance();
    println!(
        "after the corridor match: diag {:?}, pose {:?}",
        c.diagonal(),
        ekf.pose()
    );
    assert!(
        c[(0, 0)] > 0.99 * prior[(0, 0)],
        "var_x {} shrank from {}",
        c[(0, 0)],
        prior[(0, 0)]
    );
    assert!(c[(1, 1)] < 1e-6, "var_y {} should drop to the match's", c[(1, 1)]);
    assert!((ekf.pose().y - 0.12).abs() < 1e-4, "y {}", ekf.pose().y);
}

/// A singular LRF covariance (an exactly known yaw, say) is a valid measurement: the update is
/// made and pins that component; an indefinite one is refused with a typed error.
#[test]
fn singular_lrf_covariance_is_fused_and_an_indefinite_one_refused() {
    let start = Vector3::new(1.0, 2.0, 0.3);
    let mut ekf = RobotEkf::new(RobotEkfConfig::default(), start).unwrap();
    let before = ekf.covariance();
    let z = Vector3::new(1.01, 1.99, 0.31);
    let singular = Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 0.0));
    let outcome = ekf.update_lrf(&z, &singular).unwrap();
    assert!(matches!(outcome, LrfUpdate::Applied { .. }), "{outcome:?}");
    let after = ekf.covariance();
    println!(
        "yaw variance {:e} -> {:e}, yaw {}",
        before[(2, 2)],
        after[(2, 2)],
        ekf.pose().z
    );
    assert!(after[(2, 2)].abs() < 1e-12, "yaw variance {:e}", after[(2, 2)]);
    assert!((ekf.pose().z - 0.31).abs() < 1e-9, "yaw {}", ekf.pose().z);
    assert!(after[(0, 0)] < before[(0, 0)] && after[(0, 0)] > 0.0);
    let indefinite = Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, -1e-4));
    assert!(matches!(
        ekf.update_lrf(&z, &indefinite),
        Err(RobotsError::NotPositiveDefinite { .. })
    ));
}

/// Eq. (4.32)-(4.34) stack `p^n` and `p^r` into one update with `C = [I; I]` and a block-diagonal
/// `Q`; the filter makes them one after the other. For a linear measurement the two are the same
/// posterior: over 200 random beliefs and measurements they agree to rounding.
#[test]
fn sequential_pose_updates_equal_the_stacked_update_of_eq_4_32() {
    use nalgebra::{SMatrix, SVector};
    let mut rng = TestRng::new(11);
    let mut r = |a: f64, b: f64| a + (b - a) * rng.uniform();
    let config = RobotEkfConfig {
        gate_chi2: f64::INFINITY,
        fuse_odometry_pose: true,
        ..RobotEkfConfig::default()
    };
    let q_n = Matrix3::from_diagonal(&Vector3::new(0.095f64.powi(2), 0.095f64.powi(2), 0.06f64.powi(2)));
    let (mut worst, mut worst_asym) = (0.0f64, 0.0f64);
    for _ in 0..200 {
        let a = Matrix3::from_fn(|_, _| r(-0.1, 0.1));
        let sigma = a * a.transpose() + Matrix3::identity() * 1e-4;
        let b = Matrix3::from_fn(|_, _| r(-0.1, 0.1));
        let q_r = b * b.transpose() + Matrix3::identity() * 1e-4;
        let mu = Vector3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-PI, PI));
        let z_n = mu + Vector3::new(r(-0.1, 0.1), r(-0.1, 0.1), r(-0.1, 0.1));
        let z_r = mu + Vector3::new(r(-0.1, 0.1), r(-0.1, 0.1), r(-0.1, 0.1));
        let mut ekf = RobotEkf::with_covariance(config.clone(), mu, sigma).unwrap();
        ekf.update_odometry_pose(&z_n).unwrap();
        ekf.update_lrf(&z_r, &q_r).unwrap();

        let mut c = SMatrix::<f64, 6, 3>::zeros();
        c.fixed_view_mut::<3, 3>(0, 0).copy_from(&Matrix3::identity());
        c.fixed_view_mut::<3, 3>(3, 0).copy_from(&Matrix3::identity());
        let mut q = SMatrix::<f64, 6, 6>::zeros();
        q.fixed_view_mut::<3, 3>(0, 0).copy_from(&q_n);
        q.fixed_view_mut::<3, 3>(3, 3).copy_from(&q_r);
        let s = c * sigma * c.transpose() + q;
        let gain = sigma * c.transpose() * s.try_inverse().unwrap();
        let mut y = SVector::<f64, 6>::zeros();
        for i in 0..3 {
            y[i] = z_n[i] - mu[i];
            y[i + 3] = z_r[i] - mu[i];
        }
        y[2] = wrap_angle(y[2]);
        y[5] = wrap_angle(y[5]);
        let mut pose = mu + gain * y;
        pose.z = wrap_angle(pose.z);
        let cov = (Matrix3::identity() - gain * c) * sigma;
        let mut d = ekf.pose() - pose;
        d.z = wrap_angle(d.z);
        worst = worst.max(d.amax()).max((ekf.covariance() - cov).amax());
        worst_asym = worst_asym.max((ekf.covariance() - ekf.covariance().transpose()).amax());
    }
    println!("sequential vs stacked: worst difference {worst:e}, asymmetry {worst_asym:e}");
    assert!(worst < 1e-12, "worst difference {worst:e}");
    assert!(worst_asym == 0.0, "asymmetry {worst_asym:e}");
}

/// The EKF's process noise (Eq. 4.29-4.30 with `V M V^T`, white rim-speed noise of
/// `wheel_speed_sigma_mps`) against a Monte Carlo of the odometry itself: 2000 runs of 500 steps
/// of a curved drive, each wheel's rim speed perturbed by its sigma every step. The predicted
/// covariance matches the spread of the end poses (variance ratios within 12 %, about 4 sigma of
/// the sampling error of 2000 runs; the x-yaw correlation within 0.05).
#[test]
fn predicted_covariance_matches_a_monte_carlo_of_noisy_wheel_speeds() {
    let odo = Odometry::new(
        &OmniGeometry::default(),
        &EncoderParams::default(),
        &UmbCorrection::default(),
    )
    .unwrap();
    let config = RobotEkfConfig::default();
    let sigma = config.wheel_speed_sigma_mps;
    let (dt, steps, runs) = (0.01, 500, 2000);
    let rim = odo
        .kinematics()
        .rim_from_local(&(Vector3::new(0.2, 0.05, 0.5) * dt))
        / dt;
    let m_per_count = *odo.m_per_count();
    let start = Vector3::new(0.0, 0.0, 0.3);
    let counts = (rim * dt).component_div(&m_per_count);
    let mut ekf = RobotEkf::with_covariance(config, start, Matrix3::identity() * 1e-30).unwrap();
    for _ in 0..steps {
        ekf.predict_with(
            &odo,
            &OdometryInput {
                delta_counts: counts,
                dt_s: dt,
            },
        )
        .unwrap();
    }
    let mut rng = TestRng::new(7);
    let ends: Vec<Vector3<f64>> = (0..runs)
        .map(|_| {
            let mut p = start;
            for _ in 0..steps {
                let noisy = rim
                    + Vector3::new(
                        sigma[0] * rng.normal(),
                        sigma[1] * rng.normal(),
                        sigma[2] * rng.normal(),
                    );
                p = odo.step(&p, &(noisy * dt).component_div(&m_per_count));
            }
            p
        })
        .collect();
    let mean: Vector3<f64> = ends.iter().sum::<Vector3<f64>>() / runs as f64;
    let mc = ends
        .iter()
        .map(|p| (p - mean) * (p - mean).transpose())
        .sum::<Matrix3<f64>>()
        / (runs - 1) as f64;
    let cov = ekf.covariance();
    for i in 0..3 {
        let ratio = mc[(i, i)] / cov[(i, i)];
        println!(
            "axis {i}: MC {:e}, EKF {:e}, ratio {ratio:.3}",
            mc[(i, i)],
            cov[(i, i)]
        );
        assert!(
            (0.88..=1.12).contains(&ratio),
            "axis {i}: MC/EKF variance {ratio}"
        );
    }
    let corr = |m: &Matrix3<f64>| m[(0, 2)] / (m[(0, 0)] * m[(2, 2)]).sqrt();
    println!("x-yaw correlation: MC {:.3}, EKF {:.3}", corr(&mc), corr(&cov));
    assert!((corr(&mc) - corr(&cov)).abs() < 0.05);
}
