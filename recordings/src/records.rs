//! The exact records in protobuf: the `mrl.*` channels of an MCAP recording, schema
//! `proto/mrl.proto` (compiled by `build.rs`), converted to and from the plain
//! [`crate::frames`] types.
//!
//! Every f64 travels as its IEEE-754 bits, so a record reads back bit for bit (signed zeros,
//! subnormals, NaN and infinities included). A 3x3 matrix is 6 numbers, the upper triangle,
//! when it is exactly symmetric (every covariance) and 9, row-major, otherwise.

use prost::Message;

use localization::LocalizationError;
use localization::estimator::{Estimate, UpdateReport};
use localization::metrics::SolvabilityVerdict;
use localization::mrl::{FixFailures, MrlInput, UpdateOutcome};
use localization::propagation::Fix;

use crate::codec::schema_name;
use crate::geometry::{mat3_from_na, mat3_to_na, vec3_to_na};

use crate::frames::{
    CameraRangeFrame, EstimatorMetrics, EstimatorState, FloorPatchInfo, FormationFrame, Mat3,
    MeasurementUsed, MetricsFrame, MrlInputsFrame, MrlStepFrame, Pose2, Pose3, RangeInput,
    RobotEstimateFrame, RobotInfo, RobotMetrics, RunHeader, TriadChoice, TruthFrame, WallInfo,
};

/// The prost types generated from `proto/mrl.proto` (package `mrl`), for readers that want
/// the records as protobuf messages rather than [`crate::frames`].
#[allow(missing_docs, clippy::all)]
pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/mrl.rs"));
}

/// The encoded `FileDescriptorSet` of `proto/mrl.proto`: the schema data of every `mrl.*`
/// channel (schema encoding `protobuf`).
pub const FILE_DESCRIPTOR_SET: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/mrl_descriptor_set.bin"));

/// A frame type recorded as one protobuf message per frame.
pub(crate) trait Record: Sized {
    /// The protobuf message.
    type Msg: Message + Default;
    /// Its full name, the channel's schema name (`mrl.MrlStep`).
    const SCHEMA: &'static str;

    /// Writes the frame into `msg`, every field (so that a message can be reused: its
    /// vectors keep their allocations from one frame to the next).
    fn fill(&self, msg: &mut Self::Msg);

    /// This type's message in `scratch`.
    fn scratch(scratch: &mut Scratch) -> &mut Self::Msg;

    /// The frame as a new message.
    #[cfg(test)]
    fn to_msg(&self) -> Self::Msg {
        let mut msg = Self::Msg::default();
        self.fill(&mut msg);
        msg
    }

    /// The message back to a frame; `Err` names the field that does not fit.
    fn from_msg(msg: Self::Msg) -> Result<Self, String>;

    /// Encodes the frame into `buf` (cleared first), through this type's message in
    /// `scratch`.
    fn encode_into(&self, scratch: &mut Scratch, buf: &mut Vec<u8>) {
        let msg = Self::scratch(scratch);
        self.fill(msg);
        buf.clear();
        buf.reserve(msg.encoded_len());
        msg.encode_raw(buf);
    }

    /// Decodes a frame from a message's bytes.
    fn decode(data: &[u8]) -> Result<Self, String> {
        let msg = Self::Msg::decode(data).map_err(|e| format!("protobuf: {e}"))?;
        Self::from_msg(msg)
    }
}

/// One reusable message per record type: the writer encodes every frame through these, so
/// that after the first frames encoding allocates nothing.
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    header: proto::RunHeader,
    truth: proto::Truth,
    robot_estimate: proto::RobotEstimate,
    camera_range: proto::CameraRange,
    step: proto::MrlStep,
    inputs: proto::MrlInputs,
    metrics: proto::Metrics,
    formation: proto::Formation,
}

/// The associated items every [`Record`] impl shares: its message type, its schema name (a
/// [`schema_name`] constant) and its slot in [`Scratch`].
macro_rules! record_message {
    ($msg:ty, $schema:ident, $slot:ident) => {
        type Msg = $msg;
        const SCHEMA: &'static str = schema_name::$schema;

        fn scratch(scratch: &mut Scratch) -> &mut $msg {
            &mut scratch.$slot
        }
    };
}

