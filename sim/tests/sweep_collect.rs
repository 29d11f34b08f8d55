//! `sim::sweep::collect` on hand-written run records: row order independent of how the
//! records were split and ordered, torn last lines and duplicates, the Parquet file against
//! the CSV, aggregate statistics against hand-computed values, claims and the report.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

use arrow_array::{Array, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray, UInt64Array};
use arrow_schema::DataType;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde_json::{Value, json};
use sim::sweep::collect::{CollectError, CollectOutcome, collect};

/// A fresh folder under the system's temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let path = std::env::temp_dir().join(format!("mrl-sweep-collect-{name}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(path.join("runs")).unwrap();
        Self(path)
    }

    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const SIGMAS: [f64; 2] = [0.01, 0.02];
const PARTICLES: [i64; 2] = [250, 1000];
const SEEDS: [u64; 3] = [1000, 1001, 1002];
/// Runs: 2 x 2 points x 3 seeds.
const RUNS: u64 = 12;
/// The failed run (point 1, seed 1001).
const FAILED_RUN: u64 = 4;
/// The run without a record (point 3, seed 1002).
const MISSING_RUN: u64 = 11;

fn plan() -> Value {
    json!({
        "format": "mrl-sweep-1", "name": "unit_sweep", "sweep_file": "worlds/sweeps/unit.toml",
        "world": "worlds/rt_circle.toml",
        "set": [{"key": "world.duration_s", "value": 30.0}],
        "axes": [
            {"key": "sensors.camera.range_sigma_m", "values": SIGMAS},
            {"key": "localization.particles", "values": PARTICLES}
        ],
        "seeds": SEEDS,
        "runs": RUNS,
        "claims": [
            {"name": "EKF within 0.5 m", "metric": "estimators.ekf.rmse_m.xyz", "at_most": 0.5,
             "at_least": null, "in_fraction": 0.6,
             "where": [{"key": "sensors.camera.range_sigma_m", "value": 0.01}]},
            {"name": "always tracked", "metric": "estimators.ekf.tracked_fraction", "at_most": null,
             "at_least": 0.99, "in_fraction": 1.0, "where": []}
        ]
    })
}

/// The EKF's 3D RMSE of run `run`.
fn xyz(run: u64) -> f64 {
    0.05 * (run + 1) as f64
}

/// The EKF's tracked fraction of run `run`.
fn tracked(run: u64) -> f64 {
    if run == 7 { 0.9 } else { 1.0 }
}

/// The EKF's NEES of run `run` (null every third run).
fn nees(run: u64) -> Option<f64> {
    (!run.is_multiple_of(3)).then_some(2.5 + 0.1 * run as f64)
}

fn summary(run: u64) -> Value {
    let seed = SEEDS[(run % 3) as usize];
    let mut estimators = json!({
        "ekf": {
            "rmse_m": {"x": 0.01 * run as f64, "xyz": xyz(run)},
            "tracked_fraction": tracked(run),
            "lost_at_s": null,
            "nees_mean": nees(run),
            "fix_updates": 100 + run
        }
    });
    if run >= 6 {
        estimators["pf"] = json!({"rmse_m": {"xyz": 2.0 * xyz(run)}, "tracked_fraction": 0.5});
    }
    json!({
        "world": "rt_circle", "seed": seed, "sim_time_s": 30.0, "wall_time_s": 1.5 + run as f64,
        "real_time_factor": 20.0, "active_estimator": "ekf", "overrides": ["world.duration_s=30.0"],
        "estimators": estimators,
        "crlb_rms_m": {"xyz": 0.03},
        "mixed": if run == 0 { json!(2) } else { json!(2.5) },
        "triads": (0..=(run % 2)).map(|i| json!({"t_s": i as f64, "number": 1, "robots": [1, 2, 3]})).collect::<Vec<_>>(),
        "robots": [{"id": 2, "pose_rmse_m": 0.02}, {"id": 1, "pose_rmse_m": null}]
    })
}

fn command(run: u64) -> String {
    let point = run / 3;
    format!(
        "mrl run worlds/rt_circle.toml --seed {} --set 'world.duration_s=30.0' --set \
         'sensors.camera.range_sigma_m={}' --set 'localization.particles={}'",
        SEEDS[(run % 3) as usize],
        SIGMAS[(point / 2) as usize],
        PARTICLES[(point % 2) as usize]
    )
}

