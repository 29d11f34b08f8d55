//! `mrl run` records to `DIR/run.mcap` and `DIR/run.rrd`: the MCAP lists the expected
//! channels with their encodings, holds one message per recorded frame and every message
//! decodes with its schema; the `.rrd` decodes with Rerun's reader and holds the expected
//! entities; `--no-mcap` / `--no-rrd` switch the files off.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod recording_support;

use std::collections::BTreeMap;

use recording_support::{RunDir, record, rt_circle, run_mrl, temp_dir};
use recordings::rerun_writer::entity;
use recordings::{McapReader, decode_every_message, read_rrd, summary};

const ESTIMATORS: [&str; 3] = ["ekf", "pf", "range_ekf"];

fn short_run(name: &str) -> RunDir {
    record(name, &rt_circle(), &["--duration", "10"])
}

#[test]
fn mcap_of_a_short_run_lists_the_channels_with_protobuf_foxglove_views_and_mrl_records() {
    let run = short_run("channels");
    let s = summary(run.mcap()).unwrap();
    assert!(
        s.library.starts_with("mrl-recordings/"),
        "library {:?}",
        s.library
    );
    assert_eq!(s.compressions, vec!["zstd".to_string()], "chunk compressions");
    assert!(s.chunk_count >= 1);
    let mrl_records = [
        ("/mrl/header", "mrl.RunHeader"),
        ("/truth/state", "mrl.Truth"),
        ("/robots/estimate", "mrl.RobotEstimate"),
        ("/camera/range", "mrl.CameraRange"),
        ("/mrl/step", "mrl.MrlStep"),
        ("/mrl/inputs", "mrl.MrlInputs"),
        ("/mrl/metrics", "mrl.Metrics"),
        ("/formation/state", "mrl.Formation"),
    ];
    let mut views: Vec<(String, &str)> = vec![
        ("/tf/truth".into(), "foxglove.FrameTransforms"),
        ("/truth/robots".into(), "foxglove.PosesInFrame"),
        ("/truth/uav".into(), "foxglove.PoseInFrame"),
        ("/tf/robot_estimates".into(), "foxglove.FrameTransforms"),
        ("/camera/rays".into(), "foxglove.SceneUpdate"),
        ("/tf/uav_estimates".into(), "foxglove.FrameTransforms"),
        ("/uav/covariance".into(), "foxglove.SceneUpdate"),
        ("/mrl/triad".into(), "foxglove.SceneUpdate"),
        ("/formation/center".into(), "foxglove.PoseInFrame"),
        ("/solvability".into(), "foxglove.Grid"),
        ("/scene".into(), "foxglove.SceneUpdate"),
        ("/log".into(), "foxglove.Log"),
    ];
    for id in 1..=3 {
        views.push((format!("/robot_{id}/estimate"), "foxglove.Odometry"));
        views.push((format!("/robot_{id}/scan"), "foxglove.LaserScan"));
        views.push((format!("/robot_{id}/scan_points"), "foxglove.PointCloud"));
    }
    for e in ESTIMATORS {
        views.push((format!("/uav/estimate/{e}"), "foxglove.Odometry"));
    }
    for (topic, schema) in mrl_records {
        let c = s.channel(topic).unwrap_or_else(|| panic!("no channel {topic}"));
        assert_eq!(
            (
                c.schema_name.as_str(),
                c.schema_encoding.as_str(),
                c.message_encoding.as_str()
            ),
            (schema, "protobuf", "protobuf"),
            "{topic}"
        );
    }
    for (topic, schema) in &views {
        let c = s.channel(topic).unwrap_or_else(|| panic!("no channel {topic}"));
        assert_eq!(
            (
                c.schema_name.as_str(),
                c.schema_encoding.as_str(),
                c.message_encoding.as_str()
            ),
            (*schema, "protobuf", "protobuf"),
            "{topic}"
        );
    }
    assert_eq!(
        s.channels.len(),
        mrl_records.len() + views.len(),
        "channels {:?}",
        s.channels.iter().map(|c| &c.topic).collect::<Vec<_>>()
    );
}

#[test]
fn mcap_message_counts_match_the_frames_of_the_run_and_every_message_decodes() {
    let run = short_run("counts");
    let s = summary(run.mcap()).unwrap();
    let count = |topic: &str| s.channel(topic).map_or(0, |c| c.message_count);
    let mrl_steps = run.summary["mrl_steps"].as_u64().unwrap();
    assert!(mrl_steps > 900, "{mrl_steps} MRL steps in 10 s");
    assert_eq!(
        run.frames("mrl_steps"),
        mrl_steps,
        "recorded steps vs the run's metrics"
    );
    for (topic, kind) in [
        ("/mrl/step", "mrl_steps"),
        ("/mrl/inputs", "mrl_inputs"),
        ("/truth/state", "truth"),
        ("/robots/estimate", "robot_estimates"),
        ("/camera/range", "camera_ranges"),
        ("/camera/rays", "camera_ranges"),
        ("/mrl/metrics", "metrics"),
        ("/solvability", "solvability"),
        ("/log", "events"),
    ] {
        assert_eq!(count(topic), run.frames(kind), "{topic} against {kind} frames");
    }
    // Truth at every MRL step; robot estimates of 3 robots at 50 Hz over [0, 10] s; a
    // solvability slice every half second (the default 2 Hz) once the MRL runs.
    assert_eq!(count("/truth/state"), mrl_steps);
    assert_eq!(count("/robots/estimate"), 3 * 501);
    assert!(
        (19..=21).contains(&count("/solvability")),
        "{} slices",
        count("/solvability")
    );
    assert!(
        count("/camera/range") > 3 * 10 * 5,
        "{} ranges",
        count("/camera/range")
    );
    assert_eq!(count("/mrl/header"), 1);
    assert_eq!(count("/scene"), 1);
    let decoded = decode_every_message(run.mcap()).unwrap();
    let listed: BTreeMap<String, u64> = s
        .channels
        .iter()
        .filter(|c| c.message_count > 0)
        .map(|c| (c.topic.clone(), c.message_count))
        .collect();
    assert_eq!(
        decoded, listed,
        "decoded messages per topic vs the summary's counts"
    );
    assert_eq!(decoded.values().sum::<u64>(), s.message_count);
    // The reader gives back what the run wrote.
    let rec = McapReader::open(run.mcap()).unwrap();
    assert_eq!(rec.mrl_steps.len() as u64, mrl_steps);
    assert_eq!(rec.header.world_name, "rt_circle");
    assert_eq!(rec.header.estimators, ESTIMATORS.map(String::from).to_vec());
    assert!(
        rec.events
            .last()
            .is_some_and(|e| e.text.starts_with("run finished")),
        "last event {:?}",
        rec.events.last()
    );
}