fn set(dst: &mut Vec<f64>, src: &[f64]) {
    dst.clear();
    dst.extend_from_slice(src);
}

fn set_str(dst: &mut String, src: &str) {
    dst.clear();
    dst.push_str(src);
}

/// Fills `dst` with one message per element of `src`, reusing the messages already there.
fn fill_each<T, M: Default>(dst: &mut Vec<M>, src: &[T], mut fill: impl FnMut(&T, &mut M)) {
    dst.truncate(src.len());
    dst.resize_with(src.len(), M::default);
    for (d, s) in dst.iter_mut().zip(src) {
        fill(s, d);
    }
}

/// Sets an optional message field from an optional value, reusing the message.
fn fill_opt<T, M: Default>(dst: &mut Option<M>, src: Option<&T>, fill: impl FnOnce(&T, &mut M)) {
    match src {
        Some(s) => fill(s, dst.get_or_insert_with(M::default)),
        None => *dst = None,
    }
}

fn is_symmetric(m: &Mat3) -> bool {
    m[0][1].to_bits() == m[1][0].to_bits()
        && m[0][2].to_bits() == m[2][0].to_bits()
        && m[1][2].to_bits() == m[2][1].to_bits()
}

/// Sets `dst` to a matrix as 6 (upper triangle of a symmetric one) or 9 (row-major) numbers.
fn set_mat3(dst: &mut Vec<f64>, m: &Mat3) {
    dst.clear();
    if is_symmetric(m) {
        dst.extend_from_slice(&[m[0][0], m[0][1], m[0][2], m[1][1], m[1][2], m[2][2]]);
    } else {
        dst.extend(m.iter().flatten());
    }
}

/// A matrix as 6 or 9 numbers ([`set_mat3`]).
#[cfg(test)]
fn mat3(m: &Mat3) -> Vec<f64> {
    let mut v = Vec::with_capacity(9);
    set_mat3(&mut v, m);
    v
}

fn mat3_from(v: &[f64], field: &str) -> Result<Mat3, String> {
    match *v {
        [xx, xy, xz, yy, yz, zz] => Ok([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]),
        [a, b, c, d, e, f, g, h, i] => Ok([[a, b, c], [d, e, f], [g, h, i]]),
        _ => Err(format!(
            "{field} has {} numbers; a 3x3 matrix has 6 (upper triangle) or 9",
            v.len()
        )),
    }
}

fn arr<const N: usize>(v: &[f64], field: &str) -> Result<[f64; N], String> {
    v.try_into()
        .map_err(|_| format!("{field} has {} numbers, not {N}", v.len()))
}

fn present<T>(v: Option<T>, field: &str) -> Result<T, String> {
    v.ok_or_else(|| format!("{field} is missing"))
}

/// Converts each element of the repeated field `field`; an error names the element
/// (`ranges[1].station_m ...`).
fn each<T, U>(
    items: impl IntoIterator<Item = T>,
    field: &str,
    mut convert: impl FnMut(T) -> Result<U, String>,
) -> Result<Vec<U>, String> {
    (items.into_iter().enumerate())
        .map(|(i, item)| convert(item).map_err(|e| format!("{field}[{i}].{e}")))
        .collect()
}

fn pose2(p: &Pose2) -> proto::Pose2 {
    proto::Pose2 {
        x_m: p.x_m,
        y_m: p.y_m,
        yaw_rad: p.yaw_rad,
    }
}

fn pose2_from(p: &proto::Pose2) -> Pose2 {
    Pose2 {
        x_m: p.x_m,
        y_m: p.y_m,
        yaw_rad: p.yaw_rad,
    }
}

fn fill_pose3(p: &Pose3, m: &mut proto::Pose3) {
    set(&mut m.position_m, &p.position_m);
    set(&mut m.orientation_xyzw, &p.orientation_xyzw);
}

fn pose3_from(p: &proto::Pose3, field: &str) -> Result<Pose3, String> {
    Ok(Pose3 {
        position_m: arr(&p.position_m, &format!("{field}.position_m"))?,
        orientation_xyzw: arr(&p.orientation_xyzw, &format!("{field}.orientation_xyzw"))?,
    })
}

