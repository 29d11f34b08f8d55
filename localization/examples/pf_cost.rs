//! Runs batches of 200 predict + fix updates of the particle filter and prints
//! the time per update (also a driver for instruction-count profiling, e.g.
//! `valgrind --tool=cachegrind`):
//! `cargo run --release -p localization --example pf_cost -- 5000 [pool|awake] [batches]`.
//! With `pool` the filter runs on a thread of a default rayon pool (inside
//! `ThreadPool::install`), where its chunk loops go parallel from two chunks;
//! with `awake` also inside `on_awake_pool`, which keeps the pool's other
//! threads spinning (as `mrl replay` runs it). Every batch restarts from the same seed, so the
//! printed final mean is the same for every batch; the minimum over the
//! batches is the number to compare on a noisy machine.
//!
//! `GAP_US=N` makes the caller spin N µs before each update (only the update
//! is timed), as `mrl replay` does other work between two fixes: on the pool
//! the other worker then goes to sleep and each update pays its wake-up
//! (figures in `docs/particle-filter.md`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use localization::estimator::{InitialState, PositionEstimator};
use localization::particle_filter::{ParticleFilter, ParticleFilterConfig, on_awake_pool};
use nalgebra::{Matrix3, Vector3};

/// 200 predict + fix updates from seed 3; returns seconds per update and the final mean.
fn batch(particles: usize) -> (f64, Vector3<f64>) {
    let initial = InitialState {
        position: Vector3::new(0.1, -0.05, 1.5),
        velocity: Vector3::zeros(),
        position_cov: Matrix3::identity() * 0.01,
        velocity_cov: Matrix3::identity() * 0.0025,
    };
    let config = ParticleFilterConfig {
        particles,
        ..Default::default()
    };
    let mut pf = ParticleFilter::new(config, &initial, 3).expect("pf");
    let q = Matrix3::new(0.01, 0.002, 0.0, 0.002, 0.012, 0.0, 0.0, 0.0, 0.003);
    let gap_us: u64 = std::env::var("GAP_US")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    let mut spent = 0.0;
    for k in 0..200 {
        for _ in 0..17 {
            pf.predict(&Vector3::new(0.01, 0.0, 0.0), 0.01).expect("predict");
        }
        let t = std::time::Instant::now();
        while t.elapsed().as_micros() < u128::from(gap_us) {
            std::hint::spin_loop();
        }
        let started = std::time::Instant::now();
        let z = Vector3::new(0.1 + 0.0017 * k as f64, -0.05, 1.5 + 0.01 * (k % 5) as f64);
        pf.update_fix(&z, &q).expect("update");
        spent += started.elapsed().as_secs_f64();
    }
    (spent / 200.0, pf.estimate().position)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let particles = args.get(1).map_or(5000, |a| a.parse().expect("particles"));
    let awake = args.iter().any(|a| a == "awake");
    let on_pool = awake || args.iter().any(|a| a == "pool");
    let batches = args
        .get(2..)
        .and_then(|rest| rest.iter().find_map(|a| a.parse::<usize>().ok()))
        .unwrap_or(1)
        .max(1);
    let run = || (0..batches).map(|_| batch(particles)).collect::<Vec<_>>();
    let results = if on_pool {
        rayon::ThreadPoolBuilder::new()
            .build()
            .expect("pool")
            .install(|| if awake { on_awake_pool(run) } else { run() })
    } else {
        run()
    };
    let mut us: Vec<f64> = results.iter().map(|(s, _)| s * 1e6).collect();
    us.sort_by(f64::total_cmp);
    println!(
        "{particles} particles{}: {:.1} us per update (min of {batches}, median {:.1}); final mean {:?}",
        match (on_pool, awake) {
            (true, true) => " on the pool, kept awake",
            (true, false) => " on the pool",
            _ => "",
        },
        us[0],
        us[us.len() / 2],
        results[0].1
    );
}
