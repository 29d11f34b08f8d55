//! The MCAP writer's options and the chunk groups its channels' messages go to.

use crate::codec::topic;

/// Options of the MCAP writer.
#[derive(Debug, Clone, PartialEq)]
pub struct McapConfig {
    /// Rate of the derived Foxglove views, Hz: the estimates' transforms and
    /// `foxglove.Odometry` with covariance (robots and quadrotor), the true poses as
    /// `PosesInFrame`/`PoseInFrame`, the covariance ellipsoids and the triad drawing. The exact
    /// records and the scans are always written at their full rate.
    pub scene_rate_hz: f64,
    /// Rate of the true transforms `/tf/truth`, Hz (the bodies' motion in Foxglove's 3D panel).
    pub tf_rate_hz: f64,
    /// Write every `point_cloud_every`-th scan of each robot also as a `foxglove.PointCloud`
    /// (0 = never, 1 = every scan).
    pub point_cloud_every: u32,
    /// zstd level (0 = zstd's default, 3). On rt_circle level 1 is the fastest and, as the data
    /// is noise-limited (full-precision f64), also the smallest: 9.3 MB for 70 s against 10.1
    /// MB at level 3 and 9.7 MB at level 5, which takes 2.5 times longer.
    pub compression_level: u32,
    /// Uncompressed bytes a [`ChunkGroup`] collects before it is written as a chunk (or
    /// [`McapConfig::chunk_span_s`] ends it first).
    pub chunk_size_bytes: u64,
    /// Simulated time one chunk may span at most, s: a group is written as a chunk, and
    /// flushed to the file, once its oldest waiting message is this much older than the newest
    /// message written. A killed writer (SIGKILL) thus loses at most this much simulated time
    /// of each group, the messages still waiting.
    pub chunk_span_s: f64,
}

impl Default for McapConfig {
    /// 10 Hz views, 25 Hz true transforms, a point cloud of every 10th scan (1 Hz at 10 Hz
    /// scans), zstd level 1, 256 KiB chunks: small enough that a reader decodes a group's
    /// chunks in parallel (rt_circle's 70 s: 4.1 MB of replay group in 14 chunks) and that
    /// `finish` has little left to compress. Against 1 MiB on rt_circle
    /// (`examples/recording_overhead.rs`, three interleaved rounds of 10 pairs): finishing the
    /// files 13-30 ms instead of 19-47 ms (medians about 21 against 30), `mrl replay`'s read
    /// 20-22 ms instead of 24-25 ms, the file 7.51 MB instead of 7.47 MB.
    fn default() -> Self {
        Self {
            scene_rate_hz: 10.0,
            tf_rate_hz: 25.0,
            point_cloud_every: 10,
            compression_level: 1,
            chunk_size_bytes: 256 * 1024,
            chunk_span_s: 2.0,
        }
    }
}

/// Which chunks a channel's messages go to: each chunk holds the messages of one group, so a
/// reader that needs one group skips the others' chunks without decompressing them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChunkGroup {
    /// What `mrl replay` reads: the run header, the truth, the MRL inputs and the events.
    Replay = 0,
    /// The MRL step records (`mrl report` reads them with the replay group).
    Steps = 1,
    /// Everything else: the Foxglove views, scans, camera ranges, robot estimates, metrics,
    /// formation states and solvability slices.
    Views = 2,
}

impl ChunkGroup {
    pub(crate) const COUNT: usize = 3;
    /// Every group, in the order `finish` writes what is left of them.
    pub const ALL: [ChunkGroup; ChunkGroup::COUNT] =
        [ChunkGroup::Replay, ChunkGroup::Steps, ChunkGroup::Views];

    /// The group of the channel on `topic`.
    pub fn of_topic(topic: &str) -> ChunkGroup {
        match topic {
            topic::HEADER | topic::TRUTH_STATE | topic::MRL_INPUTS | topic::LOG => ChunkGroup::Replay,
            topic::MRL_STEP => ChunkGroup::Steps,
            _ => ChunkGroup::Views,
        }
    }
}
