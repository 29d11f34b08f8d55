//! Every parameter sub-table takes its defaults key by key: a table that writes one key has that
//! key's value and, for every other key, what the world has when the whole table is omitted.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::fmt::Debug;

use common::{BASE, assert_names, line_of};
use worlds::{World, WorldError};

fn parse(text: &str) -> World {
    World::from_str(text, "inline.toml").unwrap_or_else(|e| panic!("must be accepted: {e}\n{text}"))
}

fn rejected(text: &str) -> WorldError {
    World::from_str(text, "inline.toml").expect_err(text)
}

/// `BASE` with `table` (a `[...]` header and its keys) written into robot 1.
fn in_robot_1(table: &str) -> String {
    let text = BASE.replacen("id = 1\n", &format!("id = 1\n{table}"), 1);
    assert_ne!(text, BASE);
    text
}

/// Parses `text` and asserts that the table `get` reads equals the whole-table-omitted one
/// (`BASE`) changed by `set`, which writes the one key `text` gives.
fn one_key<T: PartialEq + Debug + Clone>(text: &str, get: impl Fn(&World) -> T, set: impl FnOnce(&mut T)) {
    let omitted = get(&parse(BASE));
    let mut expected = omitted.clone();
    set(&mut expected);
    assert_ne!(
        expected, omitted,
        "the test must write a value other than the default"
    );
    assert_eq!(get(&parse(text)), expected, "{text}");
}

#[test]
fn robot_geometry_takes_defaults_key_by_key() {
    one_key(
        &in_robot_1("[robot.geometry]\nwheel_radius_m = 0.035\n"),
        |w| w.robots[0].geometry.clone(),
        |g| g.wheel_radius_m = 0.035,
    );
}

#[test]
fn robot_deviations_take_defaults_key_by_key() {
    one_key(
        &in_robot_1("[robot.deviations]\narm_factor = [1.0, 1.0, 1.0]\n"),
        |w| w.robots[0].deviations.clone(),
        |d| d.arm_factor = [1.0; 3],
    );
}

#[test]
fn robot_umb_correction_takes_defaults_key_by_key() {
    one_key(
        &in_robot_1("[robot.umb_correction]\nc_umb = [1.0, 1.0, 1.0]\n"),
        |w| w.robots[0].umb_correction.clone(),
        |u| u.c_umb = [1.0; 3],
    );
}

#[test]
fn robot_motor_takes_defaults_key_by_key() {
    one_key(
        &in_robot_1("[robot.motor]\nresistance_ohm = 3.0\n"),
        |w| w.robots[0].motor.clone(),
        |m| m.resistance_ohm = 3.0,
    );
}

#[test]
fn robot_pid_takes_defaults_key_by_key() {
    one_key(
        &in_robot_1("[robot.pid]\nkp = 1.0\n"),
        |w| w.robots[0].pid.clone(),
        |p| p.kp = 1.0,
    );
}

#[test]
fn robot_encoder_takes_defaults_key_by_key() {
    one_key(
        &in_robot_1("[robot.encoder]\ngear_ratio = 30.0\n"),
        |w| w.robots[0].encoder.clone(),
        |e| e.gear_ratio = 30.0,
    );
}

#[test]
fn quadrotor_params_take_defaults_key_by_key() {
    one_key(
        &format!("{BASE}[quadrotor.params]\nmass_kg = 1.2\n"),
        |w| w.quadrotor.as_ref().unwrap().params.clone(),
        |p| p.mass_kg = 1.2,
    );
}

#[test]
fn quadrotor_gains_take_defaults_key_by_key() {
    one_key(
        &format!("{BASE}[quadrotor.gains]\nmax_tilt_rad = 0.3\n"),
        |w| w.quadrotor.as_ref().unwrap().gains.clone(),
        |g| g.max_tilt_rad = 0.3,
    );
}

