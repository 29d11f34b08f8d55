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

use std::collections::BTreeMap;
use std::f64::consts::FRAC_PI_4;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use crate::RecordingError;
use crate::codec::{self, PROTOBUF_ENCODING, fg_pose, fg_quat, fg_vec3, frame_id, timestamp, topic};
use crate::frames::{
    CameraRangeFrame, FormationFrame, Frame, LaserScanFrame, LogEvent, LogLevel, MetricsFrame,
    MrlInputsFrame, MrlStepFrame, Pose2, Pose3, RobotEstimateFrame, RunHeader, SolvabilitySliceFrame,
    TriadChoice, TruthFrame, Vec3,
};
use crate::geometry::{covariance_ellipsoid, wall_box, yaw_to_quaternion};
use crate::records::{self, Record};
use crate::sink::FrameSink;
use crate::style::{self, fg_colour};
use crate::throttle::Throttle;
use foxglove::Encode;
use foxglove::schemas::{
    Color, CubePrimitive, CylinderPrimitive, Duration, FrameTransform, FrameTransforms, Grid, LaserScan,
    LinePrimitive, Log, Odometry, PackedElementField, Point3, PointCloud, Pose, PoseInFrame, PosesInFrame,
    SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Vector2, line_primitive, log,
    packed_element_field,
};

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
    const COUNT: usize = 3;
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

/// A group's messages waiting for their chunk: their bytes end to end, and each message's
/// header with the end of its bytes.
#[derive(Debug, Default)]
struct PendingChunk {
    bytes: Vec<u8>,
    messages: Vec<(mcap::records::MessageHeader, usize)>,
}

