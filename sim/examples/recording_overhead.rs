//! The recording's cost as a ratio measured on a noisy machine: rt_circle's whole run, bare
//! and recorded to MCAP and `.rrd` (as `cargo bench -p sim --bench closed_loop -- recording`
//! times them), in interleaved pairs whose order alternates, so that the machine's drifting
//! speed hits both sides of a pair alike. Prints each pair's ratio and their median.
//!
//! `cargo run --release -p sim --example recording_overhead -- [PAIRS [WORLD]]` (default 10
//! pairs of rt_circle).
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../benches/support/mod.rs"]
mod support;

use std::path::PathBuf;

use worlds::World;

/// As `mrl` runs.
#[global_allocator]
static GLOBAL: sim::Allocator = sim::ALLOCATOR;

fn main() {
    let pairs: usize = std::env::args()
        .nth(1)
        .map_or(10, |a| a.parse().expect("PAIRS must be a count"));
    let path = std::env::args().nth(2).map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds/rt_circle.toml"),
        PathBuf::from,
    );
    let toml = std::fs::read_to_string(&path).unwrap();
    let world = World::from_str(&toml, &path.display().to_string()).unwrap();
    let dir = std::env::temp_dir().join(format!("mrl-recording-overhead-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // One untimed run of each to warm the caches and the allocator.
    support::timed_run(&world, &toml, &dir, false);
    support::timed_run(&world, &toml, &dir, true);
    let mut ratios = Vec::with_capacity(pairs);
    let run = |record| support::timed_run_split(&world, &toml, &dir, record);
    for i in 0..pairs {
        let (bare, (looped, recorded)) = if i % 2 == 0 {
            let b = run(false).1;
            (b, run(true))
        } else {
            let r = run(true);
            (run(false).1, r)
        };
        let ratio = recorded.as_secs_f64() / bare.as_secs_f64();
        let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
        println!(
            "pair {i:2}: bare {:6.1} ms, recorded {:6.1} ms = loop {:6.1} + finish {:5.1}, {:+5.1} %",
            ms(bare),
            ms(recorded),
            ms(looped),
            ms(recorded - looped),
            (ratio - 1.0) * 100.0
        );
        ratios.push(ratio);
    }
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    println!(
        "median {:+.1} % (min {:+.1} %, max {:+.1} %) over {pairs} pairs",
        (median - 1.0) * 100.0,
        (ratios[0] - 1.0) * 100.0,
        (ratios[ratios.len() - 1] - 1.0) * 100.0
    );
    std::fs::remove_dir_all(&dir).ok();
}
