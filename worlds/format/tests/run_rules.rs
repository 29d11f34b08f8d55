//! `mrl check` refuses what `mrl run` refuses: the values the simulator hands to the `robots` and
//! `localization` constructors (quadrotor, robot kinematics and EKF, scan matcher, MRL node) are
//! checked with those crates' own rules and reported as one `FILE:LINE` line naming the field.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{BASE, assert_names, line_of};
use worlds::{World, WorldError};

/// `[quadrotor.params]` with the `robots` defaults, every key written.
const PARAMS: &str = "
[quadrotor.params]
mass_kg = 1.0
inertia_kg_m2 = [0.010, 0.010, 0.018]
arm_length_m = 0.2
thrust_coefficient = 1.0e-5
drag_torque_coefficient = 1.6e-7
motor_time_constant_s = 0.02
max_rotor_speed_rad_s = 1000.0
";

/// `[quadrotor.gains]` with the `robots` defaults, every key written.
const GAINS: &str = "
[quadrotor.gains]
position_kp_per_s = [1.2, 1.2, 1.5]
velocity_kp_per_s = [3.0, 3.0, 4.0]
velocity_ki_per_s2 = [0.5, 0.5, 1.0]
velocity_integral_limit_mps2 = 2.0
attitude_kp_per_s = [6.0, 6.0, 3.0]
rate_kp_per_s = [20.0, 20.0, 8.0]
max_horizontal_speed_mps = 2.0
max_vertical_speed_mps = 1.0
max_tilt_rad = 0.5
max_body_rate_rad_s = 4.0
";

/// One wall 3 m from the formation: with it, every robot that fuses its LRF runs a scan matcher.
const WALL: &str = "
[[wall]]
start_m = [-3.0, 3.0]
end_m = [3.0, 3.0]
";

/// Asserts that `text` is refused at the line containing `needle`, naming `field`.
fn refused(text: &str, needle: &str, field: &str) -> WorldError {
    let Err(err) = World::from_str(text, "inline.toml") else {
        panic!("must be rejected:\n{text}");
    };
    assert_names(&err, "inline.toml", line_of(text, needle), field);
    err
}

fn accepted(text: &str) -> World {
    World::from_str(text, "inline.toml").unwrap_or_else(|e| panic!("must be accepted: {e}"))
}

#[test]
fn written_quadrotor_defaults_are_valid() {
    accepted(&format!("{BASE}{PARAMS}{GAINS}"));
}

#[test]
fn motor_time_constant_of_zero_is_refused() {
    // `mrl run`: "quadrotor: invalid parameter `motor_time_constant_s`: must be finite and > 0".
    let text = format!("{BASE}{}{GAINS}", PARAMS.replace("= 0.02", "= 0.0"));
    let err = refused(
        &text,
        "motor_time_constant_s",
        "quadrotor.params.motor_time_constant_s",
    );
    assert!(matches!(err, WorldError::OutOfRange { .. }), "{err:?}");
    assert!(err.to_string().contains("> 0, got 0"), "{err}");
}

#[test]
fn proportional_gains_of_zero_are_refused() {
    for (key, triple) in [
        ("position_kp_per_s", "[1.2, 1.2, 1.5]"),
        ("velocity_kp_per_s", "[3.0, 3.0, 4.0]"),
        ("attitude_kp_per_s", "[6.0, 6.0, 3.0]"),
        ("rate_kp_per_s", "[20.0, 20.0, 8.0]"),
    ] {
        let zeroed = format!("{key} = {}0.0]", &triple[..triple.rfind(", ").unwrap() + 2]);
        let gains = GAINS.replace(&format!("{key} = {triple}"), &zeroed);
        let text = format!("{BASE}{PARAMS}{gains}");
        let err = refused(&text, &zeroed, &format!("quadrotor.gains.{key}[3]"));
        assert!(matches!(err, WorldError::OutOfRange { .. }), "{err:?}");
    }
    // The integral gain may be 0 (no integral action).
    let gains = GAINS.replace("[0.5, 0.5, 1.0]", "[0.0, 0.0, 0.0]");
    accepted(&format!("{BASE}{PARAMS}{gains}"));
}

#[test]
fn velocity_integral_limit_of_zero_is_refused() {
    let gains = GAINS.replace(
        "velocity_integral_limit_mps2 = 2.0",
        "velocity_integral_limit_mps2 = 0.0",
    );
    let text = format!("{BASE}{PARAMS}{gains}");
    refused(
        &text,
        "velocity_integral_limit_mps2",
        "quadrotor.gains.velocity_integral_limit_mps2",
    );
}