/// Channel ids, in the order they are registered.
#[derive(Debug, Default)]
struct Channels {
    header: u16,
    truth_state: u16,
    tf_truth: u16,
    truth_robots: u16,
    truth_uav: u16,
    robot_estimate: u16,
    tf_robot_estimates: u16,
    robot_odometry: Vec<u16>,
    scan: Vec<u16>,
    scan_points: Vec<u16>,
    camera_range: u16,
    camera_rays: u16,
    mrl_step: u16,
    mrl_inputs: u16,
    tf_uav_estimates: u16,
    uav_odometry: Vec<u16>,
    uav_covariance: u16,
    triad: u16,
    metrics: u16,
    formation: u16,
    formation_center: u16,
    solvability: u16,
    scene: u16,
    log: u16,
}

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

    fn register_channels(&mut self) -> Result<(), RecordingError> {
        let robot_ids: Vec<u32> = self.header.robots.iter().map(|r| r.id).collect();
        let estimators = self.header.estimators.clone();
        let mut meta = BTreeMap::new();
        meta.insert("format_version".to_string(), codec::FORMAT_VERSION.to_string());
        self.ch.header = self.record_channel::<RunHeader>(topic::HEADER, &meta)?;
        let none = BTreeMap::new();
        self.ch.truth_state = self.record_channel::<TruthFrame>(topic::TRUTH_STATE, &none)?;
        self.ch.tf_truth = self.proto_channel::<FrameTransforms>(topic::TF_TRUTH, &none)?;
        self.ch.truth_robots = self.proto_channel::<PosesInFrame>(topic::TRUTH_ROBOTS, &none)?;
        self.ch.truth_uav = self.proto_channel::<PoseInFrame>(topic::TRUTH_UAV, &none)?;
        self.ch.robot_estimate = self.record_channel::<RobotEstimateFrame>(topic::ROBOT_ESTIMATE, &none)?;
        self.ch.tf_robot_estimates =
            self.proto_channel::<FrameTransforms>(topic::TF_ROBOT_ESTIMATES, &none)?;
        for &id in &robot_ids {
            let mut m = BTreeMap::new();
            m.insert("robot_id".to_string(), id.to_string());
            let odo = self.proto_channel::<Odometry>(&topic::robot_odometry(id), &m)?;
            self.ch.robot_odometry.push(odo);
            let scan = self.proto_channel::<LaserScan>(&topic::robot_scan(id), &m)?;
            self.ch.scan.push(scan);
            if self.config.point_cloud_every > 0 {
                let pts = self.proto_channel::<PointCloud>(&topic::robot_scan_points(id), &m)?;
                self.ch.scan_points.push(pts);
            }
        }
        self.ch.camera_range = self.record_channel::<CameraRangeFrame>(topic::CAMERA_RANGE, &none)?;
        self.ch.camera_rays = self.proto_channel::<SceneUpdate>(topic::CAMERA_RAYS, &none)?;
        self.ch.mrl_step = self.record_channel::<MrlStepFrame>(topic::MRL_STEP, &none)?;
        self.ch.mrl_inputs = self.record_channel::<MrlInputsFrame>(topic::MRL_INPUTS, &none)?;
        self.ch.tf_uav_estimates = self.proto_channel::<FrameTransforms>(topic::TF_UAV_ESTIMATES, &none)?;
        for name in &estimators {
            let mut m = BTreeMap::new();
            m.insert("estimator".to_string(), name.clone());
            let odo = self.proto_channel::<Odometry>(&topic::uav_odometry(name), &m)?;
            self.ch.uav_odometry.push(odo);
        }
        self.ch.uav_covariance = self.proto_channel::<SceneUpdate>(topic::UAV_COVARIANCE, &none)?;
        self.ch.triad = self.proto_channel::<SceneUpdate>(topic::MRL_TRIAD, &none)?;
        self.ch.metrics = self.record_channel::<MetricsFrame>(topic::METRICS, &none)?;
        self.ch.formation = self.record_channel::<FormationFrame>(topic::FORMATION, &none)?;
        self.ch.formation_center = self.proto_channel::<PoseInFrame>(topic::FORMATION_CENTER, &none)?;
        self.ch.solvability = self.proto_channel::<Grid>(topic::SOLVABILITY, &none)?;
        self.ch.scene = self.proto_channel::<SceneUpdate>(topic::SCENE, &none)?;
        self.ch.log = self.proto_channel::<Log>(topic::LOG, &none)?;
        Ok(())
    }

    fn set_group(&mut self, channel: u16, topic: &str) {
        let i = usize::from(channel);
        if self.group_of.len() <= i {
            self.group_of.resize(i + 1, ChunkGroup::Views);
        }
        self.group_of[i] = ChunkGroup::of_topic(topic);
    }

    /// A channel of exact records `T`: protobuf, schema `T::SCHEMA` of
    /// [`records::FILE_DESCRIPTOR_SET`].
    fn record_channel<T: Record>(
        &mut self,
        topic: &str,
        meta: &BTreeMap<String, String>,
    ) -> Result<u16, RecordingError> {
        let path = self.path.clone();
        let w = self.mcap()?;
        let sid = w
            .add_schema(T::SCHEMA, PROTOBUF_ENCODING, records::FILE_DESCRIPTOR_SET)
            .map_err(|e| mcap_io(&path, e))?;
        let id = w
            .add_channel(sid, topic, PROTOBUF_ENCODING, meta)
            .map_err(|e| mcap_io(&path, e))?;
        self.set_group(id, topic);
        Ok(id)
    }

    fn proto_channel<T: Encode>(
        &mut self,
        topic: &str,
        meta: &BTreeMap<String, String>,
    ) -> Result<u16, RecordingError> {
        let path = self.path.clone();
        let schema = T::get_schema().ok_or(RecordingError::Encode {
            what: "foxglove schema",
            reason: format!("no schema for {}", std::any::type_name::<T>()),
        })?;
        let w = self.mcap()?;
        let sid = w
            .add_schema(&schema.name, &schema.encoding, &schema.data)
            .map_err(|e| mcap_io(&path, e))?;
        let id = w
            .add_channel(sid, topic, PROTOBUF_ENCODING, meta)
            .map_err(|e| mcap_io(&path, e))?;
        self.set_group(id, topic);
        Ok(id)
    }

    /// Queues the message in `self.buf` for its group's next chunk, and writes the group out
    /// once it holds [`McapConfig::chunk_size_bytes`]; writes out every group whose oldest
    /// message is [`McapConfig::chunk_span_s`] older than this one.
    fn write_raw(&mut self, channel: u16, t_ns: i64) -> Result<(), RecordingError> {
        let seq = self.sequence.entry(channel).or_insert(0);
        let sequence = *seq;
        *seq = seq.wrapping_add(1);
        let t = t_ns.max(0) as u64;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence,
            log_time: t,
            publish_time: t,
        };
        let group = self
            .group_of
            .get(usize::from(channel))
            .copied()
            .unwrap_or(ChunkGroup::Views);
        let pending = &mut self.pending[group as usize];
        pending.bytes.extend_from_slice(&self.buf);
        pending.messages.push((header, pending.bytes.len()));
        if pending.bytes.len() as u64 >= self.config.chunk_size_bytes {
            self.write_group(group)?;
        }
        let span_ns = (self.config.chunk_span_s * robots::NS_PER_S as f64).min(u64::MAX as f64) as u64;
        for g in ChunkGroup::ALL {
            let oldest = self.pending[g as usize].messages.first().map(|(h, _)| h.log_time);
            if oldest.is_some_and(|o| t.saturating_sub(o) >= span_ns) {
                self.write_group(g)?;
            }
        }
        Ok(())
    }

    /// Writes the group's queued messages as one chunk.
    fn write_group(&mut self, group: ChunkGroup) -> Result<(), RecordingError> {
        let path = self.path.clone();
        let pending = std::mem::take(&mut self.pending[group as usize]);
        if pending.messages.is_empty() {
            return Ok(());
        }
        let w = self.writer.as_mut().ok_or(RecordingError::Finished)?;
        let mut start = 0;
        for (header, end) in &pending.messages {
            w.write_to_known_channel(header, &pending.bytes[start..*end])
                .map_err(|e| mcap_io(&path, e))?;
            start = *end;
        }
        w.flush().map_err(|e| mcap_io(&path, e))?; // ends the chunk
        let mut emptied = pending;
        emptied.bytes.clear();
        emptied.messages.clear();
        self.pending[group as usize] = emptied; // keep the allocations
        Ok(())
    }

    fn write_record<T: Record>(&mut self, channel: u16, t_ns: i64, frame: &T) -> Result<(), RecordingError> {
        frame.encode_into(&mut self.scratch, &mut self.buf);
        self.write_raw(channel, t_ns)
    }

    fn write_proto<T: Encode>(
        &mut self,
        channel: u16,
        t_ns: i64,
        what: &'static str,
        msg: &T,
    ) -> Result<(), RecordingError> {
        self.buf.clear();
        msg.encode(&mut self.buf).map_err(|e| RecordingError::Encode {
            what,
            reason: e.to_string(),
        })?;
        self.write_raw(channel, t_ns)
    }

    fn write_static_scene(&mut self) -> Result<(), RecordingError> {
        let ts = Some(timestamp(0));
        let mut entities = Vec::new();
        let walls = self
            .header
            .walls
            .iter()
            .map(|w| {
                let (c, h, yaw) = wall_box(w);
                CubePrimitive {
                    pose: Some(Pose {
                        position: Some(fg_vec3(&c)),
                        orientation: Some(fg_quat(&yaw_to_quaternion(yaw))),
                    }),
                    size: Some(fg_vec3(&[2.0 * h[0], 2.0 * h[1], 2.0 * h[2]])),
                    color: Some(fg_colour(style::WALL)),
                }
            })
            .collect();
        entities.push(SceneEntity {
            timestamp: ts,
            frame_id: frame_id::WORLD.into(),
            id: "walls".into(),
            cubes: walls,
            ..Default::default()
        });
        let patches = self
            .header
            .floor_patches
            .iter()
            .map(|p| CubePrimitive {
                pose: Some(Pose {
                    position: Some(fg_vec3(&[
                        0.5 * (p.min_m[0] + p.max_m[0]),
                        0.5 * (p.min_m[1] + p.max_m[1]),
                        0.001,
                    ])),
                    orientation: Some(fg_quat(&[0.0, 0.0, 0.0, 1.0])),
                }),
                size: Some(fg_vec3(&[
                    p.max_m[0] - p.min_m[0],
                    p.max_m[1] - p.min_m[1],
                    0.002,
                ])),
                color: Some(fg_colour(style::FLOOR_PATCH)),
            })
            .collect();
        entities.push(SceneEntity {
            timestamp: ts,
            frame_id: frame_id::WORLD.into(),
            id: "floor_patches".into(),
            cubes: patches,
            ..Default::default()
        });
        for r in &self.header.robots {
            for (frame, colour) in [
                (frame_id::robot(r.id), style::TRUTH),
                (frame_id::robot_est(r.id), style::ROBOT_ESTIMATE),
            ] {
                entities.push(SceneEntity {
                    timestamp: ts,
                    frame_id: frame.clone(),
                    id: frame,
                    frame_locked: true,
                    cylinders: vec![CylinderPrimitive {
                        pose: Some(Pose {
                            position: Some(fg_vec3(&[0.0, 0.0, 0.5 * r.height_m])),
                            orientation: Some(fg_quat(&[0.0, 0.0, 0.0, 1.0])),
                        }),
                        size: Some(fg_vec3(&[2.0 * r.radius_m, 2.0 * r.radius_m, r.height_m])),
                        bottom_scale: 1.0,
                        top_scale: 1.0,
                        color: Some(fg_colour(colour)),
                    }],
                    // Heading mark: a bar from the centre to the front.
                    cubes: vec![CubePrimitive {
                        pose: Some(Pose {
                            position: Some(fg_vec3(&[0.5 * r.radius_m, 0.0, r.height_m])),
                            orientation: Some(fg_quat(&[0.0, 0.0, 0.0, 1.0])),
                        }),
                        size: Some(fg_vec3(&[r.radius_m, 0.02, 0.01])),
                        color: Some(fg_colour(style::LRF)),
                    }],
                    ..Default::default()
                });
            }
        }
        let arm = self.header.uav_arm_length_m;
        let s = std::f64::consts::FRAC_1_SQRT_2;
        entities.push(SceneEntity {
            timestamp: ts,
            frame_id: frame_id::UAV.into(),
            id: frame_id::UAV.into(),
            frame_locked: true,
            cubes: [FRAC_PI_4, -FRAC_PI_4]
                .iter()
                .map(|&yaw| CubePrimitive {
                    pose: Some(Pose {
                        position: Some(fg_vec3(&[0.0, 0.0, 0.0])),
                        orientation: Some(fg_quat(&yaw_to_quaternion(yaw))),
                    }),
                    size: Some(fg_vec3(&[2.0 * arm, 0.02, 0.02])),
                    color: Some(fg_colour(style::TRUTH)),
                })
                .collect(),
            spheres: [[s, s], [s, -s], [-s, s], [-s, -s]]
                .iter()
                .map(|d| SpherePrimitive {
                    pose: Some(Pose {
                        position: Some(fg_vec3(&[arm * d[0], arm * d[1], 0.02])),
                        orientation: Some(fg_quat(&[0.0, 0.0, 0.0, 1.0])),
                    }),
                    size: Some(fg_vec3(&[0.6 * arm, 0.6 * arm, 0.01])),
                    color: Some(fg_colour([80, 80, 80, 160])),
                })
                .collect(),
            ..Default::default()
        });
        for (i, name) in self.header.estimators.iter().enumerate() {
            entities.push(SceneEntity {
                timestamp: ts,
                frame_id: frame_id::uav_est(name),
                id: frame_id::uav_est(name),
                frame_locked: true,
                spheres: vec![SpherePrimitive {
                    pose: Some(Pose {
                        position: Some(fg_vec3(&[0.0, 0.0, 0.0])),
                        orientation: Some(fg_quat(&[0.0, 0.0, 0.0, 1.0])),
                    }),
                    size: Some(fg_vec3(&[0.06, 0.06, 0.06])),
                    color: Some(fg_colour(style::estimator_colour(i))),
                }],
                ..Default::default()
            });
        }
        let msg = SceneUpdate {
            deletions: vec![],
            entities,
        };
        self.write_proto(self.ch.scene, 0, "SceneUpdate", &msg)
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

    /// `/tf/truth`: `world -> robot_<i>` and `world -> uav`.
    fn write_truth_tf(&mut self, frame: &TruthFrame) -> Result<(), RecordingError> {
        let t = frame.t_ns;
        let mut transforms: Vec<FrameTransform> = self
            .header
            .robots
            .iter()
            .zip(&frame.robots)
            .map(|(r, p)| {
                transform(
                    t,
                    frame_id::robot(r.id),
                    &[p.x_m, p.y_m, 0.0],
                    &yaw_to_quaternion(p.yaw_rad),
                )
            })
            .collect();
        transforms.push(transform(
            t,
            frame_id::UAV.into(),
            &frame.uav.position_m,
            &frame.uav.orientation_xyzw,
        ));
        self.write_proto(
            self.ch.tf_truth,
            t,
            "FrameTransforms",
            &FrameTransforms { transforms },
        )
    }

    fn write_triad_scene(&mut self, t_ns: i64) -> Result<(), RecordingError> {
        let ts = Some(timestamp(t_ns));
        let entity = match (&self.triad, &self.last_truth) {
            (Some(triad), Some(truth)) => {
                let points: Vec<Point3> = triad
                    .robots
                    .iter()
                    .map(|&id| {
                        let p = truth.robots[self.robot_index(id)];
                        Point3 {
                            x: p.x_m,
                            y: p.y_m,
                            z: 0.02,
                        }
                    })
                    .collect();
                let [a, b, c] = triad.robots;
                SceneEntity {
                    timestamp: ts,
                    frame_id: frame_id::WORLD.into(),
                    id: "triad".into(),
                    lines: vec![LinePrimitive {
                        r#type: line_primitive::Type::LineLoop as i32,
                        thickness: 0.02,
                        points: points.clone(),
                        color: Some(fg_colour(style::TRIAD)),
                        ..Default::default()
                    }],
                    texts: vec![TextPrimitive {
                        pose: Some(Pose {
                            position: Some(fg_vec3(&[
                                points.iter().map(|p| p.x).sum::<f64>() / 3.0,
                                points.iter().map(|p| p.y).sum::<f64>() / 3.0,
                                0.3,
                            ])),
                            orientation: Some(fg_quat(&[0.0, 0.0, 0.0, 1.0])),
                        }),
                        billboard: true,
                        font_size: 14.0,
                        scale_invariant: true,
                        color: Some(fg_colour(style::TRIAD)),
                        text: format!("f_{a}{b}{c} (#{})", triad.number),
                    }],
                    ..Default::default()
                }
            }
            _ => return Ok(()),
        };
        self.triad_drawn = self.triad;
        let msg = SceneUpdate {
            deletions: vec![],
            entities: vec![entity],
        };
        self.write_proto(self.ch.triad, t_ns, "SceneUpdate", &msg)
    }
}