/// `mrl.Belief`: an estimator's belief over `x = [p, v]` (Eq. 5.3), after a step or (as an
/// [`localization::estimator::InitialState`]) the one a reset takes.
fn fill_belief(b: &Estimate, m: &mut proto::Belief) {
    set(&mut m.position_m, b.position.as_slice());
    set(&mut m.velocity_mps, b.velocity.as_slice());
    set_mat3(&mut m.position_cov_m2, &mat3_from_na(&b.position_cov));
    set_mat3(&mut m.velocity_cov_m2ps2, &mat3_from_na(&b.velocity_cov));
}

fn belief_from(b: &proto::Belief, field: &str) -> Result<Estimate, String> {
    let v3 = |v: &[f64], name: &str| arr(v, &format!("{field}.{name}")).map(|a| vec3_to_na(&a));
    let m3 = |v: &[f64], name: &str| mat3_from(v, &format!("{field}.{name}")).map(|m| mat3_to_na(&m));
    Ok(Estimate {
        position: v3(&b.position_m, "position_m")?,
        velocity: v3(&b.velocity_mps, "velocity_mps")?,
        position_cov: m3(&b.position_cov_m2, "position_cov_m2")?,
        velocity_cov: m3(&b.velocity_cov_m2ps2, "velocity_cov_m2ps2")?,
    })
}

impl Record for RunHeader {
    record_message!(proto::RunHeader, RUN_HEADER, header);

    fn fill(&self, msg: &mut proto::RunHeader) {
        *msg = proto::RunHeader {
            world_name: self.world_name.clone(),
            seed: self.seed,
            robots: self
                .robots
                .iter()
                .map(|r| proto::RobotInfo {
                    id: r.id,
                    radius_m: r.radius_m,
                    height_m: r.height_m,
                })
                .collect(),
            walls: self
                .walls
                .iter()
                .map(|w| proto::WallInfo {
                    start_m: w.start_m.to_vec(),
                    end_m: w.end_m.to_vec(),
                    thickness_m: w.thickness_m,
                    height_m: w.height_m,
                })
                .collect(),
            floor_patches: self
                .floor_patches
                .iter()
                .map(|p| proto::FloorPatchInfo {
                    min_m: p.min_m.to_vec(),
                    max_m: p.max_m.to_vec(),
                    mu: p.mu,
                })
                .collect(),
            uav_arm_length_m: self.uav_arm_length_m,
            estimators: self.estimators.clone(),
            active_estimator: self.active_estimator.clone(),
            settings_json: self.settings_json.clone(),
        };
    }

    fn from_msg(m: proto::RunHeader) -> Result<Self, String> {
        let walls = each(&m.walls, "walls", |w| {
            Ok(WallInfo {
                start_m: arr(&w.start_m, "start_m")?,
                end_m: arr(&w.end_m, "end_m")?,
                thickness_m: w.thickness_m,
                height_m: w.height_m,
            })
        })?;
        let floor_patches = each(&m.floor_patches, "floor_patches", |p| {
            Ok(FloorPatchInfo {
                min_m: arr(&p.min_m, "min_m")?,
                max_m: arr(&p.max_m, "max_m")?,
                mu: p.mu,
            })
        })?;
        Ok(Self {
            robots: m
                .robots
                .iter()
                .map(|r| RobotInfo {
                    id: r.id,
                    radius_m: r.radius_m,
                    height_m: r.height_m,
                })
                .collect(),
            walls,
            floor_patches,
            world_name: m.world_name,
            seed: m.seed,
            uav_arm_length_m: m.uav_arm_length_m,
            estimators: m.estimators,
            active_estimator: m.active_estimator,
            settings_json: m.settings_json,
        })
    }
}

impl Record for TruthFrame {
    record_message!(proto::Truth, TRUTH, truth);

    fn fill(&self, m: &mut proto::Truth) {
        m.t_ns = self.t_ns;
        fill_each(&mut m.robots, &self.robots, |p, d| *d = pose2(p));
        fill_opt(&mut m.uav, Some(&self.uav), fill_pose3);
        set(&mut m.uav_velocity_mps, &self.uav_velocity_mps);
        set(
            &mut m.uav_setpoint_m,
            self.uav_setpoint_m.as_ref().map_or(&[], |s| s.as_slice()),
        );
    }