fn record(run: u64, host: &str) -> String {
    let point = run / 3;
    let failed = run == FAILED_RUN;
    let r = json!({
        "run": run, "point": point, "seed": SEEDS[(run % 3) as usize],
        "values": [SIGMAS[(point / 2) as usize], PARTICLES[(point % 2) as usize]],
        "status": if failed { "failed" } else { "ok" },
        "error": if failed { json!("world: boom, \"quoted\"") } else { Value::Null },
        "command": command(run),
        "summary": if failed { Value::Null } else { summary(run) },
        "host": host, "shard": "1/3", "wall_time_s": 1.25 + run as f64
    });
    serde_json::to_string(&r).unwrap()
}

fn write_plan(dir: &Path, plan: &Value) {
    std::fs::write(
        dir.join("sweep.json"),
        serde_json::to_string_pretty(plan).unwrap(),
    )
    .unwrap();
}

fn write_file(dir: &Path, name: &str, lines: &[String], tail: &str) {
    let mut text = lines.join("\n");
    text.push('\n');
    text.push_str(tail);
    std::fs::write(dir.join("runs").join(name), text).unwrap();
}

/// The recorded runs: all but [`MISSING_RUN`].
fn recorded_runs() -> Vec<u64> {
    (0..RUNS).filter(|&r| r != MISSING_RUN).collect()
}

/// Three shards, round-robin, each in run order.
fn split_round_robin(dir: &Path) {
    write_plan(dir, &plan());
    for shard in 0..3 {
        let lines: Vec<String> = recorded_runs()
            .into_iter()
            .filter(|r| r % 3 == shard)
            .map(|r| record(r, &format!("node{shard}")))
            .collect();
        write_file(dir, &format!("shard-{shard}-of-3.jsonl"), &lines, "");
    }
}

/// Two files in reverse run order, run 3 recorded three times (a resumed sweep: the first,
/// in file-name order, is on host "first"), and a torn last line.
fn split_reversed_with_duplicates(dir: &Path) {
    write_plan(dir, &plan());
    let mut runs = recorded_runs();
    runs.reverse();
    let (a, b) = runs.split_at(4);
    let mut a: Vec<String> = a.iter().map(|&r| record(r, "a")).collect();
    let mut b: Vec<String> = b.iter().filter(|&&r| r != 3).map(|&r| record(r, "b")).collect();
    a.insert(1, record(3, "first"));
    a.push(record(3, "second"));
    b.push(record(3, "third"));
    let torn = record(MISSING_RUN, "torn");
    write_file(dir, "a.jsonl", &a, &torn[..torn.len() / 2]);
    write_file(dir, "b-resumed.jsonl", &b, "");
    std::fs::write(dir.join("runs").join("notes.txt"), "not a run file\n").unwrap();
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap()
}

/// RFC 4180 CSV into rows of fields.
fn parse_csv(text: &str) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    let mut row = Vec::new();
    let mut field = String::new();
    let mut chars = text.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') => quoted = true,
            (false, ',') => row.push(std::mem::take(&mut field)),
            (false, '\n') => {
                row.push(std::mem::take(&mut field));
                rows.push(std::mem::take(&mut row));
            }
            (false, c) => field.push(c),
        }
    }
    rows
}

fn read_parquet(path: &Path) -> Vec<RecordBatch> {
    let reader = ParquetRecordBatchReaderBuilder::try_new(File::open(path).unwrap())
        .unwrap()
        .build()
        .unwrap();
    reader.map(|b| b.unwrap()).collect()
}

/// Each value as the CSV writes it.
fn cell_text(array: &dyn Array, i: usize) -> String {
    if array.is_null(i) {
        return String::new();
    }
    let any = array.as_any();
    if let Some(a) = any.downcast_ref::<Int64Array>() {
        a.value(i).to_string()
    } else if let Some(a) = any.downcast_ref::<UInt64Array>() {
        a.value(i).to_string()
    } else if let Some(a) = any.downcast_ref::<Float64Array>() {
        format!("{}", a.value(i))
    } else if let Some(a) = any.downcast_ref::<BooleanArray>() {
        a.value(i).to_string()
    } else if let Some(a) = any.downcast_ref::<StringArray>() {
        a.value(i).to_string()
    } else {
        panic!("unexpected array type {:?}", array.data_type())
    }
}

fn collect_ok(dir: &Path) -> CollectOutcome {
    collect(dir).unwrap_or_else(|e| panic!("collect of {}: {e}", dir.display()))
}

