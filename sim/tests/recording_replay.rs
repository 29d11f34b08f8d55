//! `mrl replay RECORDING.mcap` re-runs the MRL node on the recorded input stream: with the
//! run's settings it reproduces every estimate bit for bit (and so the summary); other
//! settings change what they should and nothing else.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod recording_support;

use recording_support::{read_json, record, rt_circle, run_mrl};

#[test]
fn replay_with_the_runs_settings_reproduces_its_estimates_bit_for_bit() {
    let run = record("replay_same", &rt_circle(), &["--duration", "10"]);
    let out_dir = run.dir.join("replay");
    let (out, stdout, stderr) = run_mrl(&[
        "replay",
        run.mcap().to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{stderr}\n{stdout}");
    let steps = run.summary["mrl_steps"].as_u64().unwrap();
    let claim = format!("identical to the recording at all {steps} steps (bit for bit)");
    assert!(stdout.contains(&claim), "expected {claim:?} in\n{stdout}");
    let replayed = read_json(&out_dir.join("summary.json"));
    // JSON prints every f64 shortest-round-trip: equal text is equal bits.
    for key in [
        "estimators",
        "crlb_rms_m",
        "solvable_fraction",
        "fix_failures",
        "triads",
        "robots",
        "uav",
        "mrl_steps",
        "fixes",
    ] {
        assert_eq!(
            serde_json::to_string(&replayed[key]).unwrap(),
            serde_json::to_string(&run.summary[key]).unwrap(),
            "summary field {key}: replay vs run"
        );
    }
}

#[test]
fn replay_with_fewer_particles_changes_only_the_particle_filter() {
    let run = record("replay_particles", &rt_circle(), &["--duration", "10"]);
    let out_dir = run.dir.join("replay");
    let (out, stdout, stderr) = run_mrl(&[
        "replay",
        run.mcap().to_str().unwrap(),
        "--particles",
        "200",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stdout.contains("200 particles") && stdout.contains("not compared"),
        "{stdout}"
    );
    let replayed = read_json(&out_dir.join("summary.json"));
    let est = |s: &serde_json::Value, e: &str| serde_json::to_string(&s["estimators"][e]).unwrap();
    // The EKF is active: it chooses the triads, so it and the range EKF are unchanged.
    assert_eq!(est(&replayed, "ekf"), est(&run.summary, "ekf"));
    assert_eq!(est(&replayed, "range_ekf"), est(&run.summary, "range_ekf"));
    assert_ne!(
        est(&replayed, "pf"),
        est(&run.summary, "pf"),
        "200 particles gave the 1000-particle PF"
    );
}

#[test]
fn replay_of_one_estimator_reports_only_it_as_the_active_one() {
    let run = record("replay_one", &rt_circle(), &["--duration", "10", "--no-rrd"]);
    let out_dir = run.dir.join("replay");
    let (out, stdout, stderr) = run_mrl(&[
        "replay",
        run.mcap().to_str().unwrap(),
        "--estimator",
        "range_ekf",
        "--sigma-r",
        "0.1",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{stderr}");
    let replayed = read_json(&out_dir.join("summary.json"));
    assert_eq!(replayed["active_estimator"], "range_ekf");
    let names: Vec<&String> = replayed["estimators"].as_object().unwrap().keys().collect();
    assert_eq!(names, vec!["range_ekf"], "{stdout}");
    let rmse = replayed["estimators"]["range_ekf"]["rmse_m"]["xyz"]
        .as_f64()
        .unwrap();
    assert!(rmse > 0.0 && rmse < 0.5, "range EKF rmse {rmse} with sigma_R 0.1");
}

#[test]
fn replay_reports_its_speed_against_the_run_beside_the_recording() {
    let run = record("replay_speed_line", &rt_circle(), &["--duration", "5"]);
    let mcap = run.mcap();
    let (out, stdout, stderr) = run_mrl(&["replay", mcap.to_str().unwrap()]);
    assert!(out.status.success(), "{stderr}");
    let wall = run.summary["wall_time_s"].as_f64().unwrap();
    let line = stdout
        .lines()
        .find(|l| l.starts_with("the run took"))
        .unwrap_or_else(|| panic!("no speed line in\n{stdout}"));
    assert!(
        line.contains(&format!("{wall:.3} s")),
        "{line} (run wall time {wall})"
    );
    // A summary.json of another seed beside the recording is not this run's: no line.
    let summary = run.dir.join("summary.json");
    let mut other = run.summary.clone();
    other["seed"] = serde_json::json!(run.summary["seed"].as_u64().unwrap() + 1);
    std::fs::write(&summary, serde_json::to_string(&other).unwrap()).unwrap();
    let (_, stdout, _) = run_mrl(&["replay", mcap.to_str().unwrap()]);
    assert!(!stdout.contains("the run took"), "{stdout}");
}

#[test]
fn replay_takes_the_runs_solvability_result_only_where_its_check_has_the_same_inputs() {
    use recordings::{McapReader, Records};
    use sim::cli::replay::replay;
    use sim::record::RunSettings;

    let run = record("replay_solvability", &rt_circle(), &["--duration", "10"]);
    let kinds = [Records::Truth, Records::MrlInputs, Records::Events];
    let recording = McapReader::open_only(run.mcap(), &kinds).unwrap();
    let config = RunSettings::from_header(&recording.header)
        .unwrap()
        .mrl_config()
        .unwrap();
    let checked = recording
        .mrl_inputs
        .iter()
        .filter(|f| f.solvability.is_some())
        .count();
    let steps = recording.mrl_inputs.len();
    assert!(
        checked > steps / 2,
        "{checked} of {steps} steps carry the run's check"
    );
    let fraction = |r: &recordings::Recording| {
        replay(r, &config, false)
            .unwrap()
            .metrics
            .metrics()
            .solvable_fraction()
    };
    let recorded = run.summary["solvable_fraction"].as_f64().unwrap();
    assert_eq!(fraction(&recording), recorded);

    // Flip every recorded result: the replay takes them (its checks have the same inputs).
    let mut flipped = recording.clone();
    for f in &mut flipped.mrl_inputs {
        if let Some(c) = &mut f.solvability {
            c.solvable = !c.solvable;
        }
    }
    // The replay's steps are the recording's, so the solvable count is the fraction times them.
    let solvable = (recorded * steps as f64).round() as usize;
    let expected = (checked - solvable) as f64 / steps as f64;
    assert_eq!(fraction(&flipped), expected, "flipped results");
    // With other fingerprints (other inputs) they are not used: the replay evaluates its own.
    for f in &mut flipped.mrl_inputs {
        if let Some(c) = &mut f.solvability {
            c.fingerprint ^= 1;
        }
    }
    assert_eq!(fraction(&flipped), recorded);
}
