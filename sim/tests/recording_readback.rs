//! Reading a recorded MRL step back (`sim::record::step_output`, what `mrl report` feeds the
//! metrics) returns what was recorded or a typed error, never an invented value: a failed
//! update comes back with its recorded message (not an `InvalidParameter` with value NaN), an
//! unknown estimator name is an error (not the EKF), and so is a robot id the header does not
//! list (no fallback to the id).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use localization::LocalizationError;
use recordings::{McapReader, MeasurementUsed};
use sim::mrl::UpdateOutcome;
use sim::record::step_output;

fn recording() -> recordings::Recording {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("readback-{}", std::process::id()));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mrl"))
        .args(["run", "--quiet", "--no-rrd", "--duration", "1.5", "--out"])
        .arg(&dir)
        .arg(worlds::shipped_world_path("hover.toml"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let recording = McapReader::open(dir.join("run.mcap")).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    recording
}

#[test]
fn recorded_steps_read_back_or_fail_with_the_reason() {
    let run = recording();
    let header = &run.header;
    assert!(run.mrl_steps.len() > 100, "{} steps", run.mrl_steps.len());
    for frame in &run.mrl_steps {
        step_output(frame, header).unwrap();
    }
    let with_ranges = run
        .mrl_steps
        .iter()
        .find(|f| !f.ranges.is_empty())
        .expect("a step with ranges");

    let mut unknown = with_ranges.clone();
    unknown.estimators[0].name = "kalman".into();
    let err = step_output(&unknown, header).unwrap_err().to_string();
    assert!(err.contains("unknown estimator \"kalman\""), "{err}");

    let mut stranger = with_ranges.clone();
    stranger.ranges[0].robot_id = 99;
    let err = step_output(&stranger, header).unwrap_err().to_string();
    assert!(err.contains("robot id 99"), "{err}");

    let mut failed = with_ranges.clone();
    failed.estimators[0].measurement = MeasurementUsed::Fix;
    failed.estimators[0].outcome = Some(UpdateOutcome::Failed(LocalizationError::Recorded {
        message: "singular innovation covariance".into(),
    }));
    let out = step_output(&failed, header).unwrap();
    match &out.estimators[0].fix_update {
        Some(UpdateOutcome::Failed(LocalizationError::Recorded { message })) => {
            assert_eq!(message, "singular innovation covariance");
        }
        other => panic!("expected the recorded failure, got {other:?}"),
    }
}
