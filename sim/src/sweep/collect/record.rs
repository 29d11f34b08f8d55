//! One run record: a line of a sweep's `runs/*.jsonl` files.

use serde::{Deserialize, Serialize};
use serde_json::Value;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// The run finished and wrote its summary.
    Ok,
    /// The run failed; the record carries its error.
    Failed,
}

impl RunStatus {
    /// `"ok"` or `"failed"`, as in the record.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Failed => "failed",
        }
    }
}

/// A finished run as the sweep runner appends it, one JSON line (the collect does not read
/// `values`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Run index in the plan.
    pub run: u64,
    /// Grid point index.
    pub point: u64,
    /// World seed.
    pub seed: u64,
    /// The grid point's axis values, in axis order.
    #[serde(default)]
    pub values: Vec<Value>,
    /// How the run ended.
    pub status: RunStatus,
    /// The failure, for a failed run.
    #[serde(default)]
    pub error: Option<String>,
    /// The command that reproduces the run.
    #[serde(default)]
    pub command: Option<String>,
    /// The run's `summary.json` object; `None` for a failed run.
    #[serde(default)]
    pub summary: Option<Value>,
    /// The machine that ran it.
    #[serde(default)]
    pub host: Option<String>,
    /// Its shard, `"i/n"`.
    #[serde(default)]
    pub shard: Option<String>,
    /// Wall-clock time of the run, s.
    #[serde(default)]
    pub wall_time_s: Option<f64>,
}

impl RunRecord {
    /// The summary's `real_time_factor`, when it has a numeric one.
    pub fn real_time_factor(&self) -> Option<f64> {
        self.summary.as_ref()?.get("real_time_factor")?.as_f64()
    }
}
