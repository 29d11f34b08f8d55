//! Reading an mrl MCAP back: [`McapReader::open`] gives the run header and every frame
//! ([`Recording`]) for `mrl report` and `mrl replay`; [`summary`] lists channels, schemas,
//! encodings and message counts of any MCAP file.
//!
//! Exactness: the protobuf records of `proto/mrl.proto` (header, truth, robot estimates, camera ranges, MRL steps,
//! metrics, formation) come back bit for bit. Scans, solvability slices and events are read
//! from their Foxglove messages: ranges, poses, grid values, texts are exact; a scan's
//! `angle_step_rad` is recomputed as `(end_angle - start_angle) / (n - 1)` and can differ from
//! the written one in the last bits.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use foxglove::Decode;
use foxglove::schemas::{
    FrameTransforms, Grid, LaserScan, Log, Odometry, PointCloud, PoseInFrame, PosesInFrame, SceneUpdate, log,
};
use rayon::prelude::*;

use crate::RecordingError;
use crate::codec::{FORMAT_VERSION, pose3_from_fg, schema_name, timestamp_ns, topic};
use crate::frames::{
    CameraRangeFrame, FormationFrame, LaserScanFrame, LogEvent, LogLevel, MetricsFrame, MrlInputsFrame,
    MrlStepFrame, RobotEstimateFrame, RunHeader, SolvabilitySliceFrame, TruthFrame,
};
use crate::records::Record;

/// Everything a recording holds, in the order it was written.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The run header.
    pub header: RunHeader,
    /// Ground truth frames.
    pub truth: Vec<TruthFrame>,
    /// Robots' own pose estimates (all robots, interleaved in time order).
    pub robot_estimates: Vec<RobotEstimateFrame>,
    /// Laser scans (all robots).
    pub laser_scans: Vec<LaserScanFrame>,
    /// Camera ranges (all robots).
    pub camera_ranges: Vec<CameraRangeFrame>,
    /// MRL steps.
    pub mrl_steps: Vec<MrlStepFrame>,
    /// The MRL node's input stream, one frame per step.
    pub mrl_inputs: Vec<MrlInputsFrame>,
    /// Metrics.
    pub metrics: Vec<MetricsFrame>,
    /// Formation controller states.
    pub formation: Vec<FormationFrame>,
    /// Solvability slices.
    pub solvability: Vec<SolvabilitySliceFrame>,
    /// Events.
    pub events: Vec<LogEvent>,
}

/// One channel of an MCAP file as its summary section lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSummary {
    /// Topic.
    pub topic: String,
    /// Schema name (`foxglove.LaserScan`, `mrl.MrlStep`); empty without a schema.
    pub schema_name: String,
    /// Schema encoding (`protobuf` for everything mrl writes).
    pub schema_encoding: String,
    /// Message encoding (`protobuf`, `json`).
    pub message_encoding: String,
    /// Messages on the channel.
    pub message_count: u64,
    /// Channel metadata (`robot_id`, `estimator`, `format_version`).
    pub metadata: BTreeMap<String, String>,
}

/// The summary of an MCAP file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct McapSummary {
    /// The header's `library` field (who wrote it).
    pub library: String,
    /// The header's `profile` field.
    pub profile: String,
    /// Channels sorted by topic.
    pub channels: Vec<ChannelSummary>,
    /// Messages in the file.
    pub message_count: u64,
    /// First and last message log time, ns (simulated time for mrl recordings).
    pub time_range_ns: Option<(u64, u64)>,
    /// Number of chunks.
    pub chunk_count: usize,
    /// Compression of each chunk kind present (`zstd`).
    pub compressions: Vec<String>,
}

impl McapSummary {
    /// The channel with `topic`.
    pub fn channel(&self, topic: &str) -> Option<&ChannelSummary> {
        self.channels.iter().find(|c| c.topic == topic)
    }
}

