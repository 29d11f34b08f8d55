//! The plain frame types a run is recorded as: f64 SI values whose names carry their units,
//! in the world frame (right-handed, z up) unless a name says otherwise.
//!
//! Times are `t_ns: i64`, simulated nanoseconds since the start of the run (`t_ns = 0` is the
//! first physics step); they must not be negative. Robots are named by their 1-based `id`
//! (robot 1 is `p_1` of the thesis). Matrices are `[[f64; 3]; 3]` **row-major**
//! (`m[row][col]`); [`crate::geometry`] converts to and from nalgebra. In the protobuf records
//! (`proto/mrl.proto`, [`crate::records`]) an exactly symmetric matrix is stored as its upper
//! triangle `[xx, xy, xz, yy, yz, zz]` and any other as nine numbers, row-major; both read
//! back bit for bit.
//!
//! The MRL step record ([`MrlStepFrame`]) carries every input and output of every estimator
//! at every step, so the filters can be replayed offline without physics, two ways:
//!
//! * through the estimators alone: for each [`EstimatorState`] in order, `reset(reset)` if
//!   present, `predict(u_t_mps, dt_s)` if `predicted`, then `update_fix(fix)` or
//!   `update_ranges(fresh ranges)` as `measurement` says; the replayed belief must equal
//!   `belief` bit for bit (the particle filter also needs its seed, which is in
//!   [`RunHeader::settings_json`]);
//! * through the whole MRL node (triad choice, range alignment, trilateration included): for
//!   each [`MrlInputsFrame`], feed its `inputs` in order, then step at `t_ns` with `u_t_mps`
//!   (`mrl replay`).

use crate::RecordingError;

/// A 3-vector `[x, y, z]`.
pub type Vec3 = [f64; 3];
/// A 3x3 matrix, row-major: `m[row][col]`.
pub type Mat3 = [[f64; 3]; 3];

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
    /// The robots, in the order of [`TruthFrame::robots`].
    pub robots: Vec<RobotInfo>,
    /// The walls.
    pub walls: Vec<WallInfo>,
    /// Low-friction floor patches.
    pub floor_patches: Vec<FloorPatchInfo>,
    /// Arm length of the quadrotor (centre to rotor), m, for drawing.
    pub uav_arm_length_m: f64,
    /// Names of the MRL estimators run side by side, in the order of
    /// [`MrlStepFrame::estimators`] ("ekf", "pf", "range_ekf").
    pub estimators: Vec<String>,
    /// The estimator whose output drives the controllers (one of `estimators`).
    pub active_estimator: String,
    /// The resolved settings of the run (world file after defaults), as a JSON document.
    pub settings_json: String,
}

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

/// The triad `f_abc` chosen at an MRL step (Eq. 8.1, Table 9.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TriadChoice {
    /// The three 1-based robot ids, ascending.
    pub robots: [u32; 3],
    /// The triad's number in Table 9.1 (1-based).
    pub number: u32,
}

/// A trilateration fix: the measurement `z_t` (Eq. 3.16) and its covariance `Q_t` (Eq. 6.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixInput {
    /// `z_t`, m.
    pub z_m: Vec3,
    /// `Q_t`, m².
    pub q_t_m2: Mat3,
}

/// One camera range valid at an MRL step, as the range-level estimators take it
/// (`RangeMeasurement`): the station at the range's own time and the range moved to the step
/// time (motion compensation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeInput {
    /// 1-based robot id of the station.
    pub robot_id: u32,
    /// Station position `p_i`, m.
    pub station_m: Vec3,
    /// Covariance `Σ_pi` of the station, m².
    pub station_cov_m2: Mat3,
    /// The range the estimators use `l_iu`, m (the measured one moved to the step time).
    pub range_m: f64,
    /// Variance `σ_l²` of the range, m².
    pub range_var_m2: f64,
    /// Offered to the range-level estimators at this step (each range is, once, at the first
    /// step after it was measured); a range that is not fresh was used before and is listed
    /// only because it is still valid (the triad's geometry).
    pub fresh: bool,
    /// When the range was measured, ns (0 when not recorded).
    pub measured_t_ns: i64,
}