#[test]
fn max_tilt_from_1_4_rad_is_refused() {
    let with_tilt = |tilt: &str| format!("{BASE}{PARAMS}{}", GAINS.replace("max_tilt_rad = 0.5", tilt));
    for tilt in [
        "max_tilt_rad = 1.4",
        "max_tilt_rad = 1.45",
        "max_tilt_rad = 1.5707",
    ] {
        let err = refused(&with_tilt(tilt), "max_tilt_rad", "quadrotor.gains.max_tilt_rad");
        assert!(err.to_string().contains("(0, 1.4)"), "{err}");
    }
    accepted(&with_tilt("max_tilt_rad = 1.39"));
}

#[test]
fn encoder_sigma_r_of_zero_is_refused_with_noise_on_or_off() {
    // `mrl run`: "robot 1: invalid parameter `wheel_speed_sigma_mps[1]`". sigma_r is the robot
    // EKF's process noise whatever `noise` says, so `noise = false` does not make 0 valid.
    for noise in ["true", "false"] {
        let text = format!(
            "{BASE}\n[sensors.encoder]\nnoise = {noise}\n\
             sigma = {{ sigma_r = [0.0075, 0.0, 0.007], sigma_q = [0.095, 0.095, 0.06] }}\n"
        );
        let err = refused(&text, "sigma_r", "sensors.encoder.sigma.sigma_r[2]");
        assert!(matches!(err, WorldError::OutOfRange { .. }), "{err:?}");
        let msg = err.to_string();
        assert!(msg.contains("process noise"), "{msg}");
        assert!(msg.contains("noise = false"), "{msg}");
    }
    let text = format!(
        "{BASE}\n[sensors.encoder]\nnoise = false\n\
         sigma = {{ sigma_r = [0.0075, 0.0075, 0.007], sigma_q = [0.095, 0.095, 0.06] }}\n"
    );
    assert!(!accepted(&text).sensors.encoder.noise);
}

#[test]
fn encoder_sigma_q_of_zero_is_refused() {
    let text = format!(
        "{BASE}\n[sensors.encoder]\n\
         sigma = {{ sigma_r = [0.0075, 0.0075, 0.007], sigma_q = [0.095, 0.095, 0.0] }}\n"
    );
    let err = refused(&text, "sigma_q", "sensors.encoder.sigma.sigma_q[3]");
    assert!(err.to_string().contains("no effect"), "{err}");
}

#[test]
fn robot_ids_out_of_file_order_are_refused() {
    let swapped = BASE
        .replace("id = 1\n", "id = 9\n")
        .replace("id = 2\n", "id = 1\n")
        .replace("id = 9\n", "id = 2\n");
    let err = refused(&swapped, "id = 2", "robot[1].id");
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("must be 1"), "{msg}");
    assert!(msg.contains("f123"), "says why: {msg}");
    assert!(msg.contains("file order"), "{msg}");
}

#[test]
fn robot_ids_with_a_gap_are_refused() {
    let text = BASE.replace("id = 3\n", "id = 4\npose = { x_m = 3.0, y_m = 0.0 }\n");
    let err = refused(&text, "id = 4", "robot[3].id");
    assert!(err.to_string().contains("must be 3, got 4"), "{err}");
}

/// Robot 1 with wheels at 0, 0.2 and 0.4 rad (nominally invertible) and `tables` after it.
fn robot_one_with(tables: &str) -> String {
    BASE.replace(
        "[[robot]]\nid = 1\n",
        &format!(
            "[[robot]]\nid = 1\n\n[robot.geometry]\nwheel_radius_m = 0.03\narm_length_m = 0.15\n\
             wheel_angles_rad = [0.0, 0.2, 0.4]\n{tables}\n"
        ),
    )
}

/// The arm factor of wheel 2 that makes the wheels at 0, 0.2, 0.4 rad singular:
/// det = b1 sin(0.2) - b2 sin(0.4) + b3 sin(0.2) = 0 with b1 = b3.
fn singular_arm_factor() -> f64 {
    2.0 * 0.2f64.sin() / 0.4f64.sin()
}

#[test]
fn deviations_that_make_the_true_robot_singular_are_refused() {
    // `mrl run`: "robot 1: singular wheel geometry (|det| = 4.6e-17)".
    let deviations = |f: f64| {
        format!("\n[robot.deviations]\ndiameter_factor = [1.0, 1.0, 1.0]\narm_factor = [1.0, {f:?}, 1.0]\n")
    };
    let text = robot_one_with(&deviations(singular_arm_factor()));
    let err = refused(&text, "[robot.deviations]", "robot[1].deviations");
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert!(err.to_string().contains("singular"), "{err}");
    accepted(&robot_one_with(&deviations(1.0)));
}