    fn from_msg(m: proto::Truth) -> Result<Self, String> {
        Ok(Self {
            t_ns: m.t_ns,
            robots: m.robots.iter().map(pose2_from).collect(),
            uav: pose3_from(&present(m.uav, "uav")?, "uav")?,
            uav_velocity_mps: arr(&m.uav_velocity_mps, "uav_velocity_mps")?,
            uav_setpoint_m: if m.uav_setpoint_m.is_empty() {
                None
            } else {
                Some(arr(&m.uav_setpoint_m, "uav_setpoint_m")?)
            },
        })
    }
}

impl Record for RobotEstimateFrame {
    record_message!(proto::RobotEstimate, ROBOT_ESTIMATE, robot_estimate);

    fn fill(&self, m: &mut proto::RobotEstimate) {
        m.t_ns = self.t_ns;
        m.robot_id = self.robot_id;
        m.pose = Some(pose2(&self.pose));
        set_mat3(&mut m.covariance, &self.covariance);
    }

    fn from_msg(m: proto::RobotEstimate) -> Result<Self, String> {
        Ok(Self {
            t_ns: m.t_ns,
            robot_id: m.robot_id,
            pose: pose2_from(&present(m.pose, "pose")?),
            covariance: mat3_from(&m.covariance, "covariance")?,
        })
    }
}

impl Record for CameraRangeFrame {
    record_message!(proto::CameraRange, CAMERA_RANGE, camera_range);

    fn fill(&self, m: &mut proto::CameraRange) {
        m.t_ns = self.t_ns;
        m.robot_id = self.robot_id;
        m.range_m = self.range_m;
        m.range_var_m2 = self.range_var_m2;
        set(&mut m.station_m, &self.station_m);
        set_mat3(&mut m.station_cov_m2, &self.station_cov_m2);
    }

    fn from_msg(m: proto::CameraRange) -> Result<Self, String> {
        Ok(Self {
            t_ns: m.t_ns,
            robot_id: m.robot_id,
            range_m: m.range_m,
            range_var_m2: m.range_var_m2,
            station_m: arr(&m.station_m, "station_m")?,
            station_cov_m2: mat3_from(&m.station_cov_m2, "station_cov_m2")?,
        })
    }
}

fn fill_range_input(r: &RangeInput, m: &mut proto::RangeInput) {
    m.robot_id = r.robot_id;
    set(&mut m.station_m, &r.station_m);
    set_mat3(&mut m.station_cov_m2, &r.station_cov_m2);
    m.range_m = r.range_m;
    m.range_var_m2 = r.range_var_m2;
    m.fresh = r.fresh;
    m.measured_t_ns = r.measured_t_ns;
}

fn range_input_from(r: &proto::RangeInput) -> Result<RangeInput, String> {
    Ok(RangeInput {
        robot_id: r.robot_id,
        station_m: arr(&r.station_m, "station_m")?,
        station_cov_m2: mat3_from(&r.station_cov_m2, "station_cov_m2")?,
        range_m: r.range_m,
        range_var_m2: r.range_var_m2,
        fresh: r.fresh,
        measured_t_ns: r.measured_t_ns,
    })
}

/// An update's outcome as its protobuf oneof. A failure is recorded as its error's message;
/// a failure read back from a recording ([`LocalizationError::Recorded`]) as the message it
/// holds, so that it is recorded again unchanged.
fn outcome_msg(u: &UpdateOutcome) -> proto::estimator_state::Outcome {
    use proto::estimator_state::Outcome;
    match u {
        UpdateOutcome::Accepted(r) => Outcome::Accepted(proto::UpdateReport {
            nis: r.nis,
            dof: r.dof as u32,
            accepted: r.accepted as u32,
            rejected: r.rejected as u32,
            ess: r.ess,
            recovered: r.recovered,
        }),
        UpdateOutcome::Gated { nis, threshold } => Outcome::Gated(proto::Gated {
            nis: *nis,
            threshold: *threshold,
        }),
        UpdateOutcome::Failed(LocalizationError::Recorded { message }) => Outcome::Failed(message.clone()),
        UpdateOutcome::Failed(e) => Outcome::Failed(e.to_string()),
    }
}

