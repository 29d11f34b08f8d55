//! The MRL node's step output to its `recordings` step record and back, the fingerprint of the
//! estimators' beliefs, and the ground truth as a `recordings` frame.

#[cfg(doc)]
use localization::LocalizationError;
use localization::estimator::mahalanobis2;
use localization::triad::Triad;
use nalgebra::{Matrix3, Vector3};
use recordings::geometry::{mat3_from_na, mat3_to_na, vec3_from_na, vec3_to_na};
use recordings::{
    self as rec, EstimatorState, MeasurementUsed, MrlStepFrame, Pose3, RangeInput, RecordingError, RunHeader,
    TriadChoice, TruthFrame,
};

use crate::Simulation;
use crate::metrics::Fnv1a;
use crate::mrl::{EstimatorKind, EstimatorOutput, FixOutput, MrlStepOutput, RangeUsed, TriadSource};
use robots::units::s_from_ns;

pub(super) fn estimator_kind(name: &str) -> Option<EstimatorKind> {
    [EstimatorKind::Ekf, EstimatorKind::Pf, EstimatorKind::RangeEkf]
        .into_iter()
        .find(|k| k.name() == name)
}

/// The fingerprint of every estimator's belief after a step, as documented on
/// [`rec::MrlInputsFrame::beliefs_fnv1a`]: FNV-1a (64 bit) over 64-bit words, for each estimator
/// the word 1 and the bits of position, velocity, position covariance and velocity covariance
/// (row-major), or the word 0 without a belief.
pub fn beliefs_fnv1a(out: &MrlStepOutput) -> u64 {
    let mut h = Fnv1a::new();
    for e in &out.estimators {
        match &e.estimate {
            None => h.word(0),
            Some(est) => {
                h.word(1);
                h.values(
                    est.position
                        .iter()
                        .chain(est.velocity.iter())
                        .copied()
                        .chain(row_major(&est.position_cov))
                        .chain(row_major(&est.velocity_cov)),
                );
            }
        }
    }
    h.finish()
}

/// The entries of a 3x3 matrix row by row.
pub(super) fn row_major(m: &Matrix3<f64>) -> impl Iterator<Item = f64> + '_ {
    (0..3).flat_map(move |r| (0..3).map(move |c| m[(r, c)]))
}

/// The ground truth of `sim` now, with the quadrotor's setpoint (identity pose and no setpoint
/// when the world has no quadrotor).
pub fn truth_frame(sim: &Simulation) -> TruthFrame {
    let truth = sim.truth();
    let (uav, velocity) = match &truth.quadrotor {
        Some(q) => {
            let c = q.world_from_body.coords;
            (
                Pose3 {
                    position_m: vec3_from_na(&q.position_m),
                    orientation_xyzw: [c.x, c.y, c.z, c.w],
                },
                vec3_from_na(&q.velocity_mps),
            )
        }
        None => (Pose3::IDENTITY, [0.0; 3]),
    };
    TruthFrame {
        t_ns: truth.t_ns,
        robots: truth
            .robots
            .iter()
            .map(|r| rec::Pose2 {
                x_m: r.position_m.x,
                y_m: r.position_m.y,
                yaw_rad: r.yaw_rad,
            })
            .collect(),
        uav,
        uav_velocity_mps: velocity,
        uav_setpoint_m: sim
            .quadrotor
            .as_ref()
            .filter(|_| truth.quadrotor.is_some())
            .map(|q| vec3_from_na(&q.setpoint.position_m)),
    }
}

/// The step record of one MRL step output: `ids` are the robots' ids in node order (robot
/// index `i` has id `ids[i]`); `truth` the true quadrotor position for the NEES.
pub fn step_frame(
    out: &MrlStepOutput,
    step: u64,
    header: &RunHeader,
    ids: &[u32],
    truth: Option<&Vector3<f64>>,
) -> MrlStepFrame {
    let id = |robot: usize| ids.get(robot.wrapping_sub(1)).copied().unwrap_or(robot as u32);
    let initialising = out.fix.is_some_and(|f| f.initialisation);
    let estimators = header
        .estimators
        .iter()
        .zip(&out.estimators)
        .map(|(name, e)| {
            let (measurement, update) = match (&e.fix_update, &e.range_update) {
                (Some(u), _) => (MeasurementUsed::Fix, Some(u)),
                (None, Some(u)) => (MeasurementUsed::Ranges, Some(u)),
                (None, None) => (MeasurementUsed::None, None),
            };
            EstimatorState {
                name: name.clone(),
                reset: out.initial,
                predicted: out.initialised && !initialising,
                measurement,
                outcome: update.cloned(),
                belief: e.estimate,
                nees: e
                    .estimate
                    .as_ref()
                    .zip(truth)
                    .and_then(|(est, x)| mahalanobis2(&(est.position - x), &est.position_cov).ok())
                    .filter(|v| v.is_finite()),
            }
        })
        .collect();
    MrlStepFrame {
        t_ns: out.t_ns,
        step,
        dt_s: out.dt_s,
        u_t_mps: vec3_from_na(&out.u_t),
        triad: out.triad.map(|t| TriadChoice {
            robots: t.robots.map(id),
            number: t.number as u32,
        }),
        fix: out.fix.map(|f| f.fix),
        ranges: out
            .ranges
            .iter()
            .map(|r| RangeInput {
                robot_id: id(r.robot),
                station_m: vec3_from_na(&r.station),
                station_cov_m2: mat3_from_na(&r.station_cov),
                range_m: r.range_used_m,
                range_var_m2: r.sigma_m * r.sigma_m,
                fresh: r.fresh,
                measured_t_ns: r.t_ns,
            })
            .collect(),
        fix_failures: out.fix_failures,
        estimators,
    }
}