#[test]
fn rrd_of_a_short_run_decodes_with_rerun_and_holds_the_scene_and_the_series() {
    let run = short_run("rrd");
    let c = read_rrd(run.rrd()).unwrap();
    assert_eq!(c.application_id.as_deref(), Some("mrl"));
    let mut expected: Vec<String> = vec![
        entity::WORLD.into(),
        entity::UAV_TRUTH.into(),
        format!("{}/body", entity::UAV_TRUTH),
        entity::TRIAD.into(),
        entity::SOLVABILITY.into(),
        entity::EVENTS.into(),
        entity::DOP.into(),
        entity::SEP.into(),
        entity::SOLVABILITY_VALUE.into(),
        entity::TRIAD_NUMBER.into(),
    ];
    for id in 1..=3 {
        expected.push(entity::robot_truth(id));
        expected.push(format!("{}/body", entity::robot_truth(id)));
        expected.push(entity::robot_estimate(id));
        expected.push(entity::robot_covariance(id));
        expected.push(entity::camera_ray(id));
        expected.push(entity::robot_error(id));
    }
    for e in ESTIMATORS {
        expected.push(entity::uav_estimate(e));
        expected.push(entity::uav_covariance(e));
        for axis in ["x", "y", "z"] {
            expected.push(entity::error(e, axis));
        }
        expected.push(entity::nees(e));
    }
    let missing: Vec<&String> = expected.iter().filter(|e| !c.entities.contains(*e)).collect();
    assert!(
        missing.is_empty(),
        "missing {missing:?}; present {:?}",
        c.entities
    );
    assert!(
        c.timelines.contains("sim_time") && c.timelines.contains("step"),
        "{:?}",
        c.timelines
    );
    assert!(c.blueprint_activated, "no blueprint");
    // One sample of the EKF's x error per metrics frame that has an EKF estimate, and the
    // series' static style row (colour and name).
    let rec = McapReader::open(run.mcap()).unwrap();
    let with_ekf = rec
        .metrics
        .iter()
        .filter(|m| m.estimators.iter().any(|e| e.name == "ekf"))
        .count() as u64;
    assert!(with_ekf > 400, "{with_ekf} metrics frames with the EKF");
    assert_eq!(
        c.rows_per_entity.get(&entity::error("ekf", "x")).copied(),
        Some(with_ekf + 1),
        "rows of the EKF x error against the MCAP's metrics frames"
    );
    assert_eq!(
        c.rows_per_entity.get(&entity::camera_ray(2)).copied(),
        Some(rec.camera_ranges.iter().filter(|r| r.robot_id == 2).count() as u64),
        "robot 2's camera rays against its ranges"
    );
}

#[test]
fn no_mcap_and_no_rrd_switch_the_files_off() {
    let dir = temp_dir("off");
    let d = dir.to_str().unwrap();
    let world = rt_circle();
    let w = world.to_str().unwrap();
    let (out, _, stderr) = run_mrl(&["run", w, "--quiet", "--duration", "1", "--out", d, "--no-mcap"]);
    assert!(out.status.success(), "{stderr}");
    assert!(!dir.join("run.mcap").exists() && dir.join("run.rrd").exists());
    std::fs::remove_file(dir.join("run.rrd")).unwrap();
    let (out, _, stderr) = run_mrl(&["run", w, "--quiet", "--duration", "1", "--out", d, "--no-rrd"]);
    assert!(out.status.success(), "{stderr}");
    assert!(dir.join("run.mcap").exists() && !dir.join("run.rrd").exists());
    std::fs::remove_file(dir.join("run.mcap")).unwrap();
    std::fs::remove_file(dir.join("recording.json")).unwrap();
    let (out, stdout, stderr) = run_mrl(&[
        "run",
        w,
        "--quiet",
        "--duration",
        "1",
        "--out",
        d,
        "--no-rrd",
        "--no-mcap",
    ]);
    assert!(out.status.success(), "{stderr}");
    assert!(!dir.join("run.mcap").exists() && !dir.join("run.rrd").exists());
    assert!(!dir.join("recording.json").exists());
    assert!(dir.join("summary.json").exists(), "{stdout}");
}
