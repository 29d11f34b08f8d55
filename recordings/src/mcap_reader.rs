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
use std::sync::Arc;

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
use crate::mcap_integrity::{self, ChunkRef, Damage, DamagedPart};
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
        check_library(&summary.library, &path)?;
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
    check_library(&summary.library, path)?;
    let stream = message_stream(&bytes, path)?;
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
    check_integrity(bytes, path)?;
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

/// Refuses a file whose CRCs or record framing show damage, naming the first damaged part.
/// When the writer wrote the data section's CRC and it holds (one CRC-32 pass over the file)
/// and the summary's holds, the file is as written; otherwise every chunk is decompressed to
/// find the damage (or to check the chunks' own CRCs when there is no data section CRC).
fn check_integrity(bytes: &[u8], path: &Path) -> Result<(), RecordingError> {
    let layout = mcap_integrity::layout(bytes);
    let data_crc_written = layout.data_end.is_some_and(|(_, crc)| crc != 0);
    let sound = layout.broken.is_none()
        && data_crc_written
        && mcap_integrity::check_data_crc(bytes, &layout).is_none()
        && mcap_integrity::check_summary_crc(bytes).is_ok();
    if sound {
        return Ok(());
    }
    match mcap_integrity::damages(bytes).into_iter().next() {
        Some(damage) => Err(RecordingError::Damaged {
            path: path.to_path_buf(),
            damage,
        }),
        None => Ok(()),
    }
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

/// Refuses a file whose header's `library` is not this crate's, or of another format version.
fn check_library(library: &str, path: &Path) -> Result<(), RecordingError> {
    let foreign = || RecordingError::ForeignMcap {
        path: path.to_path_buf(),
        reason: format!("written by {library:?}, not by mrl-recordings"),
    };
    if !library.starts_with("mrl-recordings/") {
        return Err(foreign());
    }
    let version = library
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
/// indexes them all; otherwise, or if a message does not decode, the sequential reader (whose
/// errors name the message's index on its channel). A chunk whose CRC does not match is an
/// error naming it.
fn decode_all(bytes: &[u8], path: &Path, kinds: &[Records]) -> Result<Recording, RecordingError> {
    match decode_chunks_in_parallel(bytes, kinds) {
        Ok(Some(rec)) => Ok(rec),
        Ok(None) => decode_sequentially(bytes, path, kinds),
        Err(damage) => Err(RecordingError::Damaged {
            path: path.to_path_buf(),
            damage,
        }),
    }
}

/// What one chunk decoded to: its records, the run header if it held it, and how many
/// messages of the wanted channels it held.
struct Part {
    rec: Recording,
    header: Option<RunHeader>,
    count: u64,
}

/// Why a chunk gave no [`Part`].
enum ChunkFailure {
    /// Its CRC does not match, or it does not decompress or parse.
    Damaged(Damage),
    /// Its CRC holds but a message does not decode.
    Decode(RecordingError),
}

/// Decodes the messages of `chunk` on the `wanted` channels (looked up in `channels`).
/// Messages are decoded as the chunk decompresses; its CRC is checked at its end, so a chunk
/// that fails it gives [`ChunkFailure::Damaged`] even if a message failed to decode first.
fn decode_chunk(
    bytes: &[u8],
    chunk: &ChunkRef,
    channels: &Channels,
    wanted: &BTreeSet<u16>,
    kinds: &[Records],
) -> Result<Part, ChunkFailure> {
    let damaged = |reason: String| {
        ChunkFailure::Damaged(Damage {
            part: chunk.part(),
            reason,
        })
    };
    let mut part = Part {
        rec: empty_recording(),
        header: None,
        count: 0,
    };
    let mut undecodable = None;
    for record in chunk.records(bytes).map_err(damaged)? {
        let record = record.map_err(|e| damaged(e.to_string()))?;
        let mcap::records::Record::Message { header, data } = record else {
            continue;
        };
        if undecodable.is_some() || !wanted.contains(&header.channel_id) {
            continue;
        }
        let Some(channel) = channels.get(&header.channel_id) else {
            continue;
        };
        let m = mcap::Message {
            channel: Arc::clone(channel),
            sequence: header.sequence,
            log_time: header.log_time,
            publish_time: header.publish_time,
            data,
        };
        match decode_one(&m, 0, kinds, &mut part.rec, &mut part.header) {
            Ok(()) => part.count += 1,
            Err(e) => undecodable = Some(e),
        }
    }
    match undecodable {
        Some(e) => Err(ChunkFailure::Decode(e)),
        None => Ok(part),
    }
}

/// Joins the chunks' parts in file order; `Err` when no part or more than one holds a run
/// header.
fn merge(parts: Vec<Part>) -> Result<Recording, &'static str> {
    let mut rec = empty_recording();
    let mut header = None;
    for part in parts {
        if part.header.is_some() {
            if header.is_some() {
                return Err("a second run header");
            }
            header = part.header;
        }
        let p = part.rec;
        rec.truth.extend(p.truth);
        rec.robot_estimates.extend(p.robot_estimates);
        rec.laser_scans.extend(p.laser_scans);
        rec.camera_ranges.extend(p.camera_ranges);
        rec.mrl_steps.extend(p.mrl_steps);
        rec.mrl_inputs.extend(p.mrl_inputs);
        rec.metrics.extend(p.metrics);
        rec.formation.extend(p.formation);
        rec.solvability.extend(p.solvability);
        rec.events.extend(p.events);
    }
    rec.header = header.ok_or("no run header")?;
    Ok(rec)
}

/// The ids of the channels a reader of `kinds` decodes.
fn wanted_ids(channels: &Channels, kinds: &[Records]) -> BTreeSet<u16> {
    channels
        .iter()
        .filter(|(_, c)| wanted(c, kinds))
        .map(|(&id, _)| id)
        .collect()
}

/// `Ok(None)`: read the file in order instead (no summary, messages outside chunks, a second
/// header, a message that does not decode).
fn decode_chunks_in_parallel(bytes: &[u8], kinds: &[Records]) -> Result<Option<Recording>, Damage> {
    let Some(summary) = mcap::Summary::read(bytes).ok().flatten() else {
        return Ok(None);
    };
    let channels: Channels = summary
        .channels
        .iter()
        .map(|(&id, c)| (id, Arc::clone(c)))
        .collect();
    let wanted_channels = wanted_ids(&channels, kinds);
    let layout = mcap_integrity::layout(bytes);
    let indexes: BTreeMap<u64, &mcap::records::ChunkIndex> = summary
        .chunk_indexes
        .iter()
        .map(|c| (c.chunk_start_offset, c))
        .collect();
    if indexes.len() != layout.chunks.len() {
        return Ok(None);
    }
    // A chunk whose message index lists none of the wanted channels is not decompressed (the
    // writer keeps the replay inputs, the step records and the views in chunks of their own;
    // see `McapWriter`). A chunk without message indexes is read.
    let chunks: Vec<&ChunkRef> = layout
        .chunks
        .iter()
        .filter(|c| {
            indexes.get(&(c.offset as u64)).is_none_or(|i| {
                i.message_index_offsets.is_empty()
                    || i.message_index_offsets
                        .keys()
                        .any(|id| wanted_channels.contains(id))
            })
        })
        .collect();
    let parts: Vec<Result<Part, ChunkFailure>> = chunks
        .par_iter()
        .map(|c| decode_chunk(bytes, c, &channels, &wanted_channels, kinds))
        .collect();
    let mut ok = Vec::with_capacity(parts.len());
    for part in parts {
        match part {
            Ok(p) => ok.push(p),
            Err(ChunkFailure::Damaged(d)) => return Err(d),
            Err(ChunkFailure::Decode(_)) => return Ok(None),
        }
    }
    let Some(stats) = summary.stats.as_ref() else {
        return Ok(None);
    };
    let expected: u64 = wanted_channels
        .iter()
        .map(|id| stats.channel_message_counts.get(id).copied().unwrap_or(0))
        .sum();
    if ok.iter().map(|p| p.count).sum::<u64>() != expected {
        return Ok(None); // messages outside chunks: read the file in order instead
    }
    Ok(merge(ok).ok())
}

fn decode_sequentially(bytes: &[u8], path: &Path, kinds: &[Records]) -> Result<Recording, RecordingError> {
    let mut header: Option<RunHeader> = None;
    let mut rec = empty_recording();
    let mut per_channel: BTreeMap<u16, usize> = BTreeMap::new();
    let stream = message_stream(bytes, path)?;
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

/// The MCAP library's message stream over `bytes`, checking every chunk's CRC.
fn message_stream<'a>(bytes: &'a [u8], path: &Path) -> Result<mcap::MessageStream<'a>, RecordingError> {
    mcap::MessageStream::new_with_options(bytes, mcap::read::Options::ValidateChunkCrcs.into()).map_err(|e| {
        RecordingError::Truncated {
            path: path.to_path_buf(),
            reason: e.to_string(),
        }
    })
}