/// The kinds of records a reader can be asked for ([`McapReader::open_only`]); the run
/// header is always read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Records {
    /// [`Recording::truth`].
    Truth,
    /// [`Recording::robot_estimates`].
    RobotEstimates,
    /// [`Recording::laser_scans`].
    LaserScans,
    /// [`Recording::camera_ranges`].
    CameraRanges,
    /// [`Recording::mrl_steps`].
    MrlSteps,
    /// [`Recording::mrl_inputs`].
    MrlInputs,
    /// [`Recording::metrics`].
    Metrics,
    /// [`Recording::formation`].
    Formation,
    /// [`Recording::solvability`].
    Solvability,
    /// [`Recording::events`].
    Events,
}

impl Records {
    /// Every kind.
    pub const ALL: [Records; 10] = [
        Records::Truth,
        Records::RobotEstimates,
        Records::LaserScans,
        Records::CameraRanges,
        Records::MrlSteps,
        Records::MrlInputs,
        Records::Metrics,
        Records::Formation,
        Records::Solvability,
        Records::Events,
    ];
}

/// Reads mrl MCAP recordings.
#[derive(Debug, Clone, Copy, Default)]
pub struct McapReader;

impl McapReader {
    /// Reads the whole recording at `path`. Errors: [`RecordingError::NotMcap`] (not an MCAP),
    /// [`RecordingError::Truncated`] (cut or damaged), [`RecordingError::ForeignMcap`] (an
    /// MCAP not written by this crate), [`RecordingError::UnsupportedVersion`],
    /// [`RecordingError::Decode`] (a message that does not decode).
    pub fn open(path: impl AsRef<Path>) -> Result<Recording, RecordingError> {
        Self::open_only(path, &Records::ALL)
    }

    /// [`McapReader::open`] decoding only the records of `kinds` (the other vectors of the
    /// [`Recording`] stay empty): much faster when a tool needs a few channels, e.g. a replay
    /// that needs only the MRL inputs and the truth.
    pub fn open_only(path: impl AsRef<Path>, kinds: &[Records]) -> Result<Recording, RecordingError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| RecordingError::io(path, e))?;
        Self::from_bytes_only(&bytes, path, kinds)
    }

    /// Reads a recording held in memory; `name` is used in errors.
    pub fn from_bytes(bytes: &[u8], name: impl AsRef<Path>) -> Result<Recording, RecordingError> {
        Self::from_bytes_only(bytes, name, &Records::ALL)
    }

    /// [`McapReader::from_bytes`] decoding only the records of `kinds`.
    pub fn from_bytes_only(
        bytes: &[u8],
        name: impl AsRef<Path>,
        kinds: &[Records],
    ) -> Result<Recording, RecordingError> {
        let path = name.as_ref().to_path_buf();
        let summary = checked_summary(bytes, &path)?;
        check_library(&summary, &path)?;
        if summary.channel(topic::HEADER).map(|c| c.schema_name.as_str()) != Some(schema_name::RUN_HEADER) {
            return Err(RecordingError::ForeignMcap {
                path,
                reason: format!(
                    "no {} channel with schema {}",
                    topic::HEADER,
                    schema_name::RUN_HEADER
                ),
            });
        }
        decode_all(bytes, &path, kinds)
    }
}

/// Lists channels, schemas, encodings and message counts of the MCAP file at `path`.
pub fn summary(path: impl AsRef<Path>) -> Result<McapSummary, RecordingError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| RecordingError::io(path, e))?;
    summary_from_bytes(&bytes, path)
}

