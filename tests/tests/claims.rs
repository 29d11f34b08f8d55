//! The thesis' claims over held-out seeds (README, "The thesis' claims as regression tests"),
//! through the sweep machinery: each world's claims sweep `worlds/sweeps/claims_<world>.toml`
//! runs in-process on two workers ([`mrl_tests::claims::run_claims`]) on its seed set A
//! (10001-10050, or 10001-10020 for the two long worlds), which no parameter of any world was
//! chosen on (each world's header names the seeds its parameters were fitted on), and every
//! claim's outcome at every grid point is asserted as it was measured on those seeds: it holds,
//! or, for a claim that does not hold, its fraction lies in the 95 % Wilson interval of the
//! measured fraction ([`Expected::measured`]). A claim that comes out against the thesis is
//! asserted to come out against it; the README gives both seed sets' numbers (set B,
//! 20001-..., was run with `mrl sweep` on the same files with `first = 20001`).
//!
//! To keep within CI's time, linear_five and circle_moving run only their fitted sigma_R column
//! (the Eq. 10.7 column is measured by the full sweeps), corridor_turn the first 20 seeds of its
//! set A, rt_square the first 10 (1200 s each), and rt_square_lrf the first 10 for 300 s instead
//! of 30 minutes (its RMSE and tracking claims are over a stationary process once the LRF bounds
//! the robots' drift; "never lost in 30 minutes" itself is measured by the full sweep only).
//! rt_circle runs its whole sweep file.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::OnceLock;

use mrl_tests::claims::{ClaimsRun, Edit, Expected, check_claims, run_claims, run_summaries};

use Expected::Holds;

fn sweep(cell: &'static OnceLock<ClaimsRun>, file_name: &str, edit: Edit) -> &'static ClaimsRun {
    cell.get_or_init(|| run_claims(file_name, &edit).unwrap_or_else(|e| panic!("{file_name}: {e}")))
}

/// The fitted sigma_R column only.
fn fitted_sigma_r() -> Edit {
    Edit {
        first_axis_values: Some(1),
        ..Edit::default()
    }
}

fn linear_five() -> &'static ClaimsRun {
    static RUN: OnceLock<ClaimsRun> = OnceLock::new();
    sweep(&RUN, "claims_linear_five.toml", fitted_sigma_r())
}

fn circle_moving() -> &'static ClaimsRun {
    static RUN: OnceLock<ClaimsRun> = OnceLock::new();
    sweep(&RUN, "claims_circle_moving.toml", fitted_sigma_r())
}

fn corridor_turn() -> &'static ClaimsRun {
    static RUN: OnceLock<ClaimsRun> = OnceLock::new();
    let edit = Edit {
        first_seeds: Some(20),
        ..Edit::default()
    };
    sweep(&RUN, "claims_corridor_turn.toml", edit)
}

fn rt_circle() -> &'static ClaimsRun {
    static RUN: OnceLock<ClaimsRun> = OnceLock::new();
    sweep(&RUN, "claims_rt_circle.toml", Edit::default())
}

fn rt_square() -> &'static ClaimsRun {
    static RUN: OnceLock<ClaimsRun> = OnceLock::new();
    let edit = Edit {
        first_seeds: Some(10),
        ..Edit::default()
    };
    sweep(&RUN, "claims_rt_square.toml", edit)
}

fn rt_square_lrf_300_s() -> &'static ClaimsRun {
    static RUN: OnceLock<ClaimsRun> = OnceLock::new();
    let edit = Edit {
        first_seeds: Some(10),
        duration_s: Some(300.0),
        ..Edit::default()
    };
    sweep(&RUN, "claims_rt_square_lrf.toml", edit)
}

/// Sec. 9.1, Fig. 9.4 (sigma_R 0.002; also 50/50 at Eq. 10.7's 0.05).
#[test]
fn linear_five_triads_pass_f123_f234_f345_in_order_on_every_seed() {
    check_claims(
        linear_five(),
        &[("triads pass f123, f234, f345 in order", &[Holds])],
    );
}

