//! `collect` at scale: writes N synthetic run records (default 100,000; summaries shaped like
//! `sim::metrics::Summary` with three estimators, three robots and a dozen triad switches;
//! three axes; 1000 shard files, round-robin, each shuffled), then times
//! `sim::sweep::collect::collect` and prints its wall time and peak RSS (`VmHWM`, reset after
//! writing the records):
//! `cargo run --release -p sim --example collect_scale -- 100000`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufWriter, Write as _};
use std::path::Path;
use std::time::Instant;

use serde_json::{Value, json};
use sim::sweep::collect::collect;

#[global_allocator]
static GLOBAL: sim::Allocator = sim::ALLOCATOR;

/// Shard files.
const SHARDS: u64 = 1000;
/// Grid: 10 x 5 x 2 = 100 points.
const SIGMAS: [f64; 10] = [0.005, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05, 0.07, 0.1, 0.15];
const PARTICLES: [i64; 5] = [100, 250, 500, 1000, 2000];
const LRF: [bool; 2] = [false, true];

/// A deterministic stream of numbers in [0, 1) (SplitMix64).
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn axes3(n: &mut Noise, scale: f64) -> Value {
    let (x, y, z) = (
        scale * (0.5 + n.next()),
        scale * (0.5 + n.next()),
        scale * (0.5 + n.next()),
    );
    json!({"x": x, "y": y, "z": z, "xyz": (x * x + y * y + z * z).sqrt()})
}

fn summary(run: u64, seed: u64, sigma: f64, n: &mut Noise) -> Value {
    let mut estimators = serde_json::Map::new();
    for (name, scale) in [("ekf", 1.0), ("pf", 1.3), ("range_ekf", 0.9)] {
        let rmse = axes3(n, scale * (0.02 + sigma));
        let failed_nees = n.next() < 0.05;
        estimators.insert(
            name.to_string(),
            json!({
                "rmse_m": rmse,
                "max_error_m": 3.0 * rmse["xyz"].as_f64().unwrap(),
                "tracked_fraction": 1.0 - 0.1 * n.next() * n.next(),
                "lost_at_s": if n.next() < 0.02 { json!(12.5) } else { Value::Null },
                "nees_mean": if failed_nees { Value::Null } else { json!(2.0 + 2.0 * n.next()) },
                "fix_updates": 150 + (n.next() * 20.0) as u64,
                "range_updates": 500 + (n.next() * 50.0) as u64,
                "gated_updates": (n.next() * 5.0) as u64
            }),
        );
    }
    let triads: Vec<Value> = (0..12)
        .map(|i| json!({"t_s": 2.5 * i as f64 + n.next(), "number": 1 + i % 4, "robots": [1, 2, 3]}))
        .collect();
    json!({
        "world": "rt_circle", "seed": seed, "sim_time_s": 30.0, "wall_time_s": 1.0 + n.next(),
        "real_time_factor": 25.0 + n.next(), "active_estimator": "ekf",
        "estimators": estimators,
        "crlb_rms_m": axes3(n, 0.01 + sigma / 2.0),
        "solvable_fraction": 0.9 + 0.1 * n.next(),
        "fix_failures": {"collinear": 0, "no_intersection": (n.next() * 3.0) as u64, "no_real_height": 0, "other": 0},
        "triads": triads,
        "robots": (1..=3).map(|id| json!({"id": id, "pose_rmse_m": 0.01 + 0.01 * n.next()})).collect::<Vec<_>>(),
        "uav": {"path_rmse_m": 0.05 + 0.01 * n.next()},
        "mrl_steps": 300 + run % 7,
        "fixes": 280 + run % 5,
        "overrides": [format!("sensors.camera.range_sigma_m={sigma}")]
    })
}