/// Decodes every message of the mrl recording at `path` with its channel's schema (the
/// Foxglove protobuf messages with the `foxglove` crate's types, the JSON records with this
/// crate's frame types) and returns how many messages each topic holds. Errors: as
/// [`McapReader::open`], and [`RecordingError::Decode`] for a message that does not decode or
/// a schema this crate does not write.
pub fn decode_every_message(path: impl AsRef<Path>) -> Result<BTreeMap<String, u64>, RecordingError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| RecordingError::io(path, e))?;
    let summary = checked_summary(&bytes, path)?;
    check_library(&summary, path)?;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| RecordingError::Truncated {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    for m in stream {
        let m = m.map_err(|e| RecordingError::Truncated {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let counter = counts.entry(m.channel.topic.clone()).or_insert(0);
        let i = *counter as usize;
        *counter += 1;
        let schema = m.channel.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
        match schema {
            schema_name::RUN_HEADER => record::<RunHeader>(&m, i).map(drop)?,
            schema_name::TRUTH => record::<TruthFrame>(&m, i).map(drop)?,
            schema_name::ROBOT_ESTIMATE => record::<RobotEstimateFrame>(&m, i).map(drop)?,
            schema_name::CAMERA_RANGE => record::<CameraRangeFrame>(&m, i).map(drop)?,
            schema_name::MRL_STEP => record::<MrlStepFrame>(&m, i).map(drop)?,
            schema_name::MRL_INPUTS => record::<MrlInputsFrame>(&m, i).map(drop)?,
            schema_name::METRICS => record::<MetricsFrame>(&m, i).map(drop)?,
            schema_name::FORMATION => record::<FormationFrame>(&m, i).map(drop)?,
            "foxglove.FrameTransforms" => proto::<FrameTransforms>(&m, i).map(drop)?,
            "foxglove.PosesInFrame" => proto::<PosesInFrame>(&m, i).map(drop)?,
            "foxglove.PoseInFrame" => proto::<PoseInFrame>(&m, i).map(drop)?,
            "foxglove.Odometry" => proto::<Odometry>(&m, i).map(drop)?,
            "foxglove.LaserScan" => proto::<LaserScan>(&m, i).map(drop)?,
            "foxglove.PointCloud" => proto::<PointCloud>(&m, i).map(drop)?,
            "foxglove.SceneUpdate" => proto::<SceneUpdate>(&m, i).map(drop)?,
            "foxglove.Grid" => slice_from_grid(&proto::<Grid>(&m, i)?, &m, i).map(drop)?,
            "foxglove.Log" => proto::<Log>(&m, i).map(drop)?,
            other => {
                return Err(decode_error(
                    &m.channel.topic,
                    i,
                    m.log_time,
                    format!("schema {other:?} is not one this crate writes"),
                ));
            }
        }
    }
    Ok(counts)
}

/// [`summary`] of an MCAP held in memory; `name` is used in errors.
pub fn summary_from_bytes(bytes: &[u8], name: impl AsRef<Path>) -> Result<McapSummary, RecordingError> {
    checked_summary(bytes, name.as_ref())
}

fn checked_summary(bytes: &[u8], path: &Path) -> Result<McapSummary, RecordingError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(RecordingError::NotMcap {
            path: path.to_path_buf(),
        });
    }
    let truncated = |reason: String| RecordingError::Truncated {
        path: path.to_path_buf(),
        reason,
    };
    if !bytes.ends_with(mcap::MAGIC) || bytes.len() < 2 * mcap::MAGIC.len() {
        return Err(truncated("the end magic is missing".into()));
    }
    let summary = mcap::Summary::read(bytes)
        .map_err(|e| truncated(e.to_string()))?
        .ok_or_else(|| RecordingError::ForeignMcap {
            path: path.to_path_buf(),
            reason: "no summary section".into(),
        })?;
    let (profile, library) = header_record(bytes).map_err(truncated)?;
    let counts = summary
        .stats
        .as_ref()
        .map(|s| s.channel_message_counts.clone())
        .unwrap_or_default();
    let mut channels: Vec<ChannelSummary> = summary
        .channels
        .values()
        .map(|c| ChannelSummary {
            topic: c.topic.clone(),
            schema_name: c.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
            schema_encoding: c.schema.as_ref().map(|s| s.encoding.clone()).unwrap_or_default(),
            message_encoding: c.message_encoding.clone(),
            message_count: counts.get(&c.id).copied().unwrap_or(0),
            metadata: c.metadata.clone(),
        })
        .collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    let mut compressions: Vec<String> = summary
        .chunk_indexes
        .iter()
        .map(|c| c.compression.clone())
        .collect();
    compressions.sort();
    compressions.dedup();
    Ok(McapSummary {
        library,
        profile,
        channels,
        message_count: summary.stats.as_ref().map_or(0, |s| s.message_count),
        time_range_ns: summary
            .stats
            .as_ref()
            .filter(|s| s.message_count > 0)
            .map(|s| (s.message_start_time, s.message_end_time)),
        chunk_count: summary.chunk_indexes.len(),
        compressions,
    })
}

