//! `--set KEY=VALUE` overrides: an overridden world equals the world file with the value written
//! in it, and an override the format refuses is refused with the override named.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use worlds::{Override, World, shipped_world_path};

fn shipped(name: &str) -> (String, String) {
    let path = shipped_world_path(name);
    (
        std::fs::read_to_string(&path).expect("shipped world readable"),
        path.display().to_string(),
    )
}

fn set(args: &[&str]) -> Vec<Override> {
    args.iter()
        .map(|a| Override::from_arg(a).expect("override parses"))
        .collect()
}

fn refusal(world: &str, args: &[&str]) -> String {
    let (text, file) = shipped(world);
    World::from_str_with(&text, &file, &set(args))
        .expect_err("override accepted")
        .to_string()
}

#[test]
fn an_override_equals_the_value_written_in_the_file() {
    let (text, file) = shipped("rt_circle.toml");
    let edited = text.replace(
        "speed_mps = 0.1\nstart_angle_rad",
        "speed_mps = 0.2\nstart_angle_rad",
    );
    assert_ne!(edited, text, "the fixture's quadrotor path line moved");
    let by_file = World::from_str(&edited, &file).expect("edited world valid");
    let by_set = World::from_str_with(&text, &file, &set(&["quadrotor.path.speed_mps=0.2"])).expect("valid");
    assert_eq!(by_set, by_file);
    let unchanged = World::from_str(&text, &file).expect("valid");
    assert_ne!(by_set, unchanged);
}

#[test]
fn an_override_may_create_a_key_left_to_its_default() {
    let (text, file) = shipped("rt_circle.toml");
    assert!(
        !text.contains("[recording]"),
        "the fixture has a [recording] table"
    );
    let world = World::from_str_with(
        &text,
        &file,
        &set(&[
            "recording.output_dir=\"elsewhere\"",
            "localization.particles=250",
            "world.seed=7",
        ]),
    )
    .expect("valid");
    assert_eq!(world.recording.output_dir, "elsewhere");
    assert_eq!(world.localization.particles, 250);
    assert_eq!(world.settings.seed, 7);
}

#[test]
fn overrides_apply_in_order_and_reach_one_robot() {
    let (text, file) = shipped("linear_five.toml");
    let base = World::from_str(&text, &file).expect("valid");
    let x_m = base.robots[1]
        .pose
        .as_ref()
        .map(|p| p.x_m)
        .expect("robot 2 has a pose")
        + 0.05;
    let world = World::from_str_with(
        &text,
        &file,
        &set(&["robot[2].pose.x_m=9.0", &format!("robot[2].pose.x_m={x_m}")]),
    )
    .expect("valid");
    assert_eq!(world.robots[1].pose.as_ref().map(|p| p.x_m), Some(x_m));
    assert_eq!(world.robots[0], base.robots[0]);
}

#[test]
fn a_value_out_of_range_names_the_override_and_the_field() {
    let e = refusal("rt_circle.toml", &["sensors.camera.range_sigma_m=-1"]);
    assert!(
        e.starts_with("--set sensors.camera.range_sigma_m=-1: sensors.camera.range_sigma_m: "),
        "{e}"
    );
}

#[test]
fn an_unknown_key_and_a_wrong_type_are_refused_as_in_a_file() {
    let e = refusal("rt_circle.toml", &["sensors.camera.range_sigma=0.1"]);
    assert!(
        e.starts_with("--set sensors.camera.range_sigma=0.1: sensors.camera.range_sigma: "),
        "{e}"
    );
    assert!(e.contains("unknown field"), "{e}");
    let e = refusal("rt_circle.toml", &["localization.particles=\"many\""]);
    assert!(
        e.starts_with("--set localization.particles=\"many\": localization.particles: "),
        "{e}"
    );
    let e = refusal("rt_circle.toml", &["nonsense.key=1"]);
    assert!(e.starts_with("--set nonsense.key=1: "), "{e}");
}

#[test]
fn an_element_the_file_lacks_is_refused() {
    let e = refusal("rt_circle.toml", &["robot[4].pose.x_m=1.0"]);
    assert!(
        e.starts_with("--set robot[4].pose.x_m=1.0: robot has 3 elements"),
        "{e}"
    );
    let e = refusal("rt_circle.toml", &["world.name.x=1"]);
    assert!(e.contains("world.name is a string, not a table"), "{e}");
}

#[test]
fn errors_in_the_file_still_name_the_file() {
    let (text, file) = shipped("rt_circle.toml");
    let broken = text.replace("l12_m = 0.98", "l12_m = -0.98");
    let e = World::from_str_with(&broken, &file, &set(&["localization.particles=250"]))
        .expect_err("accepted")
        .to_string();
    assert!(e.starts_with(&format!("{file}:")), "{e}");
    assert!(e.contains("formation.l12_m"), "{e}");
}
