//! The recorder adapter: the simulation's state after each step as `recordings` frames (MCAP
//! and Rerun, written on a thread of their own), and the way back from a recording to MRL step
//! outputs and run metrics for `mrl report` and `mrl replay`.
//!
//! What is recorded at which rate: `docs/architecture.md`, "What a step records".
//!
//! On the simulation thread [`RunRecorder::record`] only copies what it needs into a snapshot
//! (the node's step output and inputs, the truth, the robots' estimates, camera events); the
//! snapshots go in batches to a writer thread that builds the frames and writes the MCAP
//! (protobuf, zstd), and hands copies of the frames to a second thread that feeds the
//! Rerun SDK. The queues are bounded, so a slow disk slows the run instead of filling the
//! memory. The frames depend only on the simulation, never on the wall clock or on thread
//! timing: the same world and seed give byte-identical MCAP files.

mod convert;
mod recorded;
mod recorder;
mod settings;
mod snapshot;
#[cfg(test)]
mod tests;
mod writers;

pub use convert::*;
pub use recorded::*;
pub use recorder::*;
pub use settings::*;
use snapshot::*;
pub use writers::*;

/// Cells per side of the recorded solvability slice (`exact` at 29 x 29 cells per slice, on
/// the writer thread, at `[recording] map_rate_hz`).
pub const SLICE_CELLS: u32 = 29;
/// The slice spans at least this far from the triad's centre, m.
pub const SLICE_MIN_HALF_WIDTH_M: f64 = 1.5;
/// Simulated time the queue to the writer thread holds at most, s: [`QUEUE_BATCHES`] batches
/// of at most [`BATCH_SPAN_S`] each. It is what a killed run (SIGKILL) loses besides the MCAP
/// writer's open chunks ([`recordings::McapConfig::chunk_span_s`]), so that it loses at most
/// 5 s of simulated time however far the (lowest-priority) writer thread lags.
pub const QUEUE_SPAN_S: f64 = QUEUE_BATCHES as f64 * BATCH_SPAN_S;
/// Batches the queue to the writer thread holds before the run waits.
pub const QUEUE_BATCHES: usize = 16;
/// Simulated time one batch of snapshots spans at most, s (it also ends at
/// 32 snapshots).
pub const BATCH_SPAN_S: f64 = 0.125;
/// Identifies the settings document of [`RunSettings`].
pub const SETTINGS_FORMAT: &str = "mrl-run-settings 1";