#[test]
fn two_splits_and_orders_of_the_same_records_give_identical_files() {
    let (x, y) = (TempDir::new("split-a"), TempDir::new("split-b"));
    split_round_robin(x.path());
    split_reversed_with_duplicates(y.path());
    let (ox, oy) = (collect_ok(x.path()), collect_ok(y.path()));
    for name in ["results.parquet", "results.csv", "aggregate.csv"] {
        assert!(
            read(x.path(), name) == read(y.path(), name),
            "{name} differs between the two splits"
        );
    }
    assert_eq!(ox.columns, oy.columns);
    assert_eq!((ox.duplicate_records, ox.torn_lines), (0, 0));
    assert_eq!(
        (oy.duplicate_records, oy.torn_lines),
        (2, 1),
        "duplicates and torn lines of the second split (measured against expected)"
    );
}

#[test]
fn rows_are_in_run_order_and_missing_runs_are_left_out() {
    let d = TempDir::new("order");
    split_reversed_with_duplicates(d.path());
    collect_ok(d.path());
    let csv = String::from_utf8(read(d.path(), "results.csv")).unwrap();
    let rows = parse_csv(&csv);
    let runs: Vec<u64> = rows[1..].iter().map(|r| r[0].parse().unwrap()).collect();
    assert_eq!(runs, recorded_runs());
}

#[test]
fn a_torn_last_line_is_ignored_and_the_first_duplicate_is_kept() {
    let d = TempDir::new("dup");
    split_reversed_with_duplicates(d.path());
    let o = collect_ok(d.path());
    assert_eq!(
        o.runs_recorded,
        RUNS - 1,
        "the torn record of run {MISSING_RUN} must not count"
    );
    let timings = parse_csv(&String::from_utf8(read(d.path(), "timings.csv")).unwrap());
    assert_eq!(
        timings[0],
        [
            "run",
            "point",
            "seed",
            "wall_time_s",
            "real_time_factor",
            "host",
            "shard"
        ]
    );
    let run3: Vec<&Vec<String>> = timings.iter().filter(|r| r[0] == "3").collect();
    assert_eq!(run3.len(), 1, "run 3 kept once");
    assert_eq!(
        run3[0][5], "first",
        "the first record in file-name then line order is kept"
    );
    assert_eq!(run3[0][3], "4.25");
    assert_eq!(run3[0][4], "20");
}

#[test]
fn a_bad_line_that_is_not_the_last_is_an_error() {
    let d = TempDir::new("bad");
    write_plan(d.path(), &plan());
    write_file(
        d.path(),
        "s.jsonl",
        &[record(0, "h"), "{\"run\": 1,".into(), record(2, "h")],
        "",
    );
    match collect(d.path()) {
        Err(CollectError::BadRecord { line, .. }) => assert_eq!(line, 2),
        other => panic!("expected BadRecord at line 2, got {other:?}"),
    }
}

#[test]
fn a_record_whose_seed_is_not_the_plans_is_an_error() {
    let d = TempDir::new("mismatch");
    write_plan(d.path(), &plan());
    let bad = record(1, "h").replace("\"seed\":1001", "\"seed\":999");
    write_file(d.path(), "s.jsonl", &[bad], "");
    assert!(
        matches!(
            collect(d.path()),
            Err(CollectError::RecordMismatch {
                field: "seed",
                found: 999,
                expected: 1001,
                ..
            })
        ),
        "a seed other than the plan's must be rejected"
    );
}