/// A recorded outcome back: a failure as [`LocalizationError::Recorded`] with its message.
fn outcome_from(o: proto::estimator_state::Outcome) -> UpdateOutcome {
    use proto::estimator_state::Outcome;
    match o {
        Outcome::Accepted(r) => UpdateOutcome::Accepted(UpdateReport {
            nis: r.nis,
            dof: r.dof as usize,
            accepted: r.accepted as usize,
            rejected: r.rejected as usize,
            ess: r.ess,
            recovered: r.recovered,
        }),
        Outcome::Gated(g) => UpdateOutcome::Gated {
            nis: g.nis,
            threshold: g.threshold,
        },
        Outcome::Failed(message) => UpdateOutcome::Failed(LocalizationError::Recorded { message }),
    }
}

fn fill_estimator_state(e: &EstimatorState, m: &mut proto::EstimatorState) {
    set_str(&mut m.name, &e.name);
    fill_opt(&mut m.reset, e.reset.as_ref(), fill_belief);
    m.predicted = e.predicted;
    m.measurement = match e.measurement {
        MeasurementUsed::None => proto::MeasurementUsed::None,
        MeasurementUsed::Fix => proto::MeasurementUsed::Fix,
        MeasurementUsed::Ranges => proto::MeasurementUsed::Ranges,
    } as i32;
    m.outcome = e.outcome.as_ref().map(outcome_msg);
    fill_opt(&mut m.belief, e.belief.as_ref(), fill_belief);
    m.nees = e.nees;
}

fn estimator_state_from(e: proto::EstimatorState) -> Result<EstimatorState, String> {
    let measurement = match proto::MeasurementUsed::try_from(e.measurement) {
        Ok(proto::MeasurementUsed::None) => MeasurementUsed::None,
        Ok(proto::MeasurementUsed::Fix) => MeasurementUsed::Fix,
        Ok(proto::MeasurementUsed::Ranges) => MeasurementUsed::Ranges,
        Err(_) => return Err(format!("measurement {} is not a MeasurementUsed", e.measurement)),
    };
    Ok(EstimatorState {
        reset: (e.reset.as_ref().map(|b| belief_from(b, "reset"))).transpose()?,
        predicted: e.predicted,
        measurement,
        outcome: e.outcome.map(outcome_from),
        belief: e.belief.as_ref().map(|b| belief_from(b, "belief")).transpose()?,
        nees: e.nees,
        name: e.name,
    })
}

impl Record for MrlStepFrame {
    record_message!(proto::MrlStep, MRL_STEP, step);

    fn fill(&self, m: &mut proto::MrlStep) {
        let f = &self.fix_failures;
        m.t_ns = self.t_ns;
        m.step = self.step;
        m.dt_s = self.dt_s;
        set(&mut m.u_t_mps, &self.u_t_mps);
        fill_opt(&mut m.triad, self.triad.as_ref(), |t, d| {
            d.robots.clear();
            d.robots.extend_from_slice(&t.robots);
            d.number = t.number;
        });
        fill_opt(&mut m.fix, self.fix.as_ref(), |x, d| {
            set(&mut d.z_m, x.position.as_slice());
            set_mat3(&mut d.q_t_m2, &mat3_from_na(&x.covariance));
        });
        fill_each(&mut m.ranges, &self.ranges, fill_range_input);
        // The record's counts are u32: a count beyond it is recorded as u32::MAX.
        let count = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
        m.fix_failures = (*f != FixFailures::default()).then_some(proto::FixFailureCounts {
            collinear: count(f.collinear),
            no_intersection: count(f.no_intersection),
            no_real_height: count(f.no_real_height),
            other: count(f.other),
        });
        fill_each(&mut m.estimators, &self.estimators, fill_estimator_state);
    }

    fn from_msg(m: proto::MrlStep) -> Result<Self, String> {
        let triad = match m.triad {
            None => None,
            Some(t) => Some(TriadChoice {
                robots: t
                    .robots
                    .as_slice()
                    .try_into()
                    .map_err(|_| format!("triad.robots has {} ids, not 3", t.robots.len()))?,
                number: t.number,
            }),
        };
        let fix = match m.fix {
            None => None,
            Some(x) => Some(Fix {
                position: vec3_to_na(&arr(&x.z_m, "fix.z_m")?),
                covariance: mat3_to_na(&mat3_from(&x.q_t_m2, "fix.q_t_m2")?),
            }),
        };
        let f = m.fix_failures.unwrap_or_default();
        Ok(Self {
            t_ns: m.t_ns,
            step: m.step,
            dt_s: m.dt_s,
            u_t_mps: arr(&m.u_t_mps, "u_t_mps")?,
            triad,
            fix,
            ranges: each(&m.ranges, "ranges", range_input_from)?,
            fix_failures: FixFailures {
                collinear: u64::from(f.collinear),
                no_intersection: u64::from(f.no_intersection),
                no_real_height: u64::from(f.no_real_height),
                other: u64::from(f.other),
            },
            estimators: each(m.estimators, "estimators", estimator_state_from)?,
        })
    }
}

