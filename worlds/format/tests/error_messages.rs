//! Every class of world-file error gives ONE line naming the file, the line and the field path.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{BASE, assert_names, crate_path, line_of};
use worlds::{World, WorldError};

/// Loads a bad world that must fail, returning the error and the file's text.
fn load_bad(name: &str) -> (WorldError, String, String) {
    let path = crate_path(&format!("tests/bad/{name}"));
    let text = std::fs::read_to_string(&path).unwrap();
    let err = World::from_file(&path).expect_err("the bad world must be rejected");
    (err, text, path.display().to_string())
}

#[test]
fn syntax_error_names_file_line_and_key() {
    let (err, text, file) = load_bad("syntax.toml");
    assert!(matches!(err, WorldError::Syntax { .. }), "{err:?}");
    assert_names(
        &err,
        &file,
        line_of(&text, "duration_s = 60.0 s"),
        "world.duration_s",
    );
    let at = err.location().unwrap();
    assert_eq!(
        at.column,
        "duration_s = ".len() + 1,
        "column of the bad value: {at}"
    );
}

#[test]
fn unknown_field_names_the_key_and_the_allowed_ones() {
    let (err, text, file) = load_bad("unknown_field.toml");
    assert!(matches!(err, WorldError::UnknownField { .. }), "{err:?}");
    assert_names(&err, &file, line_of(&text, "mass = 2.0"), "robot[2].chassis.mass");
    assert!(err.to_string().contains("mass_kg"), "{err}");
    assert_eq!(err.location().unwrap().column, 1);
}

#[test]
fn wrong_type_names_the_value() {
    let (err, text, file) = load_bad("wrong_type.toml");
    assert!(matches!(err, WorldError::WrongType { .. }), "{err:?}");
    assert_names(&err, &file, line_of(&text, "mu = \"low\""), "floor.patch[1].mu");
    assert!(err.to_string().contains("\"low\""), "{err}");
}

#[test]
fn out_of_range_value_names_the_value_and_the_bound() {
    let (err, text, file) = load_bad("out_of_range.toml");
    assert!(matches!(err, WorldError::OutOfRange { .. }), "{err:?}");
    assert_names(
        &err,
        &file,
        line_of(&text, "wheel_radius_m = -0.02"),
        "robot[2].geometry.wheel_radius_m",
    );
    assert!(err.to_string().contains("-0.02"), "{err}");
    assert_eq!(err.location().unwrap().column, "wheel_radius_m = ".len() + 1);
}

#[test]
fn triangle_inequality_violation_names_the_longest_side() {
    let (err, text, file) = load_bad("triangle.toml");
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_names(&err, &file, line_of(&text, "l23_m = 2.5"), "formation.l23_m");
    assert!(
        err.to_string().contains("1.9"),
        "names the sum of the other sides: {err}"
    );
}

#[test]
fn two_robots_on_one_spot_are_inconsistent() {
    let (err, text, file) = load_bad("same_spot.toml");
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    let second_pose = text.rfind("pose = ").unwrap();
    let line = text[..second_pose].matches('\n').count() + 1;
    assert_names(&err, &file, line, "robot[2].pose");
    assert!(err.to_string().contains("0.000 m apart"), "{err}");
}

fn inline_err(text: &str) -> WorldError {
    let err = World::from_str(text, "inline.toml").expect_err("must be rejected");
    println!("message: {err}");
    err
}

#[test]
fn base_inline_world_is_valid() {
    let world = World::from_str(BASE, "inline.toml").unwrap();
    assert_eq!(world.robots.len(), 3);
}

#[test]
fn missing_required_key_names_the_table() {
    let text = BASE.replace("name = \"inline\"\n", "");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::MissingField { .. }), "{err:?}");
    assert_names(&err, "inline.toml", 1, "world");
    assert!(err.to_string().contains("`name`"), "{err}");
}

#[test]
fn unknown_enum_variant_is_a_wrong_type_at_the_value() {
    let text = format!("{BASE}feedback = \"estimated\"\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::WrongType { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "estimated"),
        "quadrotor.feedback",
    );
}

