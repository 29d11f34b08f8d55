//! linear_five (thesis Sec. 9.1, Fig. 9.3-9.5): the quadrotor flies a straight
//! line at 1 m/s past five static robots; the DOP-threshold policy (threshold 3,
//! order {1, 7, 10, 2, 4, 3, 8, 9, 6, 5}) should pass f123 -> f234 -> f345 and
//! the EKF errors stay within 0.1 m.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::OnceLock;

use mrl_tests::{Run, passes_in_order, shipped_run, triad_numbers};

/// f123, f234, f345 (Table 9.1 numbers).
const SEC_9_1_SEQUENCE: [usize; 3] = [1, 7, 10];
/// Fig. 9.5: "The errors in the EKF are within 0.1 m".
const EKF_RMSE_3D_MAX_M: f64 = 0.10;

fn linear_five() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    shipped_run(&RUN, "linear_five.toml")
}

#[test]
fn triad_sequence_passes_f123_f234_f345_in_order() {
    let summary = &linear_five().summary;
    let numbers = triad_numbers(summary);
    let switches: Vec<(f64, usize)> = summary.triads.iter().map(|s| (s.t_s, s.number)).collect();
    assert!(
        passes_in_order(&numbers, &SEC_9_1_SEQUENCE),
        "triad switches (t_s, number) {switches:?} do not pass {SEC_9_1_SEQUENCE:?} in order"
    );
}

/// On the world's seed 91, where its sigma_R was chosen. Over held-out seeds
/// (`tests/tests/claims.rs`) it holds on 48 of 50 (set A) and 44 of 50 (set B).
#[test]
fn ekf_rmse_3d_is_within_0_10_m() {
    let ekf = &linear_five().summary.estimators["ekf"];
    assert!(
        ekf.rmse_m.xyz <= EKF_RMSE_3D_MAX_M,
        "EKF 3D RMSE {:.3} m (x {:.3}, y {:.3}, z {:.3}), expected at most {EKF_RMSE_3D_MAX_M} m",
        ekf.rmse_m.xyz,
        ekf.rmse_m.x,
        ekf.rmse_m.y,
        ekf.rmse_m.z
    );
}