impl Record for MrlInputsFrame {
    record_message!(proto::MrlInputs, MRL_INPUTS, inputs);

    fn fill(&self, m: &mut proto::MrlInputs) {
        use proto::mrl_input::Input;
        m.t_ns = self.t_ns;
        m.step = self.step;
        set(&mut m.u_t_mps, &self.u_t_mps);
        fill_each(&mut m.inputs, &self.inputs, |r, d| match *r {
            MrlInput::RobotPose {
                robot_index,
                t_ns,
                position,
                covariance,
            } => {
                if !matches!(d.input, Some(Input::Pose(_))) {
                    d.input = Some(Input::Pose(proto::PoseInput::default()));
                }
                if let Some(Input::Pose(p)) = &mut d.input {
                    p.robot_index = robot_index as u32;
                    p.t_ns = t_ns;
                    set(&mut p.station_m, position.as_slice());
                    set_mat3(&mut p.station_cov_m2, &mat3_from_na(&covariance));
                }
            }
            MrlInput::Range {
                robot_index,
                t_ns,
                range_m,
                sigma_m,
            } => {
                d.input = Some(Input::Range(proto::RangeReading {
                    robot_index: robot_index as u32,
                    t_ns,
                    range_m,
                    sigma_m,
                }));
            }
            // Not a recorded input (the frame's own step is its `t_ns` and `u_t_mps`): the
            // writers refuse such a frame (`MrlInputsFrame::validate`) before encoding it.
            MrlInput::Step { .. } => d.input = None,
        });
        m.beliefs_fnv1a = self.beliefs_fnv1a;
        m.solvability_check_fnv1a = self.solvability.map(|c| c.fingerprint);
        m.solvable = self.solvability.map(|c| c.solvable);
    }

    fn from_msg(m: proto::MrlInputs) -> Result<Self, String> {
        use proto::mrl_input::Input;
        let input = |r: &proto::MrlInput| -> Result<MrlInput, String> {
            match &r.input {
                Some(Input::Pose(p)) => Ok(MrlInput::RobotPose {
                    robot_index: p.robot_index as usize,
                    t_ns: p.t_ns,
                    position: vec3_to_na(&arr(&p.station_m, "pose.station_m")?),
                    covariance: mat3_to_na(&mat3_from(&p.station_cov_m2, "pose.station_cov_m2")?),
                }),
                Some(Input::Range(g)) => Ok(MrlInput::Range {
                    robot_index: g.robot_index as usize,
                    t_ns: g.t_ns,
                    range_m: g.range_m,
                    sigma_m: g.sigma_m,
                }),
                None => Err("input is missing (neither pose nor range)".into()),
            }
        };
        Ok(Self {
            t_ns: m.t_ns,
            step: m.step,
            u_t_mps: arr(&m.u_t_mps, "u_t_mps")?,
            inputs: each(&m.inputs, "inputs", input)?,
            beliefs_fnv1a: m.beliefs_fnv1a,
            solvability: match (m.solvability_check_fnv1a, m.solvable) {
                (Some(fingerprint), Some(solvable)) => Some(SolvabilityVerdict {
                    fingerprint,
                    solvable,
                }),
                (None, None) => None,
                _ => return Err("solvability_check_fnv1a and solvable come together".into()),
            },
        })
    }
}

impl Record for MetricsFrame {
    record_message!(proto::Metrics, METRICS, metrics);