#[test]
fn unknown_field_inside_a_path_points_at_the_key() {
    let text = BASE.replace(
        "position = [0.0, 0.0, 1.5] }",
        "position = [0.0, 0.0, 1.5],\n  radius_m = 1.0 }",
    );
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::UnknownField { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "radius_m = 1.0"),
        "quadrotor.path.radius_m",
    );
}

#[test]
fn physics_step_other_than_1_or_2_ms_is_rejected() {
    let text = BASE.replace("duration_s = 60.0", "duration_s = 60.0\nphysics_step_s = 0.003");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::OutOfRange { .. }), "{err:?}");
    assert_names(&err, "inline.toml", 4, "world.physics_step_s");
    let ok = BASE.replace("duration_s = 60.0", "duration_s = 60.0\nphysics_step_s = 0.001");
    assert_eq!(
        World::from_str(&ok, "inline.toml")
            .unwrap()
            .settings
            .physics_step_s,
        0.001
    );
}

#[test]
fn friction_above_two_is_out_of_range() {
    let text = format!("{BASE}\n[floor]\nmu = 2.5\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::OutOfRange { .. }), "{err:?}");
    assert_names(&err, "inline.toml", line_of(&text, "mu = 2.5"), "floor.mu");
    assert!(err.to_string().contains("[0, 2]"), "{err}");
}

#[test]
fn duplicate_robot_id_names_the_second_robot() {
    let text = BASE.replace("id = 3", "id = 2");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    // The third [[robot]] now has `id = 2`: its line is the last `id = 2`.
    let line = text[..text.rfind("id = 2").unwrap()].matches('\n').count() + 1;
    assert_names(&err, "inline.toml", line, "robot[3].id");
}

#[test]
fn localisation_with_two_robots_is_inconsistent() {
    let text = BASE
        .replace("[formation]\n", "")
        .replace("[[robot]]\nid = 3\n", "");
    let text = text
        .replace("id = 1\n", "id = 1\npose = { x_m = 0.0, y_m = 0.0 }\n")
        .replace("id = 2\n", "id = 2\npose = { x_m = 1.0, y_m = 0.0 }\n")
        + "\n[localization]\nenabled = true\n";
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "enabled = true"),
        "localization.enabled",
    );
    assert!(err.to_string().contains("three robots"), "{err}");
}

#[test]
fn default_value_that_conflicts_is_located_at_its_table() {
    // localisation is on by default; with one robot the error points at line 1 and says so.
    let text = "[world]\nname = \"x\"\n\n[[robot]]\nid = 1\npose = { x_m = 0.0, y_m = 0.0 }\n";
    let err = inline_err(text);
    assert_names(&err, "inline.toml", 1, "localization.enabled");
    assert!(err.to_string().contains("default value"), "{err}");
}

#[test]
fn path_longer_than_the_world_is_inconsistent() {
    let text = BASE.replace(
        "[[robot]]\nid = 1\n",
        "[[robot]]\nid = 1\npath = { kind = \"line\", start = [0.0, 0.0, 0.0], end = [0.0, 10.0, 0.0], speed_mps = 0.1 }\n",
    );
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "end = [0.0, 10.0"),
        "robot[1].path",
    );
    assert!(err.to_string().contains("100 s"), "{err}");
}

#[test]
fn path_that_does_not_start_at_the_robot_is_inconsistent() {
    let text = BASE.replace(
        "[[robot]]\nid = 2\n",
        "[[robot]]\nid = 2\npath = { kind = \"hold\", position = [0.3, 0.0, 0.0] }\n",
    );
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "position = [0.3"),
        "robot[2].path",
    );
    assert!(err.to_string().contains("0.300000 m from"), "{err}");
}

#[test]
fn pose_given_for_a_formation_robot_is_inconsistent() {
    let text = BASE.replace("id = 2\n", "id = 2\npose = { x_m = 5.0, y_m = 0.0 }\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_names(&err, "inline.toml", line_of(&text, "x_m = 5.0"), "robot[2].pose");
}

#[test]
fn robot_inside_a_corridor_wall_is_inconsistent() {
    let text = format!("{BASE}\n[[corridor]]\ncentreline_m = [[-3.0, 0.0], [3.0, 0.0]]\nwidth_m = 0.6\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_names(&err, "inline.toml", line_of(&text, "[formation]"), "formation");
    assert!(err.to_string().contains("corridor[1]"), "{err}");
}

#[test]
fn too_sharp_corridor_turn_names_the_vertex() {
    let text = format!(
        "{BASE}\n[[corridor]]\ncentreline_m = [\n  [5.0, 0.0],\n  [9.0, 0.0],\n  [5.0, 0.5],\n]\nwidth_m = 1.0\n"
    );
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "[9.0, 0.0]"),
        "corridor[1].centreline_m[2]",
    );
}

