//! Bad input that `mrl` met without a clear message: `mrl check /dev/zero` and `mrl run
//! /dev/zero` hung (the world file was read whole, unbounded); invalid UTF-8 gave no line;
//! "no such file" printed its reason twice (the I/O error was both in the message and its
//! source); a PNG path that cannot be written printed a Rust debug struct after the work;
//! an `--out` that cannot be written failed only after the run; a world without
//! localisation wrote no summary.json; and a FIFO with no writer blocked `check` forever (the
//! open waited for a writer).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod recording_support;

use std::time::{Duration, Instant};

use recording_support::{read_json, run_mrl, temp_dir};

/// `/dev/zero` hung `check` and `run`: the reader had no size cap.
#[test]
fn an_endless_file_fails_fast_with_one_line() {
    for command in ["check", "run"] {
        let started = Instant::now();
        let (out, _, stderr) = run_mrl(&[command, "/dev/zero"]);
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "{command} took {:?}",
            started.elapsed()
        );
        assert_eq!(out.status.code(), Some(2), "{command}: {stderr}");
        assert_eq!(
            stderr.trim_end(),
            "mrl: /dev/zero: not read: larger than 1048576 bytes (1 MiB), the most a world or sweep file may have"
        );
    }
}

/// A FIFO with no writer blocked `mrl check` in its `open` forever; now it is refused at once.
/// A pipe with a writer still reads as a file.
#[test]
fn a_fifo_without_a_writer_fails_fast_and_one_with_a_writer_is_read() {
    let dir = temp_dir("fifo");
    let fifo = dir.join("world.toml");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success(), "mkfifo");
    let file = fifo.to_str().unwrap();
    let started = Instant::now();
    let (out, _, stderr) = run_mrl(&["check", file]);
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "took {:?}",
        started.elapsed()
    );
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(
        stderr.trim_end(),
        format!(
            "mrl: {file}: not read: a FIFO with no writer (nothing was writing to it when it was opened)"
        )
    );

    // A pipe whose writer is connected before mrl opens it (bash's process substitution) reads
    // as the file it carries.
    let hover = worlds::shipped_world_path("hover.toml");
    let out = std::process::Command::new("bash")
        .args(["-c", "\"$0\" check <(cat \"$1\")", env!("CARGO_BIN_EXE_mrl")])
        .arg(&hover)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains(": ok (3 robots, 30 s, step 2 ms)"), "{stdout}");
}

/// Invalid UTF-8 said "stream did not contain valid UTF-8" twice, with no line: the text was
/// read with `read_to_string`, whose error knows no position.
#[test]
fn invalid_utf8_names_its_line_column_and_byte() {
    let dir = temp_dir("utf8");
    let path = dir.join("bad.toml");
    let mut text = std::fs::read(worlds::shipped_world_path("hover.toml")).unwrap();
    // Inside the comment on line 2, after its first five characters.
    let line2 = text.iter().position(|b| *b == b'\n').unwrap() + 1;
    text.insert(line2 + 5, 0xff);
    std::fs::write(&path, &text).unwrap();
    let file = path.to_str().unwrap();
    for command in ["check", "run"] {
        let (out, _, stderr) = run_mrl(&[command, file]);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert_eq!(
            stderr.trim_end(),
            format!(
                "mrl: {file}:2:6: byte 0xff at offset {} of the file is not UTF-8 (world files are UTF-8 text)",
                line2 + 5
            )
        );
    }
}

/// "No such file" printed its reason twice: the error's message held the I/O error and so did
/// its source, and the CLI prints the chain.
#[test]
fn a_missing_file_says_why_once() {
    for command in ["check", "run"] {
        let (out, _, stderr) = run_mrl(&[command, "/nonexistent/world.toml"]);
        assert_eq!(out.status.code(), Some(2));
        assert_eq!(
            stderr.trim_end(),
            "mrl: /nonexistent/world.toml: cannot read: No such file or directory (os error 2)"
        );
    }
}

/// A PNG path in a missing folder printed plotters' debug struct after the whole map was
/// computed: the path was first opened by the image encoder.
#[test]
fn an_unwritable_png_path_is_one_readable_line_before_the_work() {
    let (out, stdout, stderr) = run_mrl(&[
        "solvability",
        "--stations",
        "0,0,0;2,0,0;0,2,0",
        "--x",
        "-1:1:5",
        "--y",
        "-1:1:5",
        "--z",
        "1",
        "--png",
        "/nonexistent/x.png",
    ]);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(
        stderr.trim_end(),
        "mrl: cannot write /nonexistent/x.png: No such file or directory (os error 2)"
    );
    assert!(stdout.is_empty(), "{stdout}");
}

/// An `--out` that cannot be created failed only after the whole run: the folder was made
/// when the recordings started (and for the summary at the end).
#[test]
fn an_unwritable_out_dir_fails_before_the_run() {
    let world = worlds::shipped_world_path("hover.toml");
    let started = Instant::now();
    let (out, stdout, stderr) = run_mrl(&[
        "run",
        world.to_str().unwrap(),
        "--quiet",
        "--out",
        "/proc/mrl-out",
    ]);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.starts_with("mrl: cannot create the output directory /proc/mrl-out:"),
        "{stderr}"
    );
    assert!(!stdout.contains("simulated time"), "the run ran: {stdout}");
    assert!(started.elapsed() < Duration::from_secs(10));
}

/// straight_drive, slip_patch and umb_calibration wrote no summary.json: the summary came from
/// the MRL node's metrics, which these worlds (no quadrotor, one robot) do not have.
#[test]
fn a_world_without_localisation_writes_a_summary() {
    for name in ["straight_drive", "slip_patch", "umb_calibration"] {
        let dir = temp_dir(name);
        let world = worlds::shipped_world_path(&format!("{name}.toml"));
        let (out, stdout, stderr) = run_mrl(&[
            "run",
            world.to_str().unwrap(),
            "--quiet",
            "--duration",
            "2",
            "--no-rrd",
            "--set",
            "recording.mcap=false",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{name}: {stderr}");
        assert!(stdout.contains("summary written to"), "{stdout}");
        let s = read_json(&dir.join("summary.json"));
        assert_eq!(s["world"].as_str(), Some(name), "{s}");
        assert_eq!(s["localization"], false, "{s}");
        assert!((s["sim_time_s"].as_f64().unwrap() - 2.0).abs() < 1e-9, "{s}");
        assert!(s["real_time_factor"].as_f64().unwrap() > 0.0, "{s}");
        assert_eq!(s["overrides"][0].as_str(), Some("recording.mcap=false"), "{s}");
        assert!(s.get("estimators").is_none(), "{s}");
    }
}