fn mcap_io(path: &Path, e: mcap::McapError) -> RecordingError {
    match e {
        mcap::McapError::Io(source) => RecordingError::io(path, source),
        other => RecordingError::Mcap(other),
    }
}

fn transform(t_ns: i64, child: String, translation: &Vec3, rotation: &[f64; 4]) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(t_ns)),
        parent_frame_id: frame_id::WORLD.into(),
        child_frame_id: child,
        translation: Some(fg_vec3(translation)),
        rotation: Some(fg_quat(rotation)),
    }
}

fn pose2_fg(p: &Pose2) -> Pose {
    fg_pose(&Pose3::from_pose2(p, 0.0))
}

/// A 6x6 row-major covariance over (x, y, z, roll, pitch, yaw) from a planar (x, y, yaw) one.
fn planar_cov6(c: &[[f64; 3]; 3]) -> Vec<f64> {
    let mut out = vec![0.0; 36];
    let map = [0usize, 1, 5];
    for (i, &r) in map.iter().enumerate() {
        for (j, &k) in map.iter().enumerate() {
            out[r * 6 + k] = c[i][j];
        }
    }
    out
}

/// A 6x6 row-major covariance whose upper-left 3x3 block is `c` (the rest zero: unknown).
fn position_cov6(c: &[[f64; 3]; 3]) -> Vec<f64> {
    let mut out = vec![0.0; 36];
    for i in 0..3 {
        for j in 0..3 {
            out[i * 6 + j] = c[i][j];
        }
    }
    out
}

