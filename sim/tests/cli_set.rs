//! `mrl run --set`: the overrides change the run, and summary.json and the recording's
//! settings name them, so `mrl report` rebuilds the overridden world's summary.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use serde_json::Value;

mod cli_support;
use cli_support::mrl;

fn scratch(name: &str) -> PathBuf {
    cli_support::scratch("cli-set", name)
}

fn hover() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../worlds/hover.toml")
        .display()
        .to_string()
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn overrides_change_the_run_and_are_recorded() {
    let (plain, set) = (scratch("plain"), scratch("set"));
    let world = hover();
    let base = [
        "run",
        world.as_str(),
        "--duration",
        "3",
        "--quiet",
        "--no-rrd",
        "--out",
    ];
    let out = mrl(&[&base[..], &[plain.to_str().unwrap(), "--no-mcap"]].concat());
    assert!(out.status.success(), "{out:?}");
    let args = [
        "--set",
        "sensors.camera.range_sigma_m=0.2",
        "--set",
        "localization.active=pf",
    ];
    let out = mrl(&[&base[..], &[set.to_str().unwrap()], &args[..]].concat());
    assert!(out.status.success(), "{out:?}");
    let (p, s) = (summary(&plain), summary(&set));
    assert_eq!(p["overrides"], serde_json::json!([]));
    assert_eq!(
        s["overrides"],
        serde_json::json!(["sensors.camera.range_sigma_m=0.2", "localization.active=\"pf\""])
    );
    assert_eq!(s["active_estimator"], "pf");
    assert_ne!(p["estimators"]["ekf"]["rmse_m"], s["estimators"]["ekf"]["rmse_m"]);

    let json = set.join("report.json");
    let out = mrl(&[
        "report",
        set.join("run.mcap").to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{out:?}");
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(report["overrides"], s["overrides"]);
    assert_eq!(
        report["estimators"]["pf"]["rmse_m"],
        s["estimators"]["pf"]["rmse_m"]
    );
}

#[test]
fn a_refused_override_is_one_line_naming_it() {
    let out = mrl(&["check", &hover(), "--set", "sensors.camera.range_sigma_m=-1"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        stderr.trim(),
        "mrl: --set sensors.camera.range_sigma_m=-1: sensors.camera.range_sigma_m: must be zero or positive, got -1"
    );
}

#[test]
fn a_duration_beyond_the_formats_range_is_refused_before_the_run() {
    let out = mrl(&[
        "run",
        &hover(),
        "--duration",
        "1e9",
        "--quiet",
        "--no-mcap",
        "--no-rrd",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--duration must be in (0, 1000000] s"),
        "{stderr}"
    );
}
