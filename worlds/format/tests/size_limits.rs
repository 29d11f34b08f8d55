//! Worlds that `mrl check` accepted but `mrl run` could not run in bounded memory and time, or ran
//! as something no world means, are refused at check time with their field: 10,000 `[[robot]]`s
//! passed check and made `run` abort allocating the triad table (C(n,3) rows); thousands of walls
//! made the path checks and the scan matcher cost walls × samples; a quadrotor starting or held
//! inside a wall was accepted and pushed out of it by the contact solver.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use worlds::{MAX_ROBOTS, MAX_WALLS, World, shipped_world_path};

const HEADER: &str = "[world]\nname = \"limits\"\nseed = 1\nduration_s = 1.0\nphysics_step_s = 0.002\n\n\
                      [localization]\nenabled = false\n\n[sensors.camera]\nenabled = false\n";

/// `n` robots one metre apart on the x axis, standing still.
fn robots(n: usize) -> String {
    (0..n)
        .map(|k| {
            format!(
                "\n[[robot]]\nid = {}\npose = {{ x_m = {k}.0, y_m = 0.0, yaw_rad = 0.0 }}\n",
                k + 1
            )
        })
        .collect()
}

/// `n` short walls 1 m apart along y = 5.
fn walls(n: usize) -> String {
    (0..n)
        .map(|k| format!("\n[[wall]]\nstart_m = [{k}.0, 5.0]\nend_m = [{k}.5, 5.0]\n"))
        .collect()
}

/// The line of `needle`'s `occurrence`-th appearance (1-based) in `text`.
fn line_of(text: &str, needle: &str, occurrence: usize) -> usize {
    let at = text.match_indices(needle).nth(occurrence - 1).unwrap().0;
    text[..at].lines().count() + 1
}

#[test]
fn more_robots_than_the_triad_enumeration_takes_are_refused_at_the_first_extra_robot() {
    let ok = format!("{HEADER}{}", robots(MAX_ROBOTS));
    World::from_str(&ok, "limits.toml").expect("MAX_ROBOTS robots are a valid world");

    let text = format!("{HEADER}{}", robots(MAX_ROBOTS + 1));
    let e = World::from_str(&text, "limits.toml").unwrap_err().to_string();
    let line = line_of(&text, "[[robot]]", MAX_ROBOTS + 1);
    assert!(e.starts_with(&format!("limits.toml:{line}:")), "{e}");
    assert!(e.contains(&format!("robot[{}]", MAX_ROBOTS + 1)), "{e}");
    assert!(
        e.contains(&format!(
            "at most {MAX_ROBOTS} [[robot]]s, got {}",
            MAX_ROBOTS + 1
        )),
        "{e}"
    );
}

#[test]
fn more_walls_than_the_limit_are_refused_at_the_first_extra_wall() {
    let ok = format!("{HEADER}{}{}", robots(3), walls(MAX_WALLS));
    World::from_str(&ok, "limits.toml").expect("MAX_WALLS walls are a valid world");

    let text = format!("{HEADER}{}{}", robots(3), walls(MAX_WALLS + 1));
    let e = World::from_str(&text, "limits.toml").unwrap_err().to_string();
    let line = line_of(&text, "[[wall]]", MAX_WALLS + 1);
    assert!(e.starts_with(&format!("limits.toml:{line}:")), "{e}");
    assert!(e.contains(&format!("wall[{}]", MAX_WALLS + 1)), "{e}");
    assert!(
        e.contains(&format!("at most {MAX_WALLS} walls, got {}", MAX_WALLS + 1)),
        "{e}"
    );
}

#[test]
fn corridor_walls_count_toward_the_wall_limit() {
    let path = shipped_world_path("corridor_turn.toml");
    let shipped = worlds::read_file(&path).unwrap();
    let base = World::from_str(&shipped, "corridor_turn.toml").unwrap();
    let existing = base.wall_segments().len();
    assert!(existing > 2, "corridor_turn has {existing} wall segments");
    // Enough extra [[wall]]s far away that the walls alone stay within the limit but the corridor's
    // walls push the total over it.
    let extra: String = (0..MAX_WALLS - 2)
        .map(|k| format!("\n[[wall]]\nstart_m = [{k}.0, 100.0]\nend_m = [{k}.5, 100.0]\n"))
        .collect();
    let text = format!("{shipped}{extra}");
    let e = World::from_str(&text, "corridor_turn.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("corridor[1]"), "{e}");
    assert!(e.contains(&format!("at most {MAX_WALLS} walls")), "{e}");
}

fn quadrotor_world(start: &str, path: &str) -> String {
    format!(
        "{HEADER}{}{}\n[quadrotor]\nstart = {start}\npath = {path}\n",
        robots(3),
        "\n[[wall]]\nstart_m = [0.0, 3.0]\nend_m = [4.0, 3.0]\nheight_m = 1.0\n"
    )
}

#[test]
fn a_quadrotor_starting_inside_a_wall_is_refused_at_its_start() {
    let text = quadrotor_world(
        "{ x_m = 2.0, y_m = 3.05, z_m = 0.0 }",
        "{ kind = \"hold\", position = [2.0, 1.0, 1.5] }",
    );
    let e = World::from_str(&text, "limits.toml").unwrap_err().to_string();
    assert!(e.contains("quadrotor.start"), "{e}");
    assert!(e.contains("inside the wall"), "{e}");
    assert!(e.contains("wall[1]"), "{e}");
    assert!(
        e.starts_with(&format!("limits.toml:{}:", line_of(&text, "start = {", 1))),
        "{e}"
    );
}

#[test]
fn a_quadrotor_held_inside_a_wall_is_refused_at_its_path() {
    let text = quadrotor_world(
        "{ x_m = 2.0, y_m = 1.0, z_m = 0.0 }",
        "{ kind = \"hold\", position = [2.0, 3.0, 0.5] }",
    );
    let e = World::from_str(&text, "limits.toml").unwrap_err().to_string();
    assert!(e.contains("quadrotor.path"), "{e}");
    assert!(e.contains("at t = 0.00 s"), "{e}");
    assert!(e.contains("inside the wall"), "{e}");
}

#[test]
fn a_quadrotor_over_a_wall_or_clear_of_it_is_accepted() {
    // Above the wall's 1 m top, and beside it with the body (half side 0.2/sqrt 2 = 0.141 m)
    // clear of the 0.1 m thick wall: 0.2 m from its centreline.
    for (start, path) in [
        (
            "{ x_m = 2.0, y_m = 1.0, z_m = 0.0 }",
            "{ kind = \"hold\", position = [2.0, 3.0, 1.5] }",
        ),
        (
            "{ x_m = 2.0, y_m = 3.2, z_m = 0.0 }",
            "{ kind = \"hold\", position = [2.0, 3.2, 0.5] }",
        ),
    ] {
        let text = quadrotor_world(start, path);
        if let Err(e) = World::from_str(&text, "limits.toml") {
            panic!("start {start}, path {path}: refused: {e}");
        }
    }
}
