//! Shared helpers of the `recording_*` tests: run the `mrl` binary into a fresh temporary
//! directory and read what it wrote.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The `mrl` binary under test.
pub fn mrl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mrl"))
}

/// A new empty directory under the system's temporary directory, unique to this process and
/// call.
pub fn temp_dir(name: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let dir = std::env::temp_dir().join(format!(
        "mrl_recording_{name}_{}_{}_{nanos}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The shipped rt_circle world.
pub fn rt_circle() -> PathBuf {
    worlds::shipped_world_path("rt_circle.toml")
}

/// Runs `mrl` with `args` and returns its output (stdout and stderr as text).
pub fn run_mrl(args: &[&str]) -> (Output, String, String) {
    let out = mrl().args(args).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    (out, stdout, stderr)
}

/// What one `mrl run` left behind.
pub struct RunDir {
    /// The output directory.
    pub dir: PathBuf,
    /// `summary.json`.
    pub summary: serde_json::Value,
    /// `recording.json` (paths, sizes, frame counts, wall times).
    pub recording: serde_json::Value,
    /// Standard output of the run.
    pub stdout: String,
}

impl RunDir {
    /// `DIR/run.mcap`.
    pub fn mcap(&self) -> PathBuf {
        self.dir.join("run.mcap")
    }
    /// `DIR/run.rrd`.
    pub fn rrd(&self) -> PathBuf {
        self.dir.join("run.rrd")
    }
    /// A frame count of `recording.json`.
    pub fn frames(&self, kind: &str) -> u64 {
        self.recording["frames"][kind]
            .as_u64()
            .unwrap_or_else(|| panic!("no frame count {kind} in {}", self.recording))
    }
}

/// Reads a JSON file.
pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// `mrl run WORLD --quiet --out DIR [extra]` into a new directory; panics if it fails.
pub fn record(name: &str, world: &Path, extra: &[&str]) -> RunDir {
    let dir = temp_dir(name);
    let world = world.to_str().unwrap();
    let out_dir = dir.to_str().unwrap();
    let mut args = vec!["run", world, "--quiet", "--out", out_dir];
    args.extend_from_slice(extra);
    let (out, stdout, stderr) = run_mrl(&args);
    assert!(out.status.success(), "mrl {args:?} failed: {stderr}\n{stdout}");
    RunDir {
        summary: read_json(&dir.join("summary.json")),
        recording: read_json(&dir.join("recording.json")),
        dir,
        stdout,
    }
}

/// The number after `key` on the line of `text` that starts with `key` (e.g. "replay time").
pub fn number_after(text: &str, key: &str) -> f64 {
    let line = text
        .lines()
        .find(|l| l.starts_with(key))
        .unwrap_or_else(|| panic!("no line {key:?} in\n{text}"));
    line[key.len()..]
        .split_whitespace()
        .next()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no number on {line:?}"))
}

/// Starts `mrl run WORLD` for an hour into `dir` and waits until its MCAP holds `bytes` (a
/// few chunks: the run is well under way, whatever the machine's load).
pub fn start_run(world: &Path, dir: &Path, bytes: u64) -> Child {
    let mut child = mrl()
        .args([
            "run",
            world.to_str().unwrap(),
            "--quiet",
            "--duration",
            "3600",
            "--out",
        ])
        .arg(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let mcap = dir.join("run.mcap");
    while std::fs::metadata(&mcap).map_or(0, |m| m.len()) < bytes {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before the signal"
        );
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "the run wrote too little"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

/// Sends `signal` (`TERM`, `HUP`, `INT`, `KILL`) to the child and waits for it to exit.
pub fn signal_and_wait(mut child: Child, signal: &str) -> Output {
    let killed = std::process::Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success(), "kill -{signal} failed");
    let started = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "the run did not stop after SIG{signal}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Runs `world` into `dir`, stops it with SIG`signal` once it is under way, and checks what
/// every handled signal must leave: exit code 1, "interrupted (SIG...)" on stderr, and a
/// `recording.json` that says so with a few simulated seconds. Returns the `recording.json` and
/// the simulated seconds it states.
#[allow(dead_code)] // the signal tests only
pub fn interrupted_run(world: &Path, dir: &Path, signal: &str) -> (serde_json::Value, f64) {
    let child = start_run(world, dir, 1_000_000);
    let out = signal_and_wait(child, signal);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let name = format!("SIG{signal}");
    assert_eq!(
        out.status.code(),
        Some(1),
        "exit code after {name}; stderr {stderr}"
    );
    assert!(stderr.contains(&format!("interrupted ({name})")), "{stderr}");
    let recording = read_json(&dir.join("recording.json"));
    assert_eq!(recording["interrupted"], true);
    let simulated_s = recording["simulated_s"].as_f64().unwrap();
    assert!(
        simulated_s > 2.0 && simulated_s < 3600.0,
        "stopped at {simulated_s} s"
    );
    (recording, simulated_s)
}
