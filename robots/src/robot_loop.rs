//! The OWMR's own 100 Hz loop (Fig. 4.4) as plain code: encoder counts in, motor voltages out.
//!
//! Each tick integrates the counts into odometry, predicts the robot EKF (Eq. 4.24-4.25), follows
//! the reference on the EKF's pose (the robot's belief, not the truth) and runs the wheel-speed
//! PIDs on the nominal geometry ([`WheelSpeedLoop`]). The encoders, their noise and the motors
//! are the plant's; the same loop would run on a real robot.

use nalgebra::{Matrix3, Vector3};

use crate::robot_ekf::{OdometryInput, OdometryModel, RobotEkf, RobotEkfConfig};
use crate::{
    EncoderParams, Odometry, OmniGeometry, PathSample, PathSpec, PidGains, ReferencePath, RobotsError,
    SegmentScript, UmbCorrection, WheelSpeedLoop, counts_vector, wrap_angle,
};

/// Gain of the path follower on the position error (1/s).
pub const POSITION_GAIN_PER_S: f64 = 1.0;
/// Gain of the path follower on the heading error (1/s).
pub const HEADING_GAIN_PER_S: f64 = 1.0;

/// What the robot follows.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// A path of the world file (boxed: it is much larger than a script).
    Path(Box<ReferencePath>),
    /// A scripted sequence of moves (UMB calibration runs).
    Script(SegmentScript),
}

impl From<PathSpec> for Reference {
    fn from(spec: PathSpec) -> Self {
        Self::Path(Box::new(spec.into()))
    }
}

impl Reference {
    /// The reference at `t_s`.
    pub fn sample(&self, t_s: f64) -> PathSample {
        match self {
            Self::Path(path) => path.sample(t_s),
            Self::Script(script) => script.sample(t_s),
        }
    }
}

/// A wheel's effective rolling radius that wanders as a first-order Gauss-Markov process over
/// the distance rolled, as the robot's software models it for its EKF's process noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactNoise {
    /// Stationary standard deviation of the relative radius error.
    pub radius_sigma: f64,
    /// Correlation length of the wander over the distance rolled, m.
    pub correlation_length_m: f64,
}

impl ContactNoise {
    /// The spectral density of the rim-distance error of a wheel rolling at `rim_speed_mps`, as a
    /// white rim-speed noise would have it [(m/s)^2 s]: `2 radius_sigma^2 correlation_length_m
    /// |v|`. Over a rolled distance much longer than the correlation length the Gauss-Markov error
    /// has the variance of a white rim-speed noise of this density, and over any distance at most
    /// that (the GM variance `2 sigma^2 l^2 (s/l - 1 + e^(-s/l)) <= 2 sigma^2 l s`), so a filter
    /// that adds it as process noise covers the drift without under-reporting.
    pub fn rim_speed_noise_density(&self, rim_speed_mps: f64) -> f64 {
        2.0 * self.radius_sigma * self.radius_sigma * self.correlation_length_m * rim_speed_mps.abs()
    }
}

/// How a robot's loop is built.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotLoopConfig {
    /// Nominal geometry: the wheel setpoints' kinematics, and with `umb_correction` the odometry's.
    pub geometry: OmniGeometry,
    /// The encoders the counts come from.
    pub encoder: EncoderParams,
    /// The odometry's UMB correction (Sec. 4.1).
    pub umb_correction: UmbCorrection,
    /// Gains of the three wheel-speed PIDs.
    pub pid: PidGains,
    /// The robot EKF.
    pub ekf: RobotEkfConfig,
    /// The contact wander the EKF adds as process noise, if the software models one.
    pub contact_noise: Option<ContactNoise>,
}

/// What one tick commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotLoopOutput {
    /// Motor voltages, V.
    pub voltage_v: [f64; 3],
    /// World-frame speed command `[vx, vy, psi_dot]` of the path follower.
    pub command: Vector3<f64>,
    /// Wheel spin setpoints, rad/s.
    pub wheel_setpoint_rad_s: [f64; 3],
}

