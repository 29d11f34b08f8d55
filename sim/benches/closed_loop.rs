//! Real-time factor of whole simulations: the physics and robot loops alone (five robots and a
//! quadrotor, issue 3), and the closed loop of the shipped worlds with sensors and all three
//! estimators (rt_circle, linear_five, rt_square_lrf; issue 5).
//!
//! Each criterion iteration advances one simulation by one simulated second (500 steps at the
//! 2 ms step), so criterion's time per iteration is wall seconds per simulated second and its
//! throughput, in simulated milliseconds per second, reads in Kelem/s as the real-time factor
//! (e.g. `thrpt: 312 Kelem/s` is 312x real time). A simulation is rebuilt (outside the timed
//! region) after [`WINDOW_S`] simulated seconds, so every figure is over the first seconds of
//! its world. Before criterion runs, each case also times one straight run of [`WINDOW_S`]
//! simulated seconds and prints its real-time factor.
//!
//! rt_circle has no walls, so its robots carry no LRF unit (`sim::perception` builds one only
//! when the world has walls): its figure covers cameras, robot EKFs and the MRL with EKF, PF
//! (1000 particles) and range EKF, but no scan. rt_square_lrf, a walled room with every
//! robot scanning at 10 Hz and matching each scan to the map, is the LRF-loaded case.
//!
//! The `recording` group times rt_circle's whole run (its 70 s, as `mrl run` runs it: the
//! recorder's fixed start and finish costs, about 15 ms, count once per run), once
//! bare (as `mrl run --no-mcap --no-rrd`) and once recorded to MCAP and `.rrd` files as `mrl run`
//! does (`sim::record::RunRecorder`: start, `record` after every step, `finish`, whose writer
//! thread runs on the second core); the recording's cost is the ratio of the two minus one.
//! The two rows run minutes apart, and this VM's speed drifts by 20-30 % within minutes, so
//! `recording_cost/rt_circle` measures the cost itself from interleaved pairs: each iteration
//! runs the world bare and recorded back to back (the order alternating) and counts the
//! recorded run's extra wall time; a pair whose recorded run came out faster counts 0, so the
//! row errs high. Divide it by the bare row for the ratio.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

mod support;

/// As `mrl` runs.
#[global_allocator]
static GLOBAL: sim::Allocator = sim::ALLOCATOR;

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sim::Simulation;
use worlds::World;

/// Simulated seconds per criterion iteration.
const CHUNK_S: f64 = 1.0;
/// Simulated seconds after which a case starts again from its world's start.
const WINDOW_S: f64 = 10.0;

fn shipped(name: &str) -> World {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../worlds")
        .join(format!("{name}.toml"));
    World::from_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// linear_five (five robots, one quadrotor) with localisation, cameras and LRF off: what is left
/// is Rapier, the omni-wheel traction, the quadrotor's rotors and controller, and the 100 Hz
/// robot loop (encoders, odometry, robot EKF, wheel PIDs).
fn physics_only(world: &mut World) {
    world.localization.enabled = false;
    world.formation_control.enabled = false;
    world.sensors.camera.enabled = false;
    world.sensors.lrf.enabled = false;
}

/// linear_five's robots hold their start poses; this variant drives each of them round a 1 m
/// circle at 0.1 m/s (the rt_circle path) so the wheels and traction work as on a moving robot.
fn physics_only_moving() -> World {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds/linear_five.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let text = format!(
        "{text}\n[robot_defaults]\npath = {{ kind = \"circle\", center = [-1.0, 0.0, 0.0], \
         radius_m = 1.0, speed_mps = 0.1, start_angle_rad = 0.0, laps = 0.5 }}\n"
    );
    let mut world = World::from_str(&text, "linear_five (moving robots)").unwrap();
    physics_only(&mut world);
    world
}

fn cases() -> Vec<(&'static str, World)> {
    let mut physics_static = shipped("linear_five");
    physics_only(&mut physics_static);
    vec![
        ("physics_5_robots_1_quad_static", physics_static),
        ("physics_5_robots_1_quad_moving", physics_only_moving()),
        ("rt_circle", shipped("rt_circle")),
        ("linear_five", shipped("linear_five")),
        ("rt_square_lrf", shipped("rt_square_lrf")),
    ]
}

fn steps_per_chunk(sim: &Simulation) -> u64 {
    (CHUNK_S / sim.dt_s()).round() as u64
}

/// One straight run of `WINDOW_S` simulated seconds: the real-time factor.
fn straight_run(world: &World) -> f64 {
    let mut sim = Simulation::new(world).unwrap();
    let steps = (WINDOW_S / sim.dt_s()).round() as u64;
    let started = Instant::now();
    for _ in 0..steps {
        sim.step().unwrap();
    }
    let wall_s = started.elapsed().as_secs_f64();
    sim.now_s() / wall_s
}

fn closed_loop(c: &mut Criterion) {
    let mut g = c.benchmark_group("real_time");
    g.sample_size(10);
    // Simulated milliseconds per iteration: criterion's Kelem/s is the real-time factor.
    g.throughput(Throughput::Elements((CHUNK_S * 1000.0).round() as u64));
    for (name, world) in cases() {
        let rtf = straight_run(&world);
        eprintln!("{name}: {WINDOW_S} simulated s straight: {rtf:.1}x real time");
        let mut sim = Simulation::new(&world).unwrap();
        let chunk = steps_per_chunk(&sim);
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    if sim.now_s() + CHUNK_S > WINDOW_S + 1e-9 {
                        sim = Simulation::new(&world).unwrap();
                    }
                    let started = Instant::now();
                    for _ in 0..chunk {
                        sim.step().unwrap();
                    }
                    total += started.elapsed();
                    black_box(sim.steps());
                }
                total
            })
        });
    }
    g.finish();
}

fn recording(c: &mut Criterion) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds/rt_circle.toml");
    let toml = std::fs::read_to_string(&path).unwrap();
    let world = World::from_str(&toml, "rt_circle.toml").unwrap();
    let dir = std::env::temp_dir().join(format!("mrl-bench-recording-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut g = c.benchmark_group("recording");
    g.sample_size(10);
    g.throughput(Throughput::Elements(
        (world.settings.duration_s * 1000.0).round() as u64
    ));
    for (name, record) in [("rt_circle_bare", false), ("rt_circle_recorded", true)] {
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                (0..iters)
                    .map(|_| support::timed_run(&world, &toml, &dir, record))
                    .sum()
            })
        });
    }
    g.finish();
    let mut g = c.benchmark_group("recording_cost");
    g.sample_size(10);
    let mut pairs = 0u64;
    g.bench_function("rt_circle", |b| {
        b.iter_custom(|iters| {
            (0..iters)
                .map(|_| {
                    pairs += 1;
                    let run = |record| support::timed_run(&world, &toml, &dir, record);
                    let (bare, recorded) = if pairs.is_multiple_of(2) {
                        (run(false), run(true))
                    } else {
                        let recorded = run(true);
                        (run(false), recorded)
                    };
                    recorded.saturating_sub(bare)
                })
                .sum()
        })
    });
    g.finish();
    std::fs::remove_dir_all(&dir).ok();
}

criterion_group!(benches, closed_loop, recording);
criterion_main!(benches);