/// Writes the plan and the records into `dir`.
fn write_sweep(dir: &Path, runs: u64) {
    let points = (SIGMAS.len() * PARTICLES.len() * LRF.len()) as u64;
    let per_point = runs.div_ceil(points);
    let seeds: Vec<u64> = (0..per_point).map(|i| 1000 + i).collect();
    let runs = points * per_point;
    let plan = json!({
        "format": "mrl-sweep-1", "name": "collect_scale", "sweep_file": "worlds/sweeps/scale.toml",
        "world": "worlds/rt_circle.toml", "set": [{"key": "world.duration_s", "value": 30.0}],
        "axes": [
            {"key": "sensors.camera.range_sigma_m", "values": SIGMAS},
            {"key": "localization.particles", "values": PARTICLES},
            {"key": "sensors.lrf.enabled", "values": LRF}
        ],
        "seeds": seeds, "runs": runs,
        "claims": [{"name": "EKF within 0.15 m", "metric": "estimators.ekf.rmse_m.xyz", "at_most": 0.15,
                    "at_least": null, "in_fraction": 0.9,
                    "where": [{"key": "sensors.camera.range_sigma_m", "value": 0.05}]}]
    });
    std::fs::create_dir_all(dir.join("runs")).unwrap();
    std::fs::write(dir.join("sweep.json"), plan.to_string()).unwrap();
    let mut n = Noise(42);
    for shard in 0..SHARDS {
        // Each shard's runs in a shuffled order, as a pool of workers would finish them.
        let mut own: Vec<u64> = (shard..runs).step_by(SHARDS as usize).collect();
        for i in (1..own.len()).rev() {
            let j = (n.next() * (i + 1) as f64) as usize;
            own.swap(i, j);
        }
        let file =
            std::fs::File::create(dir.join("runs").join(format!("shard-{shard}-of-{SHARDS}.jsonl"))).unwrap();
        let mut out = BufWriter::new(file);
        for run in own {
            let point = run / per_point;
            let seed = seeds[(run % per_point) as usize];
            let (i_sigma, rest) = ((point / 10) as usize, point % 10);
            let (i_particles, i_lrf) = ((rest / 2) as usize, (rest % 2) as usize);
            let sigma = SIGMAS[i_sigma];
            let failed = n.next() < 0.001;
            let record = json!({
                "run": run, "point": point, "seed": seed,
                "values": [sigma, PARTICLES[i_particles], LRF[i_lrf]],
                "status": if failed { "failed" } else { "ok" },
                "error": if failed { json!("localization: collinear stations") } else { Value::Null },
                "command": format!("mrl run worlds/rt_circle.toml --seed {seed} --set 'sensors.camera.range_sigma_m={sigma}'"),
                "summary": if failed { Value::Null } else { summary(run, seed, sigma, &mut n) },
                "host": format!("node{}", shard % 8), "shard": format!("{}/{SHARDS}", shard + 1),
                "wall_time_s": 1.0 + n.next()
            });
            serde_json::to_writer(&mut out, &record).unwrap();
            out.write_all(b"\n").unwrap();
        }
    }
}

/// A line of `/proc/self/status` (`VmHWM`, `VmRSS`), or "?" off Linux.
fn proc_status(field: &str) -> String {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(field))
                .map(|l| l[field.len() + 1..].trim().to_string())
        })
        .unwrap_or_else(|| "?".to_string())
}

fn main() {
    let runs: u64 = std::env::args().nth(1).map_or(100_000, |a| a.parse().unwrap());
    let dir = std::env::temp_dir().join(format!("mrl-collect-scale-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let start = Instant::now();
    write_sweep(&dir, runs);
    let bytes: u64 = std::fs::read_dir(dir.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().metadata().unwrap().len())
        .sum();
    println!(
        "wrote {runs} records ({:.1} MB in {SHARDS} files) in {:.2} s; peak RSS so far {}",
        bytes as f64 / 1e6,
        start.elapsed().as_secs_f64(),
        proc_status("VmHWM")
    );
    // Reset the peak so that VmHWM below is the collect's (Linux >= 4.0).
    let reset = std::fs::write("/proc/self/clear_refs", "5").is_ok();
    println!(
        "RSS before collect {} (peak reset: {reset})",
        proc_status("VmRSS")
    );
    let start = Instant::now();
    let outcome = collect(&dir).unwrap();
    let wall_s = start.elapsed().as_secs_f64();
    println!(
        "collect: {wall_s:.2} s wall, peak RSS {}; {} planned, {} ok, {} failed, {} missing, {} columns, {} plots, claims {}/{} hold",
        proc_status("VmHWM"),
        outcome.runs_planned,
        outcome.runs_ok,
        outcome.runs_failed,
        outcome.runs_missing,
        outcome.columns.len(),
        outcome.plots.len(),
        outcome.claims_checked - outcome.claims_failed,
        outcome.claims_checked
    );
    for name in [
        "results.parquet",
        "results.csv",
        "aggregate.csv",
        "timings.csv",
        "report.md",
    ] {
        let len = std::fs::metadata(dir.join(name)).map_or(0, |m| m.len());
        println!("  {name}: {:.1} MB", len as f64 / 1e6);
    }
    if std::env::var_os("KEEP").is_some() {
        println!("kept {}", dir.display());
    } else {
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
