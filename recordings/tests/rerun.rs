//! The Rerun writer: the `.rrd` decodes with Rerun's own decoder and holds the expected
//! entities, timelines and blueprint.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{frames, header, out_path};
use recordings::prelude::*;
use recordings::read_rrd;
use recordings::rerun_writer::entity;

#[test]
fn rrd_decodes_with_rerun_and_holds_the_expected_entities() {
    let path = out_path("entities.rrd");
    let mut w = RerunWriter::create(&header(), &RerunConfig::file(&path)).unwrap();
    let f = frames(3.0);
    for x in &f {
        x.write(&mut w).unwrap();
    }
    w.finish().unwrap();
    w.finish().unwrap();
    let c = read_rrd(&path).unwrap();
    assert_eq!(c.application_id.as_deref(), Some("mrl"));
    let mut expected: Vec<String> = vec![
        entity::WORLD.into(),
        entity::WALLS.into(),
        entity::FLOOR_PATCHES.into(),
        entity::UAV_TRUTH.into(),
        format!("{}/body", entity::UAV_TRUTH),
        entity::TRIAD.into(),
        entity::FORMATION_CENTER.into(),
        entity::FORMATION_HEADING.into(),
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
        expected.push(entity::lrf(id));
        expected.push(entity::camera_ray(id));
        expected.push(entity::robot_error(id));
    }
    for name in common::ESTIMATORS {
        expected.push(entity::uav_estimate(name));
        expected.push(entity::uav_covariance(name));
        expected.push(entity::error(name, "x"));
        expected.push(entity::error(name, "z"));
        expected.push(entity::nees(name));
        expected.push(entity::nis(name));
    }
    let missing: Vec<&String> = expected.iter().filter(|e| !c.entities.contains(*e)).collect();
    assert!(
        missing.is_empty(),
        "missing entities {missing:?}; present {:?}",
        c.entities
    );
    assert!(
        c.timelines.contains("sim_time") && c.timelines.contains("step"),
        "timelines {:?}",
        c.timelines
    );
    assert!(
        !c.timelines.contains("log_time"),
        "wall-clock timeline present: {:?}",
        c.timelines
    );
    // 3 s of 100 Hz truth frames, decimated to the 25 Hz pose rate: one transform per 40 ms.
    assert_eq!(c.rows_per_entity.get(entity::UAV_TRUTH).copied(), Some(75));
    // The time series keep every sample: one DOP per metrics frame (100 Hz).
    assert_eq!(c.rows_per_entity.get(entity::DOP).copied(), Some(300));
    assert_eq!(c.rows_per_entity.get(&entity::lrf(2)).copied(), Some(30));
    // The blueprint travelled with the recording and was activated.
    assert!(c.blueprint_activated, "no blueprint activation");
    assert!(
        c.blueprint_entities.contains("viewport"),
        "blueprint entities {:?}",
        c.blueprint_entities
    );
    let views = c
        .blueprint_entities
        .iter()
        .filter(|e| e.starts_with("view/") && !e.contains("/ViewContents"))
        .count();
    // The 3D scene, an error plot per estimator and axis (nine), NEES, DOP with solvability,
    // the triad, the event log: one unit per plot.
    assert_eq!(views, 14, "{views} views in blueprint {:?}", c.blueprint_entities);
    // The time panel opens on sim_time, the timeline the series are logged on.
    assert_eq!(
        c.blueprint_strings.get("time_panel:TimePanelBlueprint:timeline"),
        Some(&vec!["sim_time".to_string()]),
        "blueprint strings {:?}",
        c.blueprint_strings
    );
    let names: Vec<&String> = c
        .blueprint_strings
        .iter()
        .filter(|(k, _)| k.ends_with(":display_name"))
        .flat_map(|(_, v)| v)
        .collect();
    for want in [
        "ekf z error with ±3σ [m]",
        "NEES with its χ² 95 % band (3 DOF)",
        "pf error per axis [m]",
    ] {
        assert!(names.iter().any(|n| *n == want), "no {want:?} in {names:?}");
    }
    // The bands: ±3 sqrt(P_aa) per estimator and axis at every MRL step with a belief, and the
    // χ² band once per flush period and at the end (3 s: the first and the last frame).
    for name in common::ESTIMATORS {
        for side in ["upper", "lower"] {
            let band = entity::three_sigma(name, "y", side);
            let rows = c.rows_per_entity.get(&band).copied().unwrap_or(0);
            assert!(rows > 0, "{band}: {rows} rows");
        }
    }
    for side in ["lower", "upper"] {
        // One static style row and the two samples.
        assert_eq!(
            c.rows_per_entity.get(&entity::nees_band(side)).copied(),
            Some(3),
            "{side}"
        );
    }
    std::fs::remove_file(&path).ok();
}

#[test]
fn a_recorder_writes_both_files_and_refuses_bad_frames_in_both() {
    let dir = out_path("recorder");
    let config = RecorderConfig::files(&dir, &recordings::run_stem(&header()));
    let mut r = Recorder::create(&header(), &config).unwrap();
    let f = frames(0.5);
    for x in &f {
        x.write(&mut r).unwrap();
    }
    let mut m = f
        .iter()
        .find_map(|x| {
            if let common::AnyFrame::Metrics(m) = x {
                Some(m.clone())
            } else {
                None
            }
        })
        .unwrap();
    m.estimators[0].name = "ukf".into();
    assert!(matches!(
        r.write_metrics(&m).unwrap_err(),
        RecordingError::InvalidFrame { .. }
    ));
    r.finish().unwrap();
    let mcap = dir.join("rt_circle_seed42.mcap");
    let rrd = dir.join("rt_circle_seed42.rrd");
    let rec = McapReader::open(&mcap).unwrap();
    assert_eq!(rec.mrl_steps.len(), 50);
    assert_eq!(
        rec.metrics.len(),
        50,
        "the refused metrics frame must not be in the file"
    );
    let c = read_rrd(&rrd).unwrap();
    assert_eq!(c.rows_per_entity.get(entity::DOP).copied(), Some(50));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn streaming_to_a_viewer_that_is_not_running_fails_at_once() {
    // Rerun's gRPC sink retries the connection forever and blocks the logging thread once 100
    // messages wait, so a writer streaming to no viewer hung at its finish; it is refused at
    // creation now, naming the URL.
    let start = std::time::Instant::now();
    let url = "rerun+http://127.0.0.1:1/proxy";
    let config = RerunConfig::with_output(RerunOutput::Connect(Some(url.into())));
    let err = RerunWriter::create(&header(), &config)
        .err()
        .expect("no viewer on port 1");
    let waited = start.elapsed().as_secs_f64();
    assert!(matches!(err, RecordingError::Rerun(_)), "{err}");
    assert!(
        err.to_string().contains(&format!("no Rerun viewer at {url}")),
        "{err}"
    );
    assert!(waited < 5.0, "create took {waited:.1} s");
}