#[test]
fn parquet_columns_types_and_values_match_the_csv() {
    let d = TempDir::new("parquet");
    split_round_robin(d.path());
    let o = collect_ok(d.path());
    let expected: Vec<(&str, DataType)> = vec![
        ("run", DataType::Int64),
        ("point", DataType::Int64),
        ("sensors.camera.range_sigma_m", DataType::Float64),
        ("localization.particles", DataType::Int64),
        ("seed", DataType::UInt64),
        ("status", DataType::Utf8),
        ("error", DataType::Utf8),
        ("crlb_rms_m.xyz", DataType::Float64),
        ("estimators.ekf.fix_updates", DataType::Int64),
        ("estimators.ekf.lost_at_s", DataType::Float64),
        ("estimators.ekf.nees_mean", DataType::Float64),
        ("estimators.ekf.rmse_m.x", DataType::Float64),
        ("estimators.ekf.rmse_m.xyz", DataType::Float64),
        ("estimators.ekf.tracked_fraction", DataType::Float64),
        ("mixed", DataType::Float64),
        ("robots.2.pose_rmse_m", DataType::Float64),
        ("robots.1.pose_rmse_m", DataType::Float64),
        ("sim_time_s", DataType::Float64),
        ("triads.count", DataType::Int64),
        ("estimators.pf.rmse_m.xyz", DataType::Float64),
        ("estimators.pf.tracked_fraction", DataType::Float64),
    ];
    let batches = read_parquet(&d.path().join("results.parquet"));
    let schema = batches[0].schema();
    let got: Vec<(&str, DataType)> = schema
        .fields()
        .iter()
        .map(|f| (f.name().as_str(), f.data_type().clone()))
        .collect();
    assert_eq!(got, expected);
    assert_eq!(
        o.columns,
        expected.iter().map(|(n, _)| n.to_string()).collect::<Vec<_>>()
    );

    let csv = parse_csv(&String::from_utf8(read(d.path(), "results.csv")).unwrap());
    assert_eq!(
        csv[0],
        expected.iter().map(|(n, _)| n.to_string()).collect::<Vec<_>>()
    );
    let mut row = 1;
    for batch in &batches {
        for i in 0..batch.num_rows() {
            let from_parquet: Vec<String> =
                batch.columns().iter().map(|c| cell_text(c.as_ref(), i)).collect();
            assert_eq!(from_parquet, csv[row], "row {row}: Parquet against CSV");
            row += 1;
        }
    }
    assert_eq!(row, csv.len());

    let col = |name: &str| batches[0].column(schema.index_of(name).unwrap()).clone();
    let failed_row = FAILED_RUN as usize;
    let errors = col("error");
    let errors = errors.as_any().downcast_ref::<StringArray>().unwrap();
    assert_eq!(errors.value(failed_row), "world: boom, \"quoted\"");
    assert!(errors.is_null(0));
    let xyz_col = col("estimators.ekf.rmse_m.xyz");
    let xyz_col = xyz_col.as_any().downcast_ref::<Float64Array>().unwrap();
    assert_eq!(xyz_col.value(2), xyz(2));
    assert!(xyz_col.is_null(failed_row));
    let fixes = col("estimators.ekf.fix_updates");
    assert_eq!(fixes.as_any().downcast_ref::<Int64Array>().unwrap().value(5), 105);
    let mixed = col("mixed");
    let mixed = mixed.as_any().downcast_ref::<Float64Array>().unwrap();
    assert_eq!((mixed.value(0), mixed.value(1)), (2.0, 2.5));
    let pf = col("estimators.pf.rmse_m.xyz");
    assert!(pf.is_null(5) && !pf.is_null(6), "pf appears from run 6 on");
    let seeds = col("seed");
    assert_eq!(
        seeds.as_any().downcast_ref::<UInt64Array>().unwrap().value(4),
        1001
    );
}

/// The `aggregate.csv` row of `point` and `metric`, by header name.
fn aggregate_row(dir: &Path, point: u64, metric: &str) -> std::collections::HashMap<String, String> {
    let rows = parse_csv(&String::from_utf8(read(dir, "aggregate.csv")).unwrap());
    let header = &rows[0];
    let row = rows[1..]
        .iter()
        .find(|r| {
            r[0] == point.to_string() && r[header.iter().position(|h| h == "metric").unwrap()] == metric
        })
        .unwrap_or_else(|| panic!("no aggregate row for point {point} {metric}"));
    header.iter().cloned().zip(row.iter().cloned()).collect()
}

fn assert_close(got: &str, expected: f64, what: &str) {
    let got: f64 = got
        .parse()
        .unwrap_or_else(|_| panic!("{what}: {got:?} is not a number"));
    assert!(
        (got - expected).abs() <= 1e-9 * expected.abs().max(1.0),
        "{what}: {got} against {expected}"
    );
}