/// The header record's profile and library.
fn header_record(bytes: &[u8]) -> Result<(String, String), String> {
    let mut records = mcap::read::LinearReader::new(bytes).map_err(|e| e.to_string())?;
    match records.next() {
        Some(Ok(mcap::records::Record::Header(h))) => Ok((h.profile, h.library)),
        Some(Ok(_)) => Err("the first record is not a header".into()),
        Some(Err(e)) => Err(e.to_string()),
        None => Err("no records".into()),
    }
}

fn check_library(summary: &McapSummary, path: &Path) -> Result<(), RecordingError> {
    let foreign = || RecordingError::ForeignMcap {
        path: path.to_path_buf(),
        reason: format!("written by {:?}, not by mrl-recordings", summary.library),
    };
    if !summary.library.starts_with("mrl-recordings/") {
        return Err(foreign());
    }
    let version = summary
        .library
        .rsplit_once(" format ")
        .and_then(|(_, v)| v.parse::<u32>().ok())
        .ok_or_else(foreign)?;
    if version != FORMAT_VERSION {
        return Err(RecordingError::UnsupportedVersion {
            path: path.to_path_buf(),
            found: version,
            expected: FORMAT_VERSION,
        });
    }
    Ok(())
}

fn decode_error(topic: &str, index: usize, log_time_ns: u64, reason: impl Into<String>) -> RecordingError {
    RecordingError::Decode {
        topic: topic.to_string(),
        index,
        log_time_ns,
        reason: reason.into(),
    }
}

fn record<T: Record>(m: &mcap::Message, index: usize) -> Result<T, RecordingError> {
    T::decode(&m.data).map_err(|e| decode_error(&m.channel.topic, index, m.log_time, e))
}

fn proto<T: Decode>(m: &mcap::Message, index: usize) -> Result<T, RecordingError> {
    T::decode(m.data.as_ref()).map_err(|e| decode_error(&m.channel.topic, index, m.log_time, e.to_string()))
}

fn empty_recording() -> Recording {
    Recording {
        header: RunHeader {
            world_name: String::new(),
            seed: 0,
            robots: vec![],
            walls: vec![],
            floor_patches: vec![],
            uav_arm_length_m: 0.0,
            estimators: vec![],
            active_estimator: String::new(),
            settings_json: String::new(),
        },
        truth: vec![],
        robot_estimates: vec![],
        laser_scans: vec![],
        camera_ranges: vec![],
        mrl_steps: vec![],
        mrl_inputs: vec![],
        metrics: vec![],
        formation: vec![],
        solvability: vec![],
        events: vec![],
    }
}

/// Decodes one message into `rec` (or `header`); `i` is its index on its channel (for errors).
/// Where a channel's messages go: the run header, or one kind of record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Header,
    Kind(Records),
}

/// The slot of a channel, by its topic and schema name (`None`: a channel the reader does
/// not decode, e.g. the Foxglove views derived from the records).
fn slot(topic: &str, schema: &str) -> Option<Slot> {
    Some(match (topic, schema) {
        (topic::HEADER, schema_name::RUN_HEADER) => Slot::Header,
        (topic::TRUTH_STATE, schema_name::TRUTH) => Slot::Kind(Records::Truth),
        (topic::ROBOT_ESTIMATE, schema_name::ROBOT_ESTIMATE) => Slot::Kind(Records::RobotEstimates),
        (topic::CAMERA_RANGE, schema_name::CAMERA_RANGE) => Slot::Kind(Records::CameraRanges),
        (topic::MRL_STEP, schema_name::MRL_STEP) => Slot::Kind(Records::MrlSteps),
        (topic::MRL_INPUTS, schema_name::MRL_INPUTS) => Slot::Kind(Records::MrlInputs),
        (topic::METRICS, schema_name::METRICS) => Slot::Kind(Records::Metrics),
        (topic::FORMATION, schema_name::FORMATION) => Slot::Kind(Records::Formation),
        (topic::SOLVABILITY, "foxglove.Grid") => Slot::Kind(Records::Solvability),
        (topic::LOG, "foxglove.Log") => Slot::Kind(Records::Events),
        (_, "foxglove.LaserScan") => Slot::Kind(Records::LaserScans),
        _ => return None,
    })
}