fn fg_log_level(l: LogLevel) -> i32 {
    match l {
        LogLevel::Debug => log::Level::Debug as i32,
        LogLevel::Info => log::Level::Info as i32,
        LogLevel::Warning => log::Level::Warning as i32,
        LogLevel::Error => log::Level::Error as i32,
    }
}

impl<W: Write + Seek> FrameSink for McapWriter<W> {
    fn write_truth(&mut self, frame: &TruthFrame) -> Result<(), RecordingError> {
        self.ensure_open()?;
        frame.validate(&self.header)?;
        let t = frame.t_ns;
        self.write_record(self.ch.truth_state, t, frame)?;
        if self.tf_views.due(t) {
            self.write_truth_tf(frame)?;
        }
        match &mut self.last_truth {
            Some(last) => last.clone_from(frame),
            None => self.last_truth = Some(frame.clone()),
        }
        if !self.truth_views.due(t) {
            return Ok(());
        }
        let poses = PosesInFrame {
            timestamp: Some(timestamp(t)),
            frame_id: frame_id::WORLD.into(),
            poses: frame.robots.iter().map(pose2_fg).collect(),
        };
        self.write_proto(self.ch.truth_robots, t, "PosesInFrame", &poses)?;
        let uav = PoseInFrame {
            timestamp: Some(timestamp(t)),
            frame_id: frame_id::WORLD.into(),
            pose: Some(fg_pose(&frame.uav)),
        };
        self.write_proto(self.ch.truth_uav, t, "PoseInFrame", &uav)
    }