#[test]
fn aggregates_match_hand_computed_statistics() {
    let d = TempDir::new("aggregate");
    split_round_robin(d.path());
    collect_ok(d.path());
    // Point 0: runs 0, 1, 2 with 0.05, 0.10, 0.15: mean 0.1, std 0.05,
    // t_{0.975,2} = 4.302652729749464, percentiles by linear interpolation.
    let r = aggregate_row(d.path(), 0, "estimators.ekf.rmse_m.xyz");
    assert_eq!(r["sensors.camera.range_sigma_m"], "0.01");
    assert_eq!(r["localization.particles"], "250");
    assert_eq!(r["n"], "3");
    assert_close(&r["mean"], 0.1, "mean");
    assert_close(&r["std"], 0.05, "std");
    let half = 4.302652729749464 * 0.05 / 3f64.sqrt();
    assert!(
        (r["ci95_low"].parse::<f64>().unwrap() - (0.1 - half)).abs() < 1e-6,
        "ci95_low {}",
        r["ci95_low"]
    );
    assert!(
        (r["ci95_high"].parse::<f64>().unwrap() - (0.1 + half)).abs() < 1e-6,
        "ci95_high {}",
        r["ci95_high"]
    );
    assert_close(&r["median"], 0.1, "median");
    assert_close(&r["p05"], 0.055, "p05");
    assert_close(&r["p95"], 0.145, "p95");

    // Point 1: run 4 failed, so only runs 3 and 5 (0.2, 0.3): n 2, std sqrt(0.005),
    // t_{0.975,1} = 12.706204736174707.
    let r = aggregate_row(d.path(), 1, "estimators.ekf.rmse_m.xyz");
    assert_eq!(r["n"], "2");
    assert_close(&r["mean"], 0.25, "mean");
    assert_close(&r["std"], 0.005f64.sqrt(), "std");
    let half = 12.706204736174707 * 0.005f64.sqrt() / 2f64.sqrt();
    assert!(
        (r["ci95_high"].parse::<f64>().unwrap() - (0.25 + half)).abs() < 1e-6,
        "ci95_high {}",
        r["ci95_high"]
    );
    assert_close(&r["p05"], 0.205, "p05");

    // Point 1's NEES: run 3 null, run 4 failed, run 5 only: n 1, no spread.
    let r = aggregate_row(d.path(), 1, "estimators.ekf.nees_mean");
    assert_eq!(r["n"], "1");
    assert_close(&r["mean"], 3.0, "mean");
    assert_eq!(
        (r["std"].as_str(), r["ci95_low"].as_str(), r["ci95_high"].as_str()),
        ("", "", "")
    );
    assert_close(&r["median"], 3.0, "median");

    // An all-null column: n 0, every statistic empty.
    let r = aggregate_row(d.path(), 0, "estimators.ekf.lost_at_s");
    assert_eq!(
        (r["n"].as_str(), r["mean"].as_str(), r["p95"].as_str()),
        ("0", "", "")
    );
}

#[test]
fn claims_pass_and_fail_with_their_fractions_in_outcome_and_report() {
    let d = TempDir::new("claims");
    split_round_robin(d.path());
    let o = collect_ok(d.path());
    assert_eq!(
        (
            o.runs_planned,
            o.runs_recorded,
            o.runs_ok,
            o.runs_failed,
            o.runs_missing
        ),
        (12, 11, 10, 1, 1)
    );
    assert_eq!((o.claims_checked, o.claims_failed), (2, 1));
    assert!(!o.all_passed());

    let within = &o.claims[0];
    assert!(within.holds(), "EKF within 0.5 m must hold: {within:?}");
    let points: Vec<(u64, u64, u64)> = within
        .points
        .iter()
        .map(|p| (p.point, p.passing_runs, p.planned_runs))
        .collect();
    assert_eq!(
        points,
        [(0, 3, 3), (1, 2, 3)],
        "where sigma = 0.01: points 0 and 1"
    );

    let tracked = &o.claims[1];
    assert!(!tracked.holds());
    let holds: Vec<(u64, u64, bool)> = tracked
        .points
        .iter()
        .map(|p| (p.point, p.passing_runs, p.holds))
        .collect();
    // Point 1: run 4 failed; point 2: run 7 tracked 0.9; point 3: run 11 missing.
    assert_eq!(holds, [(0, 3, true), (1, 2, false), (2, 2, false), (3, 2, false)]);
    assert!((tracked.points[1].fraction - 2.0 / 3.0).abs() < 1e-12);

    let report = String::from_utf8(read(d.path(), "report.md")).unwrap();
    for needle in [
        "# Sweep unit_sweep",
        "| 12 | 11 | 10 | 1 | 1 |",
        "Missing runs: 11.",
        "### EKF within 0.5 m: holds",
        "| 1 | 0.01 | 1000 | 2/3 | 0.667 | 0.6 | pass |",
        "### always tracked: FAILS",
        "| 2 | 0.02 | 250 | 2/3 | 0.667 | 1 | FAIL |",
        "| 0 | 0.01 | 250 | 3/3 | 1.000 | 1 | pass |",
        "### Run 4 (point 1, seed 1001)",
        "```text\nworld: boom, \"quoted\"\n```",
    ] {
        assert!(report.contains(needle), "report.md lacks {needle:?}:\n{report}");
    }
    let command_block = format!("```sh\n{}\n```", command(FAILED_RUN));
    assert!(
        report.contains(&command_block),
        "report.md lacks the failed run's command:\n{report}"
    );
}

