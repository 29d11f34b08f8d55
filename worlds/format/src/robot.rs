//! `[[robot]]`: one omnidirectional ground robot (OWMR): start pose, nominal geometry, true
//! deviations, drive train, encoder, chassis and reference path.

use robots::{
    EncoderParams, MotorParams, Odometry, OmniGeometry, OmniKinematics, PathSpec, PidGains, UmbCorrection,
    WheelDeviations,
};
use serde::Deserialize;

use crate::check::{self, Check};
use crate::field_path::FieldPath;
use crate::wheel_contact::WheelContact;

/// Robot speed of the thesis' experiments [m/s] (Sec. 4.1 PID test and Sec. 10.1).
pub const THESIS_ROBOT_SPEED_MPS: f64 = 0.1;

/// A planar pose in the world frame, TOML `{ x_m = 0.0, y_m = 0.0, yaw_rad = 0.0 }`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose2 {
    /// x \[m\].
    pub x_m: f64,
    /// y \[m\].
    pub y_m: f64,
    /// Heading about z \[rad\]. Default 0.
    #[serde(default)]
    pub yaw_rad: f64,
}

impl Pose2 {
    pub(crate) fn validate(&self, path: &FieldPath) -> Check {
        crate::path::within_extent(&path.key("x_m"), self.x_m)?;
        crate::path::within_extent(&path.key("y_m"), self.y_m)?;
        crate::path::angle(&path.key("yaw_rad"), self.yaw_rad)
    }

    /// Distance between the positions of two poses \[m\].
    pub fn distance_m(&self, other: &Pose2) -> f64 {
        (self.x_m - other.x_m).hypot(self.y_m - other.y_m)
    }
}

/// `[robot.chassis]`: the rigid body the wheels are attached to, a vertical cylinder.
///
/// The thesis gives no masses or sizes; the defaults are chosen for a "mini worker"-sized
/// robot (Fig. 4.2b) carrying an upward camera.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Chassis {
    /// Total mass including wheels \[kg\]. Default 2.0.
    pub mass_kg: f64,
    /// Radius of the footprint cylinder \[m\]; also the collision radius for start-pose checks.
    /// Default 0.2 (wheel arms of 0.15 m plus the wheels).
    pub radius_m: f64,
    /// Height of the body above the floor \[m\]. Default 0.12.
    pub height_m: f64,
}

impl Default for Chassis {
    fn default() -> Self {
        Self {
            mass_kg: 2.0,
            radius_m: 0.2,
            height_m: 0.12,
        }
    }
}

impl Chassis {
    fn validate(&self, path: &FieldPath) -> Check {
        check::positive(&path.key("mass_kg"), self.mass_kg)?;
        check::positive(&path.key("radius_m"), self.radius_m)?;
        check::positive(&path.key("height_m"), self.height_m)
    }
}

/// How the positions and heading of a robot's `path` are meant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PathFrame {
    /// `"start"` (default): positions are offsets from the robot's start position (along the
    /// world axes, not rotated) and headings are relative to its start yaw. One path then moves
    /// a whole formation rigidly, e.g. from `[robot_defaults]`.
    #[default]
    Start,
    /// `"world"`: positions and headings are absolute, world frame.
    World,
}

