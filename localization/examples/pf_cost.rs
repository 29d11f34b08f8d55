//! Runs 200 predict + fix updates of the particle filter (a driver for
//! instruction-count profiling, e.g. `valgrind --tool=cachegrind`):
//! `cargo run --release -p localization --example pf_cost -- 5000`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use localization::estimator::{InitialState, PositionEstimator};
use localization::particle_filter::{ParticleFilter, ParticleFilterConfig};
use nalgebra::{Matrix3, Vector3};

fn main() {
    let particles = std::env::args()
        .nth(1)
        .map_or(5000, |a| a.parse().expect("particles"));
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
    let started = std::time::Instant::now();
    for k in 0..200 {
        for _ in 0..17 {
            pf.predict(&Vector3::new(0.01, 0.0, 0.0), 0.01).expect("predict");
        }
        let z = Vector3::new(0.1 + 0.0017 * k as f64, -0.05, 1.5 + 0.01 * (k % 5) as f64);
        pf.update_fix(&z, &q).expect("update");
    }
    let e = pf.estimate();
    println!(
        "{particles} particles: {:.1} us per update; final mean {:?}",
        started.elapsed().as_secs_f64() * 1e6 / 200.0,
        e.position
    );
}
