//! Rapier co-simulation of the multi-robot UAV localisation, and the `mrl` command line.
//!
//! [`Simulation`] builds a Rapier world from a [`worlds::World`] and steps it at
//! the world's fixed physics step, running the slower loops (robot control,
//! sensors, the MRL node of [`localization::mrl`]) from a multi-rate [`scheduler`].
//! This crate is the plant and the wiring; the estimation math, the node and the
//! run metrics are `localization`'s, the robot models `robots`', the file formats
//! `worlds`' and `recordings`'.

pub mod calibration;
pub mod cli;
pub mod error;
pub mod figures;
pub use localization::metrics;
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
/// consolidation); mimalloc's per-thread heaps take a foreign thread's frees without that
/// (measurements in `docs/performance-log.md`, "The global allocator"). The allocator changes
/// no result.
pub type Allocator = mimalloc::MiMalloc;

/// The [`Allocator`] value for `#[global_allocator]`.
pub const ALLOCATOR: Allocator = mimalloc::MiMalloc;

pub use error::SimError;
pub use simulation::Simulation;