/// `[[robot]]`: one ground robot.
///
/// ```toml
/// [[robot]]
/// id = 1
/// pose = { x_m = 0.0, y_m = 0.0, yaw_rad = 0.0 }   # or from [formation] for ids 1-3
/// path = { kind = "line", start = [0.0, 0.0, 0.0], direction = [0.0, 1.0, 0.0], speed_mps = 0.1 }
/// [robot.deviations]
/// diameter_factor = [1.01378, 1.01060, 1.00719]
/// arm_factor = [1.00056, 0.99883, 0.99605]
/// ```
///
/// Every sub-table takes its defaults key by key (the `robots` crate's defaults): an absent
/// sub-table is its defaults whole, a written one has the defaults of the keys it omits. Only
/// `motor`'s `torque_constant_nm_per_a` and `back_emf_v_s_per_rad` must be written together
/// (one constant in SI units, checked when the file is read).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Robot number, 1-based as in the thesis (`OWMR_1`, ...): its position in the file (the
    /// first `[[robot]]` has id 1), so that triad numbers and `[formation]` mean the same robot.
    pub id: u32,
    /// Start pose as written; `None` when `[formation]` places this robot (ids 1-3).
    #[serde(default)]
    pub pose: Option<Pose2>,
    /// Resolved start pose: `pose`, or the `[formation]` placement. Set by
    /// [`crate::World::from_str`]; not a key of the file.
    #[serde(skip)]
    pub start_pose: Pose2,
    /// Nominal wheel geometry, what the robot's own software believes (Eq. 4.8).
    #[serde(default)]
    pub geometry: OmniGeometry,
    /// True deviations of the physical robot from `geometry` (UMB errors). Default: the
    /// Table 4.1 factors, the thesis' measured robot.
    #[serde(default)]
    pub deviations: WheelDeviations,
    /// The UMB correction the robot's odometry applies (Eq. 4.18-4.20). Default Table 4.1, i.e.
    /// a robot calibrated for the default `deviations`; write `c_umb = [1.0, 1.0, 1.0]`,
    /// `e_b = [1.0, 1.0, 1.0]` for an uncalibrated one.
    #[serde(default)]
    pub umb_correction: UmbCorrection,
    /// DC motor of each wheel.
    #[serde(default)]
    pub motor: MotorParams,
    /// Wheel-speed PID gains of the 100 Hz loop (Fig. 4.4).
    #[serde(default)]
    pub pid: PidGains,
    /// Wheel encoders: resolution `C_e` and gear ratio `n` (Eq. 4.3).
    #[serde(default)]
    pub encoder: EncoderParams,
    /// The body.
    #[serde(default)]
    pub chassis: Chassis,
    /// `[robot.wheel_contact]`: the wandering effective rolling radius of each wheel that the
    /// encoders do not see. Default off.
    #[serde(default)]
    pub wheel_contact: WheelContact,
    /// Reference path, with its speed (`speed_mps`). Default: hold the start pose.
    #[serde(default = "hold_here")]
    pub path: PathSpec,
    /// How `path` is meant. Default `"start"`.
    #[serde(default)]
    pub path_frame: PathFrame,
    /// Whether this robot fuses its LRF scans (a "worker" robot with SLAM, Fig. 4.2a) when
    /// `[sensors.lrf]` is enabled; `false` reproduces the thesis' robots without SLAM
    /// ("mini worker", odometry only). Default true.
    #[serde(default = "yes")]
    pub lrf: bool,
}

fn yes() -> bool {
    true
}

fn hold_here() -> PathSpec {
    PathSpec::Hold {
        position: [0.0; 3],
        heading_rad: 0.0,
    }
}

/// `path` moved by `(dx, dy)` and turned by `dyaw` (heading only, positions are not rotated).
pub(crate) fn offset_path(path: &PathSpec, dx: f64, dy: f64, dyaw: f64) -> PathSpec {
    let shift = |p: [f64; 3]| [p[0] + dx, p[1] + dy, p[2]];
    let mut out = path.clone();
    match &mut out {
        PathSpec::Hold {
            position,
            heading_rad,
        } => {
            *position = shift(*position);
            *heading_rad += dyaw;
        }
        PathSpec::Line {
            start,
            end,
            heading_rad,
            ..
        } => {
            *start = shift(*start);
            *end = end.map(shift);
            *heading_rad += dyaw;
        }
        PathSpec::Circle {
            center, heading_rad, ..
        } => {
            *center = shift(*center);
            *heading_rad += dyaw;
        }
        PathSpec::SquareSwipe {
            corner, heading_rad, ..
        } => {
            *corner = shift(*corner);
            *heading_rad += dyaw;
        }
        PathSpec::Waypoints {
            points, heading_rad, ..
        } => {
            for p in points.iter_mut() {
                *p = shift(*p);
            }
            *heading_rad += dyaw;
        }
    }
    out
}

