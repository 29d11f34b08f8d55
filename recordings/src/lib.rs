//! Writers and readers of mrl recordings (MCAP and Rerun).
//!
//! The simulator converts its state into the plain frame types of [`frames`] (f64, SI units
//! in the names, no dependency on `sim`) and hands them to a [`FrameSink`]: the
//! [`McapWriter`] (Foxglove protobuf schemas for viewing plus the exact records, protobuf too), the
//! [`RerunWriter`] (an `.rrd` or a live viewer, with a blueprint), or the [`Recorder`] that
//! feeds both. [`McapReader::open`] reads a recording back for `mrl report` and `mrl replay`;
//! [`summary`] lists an MCAP's channels; [`read_rrd`] decodes an `.rrd` with Rerun's decoder.
//! The channel layout and the encoding choices are documented in `recordings/README.md`.

pub mod codec;
pub mod error;
pub mod frames;
pub mod geometry;
pub mod mcap_blueprint;
pub mod mcap_integrity;
pub mod mcap_reader;
pub mod mcap_writer;
pub mod recorder;
pub mod records;
pub mod rerun_writer;
pub mod rrd_reader;
pub mod sink;
mod style;
mod throttle;

pub use error::RecordingError;
pub use frames::{
    CameraRangeFrame, EstimatorMetrics, EstimatorState, FloorPatchInfo, FormationFrame, Frame,
    LaserScanFrame, LogEvent, LogLevel, Mat3, MeasurementUsed, MetricsFrame, MrlInputsFrame, MrlStepFrame,
    Pose2, Pose3, RangeInput, RobotEstimateFrame, RobotInfo, RobotMetrics, RunHeader, SolvabilitySliceFrame,
    TriadChoice, TruthFrame, Vec3, WallInfo,
};
pub use mcap_blueprint::{MCAP_SCENE_VIEW, MCAP_TIMELINE, write_mcap_blueprint};
pub use mcap_integrity::{Damage, DamagedPart};
pub use mcap_reader::{
    ChannelSummary, McapReader, McapSummary, Recording, Records, SalvageReport, Salvaged,
    decode_every_message, summary, summary_from_bytes,
};
pub use mcap_writer::{ChunkGroup, McapConfig, McapWriter};
pub use recorder::{Recorder, RecorderConfig, run_stem};
pub use rerun_writer::{RerunConfig, RerunOutput, RerunWriter};
pub use rrd_reader::{RrdContents, read_rrd};
pub use sink::FrameSink;

/// Everything a caller needs: `use recordings::prelude::*;`.
pub mod prelude {
    pub use crate::frames::*;
    pub use crate::{
        FrameSink, McapConfig, McapReader, McapWriter, Recorder, RecorderConfig, RecordingError, RerunConfig,
        RerunOutput, RerunWriter,
    };
}
