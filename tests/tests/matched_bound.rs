//! The matched-model bound (`matched_crlb_rms_m`, `sim::metrics::MatchedBound`): the posterior
//! bound with the process noise fitted to the run's own truth, on rt_circle (the world's seed).
//!
//! Measured (`mrl run worlds/rt_circle.toml --set localization.sigma_r=S`, seed 102): the fitted
//! noise is 1.0e-3 m/√s (the quadrotor follows its command closely), the matched bound 0.0205 m
//! 3D. With the world's sigma_R = 0.05 (Eq. 10.7) the estimators sit at 5.6-6.1x it (range EKF
//! 0.116 m, NEES 0.56): their process noise is some 200 times the motion's, so they pass each
//! fix through instead of averaging. Tuned towards the motion the ratio falls: sigma_R 0.005:
//! 2.8x (NEES 1.6); 0.001: 2.0x (NEES 3.4-3.7, about consistent); 0.0003: 1.7x (NEES 7.2-7.8,
//! overconfident). So a consistent filter sits at about 2x the matched bound, not in [1.0, 1.5]:
//! the motion about the command is not white (the quadrotor lags its command smoothly), and a
//! white noise fitted at the one-step horizon understates the drift over the ranges' window,
//! which makes the white-noise bound optimistic for this motion.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mrl_tests::{run, shipped};
use worlds::{Override, World};

fn rt_circle_with(sigma_r: &str) -> sim::metrics::Summary {
    let path = worlds::shipped_world_path("rt_circle.toml");
    let set = [Override::from_arg(&format!("localization.sigma_r={sigma_r}")).unwrap()];
    let world = World::from_file_with(&path, &set).unwrap();
    run(&world).unwrap().summary
}

#[test]
fn the_matched_bound_is_below_every_estimators_error_and_below_the_model_bound() {
    let summary = run(&shipped("rt_circle.toml").unwrap()).unwrap().summary;
    let (matched, model) = (summary.matched_crlb_rms_m.xyz, summary.crlb_rms_m.xyz);
    assert!(
        matched > 0.0 && matched < 0.25 * model,
        "matched bound {matched} m against the model's {model} m"
    );
    for (name, e) in &summary.estimators {
        let ratio = e.rmse_over_matched_crlb;
        assert!(
            ratio > 3.0,
            "{name}: RMSE / matched bound {ratio:.2} (measured 5.6-6.1 with sigma_R 0.05)"
        );
    }
}

#[test]
fn tuned_to_the_motion_the_filters_come_within_2_5x_of_the_matched_bound() {
    let summary = rt_circle_with("0.001");
    for (name, e) in &summary.estimators {
        let ratio = e.rmse_over_matched_crlb;
        assert!(
            (1.0..=2.5).contains(&ratio),
            "{name}: RMSE / matched bound {ratio:.3} with sigma_R 0.001 (measured 1.97-2.00)"
        );
    }
}
