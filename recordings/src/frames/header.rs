//! What a run is: the run header and the bodies, walls and floor patches it describes.

use super::Vec3;
use crate::RecordingError;

/// A planar pose (a ground robot): position in the world x-y plane and heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose2 {
    /// x, m.
    pub x_m: f64,
    /// y, m.
    pub y_m: f64,
    /// Heading about +z, counter-clockwise from +x, rad.
    pub yaw_rad: f64,
}

/// A 3D pose `world_from_body`: the body's origin in the world and its orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose3 {
    /// Position of the body origin, m.
    pub position_m: Vec3,
    /// Unit quaternion `[x, y, z, w]` rotating body vectors into the world.
    pub orientation_xyzw: [f64; 4],
}

impl Pose3 {
    /// The identity pose.
    pub const IDENTITY: Self = Self {
        position_m: [0.0; 3],
        orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
    };

    /// A planar pose lifted to height `z_m` (rotation about +z only).
    pub fn from_pose2(pose: &Pose2, z_m: f64) -> Self {
        let half = 0.5 * pose.yaw_rad;
        Self {
            position_m: [pose.x_m, pose.y_m, z_m],
            orientation_xyzw: [0.0, 0.0, half.sin(), half.cos()],
        }
    }
}

/// A ground robot as the recording draws it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotInfo {
    /// 1-based robot id.
    pub id: u32,
    /// Radius of the chassis, m.
    pub radius_m: f64,
    /// Height of the chassis, m (the body is drawn from z = 0 to this height).
    pub height_m: f64,
}

/// A straight wall segment from `start_m` to `end_m` on the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallInfo {
    /// One end of the wall's centre line, world x-y, m.
    pub start_m: [f64; 2],
    /// The other end, m.
    pub end_m: [f64; 2],
    /// Thickness, m.
    pub thickness_m: f64,
    /// Height, m (from z = 0).
    pub height_m: f64,
}

/// An axis-aligned floor rectangle with its own friction coefficient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorPatchInfo {
    /// Lower-left corner, world x-y, m.
    pub min_m: [f64; 2],
    /// Upper-right corner, m.
    pub max_m: [f64; 2],
    /// Coulomb friction coefficient of the patch.
    pub mu: f64,
}

/// What a run is: written once, first, at `t_ns = 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunHeader {
    /// Name of the world file's world.
    pub world_name: String,
    /// The world's RNG seed.
    pub seed: u64,
    /// The robots, in the order of [`TruthFrame::robots`](crate::frames::TruthFrame::robots).
    pub robots: Vec<RobotInfo>,
    /// The walls.
    pub walls: Vec<WallInfo>,
    /// Low-friction floor patches.
    pub floor_patches: Vec<FloorPatchInfo>,
    /// Arm length of the quadrotor (centre to rotor), m, for drawing.
    pub uav_arm_length_m: f64,
    /// Names of the MRL estimators run side by side, in the order of
    /// [`MrlStepFrame::estimators`](crate::frames::MrlStepFrame::estimators) ("ekf", "pf", "range_ekf").
    pub estimators: Vec<String>,
    /// The estimator whose output drives the controllers (one of `estimators`).
    pub active_estimator: String,
    /// The resolved settings of the run (world file after defaults), as a JSON document.
    pub settings_json: String,
}

impl RunHeader {
    /// Checks ids, names, finiteness and that `settings_json` is JSON.
    pub fn validate(&self) -> Result<(), RecordingError> {
        let bad = |reason: String| RecordingError::InvalidHeader { reason };
        for (i, r) in self.robots.iter().enumerate() {
            if r.id == 0 {
                return Err(bad(format!("robots[{i}].id is 0 (ids are 1-based)")));
            }
            if self.robots[..i].iter().any(|o| o.id == r.id) {
                return Err(bad(format!("robot id {} appears twice", r.id)));
            }
            if !(r.radius_m.is_finite() && r.radius_m > 0.0 && r.height_m.is_finite() && r.height_m > 0.0) {
                return Err(bad(format!(
                    "robots[{i}] needs a finite positive radius_m and height_m"
                )));
            }
        }
        for (i, w) in self.walls.iter().enumerate() {
            let v = [
                w.start_m[0],
                w.start_m[1],
                w.end_m[0],
                w.end_m[1],
                w.thickness_m,
                w.height_m,
            ];
            if !v.iter().all(|x| x.is_finite()) || w.thickness_m <= 0.0 || w.height_m <= 0.0 {
                return Err(bad(format!(
                    "walls[{i}] needs finite ends and positive thickness and height"
                )));
            }
        }
        for (i, p) in self.floor_patches.iter().enumerate() {
            let v = [p.min_m[0], p.min_m[1], p.max_m[0], p.max_m[1], p.mu];
            if !v.iter().all(|x| x.is_finite()) || p.max_m[0] < p.min_m[0] || p.max_m[1] < p.min_m[1] {
                return Err(bad(format!(
                    "floor_patches[{i}] needs finite values and min_m <= max_m"
                )));
            }
        }
        if !(self.uav_arm_length_m.is_finite() && self.uav_arm_length_m > 0.0) {
            return Err(bad("uav_arm_length_m must be finite and positive".into()));
        }
        for (i, name) in self.estimators.iter().enumerate() {
            if name.is_empty()
                || !name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                return Err(bad(format!(
                    "estimator name {name:?} must be non-empty [A-Za-z0-9_-]"
                )));
            }
            if self.estimators[..i].contains(name) {
                return Err(bad(format!("estimator {name:?} appears twice")));
            }
        }
        if !self.estimators.is_empty() && !self.estimators.contains(&self.active_estimator) {
            return Err(bad(format!(
                "active_estimator {:?} is not one of {:?}",
                self.active_estimator, self.estimators
            )));
        }
        serde_json::from_str::<serde_json::Value>(&self.settings_json)
            .map_err(|e| bad(format!("settings_json is not JSON: {e}")))?;
        Ok(())
    }
}
