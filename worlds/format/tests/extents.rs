//! Values that `mrl check` accepted but `mrl run` could not run are refused at check time with
//! their field: positions, yaws and path speeds of ±1e308 and a circle radius of 5e-324 passed
//! the finiteness checks and made the run fail with `speed NaN must be finite` or `state and
//! setpoint must be finite`, naming no file or line (the robots' and the quadrotor's arithmetic
//! overflowed); a `sigma_r` of 1e308 overflowed the initial covariance.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use worlds::{MAX_EXTENT_M, Override, World, shipped_world_path};

fn refusal(world: &str, arg: &str) -> String {
    let path = shipped_world_path(world);
    match World::from_file_with(&path, &[Override::from_arg(arg).unwrap()]) {
        Ok(_) => panic!("{world} with --set {arg}: accepted"),
        Err(e) => e.to_string(),
    }
}

fn accepted(world: &str, arg: &str) {
    let path = shipped_world_path(world);
    if let Err(e) = World::from_file_with(&path, &[Override::from_arg(arg).unwrap()]) {
        panic!("{world} with --set {arg}: refused: {e}");
    }
}

#[test]
fn positions_beyond_the_world_extent_are_refused_with_their_field() {
    for (world, arg, field) in [
        (
            "straight_drive.toml",
            "robot[1].pose.x_m=1e308",
            "robot[1].pose.x_m",
        ),
        (
            "quad_circle.toml",
            "quadrotor.start.z_m=1e308",
            "quadrotor.start.z_m",
        ),
        (
            "quad_circle.toml",
            "quadrotor.start.y_m=-1e308",
            "quadrotor.start.y_m",
        ),
        (
            "hover.toml",
            "formation.centre_m=[1e308, 0.0]",
            "formation.centre_m[1]",
        ),
        (
            "hover.toml",
            "quadrotor.path.position=[0.0, 1e4, 1.5]",
            "quadrotor.path.position[2]",
        ),
    ] {
        let e = refusal(world, arg);
        assert!(e.contains(&format!("{field}: must be in [")), "{arg}: {e}");
        assert!(e.contains(&MAX_EXTENT_M.to_string()), "{arg}: {e}");
    }
    accepted("straight_drive.toml", "robot[1].pose.x_m=999.0");
}

#[test]
fn yaws_speeds_radii_and_sigma_r_out_of_their_range_are_refused() {
    for (world, arg, field) in [
        ("hover.toml", "formation.yaw_rad=1e308", "formation.yaw_rad"),
        (
            "straight_drive.toml",
            "robot[1].pose.yaw_rad=-1e308",
            "robot[1].pose.yaw_rad",
        ),
        (
            "straight_drive.toml",
            "robot[1].path.speed_mps=1e308",
            "robot[1].path.speed_mps",
        ),
        (
            "quad_circle.toml",
            "quadrotor.path.radius_m=5e-324",
            "quadrotor.path.radius_m",
        ),
        (
            "quad_circle.toml",
            "quadrotor.path.speed_mps=1e9",
            "quadrotor.path.speed_mps",
        ),
        (
            "rt_circle.toml",
            "localization.sigma_r=1e308",
            "localization.sigma_r",
        ),
    ] {
        let e = refusal(world, arg);
        assert!(e.contains(&format!("{field}: must be in ")), "{arg}: {e}");
    }
    accepted("quad_circle.toml", "quadrotor.path.radius_m=0.001");
    accepted("rt_circle.toml", "localization.sigma_r=100.0");
}

/// A refused 1e308 printed all of its 309 digits ("got 1000000000...0"): values beyond 16 digits
/// are shown in scientific notation, the ones a user types stay as typed.
#[test]
fn huge_and_tiny_refused_values_are_shown_in_scientific_notation() {
    let e = refusal("quad_circle.toml", "quadrotor.start.z_m=1e308");
    assert!(e.ends_with("got 1e308"), "{e}");
    let e = refusal("quad_circle.toml", "quadrotor.start.z_m=-1e-300");
    assert!(e.ends_with("got -1e-300"), "{e}");
    let e = refusal("quad_circle.toml", "quadrotor.start.z_m=1000000000.0");
    assert!(e.ends_with("got 1000000000"), "{e}");
    let e = refusal("quad_circle.toml", "quadrotor.start.z_m=-0.5");
    assert!(e.ends_with("got -0.5"), "{e}");
}
