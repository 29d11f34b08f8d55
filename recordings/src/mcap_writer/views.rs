//! The derived Foxglove views: the static scene, the true transforms, the triad's drawing and
//! the conversions they share.

use std::f64::consts::FRAC_PI_4;
use std::io::{Seek, Write};

use crate::RecordingError;
use crate::codec::{fg_pose, fg_quat, fg_vec3, frame_id, timestamp};
use crate::frames::{LogLevel, Pose2, Pose3, TruthFrame, Vec3};
use crate::geometry::{wall_box, yaw_to_quaternion};
use crate::style::{self, fg_colour};
use foxglove::schemas::{
    CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose,
    SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, line_primitive, log,
};

use super::McapWriter;

impl<W: Write + Seek> McapWriter<W> {
    pub(super) fn write_static_scene(&mut self) -> Result<(), RecordingError> {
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

    /// `/tf/truth`: `world -> robot_<i>` and `world -> uav`.
    pub(super) fn write_truth_tf(&mut self, frame: &TruthFrame) -> Result<(), RecordingError> {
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

    pub(super) fn write_triad_scene(&mut self, t_ns: i64) -> Result<(), RecordingError> {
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

pub(super) fn transform(t_ns: i64, child: String, translation: &Vec3, rotation: &[f64; 4]) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(t_ns)),
        parent_frame_id: frame_id::WORLD.into(),
        child_frame_id: child,
        translation: Some(fg_vec3(translation)),
        rotation: Some(fg_quat(rotation)),
    }
}

pub(super) fn pose2_fg(p: &Pose2) -> Pose {
    fg_pose(&Pose3::from_pose2(p, 0.0))
}

/// A 6x6 row-major covariance over (x, y, z, roll, pitch, yaw) from a planar (x, y, yaw) one.
pub(super) fn planar_cov6(c: &[[f64; 3]; 3]) -> Vec<f64> {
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
pub(super) fn position_cov6(c: &[[f64; 3]; 3]) -> Vec<f64> {
    let mut out = vec![0.0; 36];
    for i in 0..3 {
        for j in 0..3 {
            out[i * 6 + j] = c[i][j];
        }
    }
    out
}

pub(super) fn fg_log_level(l: LogLevel) -> i32 {
    match l {
        LogLevel::Debug => log::Level::Debug as i32,
        LogLevel::Info => log::Level::Info as i32,
        LogLevel::Warning => log::Level::Warning as i32,
        LogLevel::Error => log::Level::Error as i32,
    }
}
