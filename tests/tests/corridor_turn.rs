//! corridor_turn (thesis Sec. 9.3, Fig. 9.11-9.17): a three-robot formation
//! drives up a corridor that turns from +y to +x with the quadrotor ahead; the
//! solvability range adjustment (formation control u_C) turns the formation
//! after the UAV, keeping it solvable; without it the UAV leaves the solvable
//! region.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::OnceLock;

use mrl_tests::{Run, run, shipped, summary_json_without_wall_clock};

/// The formation must turn at least this far through the corner (deg).
const MIN_TURN_DEG: f64 = 60.0;
/// With formation control, the share of steps solvable at the truth.
const MIN_SOLVABLE_WITH_CONTROL: f64 = 0.95;
/// Without it, the solvable share is lower by at least this.
const MIN_SOLVABLE_DROP_WITHOUT_CONTROL: f64 = 0.2;

/// The run with formation control; its summary's `formation_turn` follows the direction of
/// robot 1 -> robot 2 (true poses), whose perpendicular is the formation heading psi_C
/// (Sec. 8.3), at every MRL step.
fn controlled() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| {
        let world = shipped("corridor_turn.toml").unwrap();
        assert!(
            world.formation_control.enabled,
            "the shipped world runs formation control"
        );
        let run = run(&world).unwrap();
        eprintln!(
            "corridor_turn with formation control ({:?}):\n{}",
            run.summary.formation_turn,
            run.summary.table()
        );
        run
    })
}

fn uncontrolled() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| {
        let mut world = shipped("corridor_turn.toml").unwrap();
        world.formation_control.enabled = false;
        let run = run(&world).unwrap();
        eprintln!(
            "corridor_turn without formation control:\n{}",
            run.summary.table()
        );
        run
    })
}

#[test]
fn formation_turns_at_least_60_deg_through_the_corner() {
    let turn = controlled().summary.formation_turn.unwrap();
    assert!(
        turn.turned_deg.abs() >= MIN_TURN_DEG,
        "formation turned {:.1} deg from start to end (largest turn {:.1} deg), \
         expected at least {MIN_TURN_DEG} deg",
        turn.turned_deg,
        turn.max_abs_turned_deg
    );
}

#[test]
fn formation_control_keeps_the_quadrotor_solvable() {
    let solvable = controlled().summary.solvable_fraction;
    assert!(
        solvable >= MIN_SOLVABLE_WITH_CONTROL,
        "solvable fraction with formation control {solvable:.4}, expected at least {MIN_SOLVABLE_WITH_CONTROL}"
    );
}

#[test]
fn without_formation_control_the_solvable_fraction_drops_by_0_2() {
    let with = controlled().summary.solvable_fraction;
    let without = uncontrolled().summary.solvable_fraction;
    assert!(
        with - without >= MIN_SOLVABLE_DROP_WITHOUT_CONTROL,
        "solvable fraction {with:.4} with formation control, {without:.4} without: drop {:.4}, \
         expected at least {MIN_SOLVABLE_DROP_WITHOUT_CONTROL}",
        with - without
    );
}

#[test]
fn same_seed_gives_identical_summary() {
    // LRF fusion, formation control and the particle filter all in the loop.
    let world = shipped("corridor_turn.toml").unwrap();
    let first = summary_json_without_wall_clock(&controlled().summary).unwrap();
    let second = summary_json_without_wall_clock(&run(&world).unwrap().summary).unwrap();
    assert!(
        first == second,
        "two runs of seed {} differ:\n{first}\n---\n{second}",
        world.settings.seed
    );
}