/// Channels by id.
type Channels = BTreeMap<u16, Arc<mcap::Channel<'static>>>;

/// What [`McapReader::salvage_only`] read and what it skipped.
#[derive(Debug, Clone)]
pub struct Salvaged {
    /// The records of the intact chunks, in file order.
    pub recording: Recording,
    /// What was skipped.
    pub report: SalvageReport,
}

/// What a salvage skipped and how far the recording it read reaches.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SalvageReport {
    /// Chunks the file holds (complete records).
    pub chunks: usize,
    /// Chunks read.
    pub chunks_read: usize,
    /// The damages found, in file order: the chunks skipped, and a damaged data section or
    /// summary (whose indexes were then not used).
    pub damages: Vec<Damage>,
    /// Where the file stops being readable when it was cut (a killed writer): the record it
    /// ends inside, or the missing end of the data section.
    pub cut: Option<Damage>,
    /// First and last log time of the chunks read, ns.
    pub time_range_ns: Option<(u64, u64)>,
}

impl SalvageReport {
    /// Whether nothing was skipped and the file was complete.
    pub fn is_complete(&self) -> bool {
        self.damages.is_empty() && self.cut.is_none()
    }

    /// The report as lines for a terminal: each damage skipped, the cut, what was read.
    pub fn lines(&self) -> Vec<String> {
        let mut out: Vec<String> = self.damages.iter().map(|d| format!("skipped {d}")).collect();
        if let Some(cut) = &self.cut {
            out.push(format!(
                "the file was cut (no summary, e.g. a killed run): {cut}; what follows is lost"
            ));
        }
        let span = self.time_range_ns.map_or("no messages".to_string(), |(a, b)| {
            format!("t = {:.3} to {:.3} s", a as f64 * 1e-9, b as f64 * 1e-9)
        });
        out.push(format!(
            "read {} of {} chunks ({span})",
            self.chunks_read, self.chunks
        ));
        out
    }
}