/// The MRL step output a step record stands for, as far as the metrics need it (beliefs,
/// updates, the initial state, triad, fix, failure counts, ranges with their stations). Not
/// recorded, left at zero: the fix's range ages, the ranges' displacements and `in_fix`; a
/// failed update's error comes back as [`LocalizationError::Recorded`] with its message. A
/// record that names a robot or an estimator the header does not, or a fix without a triad,
/// is a [`RecordingError::Decode`].
pub fn step_output(frame: &MrlStepFrame, header: &RunHeader) -> Result<MrlStepOutput, RecordingError> {
    let bad = |reason: String| RecordingError::Decode {
        topic: "/mrl/step".into(),
        index: usize::try_from(frame.step).unwrap_or(usize::MAX),
        log_time_ns: u64::try_from(frame.t_ns).unwrap_or(0),
        reason,
    };
    let node_robot = |id: u32| {
        header
            .robots
            .iter()
            .position(|r| r.id == id)
            .map(|i| i + 1)
            .ok_or_else(|| bad(format!("robot id {id} is not among the header's robots")))
    };
    let triad = match frame.triad {
        Some(t) => {
            let mut robots = [
                node_robot(t.robots[0])?,
                node_robot(t.robots[1])?,
                node_robot(t.robots[2])?,
            ];
            robots.sort_unstable();
            Some(Triad {
                robots,
                number: t.number as usize,
            })
        }
        None => None,
    };
    let initial = frame.estimators.iter().find_map(|e| e.reset);
    let initialising = initial.is_some() && frame.estimators.iter().all(|e| !e.predicted);
    let estimators: Vec<EstimatorOutput> = frame
        .estimators
        .iter()
        .map(|e| {
            let kind =
                estimator_kind(&e.name).ok_or_else(|| bad(format!("unknown estimator {:?}", e.name)))?;
            let update = e.outcome.clone();
            Ok(EstimatorOutput {
                kind,
                estimate: e.belief,
                fix_update: if e.measurement == MeasurementUsed::Fix {
                    update.clone()
                } else {
                    None
                },
                range_update: if e.measurement == MeasurementUsed::Ranges {
                    update
                } else {
                    None
                },
            })
        })
        .collect::<Result<_, RecordingError>>()?;
    let fix = match (frame.fix, triad) {
        (Some(x), Some(triad)) => Some(FixOutput {
            triad,
            fix: x,
            mean_range_age_s: 0.0,
            max_range_age_s: 0.0,
            initialisation: initialising,
        }),
        (Some(_), None) => return Err(bad("a fix without a triad".into())),
        (None, _) => None,
    };
    let ranges = frame
        .ranges
        .iter()
        .map(|r| {
            Ok(RangeUsed {
                robot: node_robot(r.robot_id)?,
                t_ns: r.measured_t_ns,
                age_s: s_from_ns(frame.t_ns - r.measured_t_ns),
                range_m: r.range_m,
                // sqrt(fl(s * s)) == s for every double without over- or underflow.
                sigma_m: r.range_var_m2.sqrt(),
                range_used_m: r.range_m,
                displacement_m: Vector3::zeros(),
                station: vec3_to_na(&r.station_m),
                station_cov: mat3_to_na(&r.station_cov_m2),
                fresh: r.fresh,
                in_fix: false,
            })
        })
        .collect::<Result<_, RecordingError>>()?;
    let active = header
        .estimators
        .iter()
        .position(|n| *n == header.active_estimator)
        .ok_or_else(|| {
            bad(format!(
                "active estimator {:?} is not recorded",
                header.active_estimator
            ))
        })?;
    Ok(MrlStepOutput {
        t_ns: frame.t_ns,
        dt_s: frame.dt_s,
        u_t: vec3_to_na(&frame.u_t_mps),
        initialised: estimators.iter().any(|e| e.estimate.is_some()),
        initial,
        triad,
        triad_source: triad.map(|_| {
            if initialising {
                TriadSource::Initialisation
            } else {
                TriadSource::Policy
            }
        }),
        fix,
        fix_failures: frame.fix_failures,
        fix_error: None,
        ranges,
        estimators,
        active,
    })
}
