//! rt_circle (thesis Sec. 10.2, Fig. 10.4-10.7): three robots drive a 1 m
//! radius circle at 0.1 m/s with the quadrotor above them; EKF and PF track it
//! (the thesis' real robots: within 0.25 m).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::OnceLock;

use mrl_tests::{Run, run, shipped, shipped_run, summary_json_without_wall_clock, trackings};

/// EKF and PF 3D RMSE bound (m).
const FIX_FILTER_RMSE_3D_MAX_M: f64 = 0.15;
/// The range-level EKF's 3D RMSE may exceed the posterior bound by this factor.
const RANGE_EKF_OVER_CRLB_MAX: f64 = 1.3;
/// With the quadrotor flying on the estimate, its RMS distance from its path (m).
const UAV_PATH_RMSE_MAX_M: f64 = 0.3;

fn rt_circle() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    shipped_run(&RUN, "rt_circle.toml")
}

#[test]
fn every_estimator_tracks_the_whole_run() {
    let run = rt_circle();
    let all = trackings(run);
    assert_eq!(all.len(), 3, "estimators {:?}", all.keys().collect::<Vec<_>>());
    for (name, t) in all {
        assert!(t.whole_run(), "{name}: {t}");
    }
}

/// 0.125 m on the world's seed 102. Other seeds (`mrl run worlds/rt_circle.toml --seed N`): 0.156,
/// 0.147, 0.149, 0.142, 0.131 m for seeds 1-5, so the bound holds on four of five with little
/// margin: with Eq. (10.7)'s sigma_R the filters pass each fix through, and this is the fixes'
/// own error from 0.05 m ranges (the thesis' real robots: within 0.25 m). Over held-out seeds
/// (`tests/tests/claims.rs`) it holds on 31 of 50 (set A) and 24 of 50 (set B): this test states
/// the world's own seed only.
#[test]
fn ekf_and_pf_rmse_3d_are_at_most_0_15_m() {
    let estimators = &rt_circle().summary.estimators;
    for name in ["ekf", "pf"] {
        let rmse = estimators[name].rmse_m;
        assert!(
            rmse.xyz <= FIX_FILTER_RMSE_3D_MAX_M,
            "{name} 3D RMSE {:.3} m (x {:.3}, y {:.3}, z {:.3}), expected at most {FIX_FILTER_RMSE_3D_MAX_M} m",
            rmse.xyz,
            rmse.x,
            rmse.y,
            rmse.z
        );
    }
}

/// The bound is computed with the estimators' process noise (Eq. 10.7's sigma_R, as the issue
/// defines it), which the simulated quadrotor's motion is far calmer than: the range EKF sits at
/// 0.36x of it on the world's seed and 0.38-0.47x on seeds 1-5, so this check has about 3x slack
/// (README, "summary.json").
#[test]
fn range_ekf_is_within_1_3_times_the_crlb() {
    let summary = &rt_circle().summary;
    let rmse = summary.estimators["range_ekf"].rmse_m.xyz;
    let crlb = summary.crlb_rms_m.xyz;
    assert!(
        crlb.is_finite() && rmse <= RANGE_EKF_OVER_CRLB_MAX * crlb,
        "range EKF 3D RMSE {rmse:.3} m, CRLB {crlb:.3} m: ratio {:.3}, expected at most {RANGE_EKF_OVER_CRLB_MAX}",
        rmse / crlb
    );
}

#[test]
fn quadrotor_flying_on_the_estimate_stays_within_0_3_m_of_its_path() {
    let mut world = shipped("rt_circle.toml").unwrap();
    world.quadrotor.as_mut().unwrap().feedback = worlds::Feedback::Estimate;
    let run = run(&world).unwrap();
    eprintln!("rt_circle on estimate feedback:\n{}", run.summary.table());
    let path_rmse = run.summary.uav.path_rmse_m.unwrap();
    assert!(
        path_rmse < UAV_PATH_RMSE_MAX_M,
        "UAV path RMSE on estimate feedback {path_rmse:.3} m (EKF 3D RMSE {:.3} m, lost at {:?} s), \
         expected under {UAV_PATH_RMSE_MAX_M} m",
        run.summary.estimators["ekf"].rmse_m.xyz,
        run.summary.estimators["ekf"].lost_at_s
    );
}

#[test]
fn same_seed_gives_identical_summary() {
    let world = shipped("rt_circle.toml").unwrap();
    let first = summary_json_without_wall_clock(&rt_circle().summary).unwrap();
    let second = summary_json_without_wall_clock(&run(&world).unwrap().summary).unwrap();
    assert!(
        first == second,
        "two runs of seed {} differ:\n{first}\n---\n{second}",
        world.settings.seed
    );
}

#[test]
fn another_seed_gives_another_summary() {
    // The determinism test above would pass trivially if the seed did not reach the run.
    let mut world = shipped("rt_circle.toml").unwrap();
    world.settings.seed += 1;
    // The estimators' statistics, not the summary (which names the seed).
    let first = serde_json::to_string(&rt_circle().summary.estimators).unwrap();
    let other = serde_json::to_string(&run(&world).unwrap().summary.estimators).unwrap();
    assert!(
        first != other,
        "seeds {} and {} gave the same estimator statistics {first}",
        world.settings.seed - 1,
        world.settings.seed
    );
}
