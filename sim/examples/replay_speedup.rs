//! `mrl replay`'s speed-up over the run it replays, as ratios measured on a noisy machine:
//! rt_circle's whole recorded run (as `mrl run` does it) and its replay with 5000 particles
//! (all three estimators, and the particle filter alone), as `cargo bench -p sim --bench
//! replay` times them, but in interleaved rounds whose order alternates, so that the
//! machine's drifting speed hits the run and its replays alike. Prints each round's ratios
//! (also with the MCAP's read, as the `mrl replay` command pays it) and their medians.
//!
//! `cargo run --release -p sim --example replay_speedup -- [ROUNDS]` (default 10).
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../benches/support/mod.rs"]
mod support;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use recordings::{McapReader, Records};
use sim::cli::replay::replay;
use support::median;
use worlds::World;

/// As `mrl` runs.
#[global_allocator]
static GLOBAL: sim::Allocator = sim::ALLOCATOR;

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .map_or(10, |a| a.parse().expect("ROUNDS must be a count"));
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds/rt_circle.toml");
    let toml = std::fs::read_to_string(&path).unwrap();
    let world = World::from_str(&toml, "rt_circle.toml").unwrap();
    let dir = std::env::temp_dir().join(format!("mrl-replay-speedup-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // One untimed run to warm the caches and the allocator, and the recording to replay.
    support::timed_run(&world, &toml, &dir, true);
    let mcap = dir.join("run.mcap");
    let kinds = [Records::Truth, Records::MrlInputs, Records::Events];
    let read = || {
        let started = Instant::now();
        let recording = McapReader::open_only(&mcap, &kinds).unwrap();
        (recording, started.elapsed())
    };
    let (recording, _) = read();
    let [_, all, pf] = support::replay_configs(&recording);
    let replayed = |config| {
        let started = Instant::now();
        std::hint::black_box(replay(&recording, config, false).unwrap().differing);
        started.elapsed()
    };
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let (mut r_all, mut r_pf, mut r_cmd) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..rounds {
        let mut run = Duration::ZERO;
        if i % 2 == 0 {
            run = support::timed_run(&world, &toml, &dir, true);
        }
        let t_read = read().1;
        let t_all = replayed(&all);
        let t_pf = replayed(&pf);
        if i % 2 == 1 {
            run = support::timed_run(&world, &toml, &dir, true);
        }
        let x = |d: Duration| run.as_secs_f64() / d.as_secs_f64();
        println!(
            "round {i:2}: run {:6.1} ms; replay all {:5.1} ms = {:5.1}x, pf {:5.1} ms = {:5.1}x; \
             read {:5.1} ms, read + all = {:4.1}x",
            ms(run),
            ms(t_all),
            x(t_all),
            ms(t_pf),
            x(t_pf),
            ms(t_read),
            x(t_read + t_all)
        );
        r_all.push(x(t_all));
        r_pf.push(x(t_pf));
        r_cmd.push(x(t_read + t_all));
    }
    println!(
        "medians over {rounds} rounds: all three estimators {:.1}x, particle filter alone {:.1}x, \
         read + all {:.1}x",
        median(r_all),
        median(r_pf),
        median(r_cmd)
    );
    std::fs::remove_dir_all(&dir).ok();
}