/// On one seed of 50 the MRL starts (after its 1 s wait for robot 5, out of camera range)
/// on f124 for one 10 ms step before f123 (the same at sigma_R 0.05).
#[test]
fn linear_five_chooses_no_other_triad_on_49_of_50_seeds() {
    check_claims(
        linear_five(),
        &[("no triad besides f123, f234, f345", &[Expected::measured(49, 50)])],
    );
}

/// Fig. 9.5: with the fitted sigma_R on 48 of these 50 seeds (on set B 44 of 50, which does
/// not reach 90 %); with Eq. 10.7's on none (the filter passes the fixes through, 0.196 m).
#[test]
fn linear_five_ekf_rmse_is_within_0_10_m_on_set_a() {
    check_claims(linear_five(), &[("EKF 3D RMSE <= 0.10 m", &[Holds])]);
}

/// Sec. 9.2, Fig. 9.9: "the formation selected is repeated each time the UAV makes a turn":
/// three full cycles on 48 of 50 seeds at the fitted sigma_R (on two, f123 is skipped in the
/// third lap); with no other choice in between on 38 (the others switch back and forth for a
/// step or two at a sector boundary, or skip f123).
#[test]
fn circle_moving_triads_cycle_once_a_lap_on_most_seeds() {
    check_claims(
        circle_moving(),
        &[
            (
                "triads cycle through f134, f145, f125, f123 once a lap, three laps",
                &[Expected::measured(48, 50)],
            ),
            ("no triad out of the cyclic order", &[Expected::measured(41, 50)]),
        ],
    );
}

/// Issue 5's claim, every estimator within 0.5 m after initialisation: the fix-level filters
/// exceed it on 17-19 of these 50 seeds (set B: 28-29 of 50; with Eq. 10.7's sigma_R 45-50).
#[test]
fn circle_moving_tracking_within_0_5_m_holds_for_the_range_ekf_only() {
    check_claims(
        circle_moving(),
        &[
            ("initialised within 1 s", &[Holds]),
            ("EKF within 0.5 m all run", &[Expected::measured(31, 50)]),
            ("PF within 0.5 m all run", &[Expected::measured(33, 50)]),
            ("range EKF within 0.5 m all run", &[Holds]),
        ],
    );
}

/// Sec. 9.3: the formation turns after the UAV through the corner on 15 of these 20 seeds,
/// as far as the corridor (60-120 deg) on 3; on the others it does not turn, or turns past
/// 200 deg or the other way.
#[test]
fn corridor_turn_formation_turns_like_the_corridor_on_a_minority_of_seeds() {
    check_claims(
        corridor_turn(),
        &[
            (
                "the formation turns >= 60 deg clockwise, after the UAV",
                &[Expected::measured(15, 20)],
            ),
            (
                "the formation turns no more than 120 deg clockwise, as the corridor (90 deg)",
                &[Expected::measured(8, 20)],
            ),
        ],
    );
}

#[test]
fn corridor_turn_formation_control_keeps_the_quadrotor_solvable() {
    check_claims(
        corridor_turn(),
        &[
            ("with formation control >= 95 % of steps solvable", &[Holds]),
            ("without formation control <= 75 % of steps solvable", &[Holds]),
        ],
    );
}

/// The drop of the solvable fraction without formation control, paired by seed.
#[test]
fn corridor_turn_without_formation_control_each_seed_loses_at_least_0_2_solvable() {
    let run = corridor_turn();
    let runs = run_summaries(&run.dir).unwrap();
    let solvable = |point: u64, seed: u64| {
        runs.iter()
            .find(|(p, s, _)| *p == point && *s == seed)
            .and_then(|(_, _, summary)| summary["solvable_fraction"].as_f64())
    };
    let mut drops = Vec::new();
    for &seed in &run.sweep.seeds {
        // Point 0: formation control on; point 1: off (the sweep's axis).
        let (Some(with), Some(without)) = (solvable(0, seed), solvable(1, seed)) else {
            panic!(
                "seed {seed}: a run of the pair is missing in {}",
                run.dir.display()
            );
        };
        drops.push((seed, with - without));
    }
    let smallest = drops.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    eprintln!(
        "corridor_turn: paired drop of the solvable fraction without formation control, {} seeds: smallest {:.4} (seed {})",
        drops.len(),
        smallest.1,
        smallest.0
    );
    assert!(
        drops.len() == run.sweep.seeds.len() && smallest.1 >= 0.2,
        "smallest paired drop {:.4} at seed {}, expected at least 0.2 on every seed: {drops:?}",
        smallest.1,
        smallest.0
    );
}