/// Failed trilateration attempts of one MRL step, by kind (Eq. 3.8, 3.12-3.14).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FixFailureCounts {
    /// Collinear stations (Eq. 3.12).
    pub collinear: u32,
    /// Two range spheres do not meet (Eq. 3.13-3.14).
    pub no_intersection: u32,
    /// No real height above the base plane (the radicand of Eq. 3.8 negative).
    pub no_real_height: u32,
    /// Any other error.
    pub other: u32,
}

impl FixFailureCounts {
    /// All failures.
    pub fn total(&self) -> u32 {
        self.collinear + self.no_intersection + self.no_real_height + self.other
    }

    /// No failure.
    pub fn is_zero(&self) -> bool {
        *self == Self::default()
    }
}

/// One input of the MRL node (see [`MrlInputsFrame`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MrlInputRecord {
    /// A robot's station pose (`push_robot_pose`): the camera centre as the robot estimates it.
    Pose {
        /// Index of the robot in [`RunHeader::robots`] (0-based, the node's robot index).
        robot_index: u32,
        /// Time of the pose, ns.
        t_ns: i64,
        /// Station position `[x, y, camera height]`, m.
        station_m: Vec3,
        /// Its covariance, m².
        station_cov_m2: Mat3,
    },
    /// A camera range (`push_range`).
    Range {
        /// Index of the robot in [`RunHeader::robots`] (0-based).
        robot_index: u32,
        /// Time the range was measured, ns.
        t_ns: i64,
        /// Measured range, m.
        range_m: f64,
        /// Its standard deviation, m.
        sigma_m: f64,
    },
}

/// An estimator's belief over the state `x = [p, v]` (Eq. 5.3): also what `reset` takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Belief {
    /// Position `p`, m.
    pub position_m: Vec3,
    /// Velocity `v`, m/s.
    pub velocity_mps: Vec3,
    /// Covariance of the position, m².
    pub position_cov_m2: Mat3,
    /// Covariance of the velocity, (m/s)².
    pub velocity_cov_m2ps2: Mat3,
}

/// Which of the step's measurements an estimator was updated with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasurementUsed {
    /// No update this step (prediction only).
    None,
    /// `update_fix(fix.z_m, fix.q_t_m2)`.
    Fix,
    /// `update_ranges(ranges)`.
    Ranges,
}

/// What a measurement update reported (`UpdateReport`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateReportRecord {
    /// Normalised innovation squared of the accepted measurements.
    pub nis: f64,
    /// Degrees of freedom of `nis`.
    pub dof: u32,
    /// Measurements used.
    pub accepted: u32,
    /// Measurements rejected.
    pub rejected: u32,
    /// Particle filter only: effective sample size before resampling.
    pub ess: Option<f64>,
    /// Particle filter only: the particle set was reinitialised.
    pub recovered: bool,
}

/// The result of an estimator's measurement update.
#[derive(Debug, Clone, PartialEq)]
pub enum UpdateOutcome {
    /// No update was attempted.
    NotUpdated,
    /// The update was applied.
    Accepted(UpdateReportRecord),
    /// The NIS gate rejected the measurement; the belief was left unchanged. `nis` may be NaN
    /// and `threshold` infinite (both are recorded as they are).
    Gated {
        /// The measurement's NIS.
        nis: f64,
        /// The gate threshold.
        threshold: f64,
    },
    /// The estimator returned another error; the belief was left unchanged.
    Failed {
        /// The error's message.
        error: String,
    },
}

/// One estimator at one MRL step: what went in and what came out.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorState {
    /// The estimator's name (one of [`RunHeader::estimators`]).
    pub name: String,
    /// `Some(initial)` when the estimator was reset to `initial` before this step's predict
    /// (absent from the record when `None`).
    pub reset: Option<Belief>,
    /// Whether `predict(u_t_mps, dt_s)` was called this step.
    pub predicted: bool,
    /// Which measurement the update used.
    pub measurement: MeasurementUsed,
    /// What the update did.
    pub outcome: UpdateOutcome,
    /// The belief after the step (`estimate()`); `None` while the estimators wait for their
    /// first fix.
    pub belief: Option<Belief>,
    /// NEES of the position against the truth, when the covariance is positive definite.
    pub nees: Option<f64>,
}