#[test]
fn estimate_feedback_without_localisation_is_inconsistent() {
    let text = format!("{BASE}feedback = \"estimate\"\n\n[localization]\nenabled = false\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "\"estimate\""),
        "quadrotor.feedback",
    );
}

#[test]
fn value_inherited_from_robot_defaults_points_at_the_defaults() {
    let text = format!("{BASE}\n[robot_defaults.chassis]\nmass_kg = -1.0\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::OutOfRange { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "mass_kg = -1.0"),
        "robot[1].chassis.mass_kg",
    );
    assert!(
        err.to_string()
            .contains("inherited from robot_defaults.chassis.mass_kg"),
        "{err}"
    );
}

#[test]
fn wrong_type_in_robot_defaults_names_the_defaults_key() {
    let text = format!("{BASE}\n[robot_defaults.chassis]\nradius_m = \"big\"\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::WrongType { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "\"big\""),
        "robot_defaults.chassis.radius_m",
    );
}

#[test]
fn negative_seed_is_a_wrong_type() {
    let text = BASE.replace("duration_s = 60.0", "duration_s = 60.0\nseed = -1");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::WrongType { .. }), "{err:?}");
    assert_names(&err, "inline.toml", 4, "world.seed");
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let err = World::from_file("no/such/world.toml").expect_err("missing file");
    assert!(matches!(err, WorldError::Io { .. }), "{err:?}");
    assert!(err.to_string().starts_with("no/such/world.toml: "), "{err}");
}

#[test]
fn robots_crate_field_index_is_printed_one_based() {
    let text = format!(
        "{BASE}\n[robot_defaults.deviations]\ndiameter_factor = [1.0, 3.0, 1.0]\narm_factor = [1.0, 1.0, 1.0]\n"
    );
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::OutOfRange { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "diameter_factor"),
        "robot[1].deviations.diameter_factor[2]",
    );
    let col = "diameter_factor = [1.0, ".len() + 1;
    assert_eq!(err.location().unwrap().column, col, "points at the 3.0");
}

#[test]
fn formation_control_wrong_type_points_at_the_controller_value() {
    let text = format!("{BASE}\n[formation_control]\nenabled = true\nk_xy = \"fast\"\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::WrongType { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "\"fast\""),
        "formation_control.k_xy",
    );
    assert_eq!(err.location().unwrap().column, "k_xy = ".len() + 1, "{err}");
}

#[test]
fn formation_control_wrong_type_of_a_world_key_points_at_it() {
    let text = format!("{BASE}\n[formation_control]\nmode = \"angular\"\nrate_hz = \"20\"\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::WrongType { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "rate_hz"),
        "formation_control.rate_hz",
    );
}

#[test]
fn formation_control_unknown_key_lists_world_and_controller_keys() {
    let text = format!("{BASE}\n[formation_control]\nenabled = true\nk_xy_per_s = 0.5\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::UnknownField { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "k_xy_per_s"),
        "formation_control.k_xy_per_s",
    );
    assert_eq!(err.location().unwrap().column, 1);
    let msg = err.to_string();
    for key in ["`rate_hz`", "`enabled`", "`k_xy`", "`heading_rule`"] {
        assert!(msg.contains(key), "lists {key}: {msg}");
    }
    assert!(!msg.contains("`dt_s`"), "dt_s is not writable: {msg}");
}

#[test]
fn formation_control_dt_s_is_refused_in_favour_of_rate_hz() {
    let text = format!("{BASE}\n[formation_control]\ndt_s = 0.1\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::UnknownField { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "dt_s"),
        "formation_control.dt_s",
    );
    assert!(err.to_string().contains("rate_hz"), "{err}");
}