/// Whether a reader of `kinds` needs the channel's messages (the header always).
fn wanted(channel: &mcap::Channel, kinds: &[Records]) -> bool {
    let schema = channel.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
    match slot(&channel.topic, schema) {
        Some(Slot::Header) => true,
        Some(Slot::Kind(k)) => kinds.contains(&k),
        None => false,
    }
}

fn decode_one(
    m: &mcap::Message,
    i: usize,
    kinds: &[Records],
    rec: &mut Recording,
    header: &mut Option<RunHeader>,
) -> Result<(), RecordingError> {
    let t = m.channel.topic.as_str();
    let schema = m.channel.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
    let kind = match slot(t, schema) {
        Some(Slot::Header) => {
            if header.is_some() {
                return Err(decode_error(t, i, m.log_time, "a second run header"));
            }
            *header = Some(record(m, i)?);
            return Ok(());
        }
        Some(Slot::Kind(k)) if kinds.contains(&k) => k,
        _ => return Ok(()),
    };
    match kind {
        Records::Truth => rec.truth.push(record(m, i)?),
        Records::RobotEstimates => rec.robot_estimates.push(record(m, i)?),
        Records::CameraRanges => rec.camera_ranges.push(record(m, i)?),
        Records::MrlSteps => rec.mrl_steps.push(record(m, i)?),
        Records::MrlInputs => rec.mrl_inputs.push(record(m, i)?),
        Records::Metrics => rec.metrics.push(record(m, i)?),
        Records::Formation => rec.formation.push(record(m, i)?),
        Records::Solvability => rec.solvability.push(slice_from_grid(&proto(m, i)?, m, i)?),
        Records::Events => rec.events.push(event_from_log(&proto(m, i)?)),
        Records::LaserScans => {
            let robot_id = m
                .channel
                .metadata
                .get("robot_id")
                .and_then(|v| v.parse::<u32>().ok())
                .ok_or_else(|| decode_error(t, i, m.log_time, "scan channel without robot_id metadata"))?;
            rec.laser_scans.push(scan_from_fg(&proto(m, i)?, robot_id));
        }
    }
    Ok(())
}

/// Every message in file order, decoding the chunks in parallel (rayon) when the summary
/// indexes them all; otherwise, or if anything fails, the sequential reader (whose errors
/// name the message's index on its channel).
fn decode_all(bytes: &[u8], path: &Path, kinds: &[Records]) -> Result<Recording, RecordingError> {
    decode_chunks_in_parallel(bytes, kinds).map_or_else(|| decode_sequentially(bytes, path, kinds), Ok)
}

fn decode_chunks_in_parallel(bytes: &[u8], kinds: &[Records]) -> Option<Recording> {
    let summary = mcap::Summary::read(bytes).ok()??;
    let wanted_channels: BTreeSet<u16> = summary
        .channels
        .iter()
        .filter(|(_, c)| wanted(c, kinds))
        .map(|(&id, _)| id)
        .collect();
    // A chunk whose message index lists none of the wanted channels is not decompressed (the
    // writer keeps the replay inputs, the step records and the views in chunks of their own;
    // see `McapWriter`). A chunk without message indexes is read.
    let mut chunks: Vec<&mcap::records::ChunkIndex> = summary
        .chunk_indexes
        .iter()
        .filter(|c| {
            c.message_index_offsets.is_empty()
                || c.message_index_offsets
                    .keys()
                    .any(|id| wanted_channels.contains(id))
        })
        .collect();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    let parts: Vec<(Recording, Option<RunHeader>, u64)> = chunks
        .par_iter()
        .map(|index| {
            let mut rec = empty_recording();
            let mut header = None;
            let mut count = 0u64;
            for m in summary.stream_chunk(bytes, index).ok()? {
                let m = m.ok()?;
                if wanted_channels.contains(&m.channel.id) {
                    decode_one(&m, 0, kinds, &mut rec, &mut header).ok()?;
                    count += 1;
                }
            }
            Some((rec, header, count))
        })
        .collect::<Option<_>>()?;
    let counts = &summary.stats.as_ref()?.channel_message_counts;
    let expected: u64 = wanted_channels
        .iter()
        .map(|id| counts.get(id).copied().unwrap_or(0))
        .sum();
    if parts.iter().map(|p| p.2).sum::<u64>() != expected {
        return None; // messages outside chunks: read the file in order instead
    }
    let mut rec = empty_recording();
    let mut header = None;
    for (part, part_header, _) in parts {
        if part_header.is_some() {
            if header.is_some() {
                return None; // a second header: let the sequential reader say so
            }
            header = part_header;
        }
        rec.truth.extend(part.truth);
        rec.robot_estimates.extend(part.robot_estimates);
        rec.laser_scans.extend(part.laser_scans);
        rec.camera_ranges.extend(part.camera_ranges);
        rec.mrl_steps.extend(part.mrl_steps);
        rec.mrl_inputs.extend(part.mrl_inputs);
        rec.metrics.extend(part.metrics);
        rec.formation.extend(part.formation);
        rec.solvability.extend(part.solvability);
        rec.events.extend(part.events);
    }
    rec.header = header?;
    Some(rec)
}

