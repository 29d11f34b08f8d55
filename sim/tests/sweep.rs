//! `mrl sweep` end to end on `fixtures/small_sweep.toml` (hover for 3 s, 2 axes x 2 values x 3
//! seeds = 12 runs): run whole with 2 jobs, as three shards collected after, killed and resumed,
//! and on the loopback Slurm cluster, it gives the same results.parquet, byte for byte; each row
//! is the summary of the `mrl run` its record names; failing runs, claims and comparisons are reported.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use serde_json::Value;
use sim::sweep::collect::flatten_summary;
use sim::sweep::slurm::cluster_for_tests;

const RUNS: usize = 12;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

mod cli_support;
use cli_support::mrl;

/// A fresh folder for one test's sweep.
fn scratch(name: &str) -> PathBuf {
    cli_support::scratch("sweep-test", name)
}

fn text(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// `mrl sweep fixtures/SWEEP --out DIR --quiet EXTRA...` as a command.
fn sweep_command(sweep: &str, dir: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mrl"));
    c.arg("sweep")
        .arg(fixture(sweep))
        .arg("--out")
        .arg(dir)
        .arg("--quiet")
        .args(extra)
        .stdin(Stdio::null());
    c
}

fn sweep_into(dir: &Path, extra: &[&str]) -> Output {
    sweep_command("small_sweep.toml", dir, extra)
        .output()
        .expect("mrl runs")
}

/// The reference: the whole sweep on 2 jobs.
fn whole() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = scratch("whole");
        let out = sweep_into(&dir, &["--jobs", "2"]);
        assert!(out.status.success(), "{}", text(&out));
        dir
    })
}

fn parquet(dir: &Path) -> Vec<u8> {
    std::fs::read(dir.join("results.parquet")).unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
}

fn records(dir: &Path) -> Vec<Value> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir.join("runs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|x| x == "jsonl") {
            for line in std::fs::read_to_string(&path).unwrap().lines() {
                out.push(serde_json::from_str::<Value>(line).unwrap());
            }
        }
    }
    out.sort_by_key(|r| r["run"].as_u64());
    out
}

#[test]
fn the_whole_sweep_records_every_run_once() {
    let records = records(whole());
    assert_eq!(records.len(), RUNS);
    for (i, r) in records.iter().enumerate() {
        assert_eq!(r["run"].as_u64(), Some(i as u64));
        assert_eq!(r["status"], "ok", "{r}");
        assert_eq!(r["seed"].as_u64(), Some([5, 6, 7][i % 3]));
    }
    let csv = std::fs::read_to_string(whole().join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), RUNS + 1);
}

