//! circle_moving (thesis Sec. 9.2, Fig. 9.8-9.10): the quadrotor circles a
//! five-robot formation three times while the formation drives along x; the
//! DOP-threshold policy with the order {4, 6, 3, 1} picks the triads, and "the
//! formation selected is repeated each time the UAV makes a turn".
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::OnceLock;

use mrl_tests::{Run, shipped_run, trackings, triads_during};

/// One lap of the world's UAV path (its header: 25 s a lap, three laps from t = 0).
const LAP_S: f64 = 25.0;
/// The world's triad order (Table 9.1 numbers f134, f145, f125, f123).
const ORDER: [usize; 4] = [4, 6, 3, 1];

fn circle_moving() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    shipped_run(&RUN, "circle_moving.toml")
}

#[test]
fn triad_sequence_of_lap_2_equals_that_of_lap_3() {
    let switches = &circle_moving().summary.triads;
    let lap2 = triads_during(switches, LAP_S, 2.0 * LAP_S);
    let lap3 = triads_during(switches, 2.0 * LAP_S, 3.0 * LAP_S);
    // The comparison only means something if the laps cycle through the order.
    for number in ORDER {
        assert!(
            lap2.contains(&number) && lap3.contains(&number),
            "triad {number} of the order {ORDER:?} missing: lap 2 {lap2:?}, lap 3 {lap3:?}"
        );
    }
    assert_eq!(
        lap2, lap3,
        "lap 2 triads {lap2:?} differ from lap 3 triads {lap3:?}"
    );
}

/// Issue 5's claim: every estimator's 3D error stays within 0.5 m after initialisation. It
/// holds on this seed (92) with the world's `sigma_R = 0.0125`, the value at which the EKF's mean
/// NEES over the fitting seeds 1-20 is closest to its 3 degrees of freedom (the world header
/// gives the sweep): max errors 0.460 / 0.459 / 0.442 m, NEES 3.50 / 3.51 / 3.60 for EKF / PF /
/// range EKF. Over held-out seeds it holds for the fix-level filters on 31-33 of 50 only
/// (tests/tests/claims.rs). With the thesis' Ch. 10 value
/// 0.05 the filters are under-confident (NEES 1.28) and follow every fix, and the largest
/// errors are 0.58 m (EKF, PF) and 0.62 m (range EKF). Why the fixes are that noisy (measured
/// with seed 92, 2341 ranges, 462 fixes, every MRL step's ranges, stations and truth):
///
/// * The geometry, not the node, sets the fix error. The UAV flies 2 m out from robot 1 and
///   1.8 m above the cameras, with the triad's other two robots 1 m from the hub: the lines of
///   sight are nearly parallel (|det U| 0.10-0.12, DOP 2.1-2.3) and a range error of the hub
///   moves the fix 4.7x as far (the others 3.0-3.5x). With the 0.05 m ranges alone (true
///   stations) a fix has 0.30 m 3D rms error on every part of the circle, measured 0.304 m; with
///   the drifting robot poses 0.352 m. The alignment of the 5-7 Hz ranges adds 0.012 m rms
///   (motion compensation of ranges up to 0.15 s old); no fix was gated, no triad switch
///   coincides with a large error.
/// * The simulated UAV leaves its commanded velocity `u_t` by 0.069 m/s rms (0.7 mm a 10 ms
///   step), far less than `sigma_R = 0.05` a step assumes; with that value the largest error,
///   0.58 m at 20.09 s, follows two fixes whose hub range was 2.3 and 2.8 sigma short.
/// * The range-level EKF is also limited by the odometry-only robots' drift (poses off by up to
///   0.145 m late in the run, within 1.2-1.5 sigma of their own covariances).
/// * Other seeds (`mrl run worlds/circle_moving.toml --seed N`): the claim holds on seeds 1, 2,
///   3 and 5 (largest error 0.43-0.49 m) and not on seed 4, where the EKF and PF reach 0.52 and
///   0.54 m for a moment at 72 s (DOP 2.3). Seed 1 held only once the initial state took in the
///   other robots' ranges (its first fix alone was 0.58 m off).
/// * Over held-out seeds (`tests/tests/claims.rs`, `worlds/sweeps/claims_circle_moving.toml`) the
///   EKF and the PF stay within 0.5 m on 30 of 50 (set A) and 18-19 of 50 (set B) seeds, the
///   range EKF on 49 of 50 in both: this test states the world's own seed only.
#[test]
fn every_estimator_tracks_the_whole_run() {
    let run = circle_moving();
    for (name, t) in trackings(run) {
        assert!(t.whole_run(), "{name}: {t}");
    }
}
