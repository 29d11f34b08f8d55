//! How frames become MCAP messages: channel names, schema names and the conversions to Foxglove's protobuf types.

use foxglove::schemas::{Pose, Quaternion, Timestamp, Vector3};

use crate::frames::{Pose3, Vec3};

/// The version of the recording layout (channels, schemas, record fields) this crate writes and
/// reads. Written in the MCAP header's `library` string and in the `/mrl/header` channel's
/// metadata.
pub const FORMAT_VERSION: u32 = 2;

/// The MCAP header's `library` field: names this crate and the format version.
pub fn library_string() -> String {
    format!(
        "mrl-recordings/{} format {FORMAT_VERSION}",
        env!("CARGO_PKG_VERSION")
    )
}

/// Message and schema encoding of every channel: Foxglove's well-known schemas and the
/// project's own records (`proto/mrl.proto`).
pub const PROTOBUF_ENCODING: &str = "protobuf";

/// Channel topics.
pub mod topic {
    /// [`crate::RunHeader`], `mrl.RunHeader`, one message at t = 0.
    pub const HEADER: &str = "/mrl/header";
    /// [`crate::TruthFrame`] (protobuf, `mrl.*`).
    pub const TRUTH_STATE: &str = "/truth/state";
    /// `foxglove.FrameTransforms`: `world -> robot_<i>`, `world -> uav` per truth frame.
    pub const TF_TRUTH: &str = "/tf/truth";
    /// `foxglove.PosesInFrame`: the robots' true poses (at the scene rate).
    pub const TRUTH_ROBOTS: &str = "/truth/robots";
    /// `foxglove.PoseInFrame`: the quadrotor's true pose (at the scene rate).
    pub const TRUTH_UAV: &str = "/truth/uav";
    /// [`crate::RobotEstimateFrame`] (protobuf, `mrl.*`; all robots).
    pub const ROBOT_ESTIMATE: &str = "/robots/estimate";
    /// `foxglove.FrameTransforms`: `world -> robot_<i>/est` (at the scene rate).
    pub const TF_ROBOT_ESTIMATES: &str = "/tf/robot_estimates";
    /// `foxglove.FrameTransforms`: `world -> uav/est/<estimator>` (at the scene rate).
    pub const TF_UAV_ESTIMATES: &str = "/tf/uav_estimates";
    /// [`crate::CameraRangeFrame`] (protobuf, `mrl.*`; all robots).
    pub const CAMERA_RANGE: &str = "/camera/range";
    /// `foxglove.SceneUpdate`: one line per camera range, green if its robot is in the triad.
    pub const CAMERA_RAYS: &str = "/camera/rays";
    /// [`crate::MrlStepFrame`] (protobuf, `mrl.*`).
    pub const MRL_STEP: &str = "/mrl/step";
    /// [`crate::MrlInputsFrame`] (protobuf, `mrl.MrlInputs`): the MRL node's input stream, one message per step.
    pub const MRL_INPUTS: &str = "/mrl/inputs";
    /// `foxglove.SceneUpdate`: the chosen triad as a closed line and a label, on change.
    pub const MRL_TRIAD: &str = "/mrl/triad";
    /// `foxglove.SceneUpdate`: a 2-sigma ellipsoid per estimator (at `scene_rate_hz`).
    pub const UAV_COVARIANCE: &str = "/uav/covariance";
    /// [`crate::MetricsFrame`] (protobuf, `mrl.*`).
    pub const METRICS: &str = "/mrl/metrics";
    /// [`crate::FormationFrame`] (protobuf, `mrl.*`).
    pub const FORMATION: &str = "/formation/state";
    /// `foxglove.PoseInFrame`: formation centre and heading.
    pub const FORMATION_CENTER: &str = "/formation/center";
    /// `foxglove.Grid`: solvability slice (one FLOAT32 field `solvability`).
    pub const SOLVABILITY: &str = "/solvability";
    /// `foxglove.SceneUpdate`: walls, floor patches and the frame-locked bodies, at t = 0.
    pub const SCENE: &str = "/scene";
    /// `foxglove.Log`: events.
    pub const LOG: &str = "/log";