impl McapReader {
    /// Reads what is intact of the recording at `path`, decoding only the records of `kinds`:
    /// every chunk whose CRC holds, in file order, with the channels of the summary (when its
    /// CRC holds) and of the intact chunks. A file cut short (a killed writer, no summary) is
    /// read up to its last complete chunk. Errors: [`RecordingError::NotMcap`],
    /// [`RecordingError::ForeignMcap`] (another writer, or no intact chunk holds the run
    /// header), [`RecordingError::UnsupportedVersion`].
    pub fn salvage_only(path: impl AsRef<Path>, kinds: &[Records]) -> Result<Salvaged, RecordingError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| RecordingError::io(path, e))?;
        Self::salvage_from_bytes(&bytes, path, kinds)
    }

    /// [`McapReader::salvage_only`] of a recording held in memory; `name` is used in errors.
    pub fn salvage_from_bytes(
        bytes: &[u8],
        name: impl AsRef<Path>,
        kinds: &[Records],
    ) -> Result<Salvaged, RecordingError> {
        let path = name.as_ref();
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(RecordingError::NotMcap {
                path: path.to_path_buf(),
            });
        }
        let (_, library) = header_record(bytes).map_err(|reason| RecordingError::Truncated {
            path: path.to_path_buf(),
            reason,
        })?;
        check_library(&library, path)?;
        let layout = mcap_integrity::layout(bytes);
        let complete = bytes.len() >= 2 * mcap::MAGIC.len() && bytes.ends_with(mcap::MAGIC);
        let mut damages = Vec::new();
        let summary = if complete {
            match mcap_integrity::check_summary_crc(bytes) {
                Ok(()) => mcap::Summary::read(bytes).ok().flatten(),
                Err(d) => {
                    damages.push(d);
                    None
                }
            }
        } else {
            None
        };
        let checks: Vec<Result<mcap_integrity::ChunkCheck, Damage>> = layout
            .chunks
            .par_iter()
            .map(|c| mcap_integrity::check_chunk(bytes, c))
            .collect();
        let mut definitions = layout.definitions.clone();
        let mut intact = Vec::new();
        for (chunk, check) in layout.chunks.iter().zip(checks) {
            match check {
                Ok(c) => {
                    definitions.extend(c.definitions);
                    intact.push(chunk);
                }
                Err(d) => damages.push(d),
            }
        }
        let channels = mcap_integrity::channels(summary.as_ref(), definitions);
        let wanted_channels = wanted_ids(&channels, kinds);
        let parts: Vec<(&ChunkRef, Result<Part, ChunkFailure>)> = intact
            .par_iter()
            .map(|c| (*c, decode_chunk(bytes, c, &channels, &wanted_channels, kinds)))
            .collect();
        let mut read = Vec::with_capacity(parts.len());
        let mut time_range_ns: Option<(u64, u64)> = None;
        for (chunk, part) in parts {
            match part {
                Ok(p) => {
                    let (a, b) = (chunk.header.message_start_time, chunk.header.message_end_time);
                    time_range_ns = Some(time_range_ns.map_or((a, b), |(s, e)| (s.min(a), e.max(b))));
                    read.push(p);
                }
                Err(ChunkFailure::Damaged(d)) => damages.push(d),
                Err(ChunkFailure::Decode(e)) => damages.push(Damage {
                    part: chunk.part(),
                    reason: e.to_string(),
                }),
            }
        }
        damages.sort_by_key(|d| damage_offset(&d.part));
        if complete
            && layout.broken.is_none()
            && let Some(d) = mcap_integrity::check_data_crc(bytes, &layout)
            && damages.is_empty()
        {
            damages.push(d);
        }
        let chunks_read = read.len();
        let recording = merge(read).map_err(|reason| RecordingError::ForeignMcap {
            path: path.to_path_buf(),
            reason: match damages.first() {
                Some(d) => format!("{reason} in the intact chunks (skipped {d})"),
                None => format!("{reason} in the intact chunks"),
            },
        })?;
        let cut = if complete {
            // A broken record in a file that has its end is damage, not a cut; the chunks
            // after it are not read.
            damages.extend(layout.broken);
            None
        } else {
            layout.broken
        };
        Ok(Salvaged {
            recording,
            report: SalvageReport {
                chunks: layout.chunks.len(),
                chunks_read,
                damages,
                cut,
                time_range_ns,
            },
        })
    }
}

/// Where a damaged part starts, for sorting.
fn damage_offset(part: &DamagedPart) -> u64 {
    match part {
        DamagedPart::Chunk { offset, .. }
        | DamagedPart::Summary { offset }
        | DamagedPart::Record { offset } => *offset,
        DamagedPart::DataSection { end_offset } => *end_offset,
    }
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