#[test]
fn plots_are_written_per_numeric_axis_and_main_metric() {
    let d = TempDir::new("plots");
    split_round_robin(d.path());
    let o = collect_ok(d.path());
    let names: Vec<String> = o
        .plots
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for expected in [
        "sensors_camera_range_sigma_m__estimators_ekf_rmse_m_xyz.png",
        "localization_particles__estimators_ekf_tracked_fraction.png",
        "localization_particles__estimators_ekf_nees_mean.png",
        "sensors_camera_range_sigma_m__estimators_pf_rmse_m_xyz.png",
    ] {
        assert!(
            names.iter().any(|n| n == expected),
            "no plot {expected} in {names:?}"
        );
    }
    assert_eq!(names.len(), 2 * 5, "2 axes x 5 main metrics");
    for p in &o.plots {
        let bytes = std::fs::read(p).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", p.display());
    }
}

#[test]
fn a_sweep_without_axes_has_one_point_and_plots_per_seed() {
    let d = TempDir::new("no-axes");
    let mut p = plan();
    p["axes"] = json!([]);
    p["runs"] = json!(3);
    p["claims"] = json!([]);
    write_plan(d.path(), &p);
    let lines: Vec<String> = (0..3).map(|r| record(r, "h")).collect();
    write_file(d.path(), "only.jsonl", &lines, "");
    let o = collect_ok(d.path());
    assert!(o.all_passed(), "{o:?}");
    assert_eq!(o.columns[..5], ["run", "point", "seed", "status", "error"]);
    let names: Vec<String> = o
        .plots
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert!(
        names.contains(&"seed__estimators_ekf_rmse_m_xyz.png".to_string()),
        "{names:?}"
    );
    let r = aggregate_row(d.path(), 0, "estimators.ekf.rmse_m.xyz");
    assert_close(&r["mean"], 0.1, "mean");
}