    fn fill(&self, m: &mut proto::Metrics) {
        m.t_ns = self.t_ns;
        m.step = self.step;
        fill_each(&mut m.estimators, &self.estimators, |e, d| {
            set_str(&mut d.name, &e.name);
            set(&mut d.error_m, &e.error_m);
            d.nees = e.nees;
            d.nis = e.nis;
        });
        fill_each(&mut m.robots, &self.robots, |r, d| {
            d.robot_id = r.robot_id;
            set(&mut d.error_xy_m, &r.error_xy_m);
            d.error_yaw_rad = r.error_yaw_rad;
        });
        m.dop = self.dop;
        m.sep_m = self.sep_m;
        m.solvability = self.solvability;
        m.triad_number = self.triad_number;
    }

    fn from_msg(m: proto::Metrics) -> Result<Self, String> {
        let estimators = each(m.estimators, "estimators", |e| {
            Ok(EstimatorMetrics {
                error_m: arr(&e.error_m, "error_m")?,
                name: e.name,
                nees: e.nees,
                nis: e.nis,
            })
        })?;
        let robots = each(&m.robots, "robots", |r| {
            Ok(RobotMetrics {
                robot_id: r.robot_id,
                error_xy_m: arr(&r.error_xy_m, "error_xy_m")?,
                error_yaw_rad: r.error_yaw_rad,
            })
        })?;
        Ok(Self {
            t_ns: m.t_ns,
            step: m.step,
            estimators,
            robots,
            dop: m.dop,
            sep_m: m.sep_m,
            solvability: m.solvability,
            triad_number: m.triad_number,
        })
    }
}

impl Record for FormationFrame {
    record_message!(proto::Formation, FORMATION, formation);

    fn fill(&self, m: &mut proto::Formation) {
        m.t_ns = self.t_ns;
        set(&mut m.center_m, &self.center_m);
        m.heading_rad = self.heading_rad;
        set(&mut m.u_c, &self.u_c);
        m.solvability = self.solvability;
    }

