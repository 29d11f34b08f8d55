//! The metrics' thresholds, bound process model and triad order.

use super::{LOST_AFTER_S, SOLVABLE_THRESHOLD, TRACKED_THRESHOLD_M};
use crate::estimator::VelocityModel;
use crate::mrl::MrlConfig;
use crate::triad::TriadPolicy;

/// Thresholds, the process model of the bound and the triad order the switches are
/// judged against.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsConfig {
    /// See [`TRACKED_THRESHOLD_M`].
    pub tracked_threshold_m: f64,
    /// See [`LOST_AFTER_S`].
    pub lost_after_s: f64,
    /// See [`SOLVABLE_THRESHOLD`].
    pub solvable_threshold: f64,
    /// The estimators' process model (Eq. 5.1-5.5, 10.7), for the bound.
    pub process: VelocityModel,
    /// The DOP-threshold policy's `order` (Table 9.1 numbers), against which
    /// [`TriadOrderSummary`](super::TriadOrderSummary) counts the switches; `None` for a
    /// policy without one.
    pub triad_order: Option<Vec<usize>>,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self {
            tracked_threshold_m: TRACKED_THRESHOLD_M,
            lost_after_s: LOST_AFTER_S,
            solvable_threshold: SOLVABLE_THRESHOLD,
            process: VelocityModel::default(),
            triad_order: None,
        }
    }
}

impl MetricsConfig {
    /// The defaults with the process model and the triad order of `node`.
    pub fn for_node(node: &MrlConfig) -> Self {
        Self {
            process: node.process,
            triad_order: match &node.triad {
                TriadPolicy::DopThreshold { order, .. } => Some(order.clone()),
                _ => None,
            },
            ..Self::default()
        }
    }
}