    fn write_robot_estimate(&mut self, frame: &RobotEstimateFrame) -> Result<(), RecordingError> {
        self.ensure_open()?;
        frame.validate(&self.header)?;
        let t = frame.t_ns;
        let idx = self.robot_index(frame.robot_id);
        self.write_record(self.ch.robot_estimate, t, frame)?;
        if !self.robot_views[idx].due(t) {
            return Ok(());
        }
        let tf = FrameTransforms {
            transforms: vec![transform(
                t,
                frame_id::robot_est(frame.robot_id),
                &[frame.pose.x_m, frame.pose.y_m, 0.0],
                &yaw_to_quaternion(frame.pose.yaw_rad),
            )],
        };
        self.write_proto(self.ch.tf_robot_estimates, t, "FrameTransforms", &tf)?;
        let odo = Odometry {
            timestamp: Some(timestamp(t)),
            frame_id: frame_id::WORLD.into(),
            body_frame_id: frame_id::robot_est(frame.robot_id),
            pose: Some(pose2_fg(&frame.pose)),
            pose_covariance: planar_cov6(&frame.covariance),
            ..Default::default()
        };
        self.write_proto(self.ch.robot_odometry[idx], t, "Odometry", &odo)
    }

    fn write_laser_scan(&mut self, frame: &LaserScanFrame) -> Result<(), RecordingError> {
        self.ensure_open()?;
        frame.validate(&self.header)?;
        let t = frame.t_ns;
        let idx = self.robot_index(frame.robot_id);
        let n = frame.ranges_m.len();
        let end_angle = frame.start_angle_rad + frame.angle_step_rad * (n.max(1) - 1) as f64;
        let scan = LaserScan {
            timestamp: Some(timestamp(t)),
            frame_id: frame_id::WORLD.into(),
            pose: Some(fg_pose(&frame.world_from_sensor)),
            start_angle: frame.start_angle_rad,
            end_angle,
            ranges: frame.ranges_m.iter().map(|&r| f64::from(r)).collect(),
            intensities: vec![],
        };
        self.write_proto(self.ch.scan[idx], t, "LaserScan", &scan)?;
        let seen = self.scans_seen[idx];
        self.scans_seen[idx] = seen.wrapping_add(1);
        if self.config.point_cloud_every > 0 && seen.is_multiple_of(self.config.point_cloud_every) {
            // x, y and z = 0 in the scan plane: Foxglove reads a missing z as 0, Rerun's
            // importer drops a cloud without one.
            let mut data = Vec::with_capacity(12 * n);
            for (i, &r) in frame.ranges_m.iter().enumerate() {
                if r.is_finite() {
                    let a = frame.start_angle_rad + frame.angle_step_rad * i as f64;
                    let r = f64::from(r);
                    for v in [(r * a.cos()) as f32, (r * a.sin()) as f32, 0.0] {
                        data.extend_from_slice(&v.to_le_bytes());
                    }
                }
            }
            let field = |name: &str, offset: u32| PackedElementField {
                name: name.into(),
                offset,
                r#type: packed_element_field::NumericType::Float32 as i32,
            };
            let cloud = PointCloud {
                timestamp: Some(timestamp(t)),
                frame_id: frame_id::WORLD.into(),
                pose: Some(fg_pose(&frame.world_from_sensor)),
                point_stride: 12,
                fields: vec![field("x", 0), field("y", 4), field("z", 8)],
                data: data.into(),
            };
            self.write_proto(self.ch.scan_points[idx], t, "PointCloud", &cloud)?;
        }
        Ok(())
    }