#[test]
fn a_umb_correction_that_makes_the_odometry_singular_is_refused() {
    let correction =
        |f: f64| format!("\n[robot.umb_correction]\nc_umb = [1.0, 1.0, 1.0]\ne_b = [1.0, {f:?}, 1.0]\n");
    let text = robot_one_with(&correction(singular_arm_factor()));
    let err = refused(&text, "[robot.umb_correction]", "robot[1].umb_correction");
    assert!(err.to_string().contains("singular"), "{err}");
    accepted(&robot_one_with(&correction(1.0)));
}

#[test]
fn more_particles_than_the_filter_allows_are_refused() {
    // `mrl run`: "localization: invalid parameter particles = 20000000: at most 10 million".
    let text = format!("{BASE}\n[localization]\nparticles = 10000001\n");
    let err = refused(&text, "particles", "localization.particles");
    assert!(err.to_string().contains("10000000"), "{err}");
    accepted(&format!("{BASE}\n[localization]\nparticles = 10000000\n"));
    // Without the particle filter the count is not used.
    accepted(&format!(
        "{BASE}\n[localization]\nestimators = [\"ekf\"]\nparticles = 10000001\n"
    ));
}

#[test]
fn the_pf_refill_is_the_optimal_proposal_unless_the_thesis_mean_is_asked_for() {
    use localization::particle_filter::Refill;
    assert_eq!(accepted(BASE).localization.pf_refill, Refill::OptimalProposal);
    let w = accepted(&format!("{BASE}\n[localization]\npf_refill = \"thesis_mean\"\n"));
    assert_eq!(w.localization.pf_refill, Refill::ThesisMean);
    refused(
        &format!("{BASE}\n[localization]\npf_refill = \"mean\"\n"),
        "pf_refill",
        "localization.pf_refill",
    );
}

#[test]
fn a_range_window_longer_than_the_pose_history_is_refused() {
    // `mrl run`: "localization.range_window_s = 0.7 s is longer than the 64 robot poses the MRL
    // node keeps span at the 100 Hz robot loop (0.63 s)".
    let text = format!("{BASE}\n[localization]\nrange_window_s = 0.64\n");
    let err = refused(&text, "range_window_s", "localization.range_window_s");
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert!(err.to_string().contains("0.63 s"), "{err}");
    accepted(&format!("{BASE}\n[localization]\nrange_window_s = 0.63\n"));
    // The span is 63 robot-loop periods: 1.26 s at 50 Hz.
    let slow = BASE.replace("duration_s = 60.0", "duration_s = 60.0\nrobot_loop_hz = 50.0");
    accepted(&format!("{slow}\n[localization]\nrange_window_s = 1.2\n"));
    // Without localisation there is no MRL node and no history.
    accepted(&format!(
        "{BASE}\n[localization]\nenabled = false\nrange_window_s = 0.64\n"
    ));
}

#[test]
fn an_exact_lrf_is_refused_where_a_scan_matcher_runs() {
    // `mrl run`: "robot 1: invalid parameter `range_sigma_m`: must be finite and > 0, got 0".
    let lrf = "\n[sensors.lrf]\nrange_sigma_m = 0.0\n";
    let text = format!("{BASE}{WALL}{lrf}");
    let err = refused(&text, "range_sigma_m", "sensors.lrf.range_sigma_m");
    assert!(err.to_string().contains("scan matcher"), "{err}");
    // No walls, no matcher: exact beams are fine. Nor with the LRF off or unused.
    accepted(&format!("{BASE}{lrf}"));
    accepted(&format!("{BASE}{WALL}{lrf}enabled = false\n"));
    accepted(&format!("{BASE}{WALL}\n[robot_defaults]\nlrf = false\n{lrf}"));
}

#[test]
fn the_scan_matcher_takes_the_lrfs_own_shortest_range() {
    // A matcher that kept its own 0.02 m shortest range whatever the LRF said would make `mrl
    // run` refuse this LRF ("invalid parameter `min_range_m`: must be in [0, max_range_m), got
    // 0.02") where a robot fuses it: it takes the LRF's min_range_m.
    let lrf = "\n[sensors.lrf]\nmin_range_m = 0.01\nmax_range_m = 0.015\n";
    accepted(&format!("{BASE}{WALL}{lrf}"));
    accepted(&format!("{BASE}{lrf}"));
    let world = worlds::World::from_str(&format!("{BASE}{WALL}{lrf}"), "w.toml").unwrap();
    assert_eq!(world.sensors.lrf.scan_match_config().min_range_m, 0.01);
}

