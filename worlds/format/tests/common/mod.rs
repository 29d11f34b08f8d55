//! Helpers shared by the integration tests of the `worlds` crate.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use worlds::WorldError;

/// Path of a file relative to the crate directory.
pub fn crate_path(relative: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(relative)
}

/// 1-based line of the first line of `text` containing `needle` (panics if none does).
pub fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .map(|i| i + 1)
        .unwrap_or_else(|| panic!("no line contains {needle:?}"))
}

/// Robots 1, 2 and 3 with every key defaulted (placed by a `[formation]` table), as TOML.
#[macro_export]
macro_rules! three_robots {
    () => {
        "[[robot]]\nid = 1\n\n[[robot]]\nid = 2\n\n[[robot]]\nid = 3\n"
    };
}

/// A quadrotor holding 1.5 m above the origin, as TOML.
#[macro_export]
macro_rules! hovering_quadrotor {
    () => {
        "[quadrotor]\npath = { kind = \"hold\", position = [0.0, 0.0, 1.5] }\n"
    };
}

/// A small valid world with three robots and a quadrotor, for inline variations.
pub const BASE: &str = concat!(
    "[world]\nname = \"inline\"\nduration_s = 60.0\n\n[formation]\n\n",
    three_robots!(),
    "\n[quadrotor]\nstart = { x_m = 0.0, y_m = 0.0, z_m = 1.5 }\n",
    "path = { kind = \"hold\", position = [0.0, 0.0, 1.5] }\n"
);

/// The shipped world files.
pub const SHIPPED: [&str; 11] = worlds::SHIPPED_WORLDS;

/// Asserts the one-line message `FILE:LINE:COL: FIELD: ...`.
pub fn assert_names(err: &WorldError, file: &str, line: usize, field: &str) {
    let msg = err.to_string();
    println!("message: {msg}");
    assert!(!msg.contains('\n'), "message must be one line: {msg:?}");
    let prefix = format!("{file}:{line}:");
    assert!(
        msg.starts_with(&prefix),
        "expected prefix {prefix:?}, got {msg:?}"
    );
    assert!(
        msg.contains(&format!(": {field}: ")),
        "expected field {field:?} in {msg:?}"
    );
    assert_eq!(err.location().map(|l| l.line), Some(line), "{msg}");
    assert_eq!(err.field(), Some(field), "{msg}");
}