    fn write_camera_range(&mut self, frame: &CameraRangeFrame) -> Result<(), RecordingError> {
        self.ensure_open()?;
        frame.validate(&self.header)?;
        let t = frame.t_ns;
        self.write_record(self.ch.camera_range, t, frame)?;
        let target = self
            .last_truth
            .as_ref()
            .map(|tr| tr.uav.position_m)
            .or(self.last_uav_estimate);
        let s = frame.station_m;
        let end = crate::geometry::camera_ray_end(&s, frame.range_m, target);
        let in_triad = self.triad.is_some_and(|tr| tr.robots.contains(&frame.robot_id));
        let colour: Color = fg_colour(if in_triad {
            style::RAY_IN_TRIAD
        } else {
            style::RAY_OTHER
        });
        let entity = SceneEntity {
            timestamp: Some(timestamp(t)),
            frame_id: frame_id::WORLD.into(),
            id: format!("ray/robot_{}", frame.robot_id),
            lifetime: Some(Duration::new(0, 500_000_000)),
            lines: vec![LinePrimitive {
                r#type: line_primitive::Type::LineStrip as i32,
                thickness: if in_triad { 0.012 } else { 0.006 },
                points: [s, end]
                    .iter()
                    .map(|p| Point3 {
                        x: p[0],
                        y: p[1],
                        z: p[2],
                    })
                    .collect(),
                color: Some(colour),
                ..Default::default()
            }],
            ..Default::default()
        };
        self.write_proto(
            self.ch.camera_rays,
            t,
            "SceneUpdate",
            &SceneUpdate {
                deletions: vec![],
                entities: vec![entity],
            },
        )
    }

