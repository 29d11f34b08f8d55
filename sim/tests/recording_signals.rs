//! SIGTERM (what `timeout`, job schedulers and systemd send) and SIGHUP ended `mrl run` at once
//! with no summary and an MCAP and .rrd that no reader opened: only SIGINT had a handler. Now
//! all three stop the run at the next step and finish both files and the summary; after
//! SIGKILL, which no handler sees, the MCAP written so far reads with `--salvage` up to its
//! last chunk (chunks end every 2 s of simulated time and go to the file at once).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod recording_support;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use recording_support::{
    interrupted_run, number_after, read_json, run_mrl, signal_and_wait, start_run, temp_dir,
};
use recordings::{McapReader, read_rrd, rerun_writer::entity, summary};

/// The run stopped by SIG`signal` finished its files: the summary, the MCAP (every CRC
/// checked) and the .rrd read back and agree, and the command said why it stopped.
fn rt_square_lrf() -> PathBuf {
    worlds::shipped_world_path("rt_square_lrf.toml")
}

fn stops_and_finishes_the_files(signal: &str) {
    let dir: PathBuf = temp_dir(&format!("sig{signal}"));
    let (recording, _) = interrupted_run(&rt_square_lrf(), &dir, signal);
    let name = format!("SIG{signal}");
    let steps = summary(dir.join("run.mcap"))
        .unwrap()
        .channel("/mrl/step")
        .unwrap()
        .message_count;
    assert_eq!(steps, recording["frames"]["mrl_steps"].as_u64().unwrap());
    let rec = McapReader::open(dir.join("run.mcap")).unwrap();
    assert_eq!(rec.mrl_steps.len() as u64, steps);
    let last = rec.events.last().unwrap();
    assert!(
        last.text.starts_with(&format!("run interrupted ({name})")),
        "last event {last:?}"
    );
    let summary_json = read_json(&dir.join("summary.json"));
    assert_eq!(summary_json["mrl_steps"].as_u64(), Some(steps));
    let c = read_rrd(dir.join("run.rrd")).unwrap();
    for e in [entity::UAV_TRUTH.to_string(), entity::EVENTS.to_string()] {
        assert!(
            c.entities.contains(&e),
            "{e} missing from the .rrd: {:?}",
            c.entities
        );
    }
}

#[test]
fn sigterm_stops_the_run_and_leaves_complete_files() {
    stops_and_finishes_the_files("TERM");
}

#[test]
fn sighup_stops_the_run_and_leaves_complete_files() {
    stops_and_finishes_the_files("HUP");
}

#[test]
fn sigint_stops_the_run_and_leaves_complete_files() {
    stops_and_finishes_the_files("INT");
}

#[test]
fn after_sigkill_the_salvage_reads_the_mcap_to_its_last_chunk() {
    let dir = temp_dir("sigkill");
    let child = start_run(&rt_square_lrf(), &dir, 2_000_000);
    let out = signal_and_wait(child, "KILL");
    assert_eq!(out.status.code(), None, "killed by the signal");
    assert!(!dir.join("summary.json").exists());
    let mcap = dir.join("run.mcap");
    let mcap_arg = mcap.to_str().unwrap();

    let (out, _, stderr) = run_mrl(&["report", mcap_arg]);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--salvage"), "{stderr}");

    let (out, stdout, stderr) = run_mrl(&["report", "--salvage", mcap_arg]);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("the file was cut"), "{stderr}");
    assert!(number_after(&stdout, "simulated time") > 5.0, "{stdout}");
    assert!(stdout.contains("ekf*"), "{stdout}");

    let (out, stdout, stderr) = run_mrl(&["replay", "--salvage", mcap_arg]);
    assert!(out.status.success(), "{stderr}");
    assert!(stdout.contains("(bit for bit)"), "{stdout}");
}

/// What a SIGKILL would leave is the MCAP as it is on disk at that moment: here the run is
/// stopped (SIGSTOP), its file copied, and then SIGTERM stops it for good and says at which
/// simulated time, an upper bound of the time of the copy. The salvage of the copy reaches
/// within 5 s of it (the writer queue holds at most 2 s, a chunk spans at most 2 s).
#[test]
fn a_file_as_sigkill_leaves_it_loses_at_most_5_s_of_simulated_time() {
    let dir = temp_dir("sigstop");
    let child = start_run(&rt_square_lrf(), &dir, 2_000_000);
    let kill = |signal: &str| {
        let ok = std::process::Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status()
            .unwrap();
        assert!(ok.success(), "kill -{signal}");
    };
    kill("STOP");
    let stat = format!("/proc/{}/stat", child.id());
    let started = Instant::now();
    while !std::fs::read_to_string(&stat).unwrap().contains(") T ") {
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "the run did not stop"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let copy = dir.join("as_killed.mcap");
    std::fs::copy(dir.join("run.mcap"), &copy).unwrap();
    kill("TERM"); // delivered when the run continues
    let out = signal_and_wait(child, "CONT");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stopped_s: f64 = stderr
        .split("interrupted (SIGTERM) at t = ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no stop time in {stderr}"));

    let (out, stdout, stderr) = run_mrl(&["report", "--salvage", copy.to_str().unwrap()]);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("the file was cut"), "{stderr}");
    let salvaged_s = number_after(&stdout, "simulated time");
    let lost_s = stopped_s - salvaged_s;
    assert!(
        (0.0..=5.0).contains(&lost_s),
        "the salvage reaches {salvaged_s} s, the run was stopped by {stopped_s} s: {lost_s:.3} s lost (at most 5 s)"
    );
}