impl EstimatorState {
    /// The NIS of an accepted or gated update.
    pub fn nis(&self) -> Option<f64> {
        match &self.outcome {
            UpdateOutcome::Accepted(r) => Some(r.nis),
            UpdateOutcome::Gated { nis, .. } => Some(*nis),
            _ => None,
        }
    }
}

/// One step of the multi-robot localisation loop (100 Hz), enough to replay every estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct MrlStepFrame {
    /// Simulated time, ns.
    pub t_ns: i64,
    /// Step counter (0 for the first MRL step).
    pub step: u64,
    /// Prediction interval passed to `predict`, s.
    pub dt_s: f64,
    /// Commanded velocity `u_t` passed to `predict` (Eq. 5.2), m/s.
    pub u_t_mps: Vec3,
    /// The chosen triad, if one was chosen.
    pub triad: Option<TriadChoice>,
    /// The trilateration fix of the triad, if it was solvable.
    pub fix: Option<FixInput>,
    /// Every camera range valid at this step, in the node's order (measurement time, then
    /// robot); the range-level estimators take the [`RangeInput::fresh`] ones, in this order.
    pub ranges: Vec<RangeInput>,
    /// Failed trilateration attempts of this step (absent from the record when there were none).
    pub fix_failures: FixFailureCounts,
    /// Every estimator, in the order of [`RunHeader::estimators`].
    pub estimators: Vec<EstimatorState>,
}

/// The MRL node's input stream of one step: what the simulator pushed since the previous step
/// (robot poses, camera ranges), in order, then the step itself at `t_ns` with `u_t_mps`.
/// Feeding these to a node built with the run's settings reproduces every step bit for bit,
/// with no physics and no sensors (`mrl replay`).
#[derive(Debug, Clone, PartialEq)]
pub struct MrlInputsFrame {
    /// Time of the step, ns.
    pub t_ns: i64,
    /// Step counter, as in [`MrlStepFrame::step`].
    pub step: u64,
    /// Commanded quadrotor velocity `u_t` given to the step, m/s.
    pub u_t_mps: Vec3,
    /// The inputs before the step, in the order they were given.
    pub inputs: Vec<MrlInputRecord>,
    /// A fingerprint of every estimator's belief after the step, so that a replay can check
    /// that it reproduced the run bit for bit without reading the step records: FNV-1a (64
    /// bit, offset basis `0xcbf29ce484222325`, prime `0x100000001b3`) over 64-bit words: for
    /// each estimator in header order the word 1 followed by the IEEE-754 bits of position,
    /// velocity, position covariance and velocity covariance (row-major), or the word 0 when
    /// it has no belief yet.
    pub beliefs_fnv1a: u64,
    /// The run's solvability check of this step (the chosen triad's `exact` solvability at
    /// the true quadrotor position, the run's `solvable_fraction`), when the step had one:
    /// a replay whose own check has the same inputs (the same fingerprint) takes its result
    /// instead of evaluating it again.
    pub solvability: Option<RecordedCheck>,
}

/// A solvability check's result as [`MrlInputsFrame::solvability`] records it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordedCheck {
    /// FNV-1a (64 bit) fingerprint of the check's inputs (its producer defines the words).
    pub inputs_fnv1a: u64,
    /// Whether the check held.
    pub solvable: bool,
}

/// Errors of one MRL estimator against the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorMetrics {
    /// Estimator name.
    pub name: String,
    /// `estimate - truth` per axis, m.
    pub error_m: Vec3,
    /// NEES, if defined.
    pub nees: Option<f64>,
    /// NIS of this step's update, if any.
    pub nis: Option<f64>,
}

/// Errors of one robot's own pose estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotMetrics {
    /// 1-based robot id.
    pub robot_id: u32,
    /// `estimate - truth` in x and y, m.
    pub error_xy_m: [f64; 2],
    /// `estimate - truth` of the heading, wrapped to (-π, π], rad.
    pub error_yaw_rad: f64,
}