#[test]
fn encoder_sigma_takes_defaults_key_by_key() {
    one_key(
        &format!("{BASE}[sensors.encoder.sigma]\nsigma_q = [0.1, 0.1, 0.05]\n"),
        |w| w.sensors.encoder.sigma.clone(),
        |s| s.sigma_q = [0.1, 0.1, 0.05],
    );
}

#[test]
fn robot_defaults_and_a_robot_each_write_one_key_of_a_table() {
    let text = BASE.replacen(
        "[[robot]]\nid = 2\n",
        "[[robot]]\nid = 2\npid = { ki = 10.0 }\n",
        1,
    );
    let text = text.replacen(
        "[formation]\n",
        "[formation]\n\n[robot_defaults.pid]\nkp = 1.0\n",
        1,
    );
    let omitted = parse(BASE).robots[0].pid.clone();
    let world = parse(&text);
    let inherited = robots::PidGains {
        kp: 1.0,
        ..omitted.clone()
    };
    assert_eq!(world.robots[0].pid, inherited);
    assert_eq!(
        world.robots[1].pid,
        robots::PidGains {
            ki: 10.0,
            ..inherited
        }
    );
    assert_eq!(world.robots[2].pid, world.robots[0].pid);
}

#[test]
fn a_default_that_fails_with_a_written_key_is_named_as_a_default() {
    // 4 k_f w_max^2 = 40 N cannot lift 5 kg: the check runs on the merged table and names the
    // key that was left to its default.
    let text = format!("{BASE}[quadrotor.params]\nmass_kg = 5.0\n");
    let err = rejected(&text);
    assert!(matches!(err, WorldError::OutOfRange { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "[quadrotor.params]"),
        "quadrotor.params.max_rotor_speed_rad_s",
    );
    let msg = err.to_string();
    assert!(msg.contains("cannot lift"), "{msg}");
    assert!(msg.contains("default value; the key is not written"), "{msg}");
}

/// Asserts that `text` is refused as missing `missing` of `table`, at the line of `needle`.
fn missing(text: &str, needle: &str, table: &str, missing: &str) -> String {
    let err = rejected(text);
    assert!(matches!(err, WorldError::MissingField { .. }), "{err:?}");
    assert_names(&err, "inline.toml", line_of(text, needle), table);
    let msg = err.to_string();
    assert!(msg.contains(&format!("missing field `{missing}`")), "{msg}");
    msg
}

#[test]
fn motor_torque_and_back_emf_constants_are_written_together() {
    // k_t and k_e are one constant in SI units: the other's default does not go with a new value.
    let kt = in_robot_1("[robot.motor]\ntorque_constant_nm_per_a = 0.03\n");
    missing(
        &kt,
        "torque_constant_nm_per_a",
        "robot[1].motor",
        "back_emf_v_s_per_rad",
    );
    let ke = in_robot_1("[robot.motor]\nback_emf_v_s_per_rad = 0.03\n");
    missing(
        &ke,
        "back_emf_v_s_per_rad",
        "robot[1].motor",
        "torque_constant_nm_per_a",
    );
    one_key(
        &in_robot_1("[robot.motor]\ntorque_constant_nm_per_a = 0.03\nback_emf_v_s_per_rad = 0.03\n"),
        |w| w.robots[0].motor.clone(),
        |m| {
            m.torque_constant_nm_per_a = 0.03;
            m.back_emf_v_s_per_rad = 0.03;
        },
    );
}

#[test]
fn a_motor_constant_from_robot_defaults_needs_its_pair_in_every_robot() {
    let text = BASE
        .replacen(
            "[formation]\n",
            "[formation]\n\n[robot_defaults.motor]\ntorque_constant_nm_per_a = 0.03\n",
            1,
        )
        .replacen("id = 1\n", "id = 1\nmotor = { back_emf_v_s_per_rad = 0.03 }\n", 1);
    // Robot 1 has both; robot 2 only the inherited one.
    let msg = missing(
        &text,
        "torque_constant_nm_per_a",
        "robot[2].motor",
        "back_emf_v_s_per_rad",
    );
    assert!(msg.contains("inherited from robot_defaults.motor"), "{msg}");
}