    fn from_msg(m: proto::Formation) -> Result<Self, String> {
        Ok(Self {
            t_ns: m.t_ns,
            center_m: arr(&m.center_m, "center_m")?,
            heading_rad: m.heading_rad,
            u_c: arr(&m.u_c, "u_c")?,
            solvability: m.solvability,
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    fn bits(m: &Mat3) -> Vec<u64> {
        m.iter().flatten().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn matrices_round_trip_bit_for_bit_in_both_forms() {
        let sym = [
            [0.1 + 0.2, -1e-300, 3.0],
            [-1e-300, 7.5e12, -0.0],
            [3.0, -0.0, f64::NAN],
        ];
        let full = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.000000000000002]];
        assert_eq!(mat3(&sym).len(), 6, "upper triangle");
        assert_eq!(mat3(&full).len(), 9, "row-major");
        // -0.0 and 0.0 differ in bits: not symmetric.
        let signed = [[1.0, 0.0, 0.0], [-0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert_eq!(mat3(&signed).len(), 9);
        for m in [sym, full, signed] {
            assert_eq!(bits(&mat3_from(&mat3(&m), "m").unwrap()), bits(&m));
        }
    }

    #[test]
    fn malformed_fields_are_named() {
        let e = mat3_from(&[1.0; 5], "station_cov_m2").unwrap_err();
        assert!(e.contains("station_cov_m2 has 5 numbers"), "{e}");
        let step = proto::MrlStep {
            u_t_mps: vec![0.0; 3],
            ranges: vec![
                proto::RangeInput {
                    station_m: vec![0.0; 3],
                    station_cov_m2: vec![0.0; 6],
                    ..Default::default()
                },
                proto::RangeInput {
                    station_m: vec![0.0; 2],
                    station_cov_m2: vec![0.0; 6],
                    ..Default::default()
                },
            ],
            ..Default::default()
        };
        let e = MrlStepFrame::decode(&step.encode_to_vec()).unwrap_err();
        assert_eq!(e, "ranges[1].station_m has 2 numbers, not 3");
        let e = TruthFrame::decode(&proto::Truth::default().encode_to_vec()).unwrap_err();
        assert_eq!(e, "uav is missing");
        let e = MrlStepFrame::decode(b"\x0a\xff").unwrap_err();
        assert!(e.starts_with("protobuf: "), "{e}");
    }

    #[test]
    fn gate_values_that_are_not_finite_round_trip() {
        let state = EstimatorState {
            name: "ekf".into(),
            reset: None,
            predicted: true,
            measurement: MeasurementUsed::Fix,
            outcome: Some(UpdateOutcome::Gated {
                nis: f64::NAN,
                threshold: f64::INFINITY,
            }),
            belief: None,
            nees: Some(-0.0),
        };
        let mut msg = proto::EstimatorState::default();
        fill_estimator_state(&state, &mut msg);
        let back = estimator_state_from(msg).unwrap();
        let Some(UpdateOutcome::Gated { nis, threshold }) = back.outcome else {
            panic!("{:?}", back.outcome)
        };
        assert!(nis.is_nan() && threshold == f64::INFINITY);
        assert_eq!(back.nees.map(f64::to_bits), Some((-0.0f64).to_bits()));
    }

    fn belief(x: f64) -> Estimate {
        Estimate {
            position: Vector3::new(x, 2.0, 3.0),
            velocity: Vector3::new(0.1, 0.2, 0.3),
            position_cov: Matrix3::new(1.0, 0.1, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0, 2.0),
            velocity_cov: Matrix3::new(1.0, 0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 1.0),
        }
    }

    fn step(ranges: usize, reset: bool, outcome: Option<UpdateOutcome>) -> MrlStepFrame {
        MrlStepFrame {
            t_ns: 10,
            step: 1,
            dt_s: 0.01,
            u_t_mps: [0.0, 1.0, 0.0],
            triad: reset.then_some(TriadChoice {
                robots: [1, 2, 3],
                number: 1,
            }),
            fix: None,
            ranges: (0..ranges)
                .map(|i| RangeInput {
                    robot_id: i as u32 + 1,
                    station_m: [i as f64, 0.0, 0.3],
                    station_cov_m2: [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.0]],
                    range_m: 2.0,
                    range_var_m2: 0.0025,
                    fresh: i % 2 == 0,
                    measured_t_ns: 5,
                })
                .collect(),
            fix_failures: FixFailures {
                collinear: u64::from(reset),
                ..Default::default()
            },
            estimators: vec![EstimatorState {
                name: if reset { "ekf".into() } else { "pf".into() },
                reset: reset.then(|| belief(0.5)),
                predicted: !reset,
                measurement: MeasurementUsed::Ranges,
                outcome,
                belief: (!reset).then(|| belief(1.5)),
                nees: reset.then_some(2.0),
            }],
        }
    }

    #[test]
    fn a_reused_message_encodes_exactly_like_a_fresh_one() {
        let gated = Some(UpdateOutcome::Gated {
            nis: 30.0,
            threshold: 11.3,
        });
        let failed = Some(UpdateOutcome::Failed(LocalizationError::Recorded {
            message: "degenerate".into(),
        }));
        let frames = [
            step(3, true, gated.clone()),
            step(1, false, None),
            step(4, true, failed),
            step(0, false, gated),
        ];
        let mut scratch = Scratch::default();
        let mut buf = Vec::new();
        for f in &frames {
            f.encode_into(&mut scratch, &mut buf);
            assert_eq!(
                buf,
                f.to_msg().encode_to_vec(),
                "step with {} ranges",
                f.ranges.len()
            );
            assert_eq!(MrlStepFrame::decode(&buf).unwrap(), *f);
        }
        let inputs = |poses: bool| MrlInputsFrame {
            t_ns: 1,
            step: 2,
            u_t_mps: [0.0; 3],
            inputs: (0..3)
                .map(|i| {
                    if poses == (i % 2 == 0) {
                        MrlInput::RobotPose {
                            robot_index: i,
                            t_ns: 3,
                            position: Vector3::new(1.0, 2.0, 0.3),
                            covariance: Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0)),
                        }
                    } else {
                        MrlInput::Range {
                            robot_index: i,
                            t_ns: 4,
                            range_m: 2.0,
                            sigma_m: 0.05,
                        }
                    }
                })
                .collect(),
            beliefs_fnv1a: 7,
            solvability: poses.then_some(SolvabilityVerdict {
                fingerprint: 0x0123_4567_89ab_cdef,
                solvable: true,
            }),
        };
        for f in [inputs(true), inputs(false), inputs(true)] {
            f.encode_into(&mut scratch, &mut buf);
            assert_eq!(buf, f.to_msg().encode_to_vec());
            assert_eq!(MrlInputsFrame::decode(&buf).unwrap(), f);
        }
    }
}
