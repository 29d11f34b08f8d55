//! Whole runs against their physics: each shipped world's whole run (as `mrl run W --no-mcap
//! --no-rrd` steps it) and its physics-only run (localisation, cameras, LRF and formation
//! control off, as `--set localization.enabled=false --set sensors.camera.enabled=false --set
//! sensors.lrf.enabled=false --set formation_control.enabled=false` gives), back to back in
//! interleaved rounds whose order alternates, so that the machine's drifting speed hits both
//! alike. Prints per world the median real-time factors and the median of the rounds' time
//! ratios (whole / physics).
//!
//! `cargo run --release -p sim --example whole_run_speed -- [ROUNDS [WORLD.toml...]]` (default 3
//! rounds of every shipped world).
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../benches/support/mod.rs"]
mod support;

use std::time::{Duration, Instant};

use sim::Simulation;
use support::median;
use worlds::{Override, World};

/// As `mrl` runs.
#[global_allocator]
static GLOBAL: sim::Allocator = sim::ALLOCATOR;

/// What the physics-only run turns off.
const PHYSICS_ONLY: [&str; 4] = [
    "localization.enabled=false",
    "sensors.camera.enabled=false",
    "sensors.lrf.enabled=false",
    "formation_control.enabled=false",
];

/// Builds and steps `world` for its whole duration; the wall time of both.
fn run(world: &World) -> Duration {
    let started = Instant::now();
    let mut sim = Simulation::with_mrl_input_log(world, false).unwrap();
    let steps = (world.settings.duration_s / sim.dt_s()).round() as u64;
    for _ in 0..steps {
        sim.step().unwrap();
    }
    std::hint::black_box(&sim);
    started.elapsed()
}

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .map_or(3, |a| a.parse().expect("ROUNDS must be a count"));
    let files: Vec<String> = std::env::args().skip(2).collect();
    let paths: Vec<std::path::PathBuf> = if files.is_empty() {
        worlds::SHIPPED_WORLDS
            .iter()
            .map(|w| worlds::shipped_world_path(w))
            .collect()
    } else {
        files.iter().map(std::path::PathBuf::from).collect()
    };
    let physics: Vec<Override> = PHYSICS_ONLY
        .iter()
        .map(|a| Override::from_arg(a).unwrap())
        .collect();
    println!("| world | whole run | physics only | whole / physics |");
    println!("|---|---:|---:|---:|");
    for path in paths {
        let whole = World::from_file(&path).unwrap();
        let bare = World::from_file_with(&path, &physics).unwrap();
        let duration_s = whole.settings.duration_s;
        let (mut rtf_whole, mut rtf_bare, mut ratios) = (vec![], vec![], vec![]);
        for i in 0..rounds {
            let (w, b) = if i % 2 == 0 {
                let w = run(&whole);
                (w, run(&bare))
            } else {
                let b = run(&bare);
                (run(&whole), b)
            };
            rtf_whole.push(duration_s / w.as_secs_f64());
            rtf_bare.push(duration_s / b.as_secs_f64());
            ratios.push(w.as_secs_f64() / b.as_secs_f64());
        }
        println!(
            "| {} | {:.0}x | {:.0}x | {:.2} |",
            whole.settings.name,
            median(rtf_whole),
            median(rtf_bare),
            median(ratios)
        );
    }
}