/// Quality numbers at one instant (usually every MRL step).
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsFrame {
    /// Simulated time, ns.
    pub t_ns: i64,
    /// MRL step counter.
    pub step: u64,
    /// Per estimator, in the order of [`RunHeader::estimators`].
    pub estimators: Vec<EstimatorMetrics>,
    /// Per robot.
    pub robots: Vec<RobotMetrics>,
    /// Dilution of precision of the chosen triad at the estimate (Eq. 6.8).
    pub dop: Option<f64>,
    /// Spherical error probable of `Q_t` (Eq. 6.9), m.
    pub sep_m: Option<f64>,
    /// Solvability of the chosen triad at the estimate (Ch. 7), in [0, 1].
    pub solvability: Option<f64>,
    /// Table 9.1 number of the chosen triad.
    pub triad_number: Option<u32>,
}

/// The formation controller's state (Ch. 8.2, Eq. 8.3-8.12).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FormationFrame {
    /// Simulated time, ns.
    pub t_ns: i64,
    /// Formation centre `C`, world x-y, m.
    pub center_m: [f64; 2],
    /// Formation heading `ψ_C`, rad.
    pub heading_rad: f64,
    /// Command `u_C = [ẋ_C (m/s), ẏ_C (m/s), ψ̇_C (rad/s)]`.
    pub u_c: Vec3,
    /// Solvability at the quadrotor estimate, if evaluated.
    pub solvability: Option<f64>,
}

/// A horizontal slice of a solvability map at the quadrotor's height (Ch. 7).
#[derive(Debug, Clone, PartialEq)]
pub struct SolvabilitySliceFrame {
    /// Simulated time, ns.
    pub t_ns: i64,
    /// Height of the slice, m.
    pub z_m: f64,
    /// World x-y of the corner of cell (0, 0) nearest the origin, m.
    pub origin_m: [f64; 2],
    /// Side of a square cell, m.
    pub cell_size_m: f64,
    /// Number of cells along x.
    pub columns: u32,
    /// Number of cells along y.
    pub rows: u32,
    /// `rows * columns` values in [0, 1], row-major: `values[row * columns + col]` is the cell
    /// at `origin + (col, row) * cell_size`.
    pub values: Vec<f32>,
}

/// Severity of a [`LogEvent`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogLevel {
    /// Debug detail.
    Debug,
    /// Normal event (triad switch, estimator reset).
    Info,
    /// Something degraded (lost fix, gated measurement).
    Warning,
    /// Something failed.
    Error,
}

/// A discrete event of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEvent {
    /// Simulated time, ns.
    pub t_ns: i64,
    /// Severity.
    pub level: LogLevel,
    /// Which part of the simulator reported it ("mrl", "robot_2", "formation").
    pub source: String,
    /// The message.
    pub text: String,
}

/// Whether every value is finite (the fast path of the checks: field names are only formatted
/// for a frame that fails).
fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

fn finite_m3(m: &Mat3) -> bool {
    m.iter().all(|row| finite(row))
}

fn finite_belief(b: &Belief) -> bool {
    finite(&b.position_m)
        && finite(&b.velocity_mps)
        && finite_m3(&b.position_cov_m2)
        && finite_m3(&b.velocity_cov_m2ps2)
}

/// Checks the values of one frame and names the first bad field.
pub(crate) struct Checker {
    frame: &'static str,
    t_ns: i64,
}

impl Checker {
    /// A checker for `frame` at `t_ns`; fails on a negative time.
    pub(crate) fn new(frame: &'static str, t_ns: i64) -> Result<Self, RecordingError> {
        if t_ns < 0 {
            return Err(RecordingError::NegativeTime { frame, t_ns });
        }
        Ok(Self { frame, t_ns })
    }

