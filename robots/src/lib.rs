//! Robot models and controllers as plain math, no physics engine: omni-robot (OWMR) kinematics,
//! encoders, odometry with UMB correction, wheel PID and DC motor, the robot's own 100 Hz loop
//! (odometry, EKF, path follower, PIDs), UMB calibration, the quadrotor and its cascaded
//! controller, and the reference paths (thesis Ch. 4.1, App. B).

mod check;
mod drive;
mod encoder;
mod error;
mod kinematics;
mod motor;
mod odometry;
mod path;
mod pid;
pub mod quadrotor;
pub mod robot_ekf;
mod robot_loop;
pub mod scan_match;
mod segment_script;
mod umb;
pub mod units;

pub use drive::WheelSpeedLoop;
pub use encoder::{Encoder, EncoderParams};
pub use error::RobotsError;
pub use kinematics::{
    OmniGeometry, OmniKinematics, WheelDeviations, integrate_body_increment, local_from_world, rotation_b,
    world_from_local,
};
pub use motor::{DcMotor, MotorParams};
pub use odometry::{Odometry, OdometryNoise, UmbCorrection, counts_vector};
pub use path::{PathSample, PathSpec, ReferencePath};
pub use pid::{Pid, PidGains};
pub use quadrotor::{
    Mixer, QuadrotorCommand, QuadrotorController, QuadrotorGains, QuadrotorParams, QuadrotorSetpoint,
    QuadrotorState, RotorLag,
};
pub use robot_loop::{
    ContactNoise, HEADING_GAIN_PER_S, POSITION_GAIN_PER_S, Reference, RobotLoop, RobotLoopConfig,
    RobotLoopOutput,
};
pub use segment_script::SegmentScript;
pub use umb::{
    UmbCalibration, UmbMeasurements, UmbRun, UmbSegment, Umbmark, calibrate_umb, drive_segments,
    umbmark_differential,
};
pub use units::{GRAVITY_MPS2, NS_PER_S, ns_from_s, s_from_ns, wrap_angle};

/// The types most users need.
pub mod prelude {
    pub use crate::{
        DcMotor, Encoder, EncoderParams, GRAVITY_MPS2, Mixer, MotorParams, Odometry, OdometryNoise,
        OmniGeometry, OmniKinematics, PathSample, PathSpec, Pid, PidGains, QuadrotorController,
        QuadrotorGains, QuadrotorParams, QuadrotorSetpoint, QuadrotorState, Reference, ReferencePath,
        RobotLoop, RobotLoopConfig, RobotsError, RotorLag, UmbCorrection, WheelDeviations, WheelSpeedLoop,
        calibrate_umb,
    };
}
