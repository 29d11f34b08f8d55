//! The world-file format of `mrl`: one TOML file describes a whole simulation run (floor,
//! walls, robots, quadrotor, sensors, estimators, recording). [`World::from_file`] parses it
//! with serde, rejects unknown keys, checks every value and reports the first problem as one
//! [`WorldError`] line `FILE:LINE:COLUMN: FIELD.PATH: MESSAGE` (paths: see [`FieldPath`]).
//!
//! The shipped worlds are the `*.toml` files of `worlds/`, the directory above this crate's.
//! This crate only reads and checks files: it builds no simulation (that is `sim`) and maps
//! onto the math crates' own parameter types where they exist.

mod check;
mod document;
mod error;
mod field_path;
mod floor;
mod formation;
mod formation_control;
mod localization;
mod overrides;
mod path;
mod quadrotor;
mod recording;
mod robot;
mod sensors;
mod source;
mod sweep;
mod walls;
mod wheel_contact;
mod world;

pub use ::localization::formation::{ControlMode, FormationControllerConfig, HeadingRule};
pub use ::localization::triad::TriadPolicy;
pub use error::{Location, WorldError};
pub use field_path::{FieldPath, Segment};
pub use floor::{Floor, FrictionPatch, MU_MAX};
pub use formation::{FormationSpec, MIN_RELATIVE_HEIGHT, THESIS_SIDES_M};
pub use formation_control::{DEFAULT_FORMATION_RATE_HZ, FormationControl};
pub use localization::{Estimator, Localization, MAX_SIGMA_R, MRL_POSE_HISTORY_LEN};
pub use overrides::Override;
pub use path::{MAX_ANGLE_RAD, MAX_EXTENT_M, MAX_PATH_SPEED_MPS, MAX_YAW_RATE_RAD_S, MIN_PATH_SIZE_M};
pub use quadrotor::{Feedback, Pose3, QuadrotorSpec};
pub use recording::Recording;
pub use robot::{Chassis, PATH_START_TOLERANCE_M, PathFrame, Pose2, RobotSpec, THESIS_ROBOT_SPEED_MPS};
pub use sensors::{CameraSensor, EncoderSensor, LrfSensor, MAX_LRF_BEAMS, Sensors};
pub use source::{MAX_FILE_BYTES, read_file};
pub use sweep::{
    Axis, Bound, Claim, Compare, DEFAULT_CONFIDENCE, Expectation, MAX_SWEEP_RUNS, Operand, Sweep, SweepValue,
};
pub use walls::{
    Corridor, DEFAULT_WALL_HEIGHT_M, DEFAULT_WALL_THICKNESS_M, MAX_CORRIDOR_TURN_DEG, Wall, WallSegment,
};
pub use wheel_contact::{DEFAULT_CORRELATION_LENGTH_M, DEFAULT_RADIUS_SIGMA, MAX_RADIUS_SIGMA, WheelContact};
pub use world::{MAX_ROBOTS, MAX_WALLS, PATH_CHECK_STEP_S, PHYSICS_STEPS_S, World, WorldSettings};

/// Directory of the shipped world files (`worlds/`, the parent of this crate's directory,
/// absolute, fixed at build time).
pub fn worlds_dir() -> &'static std::path::Path {
    let format_crate = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    format_crate.parent().unwrap_or(format_crate)
}

/// File names of the shipped worlds, in [`worlds_dir`].
pub const SHIPPED_WORLDS: [&str; 11] = [
    "straight_drive.toml",
    "slip_patch.toml",
    "umb_calibration.toml",
    "hover.toml",
    "quad_circle.toml",
    "linear_five.toml",
    "circle_moving.toml",
    "corridor_turn.toml",
    "rt_circle.toml",
    "rt_square.toml",
    "rt_square_lrf.toml",
];

/// Full path of a shipped world file, e.g. `shipped_world_path("hover.toml")`.
pub fn shipped_world_path(file_name: &str) -> std::path::PathBuf {
    worlds_dir().join(file_name)
}

/// The types most users need.
pub mod prelude {
    pub use crate::{Pose2, RobotSpec, WallSegment, World, WorldError};
}