    pub(crate) fn f(&self, field: &str, value: f64) -> Result<(), RecordingError> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(RecordingError::NonFinite {
                frame: self.frame,
                t_ns: self.t_ns,
                field: field.to_string(),
                value,
            })
        }
    }

    pub(crate) fn opt(&self, field: &str, value: Option<f64>) -> Result<(), RecordingError> {
        value.map_or(Ok(()), |v| self.f(field, v))
    }

    pub(crate) fn all(&self, field: &str, values: &[f64]) -> Result<(), RecordingError> {
        for (i, v) in values.iter().enumerate() {
            if !v.is_finite() {
                return self.f(&format!("{field}[{i}]"), *v);
            }
        }
        Ok(())
    }

    pub(crate) fn m3(&self, field: &str, m: &Mat3) -> Result<(), RecordingError> {
        for (r, row) in m.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                if !v.is_finite() {
                    return self.f(&format!("{field}[{r}][{c}]"), *v);
                }
            }
        }
        Ok(())
    }

    pub(crate) fn pose3(&self, field: &str, p: &Pose3) -> Result<(), RecordingError> {
        if finite(&p.position_m) && finite(&p.orientation_xyzw) {
            return Ok(());
        }
        self.all(&format!("{field}.position_m"), &p.position_m)?;
        self.all(&format!("{field}.orientation_xyzw"), &p.orientation_xyzw)
    }

    pub(crate) fn belief(&self, field: &str, b: &Belief) -> Result<(), RecordingError> {
        if finite_belief(b) {
            return Ok(());
        }
        self.all(&format!("{field}.position_m"), &b.position_m)?;
        self.all(&format!("{field}.velocity_mps"), &b.velocity_mps)?;
        self.m3(&format!("{field}.position_cov_m2"), &b.position_cov_m2)?;
        self.m3(&format!("{field}.velocity_cov_m2ps2"), &b.velocity_cov_m2ps2)
    }

    pub(crate) fn invalid(&self, reason: impl Into<String>) -> RecordingError {
        RecordingError::InvalidFrame {
            frame: self.frame,
            t_ns: self.t_ns,
            reason: reason.into(),
        }
    }

    pub(crate) fn robot(&self, header: &RunHeader, robot_id: u32) -> Result<usize, RecordingError> {
        header
            .robots
            .iter()
            .position(|r| r.id == robot_id)
            .ok_or_else(|| self.invalid(format!("robot_id {robot_id} is not in the run header")))
    }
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

/// A frame type the writers accept: its name and its checks against the run header.
pub trait Frame {
    /// The frame type's name, for errors.
    const NAME: &'static str;
    /// Simulated time, ns.
    fn t_ns(&self) -> i64;
    /// Checks finiteness and consistency with `header`.
    fn validate(&self, header: &RunHeader) -> Result<(), RecordingError>;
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

impl Frame for MrlStepFrame {
    const NAME: &'static str = "MrlStepFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        c.f("dt_s", self.dt_s)?;
        c.all("u_t_mps", &self.u_t_mps)?;
        if let Some(t) = &self.triad {
            for id in t.robots {
                c.robot(header, id)?;
            }
        }
        if let Some(fix) = &self.fix {
            c.all("fix.z_m", &fix.z_m)?;
            c.m3("fix.q_t_m2", &fix.q_t_m2)?;
        }
        for (i, r) in self.ranges.iter().enumerate() {
            c.robot(header, r.robot_id)?;
            if finite(&r.station_m) && finite_m3(&r.station_cov_m2) && finite(&[r.range_m, r.range_var_m2]) {
                continue;
            }
            c.all(&format!("ranges[{i}].station_m"), &r.station_m)?;
            c.m3(&format!("ranges[{i}].station_cov_m2"), &r.station_cov_m2)?;
            c.all(&format!("ranges[{i}].range"), &[r.range_m, r.range_var_m2])?;
        }
        let same_names = self.estimators.len() == header.estimators.len()
            && self
                .estimators
                .iter()
                .zip(&header.estimators)
                .all(|(e, h)| e.name == *h);
        if !same_names {
            let names: Vec<&str> = self.estimators.iter().map(|e| e.name.as_str()).collect();
            return Err(c.invalid(format!(
                "estimators {names:?} differ from the header's {:?}",
                header.estimators
            )));
        }
        for e in &self.estimators {
            if let Some(reset) = e.reset.as_ref().filter(|b| !finite_belief(b)) {
                c.belief(&format!("{}.reset", e.name), reset)?;
            }
            if let Some(belief) = e.belief.as_ref().filter(|b| !finite_belief(b)) {
                c.belief(&format!("{}.belief", e.name), belief)?;
            }
            if e.nees.is_some_and(|v| !v.is_finite()) {
                c.opt(&format!("{}.nees", e.name), e.nees)?;
            }
            match (&e.measurement, &self.fix) {
                (MeasurementUsed::Fix, None) => {
                    return Err(c.invalid(format!("{} used the fix but the step has none", e.name)));
                }
                (MeasurementUsed::Ranges, _) if !self.ranges.iter().any(|r| r.fresh) => {
                    return Err(c.invalid(format!("{} used ranges but the step has none", e.name)));
                }
                _ => {}
            }
            if let UpdateOutcome::Accepted(r) = &e.outcome
                && (!r.nis.is_finite() || r.ess.is_some_and(|v| !v.is_finite()))
            {
                c.f(&format!("{}.outcome.nis", e.name), r.nis)?;
                c.opt(&format!("{}.outcome.ess", e.name), r.ess)?;
            }
        }
        Ok(())
    }
}