#[test]
fn formation_control_values_are_checked_by_the_controller() {
    let text = format!("{BASE}\n[formation_control]\nenabled = true\nsolvability_threshold = 1.5\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::OutOfRange { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "solvability_threshold"),
        "formation_control.solvability_threshold",
    );
    assert!(err.to_string().contains("1.5"), "{err}");
}

#[test]
fn formation_control_without_localisation_is_inconsistent() {
    let text = format!("{BASE}\n[formation_control]\nenabled = true\n\n[localization]\nenabled = false\n");
    formation_control_enabled_is_inconsistent(&text);
}

/// Asserts that `text` is refused as inconsistent at `formation_control.enabled`.
fn formation_control_enabled_is_inconsistent(text: &str) -> WorldError {
    let err = inline_err(text);
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(text, "[formation_control]") + 1,
        "formation_control.enabled",
    );
    err
}

#[test]
fn formation_control_keys_reach_the_controller_config() {
    let text = format!(
        "{BASE}\n[formation_control]\nenabled = true\nrate_hz = 10.0\nmode = \"angular\"\n\
         heading_rule = \"max-solvability\"\nk_omega = 0.7\nmax_speed_m_s = 0.25\n"
    );
    let w = World::from_str(&text, "inline.toml").unwrap();
    let fc = &w.formation_control;
    assert!(fc.enabled);
    assert_eq!(fc.rate_hz, 10.0);
    let c = &fc.controller;
    assert_eq!(c.mode, worlds::ControlMode::Angular);
    assert_eq!(c.heading_rule, worlds::HeadingRule::MaxSolvability);
    assert_eq!((c.k_omega, c.max_speed_m_s, c.dt_s), (0.7, Some(0.25), 0.1));
    // Keys not written keep the controller's defaults.
    let d = worlds::FormationControllerConfig::default();
    assert_eq!(
        (c.k_xy, c.solvability_threshold),
        (d.k_xy, d.solvability_threshold)
    );
}

#[test]
fn triad_order_number_beyond_the_robots_names_the_element() {
    let text = format!("{BASE}\n[localization.triad]\nkind = \"dop-threshold\"\norder = [1, 4]\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "order = [1, 4]"),
        "localization.triad.order[2]",
    );
    assert_eq!(err.location().unwrap().column, "order = [1, ".len() + 1, "{err}");
    assert!(
        err.to_string()
            .contains("outside 1 to 1, the triads of the world's 3 robots"),
        "{err}"
    );
}

#[test]
fn triad_order_listing_a_triad_twice_is_inconsistent() {
    let five = BASE.replace(
        "[quadrotor]",
        "[[robot]]\nid = 4\npose = { x_m = 3.0, y_m = 0.0 }\n\n[[robot]]\nid = 5\npose = { x_m = 3.0, y_m = 3.0 }\n\n[quadrotor]",
    );
    let text = format!("{five}\n[localization.triad]\nkind = \"dop-threshold\"\norder = [1, 7, 10, 7]\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "order = "),
        "localization.triad.order[4]",
    );
    assert!(err.to_string().contains("f234"), "{err}");
    let ok = text.replace("[1, 7, 10, 7]", "[1, 7, 10]");
    assert!(World::from_str(&ok, "inline.toml").is_ok());
}

#[test]
fn triad_policy_without_order_names_the_table() {
    let text = format!("{BASE}\n[localization.triad]\nkind = \"dop-threshold\"\nthreshold = 3.0\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::MissingField { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "[localization.triad]"),
        "localization.triad",
    );
    assert!(err.to_string().contains("`order`"), "{err}");
}

#[test]
fn triad_policy_unknown_key_points_at_the_key() {
    let text = format!("{BASE}\n[localization.triad]\nkind = \"nearest\"\npolicy = \"nearest\"\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::UnknownField { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "policy = "),
        "localization.triad.policy",
    );
}

#[test]
fn triad_policy_unknown_kind_is_a_wrong_type() {
    let text = format!("{BASE}\n[localization.triad]\nkind = \"nearst\"\n");
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::WrongType { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "nearst"),
        "localization.triad.kind",
    );
    assert!(
        err.to_string().contains("dop-threshold"),
        "lists the kinds: {err}"
    );
}