    fn write_mrl_step(&mut self, frame: &MrlStepFrame) -> Result<(), RecordingError> {
        self.ensure_open()?;
        frame.validate(&self.header)?;
        let t = frame.t_ns;
        self.write_record(self.ch.mrl_step, t, frame)?;
        let active = self
            .header
            .estimators
            .iter()
            .position(|n| *n == self.header.active_estimator)
            .and_then(|i| frame.estimators.get(i));
        self.last_uav_estimate = active.and_then(|e| e.belief).map(|b| b.position_m);
        let triad_changed = frame.triad != self.triad;
        self.triad = frame.triad;
        let initialised = frame.estimators.iter().any(|e| e.belief.is_some());
        if initialised && self.mrl_views.due(t) {
            let transforms = frame
                .estimators
                .iter()
                .filter_map(|e| {
                    e.belief.map(|b| {
                        transform(
                            t,
                            frame_id::uav_est(&e.name),
                            &b.position_m,
                            &[0.0, 0.0, 0.0, 1.0],
                        )
                    })
                })
                .collect();
            self.write_proto(
                self.ch.tf_uav_estimates,
                t,
                "FrameTransforms",
                &FrameTransforms { transforms },
            )?;
            for (i, e) in frame.estimators.iter().enumerate() {
                let Some(b) = &e.belief else { continue };
                let mut velocity_covariance = vec![0.0; 36];
                for r in 0..3 {
                    for c in 0..3 {
                        velocity_covariance[r * 6 + c] = b.velocity_cov_m2ps2[r][c];
                    }
                }
                let odo = Odometry {
                    timestamp: Some(timestamp(t)),
                    frame_id: frame_id::WORLD.into(),
                    body_frame_id: frame_id::uav_est(&e.name),
                    pose: Some(fg_pose(&Pose3 {
                        position_m: b.position_m,
                        orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
                    })),
                    linear_velocity: Some(fg_vec3(&b.velocity_mps)),
                    angular_velocity: None,
                    pose_covariance: position_cov6(&b.position_cov_m2),
                    velocity_covariance,
                    metadata: vec![],
                };
                self.write_proto(self.ch.uav_odometry[i], t, "Odometry", &odo)?;
            }
            let mut entities = Vec::with_capacity(frame.estimators.len());
            for (i, e) in frame.estimators.iter().enumerate() {
                let Some(b) = &e.belief else { continue };
                // A covariance that is not one (round-off gone wrong) is simply not drawn.
                let Ok(ell) = covariance_ellipsoid(&b.position_cov_m2, style::COVARIANCE_SIGMAS) else {
                    continue;
                };
                let mut colour = style::estimator_colour(i);
                colour[3] = 90;
                entities.push(SceneEntity {
                    timestamp: Some(timestamp(t)),
                    frame_id: frame_id::WORLD.into(),
                    id: format!("cov/{}", e.name),
                    spheres: vec![SpherePrimitive {
                        pose: Some(Pose {
                            position: Some(fg_vec3(&b.position_m)),
                            orientation: Some(fg_quat(&ell.orientation_xyzw)),
                        }),
                        size: Some(fg_vec3(&ell.half_sizes_m.map(|h| 2.0 * h))),
                        color: Some(fg_colour(colour)),
                    }],
                    ..Default::default()
                });
            }
            self.write_proto(
                self.ch.uav_covariance,
                t,
                "SceneUpdate",
                &SceneUpdate {
                    deletions: vec![],
                    entities,
                },
            )?;
            self.write_triad_scene(t)?;
        } else if triad_changed && self.triad_drawn != self.triad {
            self.write_triad_scene(t)?;
        }
        Ok(())
    }