#[test]
fn walls_thinner_than_a_millimetre_are_refused_where_a_scan_matcher_runs() {
    // `mrl run`: "robot 1: invalid parameter `walls[1]`: segment must be finite and at least
    // 1 mm long, got length 0.0005".
    let thin = format!("{WALL}thickness_m = 0.0005\n");
    let err = refused(&format!("{BASE}{thin}"), "thickness_m", "wall[1].thickness_m");
    assert!(err.to_string().contains("1 mm"), "{err}");
    accepted(&format!("{BASE}{thin}\n[sensors.lrf]\nenabled = false\n"));
    let corridor = "\n[[corridor]]\ncentreline_m = [[-3.0, 3.0], [3.0, 3.0]]\nwidth_m = 1.0\n\
                    wall_thickness_m = 0.0005\n";
    let text = format!("{BASE}{WALL}{corridor}");
    refused(&text, "wall_thickness_m", "corridor[1].wall_thickness_m");
}

#[test]
fn a_scan_recording_rate_above_the_lrf_rate_records_every_scan_and_is_valid() {
    // The recorder writes each fresh scan once at most every 1 / scan_rate_hz; a faster rate
    // than the LRF's simply records them all (sim/src/record/), so it is not refused.
    let text = format!("{BASE}\n[sensors.lrf]\nrate_hz = 10.0\n\n[recording]\nscan_rate_hz = 50.0\n");
    let w = accepted(&text);
    assert!(w.recording.scan_rate_hz > w.sensors.lrf.rate_hz);
}

#[test]
fn an_lrf_with_more_beams_than_a_scan_may_hold_is_refused() {
    // 360 deg at 1e-6 deg would be 3.6e8 beams per scan: the run would run out of memory.
    let err = refused(
        &format!("{BASE}\n[sensors.lrf]\nfov_deg = 360.0\nresolution_deg = 1e-6\n"),
        "resolution_deg",
        "sensors.lrf.resolution_deg",
    );
    assert!(
        err.to_string().contains(&worlds::MAX_LRF_BEAMS.to_string()),
        "{err}"
    );
    accepted(&format!(
        "{BASE}\n[sensors.lrf]\nfov_deg = 360.0\nresolution_deg = 0.004\n"
    ));
}

#[test]
fn a_camera_sigma_beyond_what_the_solvability_maps_take_is_refused() {
    // The MRL's solvability checks refuse sigmas above MAX_SIGMA_M and read 0 at every step.
    refused(
        &format!("{BASE}\n[sensors.camera]\nrange_sigma_m = 2e6\n"),
        "range_sigma_m",
        "sensors.camera.range_sigma_m",
    );
    refused(
        &format!("{BASE}\n[sensors.camera]\nsigma_growth_per_m = 1e6\nmax_range_m = 3.0\n"),
        "[sensors.camera]",
        "sensors.camera.range_sigma_m",
    );
    accepted(&format!("{BASE}\n[sensors.camera]\nrange_sigma_m = 0.5\n"));
}

#[test]
fn camera_systematic_error_terms_are_off_by_default_and_bounded() {
    let w = accepted(BASE);
    assert!(
        !w.sensors.camera.has_systematic_errors(),
        "{:?}",
        w.sensors.camera
    );
    let on = accepted(&format!(
        "{BASE}\n[sensors.camera]\nrange_bias_sigma_m = 0.02\nrange_scale_sigma = 0.01\n\
         height_bias_sigma_m = 0.01\ntag_offset_m = [0.0, 0.0, -0.05]\n"
    ));
    assert!(on.sensors.camera.has_systematic_errors());
    assert_eq!(on.sensors.camera.tag_offset_m, [0.0, 0.0, -0.05]);
    refused(
        &format!("{BASE}\n[sensors.camera]\nrange_bias_sigma_m = -0.01\n"),
        "range_bias_sigma_m",
        "sensors.camera.range_bias_sigma_m",
    );
    refused(
        &format!("{BASE}\n[sensors.camera]\nrange_scale_sigma = 0.5\n"),
        "range_scale_sigma",
        "sensors.camera.range_scale_sigma",
    );
    // A lens height error of more than a quarter of the mount height could put the lens
    // under the floor within four sigmas.
    refused(
        &format!("{BASE}\n[sensors.camera]\nheight_bias_sigma_m = 0.05\n"),
        "height_bias_sigma_m",
        "sensors.camera.height_bias_sigma_m",
    );
    refused(
        &format!("{BASE}\n[sensors.camera]\ntag_offset_m = [0.0, 1e308, 0.0]\n"),
        "tag_offset_m",
        "sensors.camera.tag_offset_m[2]",
    );
}
