//! `mrl solvability` end to end: the thesis' case A, CSV columns, the PNG, and
//! bad input (exit code 2 with a message naming the problem).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::process::{Command, Output};

const CASE_A: &str = "-1.4982,-0.8650,0;1.4982,-0.8650,0;0,1.7300,0";
const FIVE: &str = "-4.4947,-3.46,0;0,3.46,0;7.4911,-2.595,0;14.9822,1.73,0;22.4734,-5.19,0";

fn mrl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mrl"))
        .arg("solvability")
        .args(args)
        .output()
        .expect("run mrl")
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mrl-cli-solvability-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn case_a_prints_one_for_every_method() {
    for method in ["exact", "exact-mc", "pairwise", "pairwise-mc"] {
        let out = mrl(&[
            "--stations",
            CASE_A,
            "--method",
            method,
            "--samples",
            "20000",
            "--x",
            "0:0:1",
            "--y",
            "0:0:1",
            "--z",
            "1.25",
        ]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{method}: {:?} {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        let lines: Vec<&str> = stdout.lines().collect();
        assert_eq!(lines[0], "x,y,z,sm", "{method}: {stdout}");
        let sm: f64 = lines[1].split(',').nth(3).unwrap().parse().unwrap();
        assert!(lines[1].starts_with("0,0,1.25,1.00"), "{method}: {}", lines[1]);
        assert!(sm >= 0.995, "{method}: SM {sm}");
    }
}

#[test]
fn five_robots_write_triad_and_solvable_columns_and_the_fraction() {
    let points = tmp("points.csv");
    std::fs::write(&points, "x,y,z\n0,0,1.25\n7.5,0,3\n-40,30,0.5\n").unwrap();
    let csv = tmp("five.csv");
    let out = mrl(&[
        "--stations",
        FIVE,
        "--points",
        points.to_str().unwrap(),
        "--threshold",
        "0.97",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows[0], ["x", "y", "z", "sm", "triad", "solvable"]);
    assert_eq!(rows.len(), 4, "{text}");
    for r in &rows[1..] {
        let sm: f64 = r[3].parse().unwrap();
        let triad: usize = r[4].parse().unwrap();
        assert!((1..=10).contains(&triad), "triad {triad}");
        assert_eq!(r[5], if sm >= 0.97 { "1" } else { "0" }, "row {r:?}");
    }
    // Far away and low: not solvable at 97 %; above robot 3 at 3 m: solvable.
    assert_eq!((rows[2][5], rows[3][5]), ("1", "0"), "{text}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let expected = rows[1..].iter().filter(|r| r[5] == "1").count() as f64 / 3.0;
    assert!(
        stdout.contains(&format!("solvable fraction (SM >= 0.97): {expected:.4}")),
        "{stdout}"
    );
}

#[test]
fn png_heatmap_is_written() {
    let png = tmp("map.png");
    let _ = std::fs::remove_file(&png);
    let out = mrl(&[
        "--stations",
        FIVE,
        "--x",
        "-10:30:0.5",
        "--y",
        "-15:15:0.5",
        "--z",
        "1.25,3",
        "--png",
        png.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.len() > 10_000, "PNG of {} bytes", bytes.len());
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn bad_input_exits_2_with_a_message_naming_the_problem() {
    let grid = ["--x", "0:1:1", "--y", "0:0:1", "--z", "1"];
    let missing = tmp("does-not-exist.csv");
    let ring = |n: usize| -> String {
        (0..n)
            .map(|k| {
                let a = k as f64 * 0.2;
                format!("{:.3},{:.3},0", 3.0 * a.cos(), 3.0 * a.sin())
            })
            .collect::<Vec<_>>()
            .join(";")
    };
    // 1,000 stations aborted on a 4 GiB triad table; 33 are one more than the triads enumerated.
    let (thirty_three, thousand, ten) = (ring(33), ring(1000), ring(10));
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--stations", "0,0,0;1,0,0"], "at least 3 stations, got 2"),
        (
            vec!["--stations", "0,0,0;1,abc,0;0,1,0"],
            "station 2: 'abc' is not a finite number",
        ),
        (
            vec!["--stations", CASE_A, "--x", "1:0:1", "--y", "0:0:1", "--z", "1"],
            "empty grid",
        ),
        (
            vec!["--stations", CASE_A, "--points", missing.to_str().unwrap()],
            "does-not-exist.csv",
        ),
        (
            vec!["--stations", CASE_A, "--method", "montecarlo"],
            "unknown solvability method 'montecarlo'",
        ),
        (vec!["--stations", "0,0,0;1,0,0;2,0,0"], "collinear"),
        (
            vec!["--stations", CASE_A, "--triads", "124"],
            "invalid triad f124",
        ),
        (
            vec!["--stations", &thirty_three],
            "at most 32 stations (C(32,3) triads), got 33",
        ),
        (
            vec!["--stations", &thousand],
            "at most 32 stations (C(32,3) triads), got 1000",
        ),
        (
            vec!["--stations", &ten, "--method", "exact-mc", "--samples", "1000000"],
            "1000000 samples per point for 120 triads keeps 120000000 draws",
        ),
    ];
    for (mut args, want) in cases {
        if !args.contains(&"--x") && !args.contains(&"--points") {
            args.extend(grid);
        }
        let out = mrl(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(want),
            "{args:?}: stderr '{stderr}' does not name '{want}'"
        );
        assert_eq!(
            stderr.trim().lines().count(),
            1,
            "{args:?}: one message, got '{stderr}'"
        );
        assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
    }
}
