//! Whether a recorded run's memory stays flat: one run of a world (default rt_square_lrf) for
//! `DURATION` simulated seconds (default 3600), recorded to MCAP and `.rrd` as `mrl run` records
//! it, printing the process's resident memory (VmRSS) every simulated 5 minutes, and the growth
//! from the first sample (after 60 s, once buffers and caches have filled) to the last.
//!
//! `cargo run --release -p sim --example recording_memory -- [DURATION [WORLD]]`
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

#[path = "../benches/support/mod.rs"]
mod support;

use sim::Simulation;
use worlds::World;

/// As `mrl` runs.
#[global_allocator]
static GLOBAL: sim::Allocator = sim::ALLOCATOR;

/// Resident memory of this process, MB (VmRSS of /proc/self/status).
fn rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS in /proc/self/status");
    kb / 1024.0
}

fn main() {
    let duration_s: f64 = std::env::args()
        .nth(1)
        .map_or(3600.0, |a| a.parse().expect("DURATION must be seconds"));
    let path = std::env::args().nth(2).map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds/rt_square_lrf.toml"),
        PathBuf::from,
    );
    let toml = std::fs::read_to_string(&path).unwrap();
    let mut world = World::from_str(&toml, &path.display().to_string()).unwrap();
    world.settings.duration_s = duration_s;
    let dir = std::env::temp_dir().join(format!("mrl-recording-memory-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    let mut sim = Simulation::with_mrl_input_log(&world, true).unwrap();
    let mut recorder = support::start_recorder(&mut sim, &world, &toml, &dir);
    let steps = (duration_s / sim.dt_s()).round() as u64;
    let per_s = (1.0 / sim.dt_s()).round() as u64;
    let mut first: Option<f64> = None;
    let mut last = 0.0;
    println!(
        "{} for {duration_s} s, recorded to {}",
        world.settings.name,
        dir.display()
    );
    for k in 1..=steps {
        sim.step().unwrap();
        recorder.record(&mut sim).unwrap();
        let t_s = k / per_s;
        if k.is_multiple_of(per_s) && (t_s == 60 || t_s.is_multiple_of(300)) {
            last = rss_mb();
            first.get_or_insert(last);
            println!("t = {t_s:5} s: RSS {last:6.1} MB");
        }
    }
    recorder.finish("run finished").unwrap();
    let first = first.unwrap_or(last);
    println!(
        "growth from t = 60 s to t = {duration_s} s: {:+.1} MB ({:+.1} MB per simulated hour)",
        last - first,
        (last - first) / ((duration_s - 60.0) / 3600.0)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
