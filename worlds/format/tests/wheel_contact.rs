//! `[robot.wheel_contact]`: off unless asked for, on in the Ch. 10 real-robot worlds only, and
//! its bad values are reported as one `FILE:LINE` line naming the field.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{SHIPPED, line_of};
use worlds::{DEFAULT_CORRELATION_LENGTH_M, DEFAULT_RADIUS_SIGMA, World, WorldError};

const BASE: &str = r#"[world]
name = "inline"

[localization]
enabled = false

[[robot]]
id = 1
pose = { x_m = 0.0, y_m = 0.0 }

[[robot]]
id = 2
pose = { x_m = 1.0, y_m = 0.0 }
"#;

#[test]
fn absent_table_means_exact_contact() {
    let world = World::from_str(BASE, "inline.toml").unwrap();
    for robot in &world.robots {
        assert!(!robot.wheel_contact.enabled);
        assert!(!robot.wheel_contact.is_active());
        assert_eq!(robot.wheel_contact.rim_speed_noise_density(0.1), 0.0);
    }
}

#[test]
fn enabled_alone_takes_the_calibrated_defaults() {
    let text = format!("{BASE}\n[robot.wheel_contact]\nenabled = true\n");
    let world = World::from_str(&text, "inline.toml").unwrap();
    let c = &world.robots[1].wheel_contact;
    assert!(c.is_active());
    assert_eq!(c.radius_sigma, DEFAULT_RADIUS_SIGMA);
    assert_eq!(c.correlation_length_m, DEFAULT_CORRELATION_LENGTH_M);
    assert!(
        !world.robots[0].wheel_contact.enabled,
        "only robot 2's table was written"
    );
    // 2 sigma^2 l |v| at 0.1 m/s.
    let expected = 2.0 * DEFAULT_RADIUS_SIGMA.powi(2) * DEFAULT_CORRELATION_LENGTH_M * 0.1;
    assert!((c.rim_speed_noise_density(-0.1) - expected).abs() < 1e-18);
}

#[test]
fn only_the_chapter_10_real_robot_worlds_turn_it_on() {
    for file in SHIPPED {
        let world = World::from_file(worlds::shipped_world_path(file)).unwrap();
        let on = file.starts_with("rt_");
        for robot in &world.robots {
            assert_eq!(
                robot.wheel_contact.is_active(),
                on,
                "{file} robot {}: wheel_contact {:?}",
                robot.id,
                robot.wheel_contact
            );
            if on {
                assert_eq!(robot.wheel_contact.radius_sigma, DEFAULT_RADIUS_SIGMA, "{file}");
                assert_eq!(
                    robot.wheel_contact.correlation_length_m, DEFAULT_CORRELATION_LENGTH_M,
                    "{file}"
                );
            }
        }
    }
}

fn assert_error(text: &str, needle: &str, field: &str) -> WorldError {
    let err = World::from_str(text, "inline.toml").expect_err("must be rejected");
    let msg = err.to_string();
    println!("message: {msg}");
    assert!(!msg.contains('\n'), "{msg:?}");
    let line = line_of(text, needle);
    assert!(
        msg.starts_with(&format!("inline.toml:{line}:")),
        "line {line}: {msg}"
    );
    assert_eq!(err.field(), Some(field), "{msg}");
    err
}

#[test]
fn radius_sigma_above_the_bound_is_out_of_range_at_its_line() {
    let text = format!("{BASE}\n[robot.wheel_contact]\nenabled = true\nradius_sigma = 0.3\n");
    let err = assert_error(&text, "radius_sigma = 0.3", "robot[2].wheel_contact.radius_sigma");
    assert!(matches!(err, WorldError::OutOfRange { .. }), "{err:?}");
    assert!(err.to_string().contains("0.3"), "{err}");
}

#[test]
fn non_positive_correlation_length_is_out_of_range_at_its_line() {
    let text = format!("{BASE}\n[robot.wheel_contact]\ncorrelation_length_m = 0.0\n");
    let err = assert_error(
        &text,
        "correlation_length_m = 0.0",
        "robot[2].wheel_contact.correlation_length_m",
    );
    assert!(matches!(err, WorldError::OutOfRange { .. }), "{err:?}");
}

#[test]
fn unknown_key_in_the_table_is_rejected_at_its_line() {
    let text = format!("{BASE}\n[robot.wheel_contact]\nsigma = 0.01\n");
    let err = assert_error(&text, "sigma = 0.01", "robot[2].wheel_contact.sigma");
    assert!(matches!(err, WorldError::UnknownField { .. }), "{err:?}");
    assert!(
        err.to_string().contains("radius_sigma"),
        "names the allowed keys: {err}"
    );
}
