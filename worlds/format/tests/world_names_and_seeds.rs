//! A world's name is one folder under the recordings' output folder, and its seed stays within
//! the documented 0 to 2^63 - 1: a name such as `../../escape` made `mrl run` write outside
//! `recordings/out/`, and `seed = 9223372036854775808` was accepted.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use worlds::{Override, World, shipped_world_path};

fn hover_with(arg: &str) -> Result<World, String> {
    let path = shipped_world_path("hover.toml");
    World::from_file_with(&path, &[Override::from_arg(arg).unwrap()]).map_err(|e| e.to_string())
}

#[test]
fn a_name_that_is_not_one_folder_is_refused() {
    for name in ["../../escape", "/tmp/abs", "a\\\\b", "..", ".", "tab\\there"] {
        let e = hover_with(&format!("world.name=\"{name}\"")).expect_err(name);
        assert!(
            e.contains("world.name: ") && e.contains("must be one folder name"),
            "{name}: {e}"
        );
    }
    assert!(hover_with("world.name=\"hover 2.b\"").is_ok());
}

#[test]
fn a_seed_beyond_2_pow_63_minus_1_is_refused() {
    assert!(hover_with("world.seed=9223372036854775807").is_ok());
    let path = shipped_world_path("hover.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("seed = 4", "seed = 9223372036854775808");
    let e = World::from_str(&text, "hover.toml")
        .expect_err("seed 2^63 accepted")
        .to_string();
    assert!(e.contains("world.seed: "), "{e}");
}
