//! `[recording]`: which recordings a run writes (MCAP, Rerun `.rrd`), where, and how often.

use serde::Deserialize;

use crate::check::{self, Check};
use crate::field_path::FieldPath;

/// `[recording]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Recording {
    /// Write an MCAP file. Default true.
    pub mcap: bool,
    /// Write a Rerun `.rrd` file. Default true.
    pub rrd: bool,
    /// Directory for the files, relative to the working directory. Default `recordings/out`.
    pub output_dir: String,
    /// Rate of pose, estimate and command frames \[Hz\]. Default 50.
    pub state_rate_hz: f64,
    /// Highest rate at which each robot's fresh LRF scans are recorded \[Hz\]; at or above the
    /// LRF's `rate_hz` every scan is (a larger value is harmless). Default 10.
    pub scan_rate_hz: f64,
    /// Rate of solvability maps \[Hz\]. Default 2 ("refreshed at a few Hz").
    pub map_rate_hz: f64,
}

impl Default for Recording {
    fn default() -> Self {
        Self {
            mcap: true,
            rrd: true,
            output_dir: "recordings/out".to_owned(),
            state_rate_hz: 50.0,
            scan_rate_hz: 10.0,
            map_rate_hz: 2.0,
        }
    }
}

impl Recording {
    pub(crate) fn validate(&self, path: &FieldPath, physics_step_s: f64) -> Check {
        if self.output_dir.trim().is_empty() {
            return Err(check::out_of_range(path.key("output_dir"), "must not be empty"));
        }
        check::step_rate(&path.key("state_rate_hz"), self.state_rate_hz, physics_step_s)?;
        check::step_rate(&path.key("scan_rate_hz"), self.scan_rate_hz, physics_step_s)?;
        check::step_rate(&path.key("map_rate_hz"), self.map_rate_hz, physics_step_s)
    }
}
