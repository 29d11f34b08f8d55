//! UMB calibration in simulation recovers the true wheel factors (Sec. 4.1, Table 4.1).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod cli_support;

use cli_support::mrl_printed;
use sim::calibration::calibrate;
use worlds::{World, shipped_world_path};

#[test]
fn umb_calibration_recovers_table_4_1_factors() {
    let world = World::from_file(shipped_world_path("umb_calibration.toml")).unwrap();
    let truth = world.robots[0].deviations.clone();
    let result = calibrate(&world, 1).unwrap();
    let est = &result.calibration.correction;
    for i in 0..3 {
        let d = est.c_umb[i] / truth.diameter_factor[i] - 1.0;
        let a = est.e_b[i] / truth.arm_factor[i] - 1.0;
        println!(
            "wheel {}: diameter {:+.4} %, arm {:+.4} %",
            i + 1,
            100.0 * d,
            100.0 * a
        );
        assert!(
            d.abs() < 0.002,
            "wheel {} diameter factor {} vs {}",
            i + 1,
            est.c_umb[i],
            truth.diameter_factor[i]
        );
        assert!(
            a.abs() < 0.005,
            "wheel {} arm factor {} vs {}",
            i + 1,
            est.e_b[i],
            truth.arm_factor[i]
        );
    }
}

#[test]
fn mrl_calibrate_prints_the_factors_and_check_rejects_bad_worlds() {
    let (status, text, stderr) = mrl_printed(&[
        "calibrate",
        &shipped_world_path("umb_calibration.toml").to_string_lossy(),
    ]);
    assert!(status.success(), "{stderr}");
    assert!(text.contains("c_umb = [1.01"), "{text}");

    for (file, field) in [
        ("syntax.toml", ""),
        ("unknown_field.toml", "robot[2].chassis.mass"),
        ("wrong_type.toml", "floor.patch[1].mu"),
        ("out_of_range.toml", "robot[2].geometry.wheel_radius_m"),
        ("triangle.toml", "formation.l23_m"),
    ] {
        let path = shipped_world_path("format/tests/bad").join(file);
        let good = shipped_world_path("hover.toml");
        let (status, _, err) = mrl_printed(&["check", &good.to_string_lossy(), &path.to_string_lossy()]);
        assert_eq!(status.code(), Some(2), "{file}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{file}: one line expected: {err}");
        assert!(err.contains(file) && err.contains(field), "{file}: {err}");
        // file:line:column
        let after = &err[err.find(file).unwrap() + file.len()..];
        let mut parts = after.trim_start_matches(':').split(':');
        let line: u32 = parts.next().unwrap().parse().expect("a line number");
        let column: u32 = parts.next().unwrap().parse().expect("a column number");
        assert!(line >= 1 && column >= 1, "{file}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn check_reports_every_bad_world_not_only_the_first() {
    let bad = shipped_world_path("format/tests/bad");
    let (a, b) = (bad.join("unknown_field.toml"), bad.join("triangle.toml"));
    let good = shipped_world_path("hover.toml");
    let (status, stdout, stderr) = mrl_printed(&[
        "check",
        &a.to_string_lossy(),
        &good.to_string_lossy(),
        &b.to_string_lossy(),
    ]);
    assert_eq!(status.code(), Some(2), "{stderr}");
    let lines: Vec<&str> = stderr.trim().lines().collect();
    assert_eq!(lines.len(), 2, "one line per bad file: {stderr}");
    assert!(
        lines[0].contains("unknown_field.toml") && lines[0].contains("robot[2].chassis.mass"),
        "{stderr}"
    );
    assert!(
        lines[1].contains("triangle.toml") && lines[1].contains("formation.l23_m"),
        "{stderr}"
    );
    assert!(stdout.contains("hover.toml: ok (3 robots"), "{stdout}");
}

#[test]
fn check_of_a_directory_validates_its_world_files_and_skips_cargo_toml() {
    let dir = shipped_world_path("hover.toml").parent().unwrap().to_path_buf();
    let (status, stdout, stderr) = mrl_printed(&["check", &dir.to_string_lossy()]);
    assert!(status.success(), "{stderr}");
    let shipped = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            name.ends_with(".toml") && name != "Cargo.toml"
        })
        .count();
    assert!(shipped >= 11, "{shipped} world files");
    assert_eq!(
        stdout.lines().filter(|l| l.contains(": ok (")).count(),
        shipped,
        "{stdout}"
    );
    assert!(
        !stdout.contains("Cargo.toml") && stderr.is_empty(),
        "{stdout}{stderr}"
    );
}

/// `mrl check worlds/*.toml` as a shell expands it: every `*.toml` file in `worlds/` is a world
/// (the format's crate lives in `worlds/format/`, out of the glob's way).
#[test]
fn check_of_every_toml_file_in_worlds_passes() {
    let dir = shipped_world_path("hover.toml").parent().unwrap().to_path_buf();
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "toml"))
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert!(files.len() >= 11, "{files:?}");
    let args: Vec<&str> = std::iter::once("check")
        .chain(files.iter().map(String::as_str))
        .collect();
    let (status, stdout, stderr) = mrl_printed(&args);
    assert!(status.success(), "{stdout}{stderr}");
    assert_eq!(
        stdout.lines().filter(|l| l.contains(": ok (")).count(),
        files.len(),
        "{stdout}"
    );
}

/// `mrl calibrate --seed S --set KEY=VALUE` calibrates the world as `mrl run` would run it: with
/// encoder noise switched on the estimate moves off the noise-free one, and the seed chooses
/// the noise.
#[test]
fn mrl_calibrate_takes_a_seed_and_overrides() {
    let world = shipped_world_path("umb_calibration.toml")
        .to_string_lossy()
        .into_owned();
    let calibrate = |extra: &[&str]| {
        let args = [&["calibrate", world.as_str()][..], extra].concat();
        let (status, text, stderr) = mrl_printed(&args);
        assert!(status.success(), "{stderr}");
        let e_b = text
            .lines()
            .find(|l| l.starts_with("e_b = ["))
            .unwrap_or_else(|| panic!("no e_b line in\n{text}"))
            .to_owned();
        (text, e_b)
    };
    let (quiet, quiet_e_b) = calibrate(&[]);
    assert!(quiet.contains("seed 3, encoder noise off"), "{quiet}");
    let noise = ["--set", "sensors.encoder.noise=true"];
    let (noisy, e_b_5) = calibrate(&[&["--seed", "5"][..], &noise[..]].concat());
    assert!(noisy.contains("seed 5, encoder noise on"), "{noisy}");
    let (_, e_b_6) = calibrate(&[&["--seed", "6"][..], &noise[..]].concat());
    assert_ne!(e_b_5, quiet_e_b, "encoder noise on must change the estimate");
    assert_ne!(e_b_5, e_b_6, "another seed must draw other encoder noise");
}