#[test]
fn a_sweep_with_no_records_reports_every_run_missing() {
    let d = TempDir::new("empty");
    write_plan(d.path(), &plan());
    std::fs::remove_dir(d.path().join("runs")).unwrap();
    let o = collect_ok(d.path());
    assert_eq!((o.runs_recorded, o.runs_missing, o.claims_failed), (0, 12, 2));
    let csv = String::from_utf8(read(d.path(), "results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1, "header only");
    let batches = read_parquet(&d.path().join("results.parquet"));
    assert_eq!(batches.iter().map(|b| b.num_rows()).sum::<usize>(), 0);
}

/// [`plan`] with four comparisons whose verdicts are known from the records:
/// 1. EKF against PF 3D RMSE (`d = -xyz(run)`, the PF from run 6 on), `a < b` at 90 %, where
///    sigma = 0.02 (points 2 and 3): shown at both;
/// 2. the same `a > b`: contradicted at both;
/// 3. the EKF's x RMSE (`0.01 run`) equal to 0.07 within 0.03, every point: contradicted at
///    point 0, not shown at 1 and 3, shown at 2;
/// 4. the EKF's NEES (null every third run) `a < b` than 3, where particles = 1000 (points 1
///    and 3): one pair at each, so not shown.
fn plan_with_comparisons() -> Value {
    let mut p = plan();
    p["compares"] = json!([
        {"name": "EKF better than PF", "a": "estimators.ekf.rmse_m.xyz", "b": "estimators.pf.rmse_m.xyz",
         "expect": "a < b", "within": null, "confidence": 0.9,
         "where": [{"key": "sensors.camera.range_sigma_m", "value": 0.02}]},
        {"name": "PF better than EKF", "a": "estimators.ekf.rmse_m.xyz", "b": "estimators.pf.rmse_m.xyz",
         "expect": "a > b", "confidence": 0.95,
         "where": [{"key": "sensors.camera.range_sigma_m", "value": 0.02}]},
        {"name": "x RMSE about 0.07", "a": "estimators.ekf.rmse_m.x", "b": 0.07,
         "expect": "equal", "within": 0.03, "confidence": 0.95, "where": []},
        {"name": "NEES below 3", "a": "estimators.ekf.nees_mean", "b": 3.0,
         "expect": "a < b", "confidence": 0.95,
         "where": [{"key": "localization.particles", "value": 1000}]}
    ]);
    p
}

/// The `comparisons.csv` row of `comparison` at `point`, by header name.
fn comparison_row(dir: &Path, comparison: &str, point: u64) -> std::collections::HashMap<String, String> {
    let rows = parse_csv(&String::from_utf8(read(dir, "comparisons.csv")).unwrap());
    let header = &rows[0];
    let row = rows[1..]
        .iter()
        .find(|r| r[0] == comparison && r[1] == point.to_string())
        .unwrap_or_else(|| panic!("no comparisons.csv row for {comparison:?} at point {point}"));
    header.iter().cloned().zip(row.iter().cloned()).collect()
}

fn assert_interval(row: &std::collections::HashMap<String, String>, mean: f64, half: f64, what: &str) {
    for (key, expected) in [("ci_low", mean - half), ("ci_high", mean + half)] {
        let got: f64 = row[key]
            .parse()
            .unwrap_or_else(|_| panic!("{what} {key}: {:?}", row[key]));
        assert!(
            (got - expected).abs() < 1e-9,
            "{what} {key}: {got} against {expected} (mean {mean} ∓ {half})"
        );
    }
}

#[test]
fn comparisons_match_hand_computed_paired_statistics_and_verdicts() {
    let d = TempDir::new("compare");
    write_plan(d.path(), &plan_with_comparisons());
    let lines: Vec<String> = recorded_runs().into_iter().map(|r| record(r, "h")).collect();
    write_file(d.path(), "all.jsonl", &lines, "");
    let o = collect_ok(d.path());
    assert_eq!(
        (o.comparisons_checked, o.comparisons_failed),
        (4, 3),
        "comparisons checked and failed"
    );
    assert!(!o.all_passed());
    assert!(
        o.one_line().ends_with("; comparisons: 1 of 4 shown"),
        "{}",
        o.one_line()
    );
    assert!(
        o.problems().contains("3 comparisons not shown"),
        "{}",
        o.problems()
    );

    // 1. Point 2 (runs 6, 7, 8): d = -0.35, -0.40, -0.45, mean -0.4, sd 0.05,
    //    t_{0.95, 2} = 2.919985580353726. Point 3 (runs 9, 10; 11 missing): d = -0.5, -0.55,
    //    sd 0.05 / sqrt(2), t_{0.95, 1} = 6.313751514675043.
    let better = &o.comparisons[0];
    assert!(better.holds(), "{better:?}");
    let verdicts: Vec<(u64, u64, &str)> = better
        .points
        .iter()
        .map(|p| (p.point, p.stats.n, p.verdict.as_str()))
        .collect();
    assert_eq!(verdicts, [(2, 3, "shown"), (3, 2, "shown")]);
    let r = comparison_row(d.path(), "EKF better than PF", 2);
    assert_eq!((r["n"].as_str(), r["planned_runs"].as_str()), ("3", "3"));
    assert_close(&r["mean"], -0.4, "point 2 mean d");
    assert_close(&r["sd"], 0.05, "point 2 sd d");
    assert_interval(&r, -0.4, 2.919985580353726 * 0.05 / 3f64.sqrt(), "point 2");
    assert_close(&r["share_a_less"], 1.0, "point 2 share a < b");
    assert_eq!((r["verdict"].as_str(), r["leans"].as_str()), ("shown", "a < b"));
    assert_eq!(r["b"], "estimators.pf.rmse_m.xyz");
    assert_eq!(
        (
            r["sensors.camera.range_sigma_m"].as_str(),
            r["localization.particles"].as_str()
        ),
        ("0.02", "250")
    );
    let r = comparison_row(d.path(), "EKF better than PF", 3);
    assert_close(&r["mean"], -0.525, "point 3 mean d");
    assert_interval(&r, -0.525, 6.313751514675043 * 0.025, "point 3");

    // 2. The same differences against `a > b`: contradicted (the interval lies below 0).
    let worse = &o.comparisons[1];
    assert!(!worse.holds());
    assert!(
        worse.points.iter().all(|p| p.verdict.as_str() == "contradicted"),
        "{worse:?}"
    );
    assert_eq!(worse.verdict_text(&worse.points[0]), "contradicted (a < b)");

    // 3. d = 0.01 run - 0.07, t_{0.975, 2} = 4.302652729749464, t_{0.975, 1} = 12.706204736174707.
    //    Point 0: -0.07, -0.06, -0.05: interval -0.06 ∓ 0.0248 wholly below -0.03.
    //    Point 1: runs 3, 5 (4 failed): -0.04, -0.02: -0.03 ∓ 0.127, leans a < b.
    //    Point 2: -0.01, 0, 0.01: 0 ∓ 0.0248 inside ±0.03; one of three below 0.
    //    Point 3: 0.02, 0.03: 0.025 ∓ 0.0635, leans a > b.
    let equal = &o.comparisons[2];
    let texts: Vec<String> = equal.points.iter().map(|p| equal.verdict_text(p)).collect();
    assert_eq!(
        texts,
        [
            "contradicted (|a - b| > 0.03)",
            "not shown (leans a < b)",
            "shown",
            "not shown (leans a > b)"
        ]
    );
    let r = comparison_row(d.path(), "x RMSE about 0.07", 0);
    assert_close(&r["mean"], -0.06, "point 0 mean d");
    assert_interval(&r, -0.06, 4.302652729749464 * 0.01 / 3f64.sqrt(), "point 0");
    let r = comparison_row(d.path(), "x RMSE about 0.07", 1);
    assert_eq!(
        (r["n"].as_str(), r["planned_runs"].as_str()),
        ("2", "3"),
        "the failed run has no pair"
    );
    assert_interval(&r, -0.03, 12.706204736174707 * 0.01, "point 1");
    let r = comparison_row(d.path(), "x RMSE about 0.07", 2);
    assert_close(
        &r["share_a_less"],
        1.0 / 3.0,
        "point 2 share a < b (a tie is not a < b)",
    );
    assert_eq!(
        (r["b"].as_str(), r["within"].as_str(), r["expect"].as_str()),
        ("0.07", "0.03", "equal")
    );

    // 4. NEES 2.5 + 0.1 run, null at runs 0, 3, 6, 9. Point 1 (particles 1000): run 3 null,
    //    run 4 failed, run 5 only: one pair, no interval. Point 3: run 9 null, run 10 only.
    let nees = &o.comparisons[3];
    let texts: Vec<(u64, u64, String)> = nees
        .points
        .iter()
        .map(|p| (p.point, p.stats.n, nees.verdict_text(p)))
        .collect();
    assert_eq!(
        texts,
        [
            (1, 1, "not shown (fewer than 2 pairs)".to_owned()),
            (3, 1, "not shown (fewer than 2 pairs)".to_owned())
        ]
    );
    let r = comparison_row(d.path(), "NEES below 3", 1);
    assert_close(&r["mean"], 3.0 - 3.0, "point 1 mean d (NEES 3.0 of run 5)");
    assert_eq!((r["sd"].as_str(), r["ci_low"].as_str()), ("", ""));

    let report = String::from_utf8(read(d.path(), "report.md")).unwrap();
    for needle in [
        "## Comparisons",
        "1 of 4 comparisons shown.",
        "### EKF better than PF: shown",
        "expected `a < b` by the 90 % t interval",
        "| 2 | 0.02 | 250 | 3/3 | -0.4000 | 0.0500 | [-0.4843, -0.3157] | 1.000 | shown |",
        "### x RMSE about 0.07: NOT SHOWN",
        "expected `|a - b| <= 0.03`",
        "| 1 | 0.01 | 1000 | 2/3 | -0.0300 | 0.0141 | [-0.1571, 0.0971] | 1.000 | not shown (leans a < b) |",
        "| 1 | 0.01 | 1000 | 1/3 | 0.0000 | - | - | 0.000 | not shown (fewer than 2 pairs) |",
        "| 0 | 0.01 | 250 | 3/3 | -0.0600 | 0.0100 | [-0.0848, -0.0352] | 1.000 | contradicted (\\|a - b\\| > 0.03) |",
    ] {
        assert!(report.contains(needle), "report.md lacks {needle:?}:\n{report}");
    }
}

#[test]
fn a_plan_comparison_without_its_margin_is_refused() {
    let d = TempDir::new("compare-margin");
    let mut p = plan_with_comparisons();
    p["compares"][2]["within"] = Value::Null;
    write_plan(d.path(), &p);
    match collect(d.path()) {
        Err(CollectError::CompareMargin { compare, .. }) => assert_eq!(compare, "x RMSE about 0.07"),
        other => panic!("expected CompareMargin, got {other:?}"),
    }
    p["compares"][2]["within"] = json!(0.03);
    p["compares"][0]["confidence"] = json!(1.0);
    write_plan(d.path(), &p);
    assert!(
        matches!(collect(d.path()), Err(CollectError::CompareConfidence { .. })),
        "a confidence of 1 must be refused"
    );
}