fn decode_sequentially(bytes: &[u8], path: &Path, kinds: &[Records]) -> Result<Recording, RecordingError> {
    let mut header: Option<RunHeader> = None;
    let mut rec = empty_recording();
    let mut per_channel: BTreeMap<u16, usize> = BTreeMap::new();
    let stream = mcap::MessageStream::new(bytes).map_err(|e| RecordingError::Truncated {
        path: PathBuf::from(path),
        reason: e.to_string(),
    })?;
    for m in stream {
        let m = m.map_err(|e| RecordingError::Truncated {
            path: PathBuf::from(path),
            reason: e.to_string(),
        })?;
        let counter = per_channel.entry(m.channel.id).or_insert(0);
        let i = *counter;
        *counter += 1;
        decode_one(&m, i, kinds, &mut rec, &mut header)?;
    }
    rec.header = header.ok_or_else(|| RecordingError::ForeignMcap {
        path: path.to_path_buf(),
        reason: format!("no message on {}", topic::HEADER),
    })?;
    Ok(rec)
}

fn scan_from_fg(s: &LaserScan, robot_id: u32) -> LaserScanFrame {
    let n = s.ranges.len();
    LaserScanFrame {
        t_ns: timestamp_ns(&s.timestamp),
        robot_id,
        world_from_sensor: pose3_from_fg(&s.pose),
        start_angle_rad: s.start_angle,
        angle_step_rad: if n > 1 {
            (s.end_angle - s.start_angle) / (n - 1) as f64
        } else {
            0.0
        },
        ranges_m: s.ranges.iter().map(|&r| r as f32).collect(),
    }
}

fn slice_from_grid(g: &Grid, m: &mcap::Message, i: usize) -> Result<SolvabilitySliceFrame, RecordingError> {
    let columns = g.column_count;
    if g.cell_stride != 4
        || g.row_stride != 4 * columns
        || columns == 0
        || !g.data.len().is_multiple_of(g.row_stride as usize)
    {
        return Err(decode_error(
            &m.channel.topic,
            i,
            m.log_time,
            "grid is not one FLOAT32 field per cell",
        ));
    }
    let rows = (g.data.len() / g.row_stride as usize) as u32;
    let values = g
        .data
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let origin = pose3_from_fg(&g.pose).position_m;
    Ok(SolvabilitySliceFrame {
        t_ns: timestamp_ns(&g.timestamp),
        z_m: origin[2],
        origin_m: [origin[0], origin[1]],
        cell_size_m: g.cell_size.map_or(0.0, |c| c.x),
        columns,
        rows,
        values,
    })
}

fn event_from_log(l: &Log) -> LogEvent {
    let level = match log::Level::try_from(l.level) {
        Ok(log::Level::Debug) | Ok(log::Level::Unknown) | Err(_) => LogLevel::Debug,
        Ok(log::Level::Info) => LogLevel::Info,
        Ok(log::Level::Warning) => LogLevel::Warning,
        Ok(log::Level::Error) | Ok(log::Level::Fatal) => LogLevel::Error,
    };
    LogEvent {
        t_ns: timestamp_ns(&l.timestamp),
        level,
        source: l.name.clone(),
        text: l.message.clone(),
    }
}
