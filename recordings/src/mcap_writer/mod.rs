//! [`McapWriter`]: frames to an MCAP file with Foxglove's protobuf schemas for viewing and the
//! project's own protobuf records (`proto/mrl.proto`) for exact read-back, zstd chunks, summary and indexes.
//!
//! Times: every message's `log_time` and `publish_time` are the frame's simulated time in
//! nanoseconds since the start of the run (epoch = first physics step, not the Unix epoch),
//! and Foxglove `timestamp` fields carry the same instant. Nothing in the file depends on the
//! wall clock, the machine or the thread count, so the same frames give the same bytes.
//!
//! Chunks: messages are grouped by what reads them, and each chunk holds one group (see
//! [`ChunkGroup`]): the replay inputs (header, truth, MRL inputs, events), the MRL step
//! records, and everything else (the Foxglove views, scans, metrics). A tool that needs one
//! group decompresses only its chunks (`mrl replay` about a quarter of the file). The groups'
//! chunks interleave in the file and their time ranges overlap, which MCAP allows; readers
//! that follow the index (Foxglove, the Rerun viewer, `mcap cat`) see every channel in time
//! order, and each channel's messages are in time order in the file too.
//!
//! Parts: `config` (the options and [`ChunkGroup`]), `channels` (channel registration and the
//! groups' chunks), `views` (the derived Foxglove views), `sink` (each frame to its messages).

mod channels;
mod config;
mod sink;
mod views;

pub use config::{ChunkGroup, McapConfig};

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use crate::RecordingError;
use crate::codec;
use crate::frames::{RunHeader, TriadChoice, TruthFrame, Vec3};
use crate::records;
#[cfg(doc)]
use crate::sink::FrameSink;
use crate::throttle::Throttle;

use channels::{Channels, PendingChunk};

/// Writes one run to MCAP. Create with [`McapWriter::create`] (a file) or
/// [`McapWriter::new`] (any `Write + Seek`, e.g. a `Cursor<Vec<u8>>`), feed frames through
/// [`FrameSink`], then call [`FrameSink::finish`].
pub struct McapWriter<W: Write + Seek = BufWriter<File>> {
    writer: Option<mcap::Writer<W>>,
    path: PathBuf,
    header: RunHeader,
    config: McapConfig,
    ch: Channels,
    sequence: BTreeMap<u16, u32>,
    buf: Vec<u8>,
    /// The reused protobuf message of each record type.
    scratch: records::Scratch,
    /// The group of each channel id (index), [`ChunkGroup::Views`] when not listed.
    group_of: Vec<ChunkGroup>,
    /// Messages waiting for their group's next chunk.
    pending: [PendingChunk; ChunkGroup::COUNT],
    last_truth: Option<TruthFrame>,
    last_uav_estimate: Option<Vec3>,
    triad: Option<TriadChoice>,
    triad_drawn: Option<TriadChoice>,
    truth_views: Throttle,
    tf_views: Throttle,
    robot_views: Vec<Throttle>,
    mrl_views: Throttle,
    scans_seen: Vec<u32>,
    inner: Option<W>,
}

impl McapWriter<BufWriter<File>> {
    /// Creates (truncates) `path` and writes the header, the static scene and the run header
    /// record at t = 0.
    pub fn create(
        path: impl AsRef<Path>,
        header: &RunHeader,
        config: &McapConfig,
    ) -> Result<Self, RecordingError> {
        let path = path.as_ref();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| RecordingError::io(dir, e))?;
        }
        let file = File::create(path).map_err(|e| RecordingError::io(path, e))?;
        Self::with_path(BufWriter::new(file), path.to_path_buf(), header, config)
    }
}

impl<W: Write + Seek> McapWriter<W> {
    /// Writes to `sink` (for a file use [`McapWriter::create`]).
    pub fn new(sink: W, header: &RunHeader, config: &McapConfig) -> Result<Self, RecordingError> {
        Self::with_path(sink, PathBuf::from("<memory>"), header, config)
    }

    fn with_path(
        sink: W,
        path: PathBuf,
        header: &RunHeader,
        config: &McapConfig,
    ) -> Result<Self, RecordingError> {
        header.validate()?;
        for (name, rate) in [
            ("scene_rate_hz", config.scene_rate_hz),
            ("tf_rate_hz", config.tf_rate_hz),
        ] {
            if !(rate.is_finite() && rate > 0.0) {
                return Err(RecordingError::InvalidHeader {
                    reason: format!("McapConfig::{name} = {rate} must be positive"),
                });
            }
        }
        // Infinite: chunks end by size alone.
        if config.chunk_span_s.is_nan() || config.chunk_span_s <= 0.0 {
            return Err(RecordingError::InvalidHeader {
                reason: format!(
                    "McapConfig::chunk_span_s = {} must be positive",
                    config.chunk_span_s
                ),
            });
        }
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(config.compression_level)
            // One thread: zstd's multi-threaded output differs from single-threaded output, and
            // the default (the number of physical cores) would make the bytes machine-dependent.
            .compression_threads(0)
            // Chunks end where a group is written out (`write_group`), not at a size.
            .chunk_size(None)
            .profile("")
            .library(codec::library_string());
        let writer = options.create(sink).map_err(|e| mcap_io(&path, e))?;
        let mut w = Self {
            writer: Some(writer),
            path,
            header: header.clone(),
            config: config.clone(),
            ch: Channels::default(),
            sequence: BTreeMap::new(),
            buf: Vec::with_capacity(8192),
            scratch: records::Scratch::default(),
            group_of: Vec::new(),
            pending: Default::default(),
            last_truth: None,
            last_uav_estimate: None,
            triad: None,
            triad_drawn: None,
            truth_views: Throttle::new(config.scene_rate_hz),
            tf_views: Throttle::new(config.tf_rate_hz),
            robot_views: vec![Throttle::new(config.scene_rate_hz); header.robots.len()],
            mrl_views: Throttle::new(config.scene_rate_hz),
            scans_seen: vec![0; header.robots.len()],
            inner: None,
        };
        w.register_channels()?;
        let hdr = w.header.clone();
        w.write_record(w.ch.header, 0, &hdr)?;
        // The schemas, the channels and the run header in a chunk of their own, at once: a
        // damaged data chunk then never takes them with it, and a salvage of a cut file
        // (no summary) finds them.
        w.write_group(ChunkGroup::Replay)?;
        w.write_static_scene()?;
        Ok(w)
    }

    /// The run header this writer was created with.
    pub fn header(&self) -> &RunHeader {
        &self.header
    }

    /// After [`FrameSink::finish`], the underlying sink (e.g. the `Cursor<Vec<u8>>` holding
    /// the file), flushed.
    pub fn into_inner(mut self) -> Option<W> {
        self.inner.take()
    }

    fn mcap(&mut self) -> Result<&mut mcap::Writer<W>, RecordingError> {
        self.writer.as_mut().ok_or(RecordingError::Finished)
    }

    fn ensure_open(&self) -> Result<(), RecordingError> {
        if self.writer.is_some() {
            Ok(())
        } else {
            Err(RecordingError::Finished)
        }
    }

    fn robot_index(&self, id: u32) -> usize {
        self.header.robots.iter().position(|r| r.id == id).unwrap_or(0)
    }
}

pub(super) fn mcap_io(path: &Path, e: mcap::McapError) -> RecordingError {
    match e {
        mcap::McapError::Io(source) => RecordingError::io(path, source),
        other => RecordingError::Mcap(other),
    }
}
