//! Criterion bench of `mrl replay` against the run it replays (issue: replay with 5000
//! particles at least 10x faster than the original run).
//!
//! Setup (untimed): rt_circle's whole 70 s run recorded to MCAP and `.rrd` as `mrl run` does,
//! and the MCAP read back. Rows (each one whole run or replay per iteration, 10 samples):
//! - `run_recorded`: the original run, physics + sensors + MRL (PF with 1000 particles) +
//!   recording to both files, as `mrl run` times it;
//! - `read`: reading the MCAP's truth, MRL inputs and events (`McapReader::open_only`, as
//!   `mrl replay` does);
//! - `replay_own_settings`: the three estimators with the run's settings over the recorded
//!   input stream, scored against the recorded truth, compared bit for bit;
//! - `replay_pf_5000` / `replay_all_pf_5000`: the particle filter alone / all three
//!   estimators with 5000 particles (`--particles 5000 [--estimator pf]`).
//!
//! The speed-ups are `run_recorded` over a replay row (and over `read` + the row, for the
//! whole `mrl replay` command).
//!
//! The replay rows run as `mrl replay` does, inside `on_awake_pool` (`replay()`): the pool's
//! other threads spin for the replay's duration, stealing the particle filter's chunks as
//! soon as an update forks them, instead of falling asleep between two updates (about 17
//! MRL steps apart) and paying a wake-up per parallel pass. They take the other cores for
//! as long as the replay lasts, so with the machine loaded (another build) the replay rows
//! get slower than without the spinners (see `on_awake_pool`'s doc for the figures).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

mod support;

/// As `mrl` runs.
#[global_allocator]
static GLOBAL: sim::Allocator = sim::ALLOCATOR;

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use recordings::{McapReader, Records};
use sim::cli::replay::replay;
use worlds::World;

/// The whole recorded run of `world` into `dir`, as `mrl run` does it; its wall time.
fn recorded_run(world: &World, toml: &str, dir: &Path) -> Duration {
    support::timed_run(world, toml, dir, true)
}

fn bench(c: &mut Criterion) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds/rt_circle.toml");
    let toml = std::fs::read_to_string(&path).unwrap();
    let world = World::from_str(&toml, "rt_circle.toml").unwrap();
    let dir = std::env::temp_dir().join(format!("mrl-bench-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    recorded_run(&world, &toml, &dir);
    let mcap = dir.join("run.mcap");
    let kinds = [Records::Truth, Records::MrlInputs, Records::Events];
    let recording = McapReader::open_only(&mcap, &kinds).unwrap();
    let [own, all_5000, pf_5000] = support::replay_configs(&recording);

    let mut g = c.benchmark_group("replay");
    g.sample_size(10);
    g.bench_function("run_recorded", |b| {
        b.iter_custom(|iters| (0..iters).map(|_| recorded_run(&world, &toml, &dir)).sum())
    });
    g.bench_function("read", |b| {
        b.iter(|| black_box(McapReader::open_only(&mcap, &kinds).unwrap().mrl_inputs.len()))
    });
    g.bench_function("replay_own_settings", |b| {
        b.iter(|| {
            let r = replay(&recording, &own, true).unwrap();
            assert_eq!(r.differing, 0, "the replay no longer reproduces the run");
            black_box(r.differing)
        })
    });
    for (name, config) in [("replay_pf_5000", &pf_5000), ("replay_all_pf_5000", &all_5000)] {
        g.bench_function(name, |b| {
            b.iter(|| black_box(replay(&recording, config, false).unwrap().differing))
        });
    }
    g.finish();
    std::fs::remove_dir_all(&dir).ok();
}

criterion_group!(benches, bench);
criterion_main!(benches);