/// Largest distance \[m\] between a robot's start position and the start of its path.
pub const PATH_START_TOLERANCE_M: f64 = 1e-6;

impl RobotSpec {
    /// The reference path in the world frame (applies `path_frame` to `start_pose`).
    pub fn world_path(&self) -> PathSpec {
        match self.path_frame {
            PathFrame::World => self.path.clone(),
            PathFrame::Start => offset_path(
                &self.path,
                self.start_pose.x_m,
                self.start_pose.y_m,
                self.start_pose.yaw_rad,
            ),
        }
    }

    /// Checks the robot's own values (not its relations to others); `duration_s` is the world's.
    pub(crate) fn validate(&self, path: &FieldPath, duration_s: f64) -> Check {
        if self.id == 0 {
            return Err(check::out_of_range(
                path.key("id"),
                "robot ids are 1-based (OWMR_1, OWMR_2, ...), got 0",
            ));
        }
        if let Some(pose) = &self.pose {
            pose.validate(&path.key("pose"))?;
        }
        let robots_check = |key: &str, result: Result<(), robots::RobotsError>| {
            result.map_err(|e| check::from_robots(&path.key(key), e))
        };
        robots_check("geometry", self.geometry.validate())?;
        robots_check("deviations", self.deviations.validate())?;
        robots_check("umb_correction", self.umb_correction.validate())?;
        robots_check("motor", self.motor.validate())?;
        robots_check("pid", self.pid.validate())?;
        robots_check("encoder", self.encoder.validate())?;
        // The simulator also builds the true robot (nominal geometry with the deviations) and
        // the odometry's calibrated kinematics (with the UMB correction); each must be
        // invertible, which the nominal geometry alone does not guarantee.
        let singular = |key: &str, what: &str, result: Result<(), robots::RobotsError>| {
            result.map_err(|e| match e {
                robots::RobotsError::SingularGeometry { det } => check::inconsistent(
                    path.key(key),
                    format!("{what} (the geometry with these factors) has a singular wheel matrix, |det| = {det:e}"),
                ),
                other => check::from_robots(&path.key(key), other),
            })
        };
        singular(
            "deviations",
            "the true robot",
            OmniKinematics::with_deviations(&self.geometry, &self.deviations).map(|_| ()),
        )?;
        singular(
            "umb_correction",
            "the kinematics the odometry uses",
            Odometry::new(&self.geometry, &self.encoder, &self.umb_correction).map(|_| ()),
        )?;
        self.chassis.validate(&path.key("chassis"))?;
        self.wheel_contact.validate(&path.key("wheel_contact"))?;
        crate::path::validate_path(&path.key("path"), &self.path, duration_s)
    }

    /// Checks that the path starts where the robot starts (after `start_pose` is resolved).
    pub(crate) fn validate_path_start(&self, path: &FieldPath) -> Check {
        let p = self.world_path().start_position();
        let gap = (p[0] - self.start_pose.x_m).hypot(p[1] - self.start_pose.y_m);
        if gap > PATH_START_TOLERANCE_M {
            let frame = match self.path_frame {
                PathFrame::Start => "as an offset from the start (path_frame = \"start\")",
                PathFrame::World => "in the world frame (path_frame = \"world\")",
            };
            return Err(check::inconsistent(
                path.key("path"),
                format!(
                    "the path starts at ({:.6}, {:.6}) m, {gap:.6} m from the robot's start \
                     ({:.6}, {:.6}) m; its first point is read {frame}",
                    p[0], p[1], self.start_pose.x_m, self.start_pose.y_m
                ),
            ));
        }
        Ok(())
    }
}