impl Frame for MrlInputsFrame {
    const NAME: &'static str = "MrlInputsFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        c.all("u_t_mps", &self.u_t_mps)?;
        for (i, input) in self.inputs.iter().enumerate() {
            let index = match input {
                MrlInputRecord::Pose {
                    robot_index,
                    station_m,
                    station_cov_m2,
                    ..
                } => {
                    if !(finite(station_m) && finite_m3(station_cov_m2)) {
                        c.all(&format!("inputs[{i}].station_m"), station_m)?;
                        c.m3(&format!("inputs[{i}].station_cov_m2"), station_cov_m2)?;
                    }
                    *robot_index
                }
                MrlInputRecord::Range {
                    robot_index,
                    range_m,
                    sigma_m,
                    ..
                } => {
                    if !(range_m.is_finite() && sigma_m.is_finite()) {
                        c.all(&format!("inputs[{i}].range"), &[*range_m, *sigma_m])?;
                    }
                    *robot_index
                }
            };
            if index as usize >= header.robots.len() {
                return Err(c.invalid(format!(
                    "inputs[{i}].robot_index {index} for {} robots in the header",
                    header.robots.len()
                )));
            }
        }
        Ok(())
    }
}

impl Frame for MetricsFrame {
    const NAME: &'static str = "MetricsFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        for e in &self.estimators {
            if !header.estimators.contains(&e.name) {
                return Err(c.invalid(format!("estimator {:?} is not in the header", e.name)));
            }
            let bad = |v: Option<f64>| v.is_some_and(|v| !v.is_finite());
            if !finite(&e.error_m) || bad(e.nees) || bad(e.nis) {
                c.all(&format!("{}.error_m", e.name), &e.error_m)?;
                c.opt(&format!("{}.nees", e.name), e.nees)?;
                c.opt(&format!("{}.nis", e.name), e.nis)?;
            }
        }
        for r in &self.robots {
            c.robot(header, r.robot_id)?;
            let errors = [r.error_xy_m[0], r.error_xy_m[1], r.error_yaw_rad];
            if !finite(&errors) {
                c.all(&format!("robot_{}.errors", r.robot_id), &errors)?;
            }
        }
        c.opt("dop", self.dop)?;
        c.opt("sep_m", self.sep_m)?;
        c.opt("solvability", self.solvability)
    }
}

impl Frame for FormationFrame {
    const NAME: &'static str = "FormationFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, _header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        c.all("center_m", &self.center_m)?;
        c.f("heading_rad", self.heading_rad)?;
        c.all("u_c", &self.u_c)?;
        c.opt("solvability", self.solvability)
    }
}

impl Frame for SolvabilitySliceFrame {
    const NAME: &'static str = "SolvabilitySliceFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, _header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        c.all(
            "geometry",
            &[self.z_m, self.origin_m[0], self.origin_m[1], self.cell_size_m],
        )?;
        if self.cell_size_m <= 0.0 {
            return Err(c.invalid(format!("cell_size_m = {} must be positive", self.cell_size_m)));
        }
        let n = self.columns as usize * self.rows as usize;
        if n == 0 || self.values.len() != n {
            return Err(c.invalid(format!(
                "{} values for {} x {} cells",
                self.values.len(),
                self.columns,
                self.rows
            )));
        }
        if let Some(i) = self.values.iter().position(|v| !v.is_finite()) {
            return Err(c.invalid(format!("values[{i}] = {} is not finite", self.values[i])));
        }
        Ok(())
    }
}

impl Frame for LogEvent {
    const NAME: &'static str = "LogEvent";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, _header: &RunHeader) -> Result<(), RecordingError> {
        Checker::new(Self::NAME, self.t_ns).map(|_| ())
    }
}
