//! `[robot_defaults]` merges under every `[[robot]]`, and robot paths are offsets from the start.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use robots::PathSpec;
use worlds::{PathFrame, World, WorldError};

const TEXT: &str = r#"
[world]
name = "defaults"
duration_s = 100.0
[localization]
enabled = false
[formation]
centre_m = [2.0, 1.0]

[robot_defaults]
path = { kind = "line", start = [0.0, 0.0, 0.0], end = [0.0, 5.0, 0.0], speed_mps = 0.1 }
[robot_defaults.chassis]
mass_kg = 3.5
radius_m = 0.15

[[robot]]
id = 1

[[robot]]
id = 2
chassis = { mass_kg = 1.25 }

[[robot]]
id = 3
path = { kind = "hold", position = [0.0, 0.0, 0.0] }

[[robot]]
id = 4
pose = { x_m = -3.0, y_m = 4.0, yaw_rad = 0.5 }
path_frame = "world"
path = { kind = "line", start = [-3.0, 4.0, 0.0], end = [-3.0, 6.0, 0.0], speed_mps = 0.1 }
"#;

#[test]
fn defaults_fill_missing_keys_and_own_keys_win() {
    let w = World::from_str(TEXT, "defaults.toml").unwrap();
    let mass: Vec<f64> = w.robots.iter().map(|r| r.chassis.mass_kg).collect();
    assert_eq!(mass, vec![3.5, 1.25, 3.5, 3.5]);
    let radius: Vec<f64> = w.robots.iter().map(|r| r.chassis.radius_m).collect();
    assert_eq!(
        radius,
        vec![0.15; 4],
        "robot 2's own chassis table merges key by key"
    );
    assert!(
        matches!(w.robots[2].path, PathSpec::Hold { .. }),
        "own path replaces the default whole"
    );
}

#[test]
fn start_frame_paths_move_with_each_robot() {
    let w = World::from_str(TEXT, "defaults.toml").unwrap();
    for r in &w.robots[..2] {
        assert_eq!(r.path_frame, PathFrame::Start);
        let PathSpec::Line {
            start,
            end: Some(end),
            ..
        } = r.world_path()
        else {
            panic!("line")
        };
        let (x, y) = (r.start_pose.x_m, r.start_pose.y_m);
        assert_eq!(start, [x, y, 0.0], "robot {}", r.id);
        assert_eq!(end, [x, y + 5.0, 0.0], "robot {}", r.id);
    }
    let r4 = w.robot(4).unwrap();
    assert_eq!(r4.world_path(), r4.path, "world-frame paths are used as written");
}

#[test]
fn robot_defaults_may_not_set_an_id() {
    let text = TEXT.replace("[robot_defaults]\n", "[robot_defaults]\nid = 7\n");
    let err = World::from_str(&text, "defaults.toml").unwrap_err();
    println!("{err}");
    assert!(matches!(err, WorldError::Inconsistent { .. }), "{err:?}");
    assert_eq!(err.field(), Some("robot_defaults.id"));
    let line = text.lines().position(|l| l == "id = 7").unwrap() + 1;
    assert_eq!(err.location().unwrap().line, line);
}

#[test]
fn unknown_key_in_robot_defaults_is_named_there() {
    let text = TEXT.replace("mass_kg = 3.5", "mass_kg = 3.5\nmas_kg = 1.0");
    let err = World::from_str(&text, "defaults.toml").unwrap_err();
    println!("{err}");
    assert!(matches!(err, WorldError::UnknownField { .. }), "{err:?}");
    assert_eq!(err.field(), Some("robot_defaults.chassis.mas_kg"));
    let line = text.lines().position(|l| l == "mas_kg = 1.0").unwrap() + 1;
    assert_eq!(err.location().unwrap().line, line);
}