#[test]
fn robot_path_into_a_wall_names_the_path_time_and_wall() {
    // The formation starts clear of the corridor's walls but its line runs out through the
    // right wall (the corridor is 1.5 m wide around y = 0, the path heads to y = -3).
    let text = BASE.replace(
        "[[robot]]\nid = 1\n",
        "[[robot]]\nid = 1\npath = { kind = \"line\", start = [0.0, 0.0, 0.0], end = [0.0, -3.0, 0.0], speed_mps = 0.1 }\npath_frame = \"start\"\n",
    ) + "\n[[corridor]]\ncentreline_m = [[-3.0, 0.0], [3.0, 0.0]]\nwidth_m = 1.5\n";
    let err = inline_err(&text);
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_names(
        &err,
        "inline.toml",
        line_of(&text, "end = [0.0, -3.0"),
        "robot[1].path",
    );
    let msg = err.to_string();
    assert!(msg.contains("corridor[1]"), "{msg}");
    // Robot 1 starts at y = 0.2653 m; its 0.2 m chassis reaches the right wall's face
    // (y = -0.75 m) at y = -0.55 m, after (0.2653 + 0.55) / 0.1 = 8.153 s: the first sample
    // on the PATH_CHECK_STEP_S = 0.05 s grid past it is 8.20 s.
    assert_eq!(worlds::PATH_CHECK_STEP_S, 0.05);
    assert!(msg.contains("t = 8.20 s"), "{msg}");
    assert!(msg.contains("(-0.480, -0.555) m"), "{msg}");
}

#[test]
fn formation_control_needs_exactly_three_robots() {
    let mut text = String::from("[world]\nname = \"four\"\nduration_s = 60.0\n");
    for (id, x, y) in [(1, 0.0, 0.0), (2, 1.0, 0.0), (3, 0.0, 1.0), (4, 1.0, 1.0)] {
        text += &format!("\n[[robot]]\nid = {id}\npose = {{ x_m = {x}, y_m = {y} }}\n");
    }
    text += "\n[quadrotor]\nstart = { x_m = 0.0, y_m = 0.0, z_m = 1.5 }\n\
             path = { kind = \"hold\", position = [0.0, 0.0, 1.5] }\n\
             \n[localization]\nenabled = true\n\n[formation_control]\nenabled = true\n";
    let err = formation_control_enabled_is_inconsistent(&text);
    assert!(
        err.to_string().contains("three robots; this world has 4"),
        "{err}"
    );
}

/// A duplicate key under an array-of-tables entry named the key *before* it (deleting the second
/// `[[wall]]` header of rt_square_lrf reported `wall[1].end_m[2]`): the recoverable parse keeps
/// the first definition only, and the nearest node to the error was the previous value.
#[test]
fn a_duplicate_key_names_itself_and_its_table() {
    let shipped = worlds::read_file(&worlds::shipped_world_path("rt_square_lrf.toml")).unwrap();
    let second_wall = shipped.match_indices("[[wall]]").nth(1).unwrap().0;
    let text = format!(
        "{}{}",
        &shipped[..second_wall],
        &shipped[second_wall + "[[wall]]\n".len()..]
    );
    let err = World::from_str(&text, "rt_square_lrf.toml").unwrap_err();
    let dup_line = text[..second_wall].lines().count() + 1;
    assert_names(&err, "rt_square_lrf.toml", dup_line, "wall[1].start_m");
    assert!(err.to_string().ends_with("duplicate key"), "{err}");

    // In an inline table, and in the first table, the path is the same key.
    let inline = BASE.replacen("z_m = 1.5 }", "z_m = 1.5, z_m = 2.0 }", 1);
    assert_ne!(inline, BASE, "BASE has an inline quadrotor start");
    let err = World::from_str(&inline, "inline.toml").unwrap_err();
    assert_eq!(err.field(), Some("quadrotor.start.z_m"), "{err}");
    let twice = BASE.replacen("duration_s = 60.0", "duration_s = 60.0\nduration_s = 6.0", 1);
    let err = World::from_str(&twice, "twice.toml").unwrap_err();
    assert_eq!(err.field(), Some("world.duration_s"), "{err}");
}