/// The loop of one robot.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotLoop {
    odometry: Odometry,
    wheels: WheelSpeedLoop,
    reference: Reference,
    contact_noise: Option<ContactNoise>,
    /// Pose from odometry alone `[x, y, psi]`.
    pub odometry_pose: Vector3<f64>,
    /// The robot's own EKF (Eq. 4.24-4.34): odometry prediction, LRF updates.
    pub ekf: RobotEkf,
    /// Extra world-frame velocity added to the reference (formation control's share).
    pub extra_command: Vector3<f64>,
    /// The displacement the extra command has accumulated: the robot follows its reference
    /// shifted by it, so the path follower does not pull the formation's motion (Eq. 8.11) back.
    pub reference_offset: Vector3<f64>,
    /// Rim distance each wheel has rolled by its encoder (m, nominal radius).
    pub encoder_rim_distance_m: [f64; 3],
}

impl RobotLoop {
    /// A loop at rest at `start_pose` `[x, y, psi]`, following `reference`.
    pub fn new(
        config: &RobotLoopConfig,
        start_pose: Vector3<f64>,
        reference: Reference,
    ) -> Result<Self, RobotsError> {
        Ok(Self {
            odometry: Odometry::new(&config.geometry, &config.encoder, &config.umb_correction)?,
            wheels: WheelSpeedLoop::new(&config.geometry, &config.pid)?,
            reference,
            contact_noise: config.contact_noise,
            odometry_pose: start_pose,
            ekf: RobotEkf::new(config.ekf.clone(), start_pose)?,
            extra_command: Vector3::zeros(),
            reference_offset: Vector3::zeros(),
            encoder_rim_distance_m: [0.0; 3],
        })
    }

    /// Replaces the reference.
    pub fn set_reference(&mut self, reference: Reference) {
        self.reference = reference;
    }

    /// The odometry model (nominal geometry with UMB correction).
    pub fn odometry(&self) -> &Odometry {
        &self.odometry
    }

    /// One tick at `t_s` of length `dt_s` with the encoders' count increments since the last.
    pub fn tick(&mut self, t_s: f64, dt_s: f64, counts: [i64; 3]) -> Result<RobotLoopOutput, RobotsError> {
        let m_per_count = *self.odometry.m_per_count();
        let mut measured = Vector3::zeros();
        for i in 0..3 {
            let rim_m = counts[i] as f64 * m_per_count[i];
            self.encoder_rim_distance_m[i] += rim_m;
            measured[i] = rim_m / dt_s / self.odometry.kinematics().wheel_radii_m()[i];
        }
        self.odometry_pose = self.odometry.step_counts(&self.odometry_pose, counts);
        let input = OdometryInput {
            delta_counts: counts_vector(counts),
            dt_s,
        };
        match &self.contact_noise {
            Some(contact) => {
                // Honest process noise: the wheel-speed noise of Eq. (4.22) plus the white-noise
                // equivalent of the contact wander at the measured rim speed (an upper bound of
                // its variance).
                let step = self.odometry.odometry_step(&self.ekf.pose(), &input)?;
                let sigma = self.ekf.config().wheel_speed_sigma_mps;
                let mut m = Matrix3::zeros();
                for i in 0..3 {
                    let rim_speed_mps = counts[i] as f64 * m_per_count[i] / dt_s;
                    m[(i, i)] = sigma[i] * sigma[i] + contact.rim_speed_noise_density(rim_speed_mps) / dt_s;
                }
                self.ekf.predict_with_input_covariance(&step, &m)?;
            }
            None => self.ekf.predict_with(&self.odometry, &input)?,
        }

        // Path follower on the robot's own belief.
        let pose = self.ekf.pose();
        let sample = self.reference.sample(t_s);
        self.reference_offset += self.extra_command * dt_s;
        let offset = self.reference_offset;
        let heading_error = wrap_angle(sample.heading_rad + offset.z - pose.z);
        let command = Vector3::new(
            sample.velocity.x + POSITION_GAIN_PER_S * (sample.position.x + offset.x - pose.x),
            sample.velocity.y + POSITION_GAIN_PER_S * (sample.position.y + offset.y - pose.y),
            sample.yaw_rate_rad_s + HEADING_GAIN_PER_S * heading_error,
        ) + self.extra_command;
        let setpoint = self.wheels.setpoints_from_world(pose.z, &command);
        let voltage = self.wheels.update(&setpoint, &measured, dt_s)?;
        Ok(RobotLoopOutput {
            voltage_v: [voltage[0], voltage[1], voltage[2]],
            command,
            wheel_setpoint_rad_s: [setpoint[0], setpoint[1], setpoint[2]],
        })
    }
}
