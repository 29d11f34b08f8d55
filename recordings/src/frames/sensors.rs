//! The truth and the robots' sensing: true poses, the robots' own estimates, laser scans and
//! camera ranges.

use super::check::{Checker, finite};
use super::{Frame, Mat3, Pose2, Pose3, RunHeader, Vec3};
use crate::RecordingError;

/// Ground truth at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthFrame {
    /// Simulated time, ns since the start of the run.
    pub t_ns: i64,
    /// True pose of each robot, in the order of [`RunHeader::robots`].
    pub robots: Vec<Pose2>,
    /// True pose of the quadrotor.
    pub uav: Pose3,
    /// True velocity of the quadrotor, world frame, m/s.
    pub uav_velocity_mps: Vec3,
    /// The quadrotor controller's reference position at this instant (its path), m; `None`
    /// when not known. `mrl report` takes the path error `|truth - setpoint|` from it.
    pub uav_setpoint_m: Option<Vec3>,
}

/// One robot's own pose estimate (its EKF fusing odometry and LRF, Ch. 4.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotEstimateFrame {
    /// Simulated time, ns.
    pub t_ns: i64,
    /// 1-based robot id.
    pub robot_id: u32,
    /// Estimated pose.
    pub pose: Pose2,
    /// Covariance of `(x, y, yaw)`, m², m·rad, rad².
    pub covariance: Mat3,
}

/// One laser range finder scan.
#[derive(Debug, Clone, PartialEq)]
pub struct LaserScanFrame {
    /// Simulated time, ns.
    pub t_ns: i64,
    /// 1-based robot id.
    pub robot_id: u32,
    /// Pose of the scanner in the world (`world_from_sensor`); beams lie in its x-y plane.
    pub world_from_sensor: Pose3,
    /// Bearing of the first beam in the sensor frame, counter-clockwise from +x, rad.
    pub start_angle_rad: f64,
    /// Angle between consecutive beams, rad.
    pub angle_step_rad: f64,
    /// One range per beam, m; `f32::INFINITY` for a beam with no return (REP-117). NaN and
    /// negative ranges are rejected.
    pub ranges_m: Vec<f32>,
}

/// One camera range `l_iu` (Ch. 4.3) from a robot's camera to the quadrotor's tag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraRangeFrame {
    /// Simulated time of the measurement, ns.
    pub t_ns: i64,
    /// 1-based robot id.
    pub robot_id: u32,
    /// Measured range, m.
    pub range_m: f64,
    /// Variance of the range itself, m².
    pub range_var_m2: f64,
    /// Station position `p_i` (the camera centre) as the robot estimates it, m.
    pub station_m: Vec3,
    /// Covariance `Σ_pi` of the station position, m².
    pub station_cov_m2: Mat3,
}

impl Frame for TruthFrame {
    const NAME: &'static str = "TruthFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        if self.robots.len() != header.robots.len() {
            return Err(c.invalid(format!(
                "{} robot poses for {} robots in the header",
                self.robots.len(),
                header.robots.len()
            )));
        }
        for (i, p) in self.robots.iter().enumerate() {
            if !finite(&[p.x_m, p.y_m, p.yaw_rad]) {
                c.all(&format!("robots[{i}]"), &[p.x_m, p.y_m, p.yaw_rad])?;
            }
        }
        c.pose3("uav", &self.uav)?;
        if let Some(sp) = &self.uav_setpoint_m {
            c.all("uav_setpoint_m", sp)?;
        }
        c.all("uav_velocity_mps", &self.uav_velocity_mps)
    }
}

impl Frame for RobotEstimateFrame {
    const NAME: &'static str = "RobotEstimateFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        c.robot(header, self.robot_id)?;
        c.all("pose", &[self.pose.x_m, self.pose.y_m, self.pose.yaw_rad])?;
        c.m3("covariance", &self.covariance)
    }
}

impl Frame for LaserScanFrame {
    const NAME: &'static str = "LaserScanFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        c.robot(header, self.robot_id)?;
        c.pose3("world_from_sensor", &self.world_from_sensor)?;
        c.all("angles", &[self.start_angle_rad, self.angle_step_rad])?;
        if let Some(i) = self.ranges_m.iter().position(|r| r.is_nan() || *r < 0.0) {
            return Err(c.invalid(format!(
                "ranges_m[{i}] = {} (use +inf for no return)",
                self.ranges_m[i]
            )));
        }
        Ok(())
    }
}

impl Frame for CameraRangeFrame {
    const NAME: &'static str = "CameraRangeFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        c.robot(header, self.robot_id)?;
        c.all("range", &[self.range_m, self.range_var_m2])?;
        c.all("station_m", &self.station_m)?;
        c.m3("station_cov_m2", &self.station_cov_m2)
    }
}