/// The thesis' real robots: "both estimators, EKF and PF, can track the UAV effectively".
#[test]
fn rt_circle_every_estimator_tracks_the_whole_run() {
    check_claims(
        rt_circle(),
        &[
            ("initialised within 1 s", &[Holds]),
            ("EKF within 0.5 m all run", &[Holds]),
            ("PF within 0.5 m all run", &[Holds]),
            ("range EKF within 0.5 m all run", &[Holds]),
        ],
    );
}

/// Issue 5's 0.15 m holds on 31 of these 50 seeds: it sits at the fixes' own error (about
/// 0.14 m from 0.05 m ranges in this geometry), which Eq. 10.7's sigma_R passes through.
#[test]
fn rt_circle_ekf_and_pf_rmse_within_0_15_m_does_not_hold_on_90_percent() {
    check_claims(
        rt_circle(),
        &[
            ("EKF 3D RMSE <= 0.15 m", &[Expected::measured(31, 50)]),
            ("PF 3D RMSE <= 0.15 m", &[Expected::measured(31, 50)]),
        ],
    );
}

#[test]
fn rt_circle_range_ekf_is_within_1_3_times_the_crlb() {
    check_claims(rt_circle(), &[("range EKF 3D RMSE <= 1.3 x CRLB", &[Holds])]);
}

/// The matched-model bound (the CRLB with the process noise fitted to each run's truth): the
/// range EKF is above it on every seed, and within 1.5x of it on none (median 6.6x): with Eq.
/// 10.7's sigma_R it passes each fix through (tests/tests/matched_bound.rs).
#[test]
fn rt_circle_range_ekf_is_above_the_matched_bound_but_not_within_1_5_times_it() {
    check_claims(
        rt_circle(),
        &[
            ("range EKF 3D RMSE >= the matched-model bound", &[Holds]),
            (
                "range EKF 3D RMSE <= 1.5 x the matched-model bound",
                &[Expected::measured(0, 50)],
            ),
        ],
    );
}

#[test]
fn rt_circle_quadrotor_on_its_estimate_stays_within_0_3_m_of_its_path() {
    check_claims(
        rt_circle(),
        &[(
            "flying on its own EKF estimate, the UAV within 0.3 m RMS of its path",
            &[Holds],
        )],
    );
}

/// Sec. 10.3: lost, and not before 60 s; on set A's 20 seeds for 19 (EKF) and 18 (PF), which
/// holds; on these first 10 for 9 and 8 (seeds 10007 and 10010 not lost in 1200 s), so the
/// PF's claim does not hold on them.
#[test]
fn rt_square_odometry_only_loses_the_quadrotor_but_not_before_60_s() {
    check_claims(
        rt_square(),
        &[
            ("EKF lost, not before 60 s", &[Holds]),
            ("PF lost, not before 60 s", &[Expected::measured(8, 10)]),
        ],
    );
}

/// The first 300 s of the 30-minute claims (see the file's docs).
#[test]
fn rt_square_lrf_tracks_within_0_5_m_and_ekf_rmse_within_0_10_m_over_300_s() {
    check_claims(
        rt_square_lrf_300_s(),
        &[
            ("initialised within 1 s", &[Holds]),
            ("EKF within 0.5 m all run", &[Holds]),
            ("PF within 0.5 m all run", &[Holds]),
            ("range EKF within 0.5 m all run", &[Holds]),
            ("EKF 3D RMSE <= 0.10 m", &[Holds]),
        ],
    );
}
