//! The channels (registered once, ids kept) and the writing of messages into their groups' chunks.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use crate::RecordingError;
use crate::codec::{self, PROTOBUF_ENCODING, topic};
use crate::frames::{
    CameraRangeFrame, FormationFrame, MetricsFrame, MrlInputsFrame, MrlStepFrame, RobotEstimateFrame,
    RunHeader, TruthFrame,
};
use crate::records::{self, Record};
use foxglove::Encode;
use foxglove::schemas::{
    FrameTransforms, Grid, LaserScan, Log, Odometry, PointCloud, PoseInFrame, PosesInFrame, SceneUpdate,
};

use super::{ChunkGroup, McapWriter, mcap_io};

/// A group's messages waiting for their chunk: their bytes end to end, and each message's
/// header with the end of its bytes.
#[derive(Debug, Default)]
pub(super) struct PendingChunk {
    pub(super) bytes: Vec<u8>,
    pub(super) messages: Vec<(mcap::records::MessageHeader, usize)>,
}

/// Channel ids, in the order they are registered.
#[derive(Debug, Default)]
pub(super) struct Channels {
    pub(super) header: u16,
    pub(super) truth_state: u16,
    pub(super) tf_truth: u16,
    pub(super) truth_robots: u16,
    pub(super) truth_uav: u16,
    pub(super) robot_estimate: u16,
    pub(super) tf_robot_estimates: u16,
    pub(super) robot_odometry: Vec<u16>,
    pub(super) scan: Vec<u16>,
    pub(super) scan_points: Vec<u16>,
    pub(super) camera_range: u16,
    pub(super) camera_rays: u16,
    pub(super) mrl_step: u16,
    pub(super) mrl_inputs: u16,
    pub(super) tf_uav_estimates: u16,
    pub(super) uav_odometry: Vec<u16>,
    pub(super) uav_covariance: u16,
    pub(super) triad: u16,
    pub(super) metrics: u16,
    pub(super) formation: u16,
    pub(super) formation_center: u16,
    pub(super) solvability: u16,
    pub(super) scene: u16,
    pub(super) log: u16,
}

impl<W: Write + Seek> McapWriter<W> {
    pub(super) fn register_channels(&mut self) -> Result<(), RecordingError> {
        let robot_ids: Vec<u32> = self.header.robots.iter().map(|r| r.id).collect();
        let estimators = self.header.estimators.clone();
        let meta = BTreeMap::from([("format_version".to_string(), codec::FORMAT_VERSION.to_string())]);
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
            let m = BTreeMap::from([("robot_id".to_string(), id.to_string())]);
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
            let m = BTreeMap::from([("estimator".to_string(), name.clone())]);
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

    pub(super) fn set_group(&mut self, channel: u16, topic: &str) {
        let i = usize::from(channel);
        if self.group_of.len() <= i {
            self.group_of.resize(i + 1, ChunkGroup::Views);
        }
        self.group_of[i] = ChunkGroup::of_topic(topic);
    }

    /// A channel of exact records `T`: protobuf, schema `T::SCHEMA` of
    /// [`records::FILE_DESCRIPTOR_SET`].
    pub(super) fn record_channel<T: Record>(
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

    pub(super) fn proto_channel<T: Encode>(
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
    pub(super) fn write_raw(&mut self, channel: u16, t_ns: i64) -> Result<(), RecordingError> {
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
    pub(super) fn write_group(&mut self, group: ChunkGroup) -> Result<(), RecordingError> {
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

    pub(super) fn write_record<T: Record>(
        &mut self,
        channel: u16,
        t_ns: i64,
        frame: &T,
    ) -> Result<(), RecordingError> {
        frame.encode_into(&mut self.scratch, &mut self.buf);
        self.write_raw(channel, t_ns)
    }

    pub(super) fn write_proto<T: Encode>(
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
}
