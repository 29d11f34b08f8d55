//! [`FrameSink`] for [`McapWriter`]: each frame to its exact record and its Foxglove views.

use std::io::{Seek, Write};

use crate::RecordingError;
use crate::codec::{fg_pose, fg_quat, fg_vec3, frame_id, timestamp};
use crate::frames::{
    CameraRangeFrame, FormationFrame, Frame, LaserScanFrame, LogEvent, MetricsFrame, MrlInputsFrame,
    MrlStepFrame, Pose2, Pose3, RobotEstimateFrame, SolvabilitySliceFrame, TruthFrame,
};
use crate::geometry::{covariance_ellipsoid, mat3_from_na, vec3_from_na, yaw_to_quaternion};
use crate::sink::FrameSink;
use crate::style::{self, fg_colour};
use foxglove::schemas::{
    Color, Duration, FrameTransforms, Grid, LaserScan, LinePrimitive, Log, Odometry, PackedElementField,
    Point3, PointCloud, Pose, PoseInFrame, PosesInFrame, SceneEntity, SceneUpdate, SpherePrimitive, Vector2,
    line_primitive, packed_element_field,
};

use super::views::{fg_log_level, planar_cov6, pose2_fg, position_cov6, transform};
use super::{ChunkGroup, McapWriter, mcap_io};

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
        self.last_uav_estimate = active.and_then(|e| e.belief).map(|b| vec3_from_na(&b.position));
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
                            &vec3_from_na(&b.position),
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
                        velocity_covariance[r * 6 + c] = b.velocity_cov[(r, c)];
                    }
                }
                let odo = Odometry {
                    timestamp: Some(timestamp(t)),
                    frame_id: frame_id::WORLD.into(),
                    body_frame_id: frame_id::uav_est(&e.name),
                    pose: Some(fg_pose(&Pose3 {
                        position_m: vec3_from_na(&b.position),
                        orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
                    })),
                    linear_velocity: Some(fg_vec3(&vec3_from_na(&b.velocity))),
                    angular_velocity: None,
                    pose_covariance: position_cov6(&mat3_from_na(&b.position_cov)),
                    velocity_covariance,
                    metadata: vec![],
                };
                self.write_proto(self.ch.uav_odometry[i], t, "Odometry", &odo)?;
            }
            let mut entities = Vec::with_capacity(frame.estimators.len());
            for (i, e) in frame.estimators.iter().enumerate() {
                let Some(b) = &e.belief else { continue };
                // A covariance that is not one (round-off gone wrong) is simply not drawn.
                let Ok(ell) = covariance_ellipsoid(&mat3_from_na(&b.position_cov), style::COVARIANCE_SIGMAS)
                else {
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
                            position: Some(fg_vec3(&vec3_from_na(&b.position))),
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