    fn write_mrl_inputs(&mut self, frame: &MrlInputsFrame) -> Result<(), RecordingError> {
        self.ensure_open()?;
        frame.validate(&self.header)?;
        self.write_record(self.ch.mrl_inputs, frame.t_ns, frame)
    }

    fn write_metrics(&mut self, frame: &MetricsFrame) -> Result<(), RecordingError> {
        self.ensure_open()?;
        frame.validate(&self.header)?;
        self.write_record(self.ch.metrics, frame.t_ns, frame)
    }

    fn write_formation(&mut self, frame: &FormationFrame) -> Result<(), RecordingError> {
        self.ensure_open()?;
        frame.validate(&self.header)?;
        let t = frame.t_ns;
        self.write_record(self.ch.formation, t, frame)?;
        let pose = PoseInFrame {
            timestamp: Some(timestamp(t)),
            frame_id: frame_id::WORLD.into(),
            pose: Some(pose2_fg(&Pose2 {
                x_m: frame.center_m[0],
                y_m: frame.center_m[1],
                yaw_rad: frame.heading_rad,
            })),
        };
        self.write_proto(self.ch.formation_center, t, "PoseInFrame", &pose)
    }

    fn write_solvability(&mut self, frame: &SolvabilitySliceFrame) -> Result<(), RecordingError> {
        self.ensure_open()?;
        frame.validate(&self.header)?;
        let t = frame.t_ns;
        let mut data = Vec::with_capacity(4 * frame.values.len());
        for v in &frame.values {
            data.extend_from_slice(&v.to_le_bytes());
        }
        let grid = Grid {
            timestamp: Some(timestamp(t)),
            frame_id: frame_id::WORLD.into(),
            pose: Some(fg_pose(&Pose3 {
                position_m: [frame.origin_m[0], frame.origin_m[1], frame.z_m],
                orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            })),
            column_count: frame.columns,
            cell_size: Some(Vector2 {
                x: frame.cell_size_m,
                y: frame.cell_size_m,
            }),
            row_stride: 4 * frame.columns,
            cell_stride: 4,
            fields: vec![PackedElementField {
                name: "solvability".into(),
                offset: 0,
                r#type: packed_element_field::NumericType::Float32 as i32,
            }],
            data: data.into(),
        };
        self.write_proto(self.ch.solvability, t, "Grid", &grid)
    }

    fn write_event(&mut self, event: &LogEvent) -> Result<(), RecordingError> {
        self.ensure_open()?;
        event.validate(&self.header)?;
        let msg = Log {
            timestamp: Some(timestamp(event.t_ns)),
            level: fg_log_level(event.level),
            message: event.text.clone(),
            name: event.source.clone(),
            file: String::new(),
            line: 0,
        };
        self.write_proto(self.ch.log, event.t_ns, "Log", &msg)
    }

    fn finish(&mut self) -> Result<(), RecordingError> {
        if self.writer.is_none() {
            return Ok(());
        }
        for group in ChunkGroup::ALL {
            self.write_group(group)?;
        }
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        writer.finish().map_err(|e| mcap_io(&self.path, e))?;
        let mut inner = writer.into_inner();
        inner.flush().map_err(|e| RecordingError::io(&self.path, e))?;
        self.inner = Some(inner);
        Ok(())
    }
}
