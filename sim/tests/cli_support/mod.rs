//! Shared helpers of the tests that run the `mrl` binary as a user would: run it to completion
//! and give each test a fresh scratch path.
#![allow(dead_code, clippy::expect_used)]

use std::path::PathBuf;
use std::process::{Command, ExitStatus, Output, Stdio};

/// Runs `mrl ARGS...` with no stdin and returns what it printed and its exit status.
pub fn mrl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mrl"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("mrl runs")
}

/// Runs `mrl ARGS...` as [`mrl`] and returns its exit status, stdout and stderr as text.
pub fn mrl_printed<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> (ExitStatus, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mrl"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("mrl runs");
    (
        out.status,
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A path under the system's temporary folder unique to this test binary (`suite`), this
/// process and `name`, removed if it is left from an earlier run; not created.
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mrl-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}
