//! Where the Rerun stream goes and the writer's options.

use std::path::PathBuf;

#[cfg(doc)]
use super::SERIES_FLUSH_S;

/// Where the Rerun stream goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunOutput {
    /// An `.rrd` file.
    File(PathBuf),
    /// A running viewer over gRPC; `None` is the default `rerun+http://127.0.0.1:9876/proxy`.
    Connect(Option<String>),
    /// Spawn a `rerun` viewer from `PATH` and stream to it.
    Spawn,
    /// Both a file and a running viewer.
    FileAndConnect {
        /// The `.rrd` file.
        path: PathBuf,
        /// The viewer's gRPC URL (`None`: the default).
        url: Option<String>,
    },
    /// Both a file and a `rerun` viewer spawned from `PATH` (or the one already listening on
    /// the default port).
    FileAndSpawn {
        /// The `.rrd` file.
        path: PathBuf,
    },
}

/// Options of the Rerun writer.
#[derive(Debug, Clone, PartialEq)]
pub struct RerunConfig {
    /// Where the stream goes.
    pub output: RerunOutput,
    /// Rate of covariance ellipsoids, triad drawing, Hz.
    pub scene_rate_hz: f64,
    /// Rate of the bodies' transforms (truth and robot estimates) and of the quadrotor
    /// estimates' points, Hz. The time series under `metrics/` are logged at the rate their
    /// frames come, in columns of [`SERIES_FLUSH_S`] of simulated time.
    pub pose_rate_hz: f64,
    /// Log every `lrf_stride`-th LRF beam (1 = all).
    pub lrf_stride: usize,
    /// Send the blueprint (3D view | time series over text log).
    pub blueprint: bool,
}

impl RerunConfig {
    /// Writes `path` with 10 Hz scenes, 25 Hz poses, every second LRF beam and the blueprint.
    pub fn file(path: impl Into<PathBuf>) -> Self {
        Self::with_output(RerunOutput::File(path.into()))
    }

    /// The default options (10 Hz scenes, 25 Hz poses, every second LRF beam, blueprint) for
    /// `output`.
    pub fn with_output(output: RerunOutput) -> Self {
        Self {
            output,
            scene_rate_hz: 10.0,
            pose_rate_hz: 25.0,
            lrf_stride: 2,
            blueprint: true,
        }
    }
}