#[test]
fn three_shards_collected_give_the_same_bytes() {
    let dir = scratch("shards");
    for i in 0..3 {
        let shard = format!("{i}/3");
        let out = sweep_into(&dir, &["--shard", &shard, "--jobs", "1"]);
        assert!(out.status.success(), "{}", text(&out));
        assert!(
            !dir.join("results.parquet").exists(),
            "a shard collected on its own"
        );
    }
    let out = mrl(&["sweep", "collect", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        parquet(&dir) == parquet(whole()),
        "sharded results.parquet differs from the whole sweep's"
    );
    assert_eq!(
        std::fs::read(dir.join("results.csv")).unwrap(),
        std::fs::read(whole().join("results.csv")).unwrap()
    );
}

#[test]
fn a_killed_sweep_resumed_gives_the_same_bytes() {
    let dir = scratch("killed");
    let mut child = sweep_command("small_sweep.toml", &dir, &["--jobs", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let shard = dir.join("runs/shard-0-of-1.jsonl");
    let started = Instant::now();
    loop {
        let lines = std::fs::read_to_string(&shard).map_or(0, |t| t.lines().count());
        if lines >= 2 {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "no run recorded in a minute"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let kept = std::fs::read_to_string(&shard).unwrap().lines().count();
    assert!(
        kept < RUNS,
        "the sweep finished ({kept} runs) before it was killed"
    );
    // A record torn by the kill.
    let mut f = std::fs::OpenOptions::new().append(true).open(&shard).unwrap();
    f.write_all(br#"{"run":11,"point":3,"seed":7,"values":[0.0"#)
        .unwrap();
    drop(f);
    let out = sweep_into(&dir, &["--resume", "--jobs", "2"]);
    assert!(out.status.success(), "{}", text(&out));
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.contains(&format!("{} already recorded", kept)), "{said}");
    assert!(
        parquet(&dir) == parquet(whole()),
        "resumed results.parquet differs from the whole sweep's"
    );
}

#[test]
fn the_sweep_on_slurm_gives_the_same_bytes() {
    let Some(_cluster) = cluster_for_tests().unwrap() else {
        return;
    };
    let dir = scratch("slurm");
    let out = sweep_into(&dir, &["--slurm", "--shards", "3", "--wait"]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(dir.join("slurm/sweep.sbatch").exists());
    let hosts: Vec<String> = records(&dir)
        .iter()
        .map(|r| r["shard"].as_str().unwrap().to_owned())
        .collect();
    for i in 0..3 {
        assert!(
            hosts.contains(&format!("{i}/3")),
            "shard {i}/3 ran no run: {hosts:?}"
        );
    }
    assert!(
        parquet(&dir) == parquet(whole()),
        "Slurm results.parquet differs from the local sweep's"
    );
}

/// The words of a record's `command` (the shell quoting of `shell_quote` undone).
fn words(command: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut word = String::new();
    let mut quoted = false;
    let mut any = false;
    for c in command.chars() {
        match c {
            '\'' => {
                quoted = !quoted;
                any = true;
            }
            ' ' if !quoted => {
                if any || !word.is_empty() {
                    out.push(std::mem::take(&mut word));
                }
                any = false;
            }
            c => word.push(c),
        }
    }
    if any || !word.is_empty() {
        out.push(word);
    }
    out
}

fn without_wall_clock(mut summary: Value) -> Value {
    let map = summary.as_object_mut().unwrap();
    map.remove("wall_time_s");
    map.remove("real_time_factor");
    summary
}

#[test]
fn each_row_is_the_summary_of_its_mrl_run() {
    let records = records(whole());
    let csv = std::fs::read_to_string(whole().join("results.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    for (r, row) in records.iter().zip(&rows).step_by(5) {
        let command = words(r["command"].as_str().unwrap());
        assert_eq!(command[..2], ["mrl", "run"]);
        let out_dir = scratch(&format!("run-{}", r["run"]));
        let mut args: Vec<&str> = command[1..].iter().map(String::as_str).collect();
        args.extend([
            "--out",
            out_dir.to_str().unwrap(),
            "--no-mcap",
            "--no-rrd",
            "--quiet",
        ]);
        let out = mrl(&args);
        assert!(out.status.success(), "{}", text(&out));
        let alone: Value =
            serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap()).unwrap();
        assert_eq!(
            without_wall_clock(alone.clone()),
            without_wall_clock(r["summary"].clone()),
            "run {}: `{}` gave another summary",
            r["run"],
            r["command"]
        );
        for leaf in flatten_summary(&alone) {
            let column = header
                .iter()
                .position(|h| *h == leaf.key)
                .unwrap_or_else(|| panic!("no column {}", leaf.key));
            let cell = row[column];
            match leaf.value.as_f64() {
                Some(v) => assert_eq!(cell.parse::<f64>().ok(), Some(v), "run {} {}", r["run"], leaf.key),
                None => assert_eq!(cell, "", "run {} {}", r["run"], leaf.key),
            }
        }
    }
}

#[test]
fn failing_runs_and_claims_are_recorded_reported_and_fail_the_sweep() {
    let dir = scratch("failing");
    let out = sweep_command("failing_sweep.toml", &dir, &["--jobs", "2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("6 runs failed, 2 claims failed"), "{stderr}");
    let records = records(&dir);
    assert_eq!(records.len(), 8);
    let status: Vec<&str> = records.iter().map(|r| r["status"].as_str().unwrap()).collect();
    assert_eq!(
        status,
        [
            "ok", "ok", "failed", "failed", "failed", "failed", "failed", "failed"
        ]
    );
    let refused = records[2]["error"].as_str().unwrap();
    assert!(
        refused.contains("sensors.camera.range_sigma_m: must be zero or positive, got -1"),
        "{refused}"
    );
    let too_high = records[4]["error"].as_str().unwrap();
    assert!(
        too_high.contains("quadrotor.start.z_m: must be in [0, 1000], got 1e308"),
        "{too_high}"
    );

    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for needle in [
        "### steps: holds",
        "### never: FAILS",
        "### a quarter: FAILS",
        "| 2/2 | 1.000 | 0.25 | pass |",
        "| 0/2 | 0.000 | 0.25 | FAIL |",
    ] {
        assert!(report.contains(needle), "report.md lacks {needle:?}:\n{report}");
    }
    for r in &records[2..] {
        let command = r["command"].as_str().unwrap();
        assert!(report.contains(command), "report.md lacks {command}");
    }
    // The printed command reproduces the failure alone.
    let command = words(records[4]["command"].as_str().unwrap());
    let alone = mrl(&command[1..]
        .iter()
        .map(String::as_str)
        .chain([
            "--no-mcap",
            "--no-rrd",
            "--quiet",
            "--out",
            scratch("failing-alone").to_str().unwrap(),
        ])
        .collect::<Vec<_>>());
    assert_eq!(alone.status.code(), Some(2), "{}", text(&alone));
    assert!(
        String::from_utf8_lossy(&alone.stderr).contains("quadrotor.start.z_m: must be in [0, 1000]"),
        "{}",
        text(&alone)
    );
}

/// A fixture's text with its world path made absolute, so the copy can live in the scratch
/// folder.
fn fixture_text_with_absolute_world(name: &str) -> String {
    std::fs::read_to_string(fixture(name)).unwrap().replace(
        "world = \"../../../worlds/hover.toml\"",
        &format!(
            "world = {:?}",
            fixture("../../../worlds/hover.toml").display().to_string()
        ),
    )
}

/// Writes `sweep_text` as the sweep file `<scratch name>.toml`, runs it, and checks that it is refused
/// (exit 2) with `expected(file)` on stderr and no output folder.
fn assert_refused_before_any_run(name: &str, sweep_text: &str, expected: impl Fn(&Path) -> String) {
    let dir = scratch(name);
    let bad = dir.with_extension("toml");
    std::fs::write(&bad, sweep_text).unwrap();
    let out = mrl(&[
        "sweep",
        bad.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let expected = expected(&bad);
    assert!(stderr.contains(&expected), "expected {expected:?} in\n{stderr}");
    assert!(!dir.exists(), "a refused sweep wrote {}", dir.display());
}

#[test]
fn a_bad_sweep_file_is_refused_before_any_run() {
    let text = fixture_text_with_absolute_world("small_sweep.toml")
        .replace("values = [200, 400]", "values = [200, \"many\"]");
    assert_refused_before_any_run("refused", &text, |bad| {
        format!(
            "{}:14:16 (axis[2].values[2]): localization.particles: ",
            bad.display()
        )
    });
}

#[test]
fn record_writes_each_runs_recordings_under_its_folder() {
    let dir = scratch("record");
    let out = sweep_into(&dir, &["--shard", "0/6", "--record", "--jobs", "2"]);
    assert!(out.status.success(), "{}", text(&out));
    let records = records(&dir);
    assert_eq!(
        records
            .iter()
            .map(|r| r["run"].as_u64().unwrap())
            .collect::<Vec<_>>(),
        [0, 6]
    );
    for r in &records {
        let run_dir = dir.join("runs").join(r["run"].to_string());
        assert!(run_dir.join("run.rrd").metadata().unwrap().len() > 0);
        let json = run_dir.join("report.json");
        let mcap = run_dir.join("run.mcap");
        let report = mrl(&["report", mcap.to_str().unwrap(), "--json", json.to_str().unwrap()]);
        assert!(report.status.success(), "{}", text(&report));
        let from_mcap: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(
            from_mcap["estimators"], r["summary"]["estimators"],
            "run {}",
            r["run"]
        );
        assert_eq!(
            from_mcap["overrides"], r["summary"]["overrides"],
            "run {}",
            r["run"]
        );
    }
}

/// The rows of a CSV without quoted fields, by header name.
fn csv_rows(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            header
                .iter()
                .map(|h| h.to_string())
                .zip(l.split(',').map(str::to_owned))
                .collect()
        })
        .collect()
}

#[test]
fn comparisons_are_tested_reported_and_a_failed_one_fails_the_sweep() {
    let dir = scratch("compare");
    let out = sweep_command("compare_sweep.toml", &dir, &["--jobs", "2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("4 runs planned: 4 ok, 0 failed, 0 missing; claims: 0 of 0 hold; comparisons:"),
        "{stdout}"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("comparison"), "{stderr}");

    let rows = csv_rows(&dir.join("comparisons.csv"));
    let row = |name: &str| {
        rows.iter()
            .find(|r| r["comparison"] == name)
            .unwrap_or_else(|| panic!("no comparisons.csv row {name:?}"))
    };
    let r = row("every run lasts 3 s");
    assert_eq!(
        (
            r["n"].as_str(),
            r["mean"].as_str(),
            r["sd"].as_str(),
            r["verdict"].as_str()
        ),
        ("4", "0", "0", "shown"),
        "sim_time_s - 3.0 over the 4 runs"
    );
    assert_eq!(row("more steps than fixes")["verdict"], "shown");
    let fewer = row("fewer steps than fixes");
    assert_eq!(
        (fewer["verdict"].as_str(), fewer["leans"].as_str()),
        ("contradicted", "a > b")
    );

    // The estimators' comparison against the paired differences recomputed from results.csv.
    let results = csv_rows(&dir.join("results.csv"));
    let d: Vec<f64> = results
        .iter()
        .map(|r| {
            r["estimators.ekf.rmse_m.xyz"].parse::<f64>().unwrap()
                - r["estimators.pf.rmse_m.xyz"].parse::<f64>().unwrap()
        })
        .collect();
    assert_eq!(d.len(), 4);
    let mean = d.iter().sum::<f64>() / 4.0;
    let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 3.0).sqrt();
    let half = 3.182446305284263 * sd / 2.0; // t_{0.975, 3}
    let r = row("EKF against PF");
    for (key, expected) in [
        ("mean", mean),
        ("sd", sd),
        ("ci_low", mean - half),
        ("ci_high", mean + half),
        (
            "share_a_less",
            d.iter().filter(|&&x| x < 0.0).count() as f64 / 4.0,
        ),
    ] {
        let got: f64 = r[key].parse().unwrap();
        assert!(
            (got - expected).abs() <= 1e-9 * expected.abs().max(1e-3),
            "EKF against PF {key}: comparisons.csv {got}, recomputed from results.csv {expected}"
        );
    }

    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for needle in [
        "## Comparisons",
        "### every run lasts 3 s: shown",
        "### more steps than fixes: shown",
        "### fewer steps than fixes: NOT SHOWN",
        "expected `a < b` by the 99 % t interval",
        "| contradicted (a > b) |",
    ] {
        assert!(report.contains(needle), "report.md lacks {needle:?}:\n{report}");
    }
}

#[test]
fn a_comparison_of_a_metric_the_world_does_not_write_is_refused_before_any_run() {
    let text = fixture_text_with_absolute_world("compare_sweep.toml").replace(
        "b = \"fixes\"\nexpect = \"a > b\"",
        "b = \"fixes_done\"\nexpect = \"a > b\"",
    );
    assert_refused_before_any_run("compare-refused", &text, |bad| {
        format!(
            "{}:21:5: compare[2].b: summary.json has no numeric field `fixes_done`",
            bad.display()
        )
    });
}

#[test]
fn a_claim_on_a_metric_summary_json_lacks_is_refused_with_its_place() {
    let hover = fixture("../../../worlds/hover.toml").display().to_string();
    let text = format!(
        "[sweep]\nname = \"m\"\nworld = {hover:?}\nseeds = [1]\n\n[[claim]]\nname = \"x\"\nmetric = \"estimators.ekf.rmse\"\nat_most = 1.0\n"
    );
    assert_refused_before_any_run("bad-metric", &text, |bad| {
        format!(
            "{}:8:10: claim[1].metric: summary.json has no numeric field `estimators.ekf.rmse`",
            bad.display()
        )
    });
}
