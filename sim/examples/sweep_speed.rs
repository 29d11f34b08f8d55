//! What `mrl sweep` costs, timed as whole processes (the `mrl` binary next to this example:
//! build it first with `cargo build --release --bin mrl`):
//!
//! 1. overhead: `mrl sweep --jobs 1` of rt_circle over SEEDS seeds against the sum of its runs'
//!    own wall times (the records' `wall_time_s`) and against SEEDS separate
//!    `mrl run --no-mcap --no-rrd` processes;
//! 2. throughput: the same sweep with `--jobs 2` against `--jobs 1`;
//! 3. memory: the peak RSS of a 1000-run and of a 10-run sweep of hover shortened to 5 s
//!    (`--jobs 2`);
//! 4. Slurm (when `SLURM_CONF` names a running cluster): `--slurm --shards 3 --wait` of the
//!    12-run test sweep against the same sweep run here.
//!
//! `cargo run --release -p sim --example sweep_speed -- [SEEDS]` (default 20).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn mrl() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let bin = exe.parent().unwrap().parent().unwrap().join("mrl");
    assert!(
        bin.exists(),
        "{} is missing: cargo build --release --bin mrl",
        bin.display()
    );
    bin
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// Runs `mrl ARGS`, returns its wall time and peak RSS (kB, `VmHWM` sampled every 5 ms).
fn timed(args: &[&str]) -> (Duration, u64) {
    let started = Instant::now();
    let mut child = Command::new(mrl())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let status_path = format!("/proc/{}/status", child.id());
    let mut peak_kb = 0;
    loop {
        if let Ok(status) = std::fs::read_to_string(&status_path)
            && let Some(line) = status.lines().find(|l| l.starts_with("VmHWM:"))
        {
            let kb: u64 = line.split_whitespace().nth(1).unwrap_or("0").parse().unwrap_or(0);
            peak_kb = peak_kb.max(kb);
        }
        if let Some(status) = child.try_wait().unwrap() {
            assert!(
                status.success() || args.contains(&"--slurm"),
                "mrl {args:?}: {status}"
            );
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    (started.elapsed(), peak_kb)
}

fn write_sweep(dir: &Path, name: &str, world: &str, seeds: &str, set: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let world = repo().join("worlds").join(world);
    std::fs::write(
        &path,
        format!(
            "[sweep]\nname = \"{name}\"\nworld = {:?}\nseeds = {seeds}\n{set}\n",
            world.display().to_string()
        ),
    )
    .unwrap();
    path
}

fn run_times(dir: &Path) -> f64 {
    let mut sum = 0.0;
    for entry in std::fs::read_dir(dir.join("runs")).unwrap() {
        for line in std::fs::read_to_string(entry.unwrap().path()).unwrap().lines() {
            let v: serde_json::Value = serde_json::from_str(line).unwrap();
            sum += v["wall_time_s"].as_f64().unwrap();
        }
    }
    sum
}

fn main() {
    let seeds: usize = std::env::args().nth(1).map_or(20, |s| s.parse().unwrap());
    let scratch = std::env::temp_dir().join(format!("mrl-sweep-speed-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    let out = |name: &str| {
        let d = scratch.join(name);
        let _ = std::fs::remove_dir_all(&d);
        d.display().to_string()
    };
    let uptime = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!("load average at start: {}", uptime.trim());

    let rt = write_sweep(
        &scratch,
        "rt",
        "rt_circle.toml",
        &format!("{{ first = 1000, count = {seeds} }}"),
        "",
    );
    let rt = rt.to_str().unwrap();
    let d1 = out("rt1");
    let (one, rss1) = timed(&["sweep", rt, "--out", &d1, "--jobs", "1", "--quiet"]);
    let sum = run_times(Path::new(&d1));
    let mut separate = Duration::ZERO;
    let world = repo().join("worlds/rt_circle.toml").display().to_string();
    for k in 0..seeds {
        let seed = (1000 + k).to_string();
        let d = out("alone");
        separate += timed(&[
            "run",
            &world,
            "--seed",
            &seed,
            "--no-mcap",
            "--no-rrd",
            "--quiet",
            "--out",
            &d,
        ])
        .0;
    }
    let d2 = out("rt2");
    let (two, _) = timed(&["sweep", rt, "--out", &d2, "--jobs", "2", "--quiet"]);
    // This VM's speed drifts by 20-30 % within minutes: the throughput ratio also from
    // interleaved pairs (--jobs 1 then --jobs 2, three times), with the median.
    let mut ratios = Vec::new();
    for _ in 0..3 {
        let a = timed(&["sweep", rt, "--out", &out("rt1"), "--jobs", "1", "--quiet"]).0;
        let b = timed(&["sweep", rt, "--out", &out("rt2"), "--jobs", "2", "--quiet"]).0;
        ratios.push(a.as_secs_f64() / b.as_secs_f64());
    }
    ratios.sort_by(f64::total_cmp);
    println!(
        "rt_circle x {seeds} seeds, --jobs 1: {:.2} s (peak RSS {} MB); its runs' own times sum to {sum:.2} s: overhead {:+.1} %; \
         {seeds} separate `mrl run` processes: {:.2} s ({:+.1} %)",
        one.as_secs_f64(),
        rss1 / 1024,
        100.0 * (one.as_secs_f64() / sum - 1.0),
        separate.as_secs_f64(),
        100.0 * (one.as_secs_f64() / separate.as_secs_f64() - 1.0),
    );
    println!(
        "rt_circle x {seeds} seeds, --jobs 2: {:.2} s: {:.2}x the throughput of --jobs 1; interleaved pairs {:.2?}, median {:.2}x",
        two.as_secs_f64(),
        one.as_secs_f64() / two.as_secs_f64(),
        ratios,
        ratios[1]
    );

    let set = "set = { \"world.duration_s\" = 5.0 }";
    let small = write_sweep(&scratch, "m10", "hover.toml", "{ first = 1, count = 10 }", set);
    let large = write_sweep(
        &scratch,
        "m1000",
        "hover.toml",
        "{ first = 1, count = 1000 }",
        set,
    );
    let (t10, rss10) = timed(&[
        "sweep",
        small.to_str().unwrap(),
        "--out",
        &out("m10"),
        "--jobs",
        "2",
        "--quiet",
    ]);
    let (t1000, rss1000) = timed(&[
        "sweep",
        large.to_str().unwrap(),
        "--out",
        &out("m1000"),
        "--jobs",
        "2",
        "--quiet",
    ]);
    println!(
        "hover 5 s, --jobs 2: 10 runs {:.2} s, peak RSS {} kB; 1000 runs {:.2} s, peak RSS {} kB ({:.2}x)",
        t10.as_secs_f64(),
        rss10,
        t1000.as_secs_f64(),
        rss1000,
        rss1000 as f64 / rss10 as f64
    );

    if std::env::var_os("SLURM_CONF").is_some() {
        let fixture = repo()
            .join("sim/tests/fixtures/small_sweep.toml")
            .display()
            .to_string();
        let (here, _) = timed(&[
            "sweep",
            &fixture,
            "--out",
            &out("s-here"),
            "--jobs",
            "2",
            "--quiet",
        ]);
        let (slurm, _) = timed(&[
            "sweep",
            &fixture,
            "--out",
            &out("s-slurm"),
            "--slurm",
            "--shards",
            "3",
            "--wait",
        ]);
        println!(
            "12-run test sweep: here (--jobs 2) {:.2} s, on the loopback Slurm cluster (3 shards, --wait) {:.2} s: \
             {:.2} s more, {:.3} s per run",
            here.as_secs_f64(),
            slurm.as_secs_f64(),
            slurm.as_secs_f64() - here.as_secs_f64(),
            (slurm.as_secs_f64() - here.as_secs_f64()) / 12.0
        );
    } else {
        println!("Slurm: skipped (no SLURM_CONF; bash .ci/slurm.sh start && source /tmp/mrl-slurm/env)");
    }
    let _ = std::fs::remove_dir_all(&scratch);
}
