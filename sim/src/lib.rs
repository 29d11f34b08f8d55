//! Rapier co-simulation of the multi-robot UAV localisation, and the `mrl` command line.
//!
//! [`Simulation`] builds a Rapier world from a [`worlds::World`] and steps it at
//! the world's fixed physics step, running the slower loops (robot control,
//! sensors, estimators) from a multi-rate [`scheduler`].

pub mod calibration;
pub mod cli;
pub mod error;
pub mod figures;
pub mod metrics;
pub mod mrl;
pub mod omni;
pub mod perception;
pub mod physics;
pub mod quadrotor;
pub mod record;
pub mod rng;
pub mod robot;
pub mod scheduler;
pub mod sensors;
pub mod simulation;
pub mod sweep;

/// The global allocator of `mrl` and of the benches and examples that time what it does
/// (`#[global_allocator] static GLOBAL: sim::Allocator = sim::ALLOCATOR;`): mimalloc rather
/// than the system's.
///
/// A recorded run allocates its snapshots on the simulation thread and frees them on the
/// recorder thread, which glibc's malloc pays for on the simulation thread (arena locking,
/// consolidation: `perf record` of `mrl run worlds/rt_circle.toml`, malloc, free and
/// consolidation 4.1 % of the recorded run's samples against 0.7 % of the bare run's; copies
/// 2.6 against 0.8 %). mimalloc's per-thread heaps take a foreign thread's frees without
/// that. Measured with `examples/recording_overhead.rs`, three interleaved rounds of 10
/// bare/recorded pairs: the recorded run's fastest three 275-289 ms against 296-316 ms with
/// glibc's malloc, the bare run's 236-245 against 240-256 ms. The allocator changes no result.
pub type Allocator = mimalloc::MiMalloc;

/// The [`Allocator`] value for `#[global_allocator]`.
pub const ALLOCATOR: Allocator = mimalloc::MiMalloc;

pub use error::SimError;
pub use simulation::Simulation;
