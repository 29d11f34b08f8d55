//! Ctrl-C (SIGINT) stops `mrl run` at the next step and still finishes both recordings: the
//! MCAP reads back with its summary, the `.rrd` decodes, the summary of the part that ran is
//! written and the command says it was interrupted.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod recording_support;

use recording_support::{interrupted_run, read_json, rt_circle, run_mrl, temp_dir};
use recordings::{McapReader, read_rrd, rerun_writer::entity, summary};

#[test]
fn sigint_stops_the_run_and_leaves_complete_recordings() {
    let dir = temp_dir("sigint");
    let world = rt_circle();
    // A few chunks written: a few simulated seconds at least.
    let (recording, simulated_s) = interrupted_run(&world, &dir, "INT");
    let s = summary(dir.join("run.mcap")).unwrap();
    let steps = s.channel("/mrl/step").unwrap().message_count;
    assert_eq!(steps, recording["frames"]["mrl_steps"].as_u64().unwrap());
    assert!(
        steps as f64 > 90.0 * (simulated_s - 0.5),
        "{steps} steps in {simulated_s} s"
    );
    let rec = McapReader::open(dir.join("run.mcap")).unwrap();
    assert_eq!(rec.mrl_steps.len() as u64, steps);
    let last = rec.events.last().unwrap();
    assert!(
        last.text.starts_with("run interrupted (SIGINT)"),
        "last event {last:?}"
    );
    let summary_json = read_json(&dir.join("summary.json"));
    assert_eq!(summary_json["mrl_steps"].as_u64(), Some(steps));

    let c = read_rrd(dir.join("run.rrd")).unwrap();
    for e in [
        entity::UAV_TRUTH.to_string(),
        entity::error("ekf", "x"),
        entity::EVENTS.to_string(),
    ] {
        assert!(
            c.entities.contains(&e),
            "{e} missing from the interrupted .rrd: {:?}",
            c.entities
        );
    }
    // The interrupted recording is a normal one for the tools.
    let (out, stdout, stderr) = run_mrl(&["report", dir.join("run.mcap").to_str().unwrap()]);
    assert!(out.status.success(), "{stderr}");
    assert!(stdout.contains("ekf*"), "{stdout}");
}