    /// `foxglove.Odometry` of robot `id`'s own estimate with its covariance (scene rate).
    pub fn robot_odometry(id: u32) -> String {
        format!("/robot_{id}/estimate")
    }
    /// `foxglove.LaserScan` of robot `id`.
    pub fn robot_scan(id: u32) -> String {
        format!("/robot_{id}/scan")
    }
    /// `foxglove.PointCloud` of every n-th scan of robot `id` (FLOAT32 x, y, z = 0 in the sensor
    /// frame, `pose` = the sensor pose in `world`).
    pub fn robot_scan_points(id: u32) -> String {
        format!("/robot_{id}/scan_points")
    }
    /// `foxglove.Odometry` of an MRL estimator's quadrotor estimate (scene rate).
    pub fn uav_odometry(estimator: &str) -> String {
        format!("/uav/estimate/{estimator}")
    }
}

/// Coordinate frame ids (`frame_id` / `child_frame_id`).
pub mod frame_id {
    /// The world frame.
    pub const WORLD: &str = "world";
    /// The quadrotor's true body frame.
    pub const UAV: &str = "uav";
    /// Robot `id`'s true body frame.
    pub fn robot(id: u32) -> String {
        format!("robot_{id}")
    }
    /// Robot `id`'s estimated body frame.
    pub fn robot_est(id: u32) -> String {
        format!("robot_{id}/est")
    }
    /// The quadrotor's body frame as `estimator` estimates it.
    pub fn uav_est(estimator: &str) -> String {
        format!("uav/est/{estimator}")
    }
}

/// Schema names of the project's records: messages of `proto/mrl.proto`.
pub mod schema_name {
    /// [`crate::RunHeader`].
    pub const RUN_HEADER: &str = "mrl.RunHeader";
    /// [`crate::TruthFrame`].
    pub const TRUTH: &str = "mrl.Truth";
    /// [`crate::RobotEstimateFrame`].
    pub const ROBOT_ESTIMATE: &str = "mrl.RobotEstimate";
    /// [`crate::CameraRangeFrame`].
    pub const CAMERA_RANGE: &str = "mrl.CameraRange";
    /// [`crate::MrlStepFrame`].
    pub const MRL_STEP: &str = "mrl.MrlStep";
    /// [`crate::MrlInputsFrame`].
    pub const MRL_INPUTS: &str = "mrl.MrlInputs";
    /// [`crate::MetricsFrame`].
    pub const METRICS: &str = "mrl.Metrics";
    /// [`crate::FormationFrame`].
    pub const FORMATION: &str = "mrl.Formation";
}

/// A simulated time as a Foxglove timestamp (seconds and nanoseconds since the start of the
/// run). `t_ns` must be non-negative (the writers check).
pub(crate) fn timestamp(t_ns: i64) -> Timestamp {
    let t = t_ns.max(0);
    let sec = u32::try_from(t / robots::NS_PER_S).unwrap_or(u32::MAX);
    Timestamp::new(sec, (t % robots::NS_PER_S) as u32)
}

/// A Foxglove timestamp back to simulated nanoseconds.
pub(crate) fn timestamp_ns(ts: &Option<Timestamp>) -> i64 {
    ts.map_or(0, |t| i64::from(t.sec()) * robots::NS_PER_S + i64::from(t.nsec()))
}

/// A [`Vec3`] as a Foxglove vector.
pub(crate) fn fg_vec3(v: &Vec3) -> Vector3 {
    Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

/// A quaternion `[x, y, z, w]` as a Foxglove quaternion.
pub(crate) fn fg_quat(q: &[f64; 4]) -> Quaternion {
    Quaternion {
        x: q[0],
        y: q[1],
        z: q[2],
        w: q[3],
    }
}

/// A [`Pose3`] as a Foxglove pose.
pub(crate) fn fg_pose(p: &Pose3) -> Pose {
    Pose {
        position: Some(fg_vec3(&p.position_m)),
        orientation: Some(fg_quat(&p.orientation_xyzw)),
    }
}

/// A Foxglove pose back to a [`Pose3`] (missing parts are the identity).
pub(crate) fn pose3_from_fg(p: &Option<Pose>) -> Pose3 {
    let mut out = Pose3::IDENTITY;
    if let Some(p) = p {
        if let Some(v) = &p.position {
            out.position_m = [v.x, v.y, v.z];
        }
        if let Some(q) = &p.orientation {
            out.orientation_xyzw = [q.x, q.y, q.z, q.w];
        }
    }
    out
}
