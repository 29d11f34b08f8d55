//! Run metrics: each estimator's error against the truth at every MRL step,
//! the posterior Cramér-Rao bound of the quadrotor position, the solvability
//! of the chosen triads, the triad switches and how they follow the policy's
//! order, the formation's turn, and the run [`Summary`] (JSON and a terminal
//! table).
//!
//! [`RunMetrics`] is fed one [`MrlStepOutput`](crate::mrl::MrlStepOutput) and the true
//! quadrotor position per MRL step (plus, optionally, robot pose and path errors), so a
//! summary can be recomputed from a recording of the node's outputs and the truth.

mod axes;
mod config;
mod crlb;
mod error_stats;
mod fnv1a;
mod matched;
mod run;
mod solvable;
mod summary;
mod triads;
mod turn;

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests;

pub use axes::Axes;
pub use config::MetricsConfig;
pub use crlb::{PositionCrlb, RangeInfo};
pub use error_stats::ErrorStats;
pub use fnv1a::Fnv1a;
pub use matched::MatchedBound;
pub use run::RunMetrics;
pub use solvable::{SolvabilityCheck, SolvabilityVerdict};
pub use summary::{EstimatorSummary, PlainSummary, RobotSummary, RunInfo, Summary, UavSummary};
pub use triads::{TriadOrderSummary, TriadSwitch};
pub use turn::FormationTurn;

/// A step counts as tracked when the 3D error is at most this (m).
pub const TRACKED_THRESHOLD_M: f64 = 0.5;
/// An estimator is lost once its error has stayed above the tracked threshold
/// this long (s).
pub const LOST_AFTER_S: f64 = 2.0;
/// A triad counts as solvable at the truth when its `exact` solvability is at
/// least this.
pub const SOLVABLE_THRESHOLD: f64 = 0.97;
