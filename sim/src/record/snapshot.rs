//! What the simulation thread copies after a step, and the frames the writer thread builds
//! from it.

use localization::estimator::mahalanobis2;
use localization::formation::FormationStatus;
use localization::propagation::{dop, sep_cholesky};
use localization::solvability::{TriadUncertainty, solvability_exact};
use localization::triad::Triad;
use nalgebra::{Matrix3, Vector3};
use recordings::geometry::{mat3_from_na, vec3_from_na, vec3_to_na};
use recordings::{
    self as rec, CameraRangeFrame, EstimatorMetrics, FormationFrame, FrameSink, LaserScanFrame, LogEvent,
    LogLevel, MetricsFrame, MrlInputsFrame, RecordingError, RobotEstimateFrame, RobotMetrics, RunHeader,
    TruthFrame,
};

use crate::metrics::{LOST_AFTER_S, SolvabilityVerdict, TRACKED_THRESHOLD_M};
use crate::mrl::{MrlInput, MrlStepOutput, TriadSource, UpdateOutcome};
use crate::sensors::{CameraEvent, CameraOutcome};
use robots::units::{ns_from_s, s_from_ns};

use super::*;

/// One robot's own estimate at a state-rate instant.
#[derive(Debug, Clone, Copy)]
pub(super) struct RobotSnapshot {
    pub(super) id: u32,
    /// `(x, y, yaw)`.
    pub(super) pose: Vector3<f64>,
    /// Covariance of `(x, y, yaw)`.
    pub(super) covariance: Matrix3<f64>,
}

/// A camera event with the station as the robot estimated it then.
#[derive(Debug, Clone, Copy)]
pub(super) struct CameraSnapshot {
    pub(super) event: CameraEvent,
    pub(super) station_xy_m: [f64; 2],
    pub(super) station_cov: Matrix3<f64>,
}

/// An MRL step as the recorder takes it: the node's output, its inputs since the previous
/// step, and the metrics' solvability check of the step.
#[derive(Debug, Clone)]
pub(super) struct StepSnapshot {
    /// The node's output of the step.
    pub(super) out: MrlStepOutput,
    /// The node's inputs since the previous step.
    pub(super) inputs: Vec<MrlInput>,
    /// The metrics' solvability check of the step.
    pub(super) solvability: Option<SolvabilityVerdict>,
}

/// What one physics step left to record, copied cheaply on the simulation thread; the frames
/// are built from it on the writer thread.
#[derive(Debug, Clone, Default)]
pub(super) struct Snapshot {
    pub(super) t_ns: i64,
    /// The truth now (when it is recorded or the metrics need it).
    pub(super) truth: Option<TruthFrame>,
    /// Whether `truth` is written as a frame.
    pub(super) write_truth: bool,
    pub(super) cameras: Vec<CameraSnapshot>,
    /// The node's output and its inputs since the previous step, when it stepped.
    pub(super) step: Option<Box<StepSnapshot>>,
    /// The robots' estimates, at the state rate.
    pub(super) robots: Vec<RobotSnapshot>,
    /// The formation controller's state, at the state rate.
    pub(super) formation: Option<FormationStatus>,
    pub(super) scans: Vec<LaserScanFrame>,
    pub(super) slice: Option<SliceJob>,
    /// The final event (the run's end).
    pub(super) event: Option<LogEvent>,
}

/// Builds the frames from the snapshots on the writer thread and writes them.
pub(super) struct FrameBuilder {
    pub(super) sink: Tee,
    pub(super) header: RunHeader,
    pub(super) ids: Vec<u32>,
    pub(super) camera_height_m: f64,
    pub(super) steps: u64,
    pub(super) last_output: Option<MrlStepOutput>,
    pub(super) last_triad: Option<usize>,
    pub(super) last_q_t: Option<Matrix3<f64>>,
    pub(super) tracking: Vec<TrackState>,
    pub(super) cameras: Vec<CameraState>,
}

impl FrameBuilder {
    fn event(
        &mut self,
        t_ns: i64,
        level: LogLevel,
        source: String,
        text: String,
    ) -> Result<(), RecordingError> {
        self.sink.write_event(&LogEvent {
            t_ns,
            level,
            source,
            text,
        })
    }

    pub(super) fn write(&mut self, snap: Snapshot) -> Result<(), RecordingError> {
        if let (Some(truth), true) = (&snap.truth, snap.write_truth) {
            self.sink.write_truth(truth)?;
        }
        for cam in &snap.cameras {
            self.camera(cam)?;
        }
        if let Some(step) = snap.step {
            let StepSnapshot {
                out,
                inputs,
                solvability,
            } = *step;
            self.step(&out, &inputs, solvability, snap.truth.as_ref())?;
            self.last_output = Some(out);
        }
        for robot in &snap.robots {
            let p = robot.pose;
            self.sink.write_robot_estimate(&RobotEstimateFrame {
                t_ns: snap.t_ns,
                robot_id: robot.id,
                pose: rec::Pose2 {
                    x_m: p.x,
                    y_m: p.y,
                    yaw_rad: p.z,
                },
                covariance: mat3_from_na(&robot.covariance),
            })?;
        }
        if !snap.robots.is_empty()
            && let (Some(out), Some(truth)) = (&self.last_output, &snap.truth)
        {
            let frame = self.metrics_frame(snap.t_ns, out, truth, &snap.robots);
            self.sink.write_metrics(&frame)?;
        }
        if let Some(status) = &snap.formation {
            self.sink.write_formation(&FormationFrame {
                t_ns: snap.t_ns,
                center_m: [status.center.x, status.center.y],
                heading_rad: status.psi_c_rad,
                u_c: vec3_from_na(&status.u_c),
                solvability: Some(status.solvability).filter(|v| v.is_finite()),
            })?;
        }
        for scan in &snap.scans {
            self.sink.write_laser_scan(scan)?;
        }
        if let Some(job) = &snap.slice {
            self.sink.write_solvability(&job.compute())?;
        }
        if let Some(e) = &snap.event {
            self.sink.write_event(e)?;
        }
        Ok(())
    }

    fn camera(&mut self, cam: &CameraSnapshot) -> Result<(), RecordingError> {
        let ev = cam.event;
        let Some(i) = self.ids.iter().position(|id| *id == ev.robot_id) else {
            return Ok(());
        };
        let source = format!("robot_{} camera", ev.robot_id);
        let state = match ev.outcome {
            CameraOutcome::Range { range_m, sigma_m } => {
                self.sink.write_camera_range(&CameraRangeFrame {
                    t_ns: ev.t_ns,
                    robot_id: ev.robot_id,
                    range_m,
                    range_var_m2: sigma_m * sigma_m,
                    station_m: [cam.station_xy_m[0], cam.station_xy_m[1], self.camera_height_m],
                    station_cov_m2: mat3_from_na(&cam.station_cov),
                })?;
                CameraState::Ranging
            }
            CameraOutcome::Dropout => {
                return self.event(
                    ev.t_ns,
                    LogLevel::Info,
                    source,
                    "dropout: the tag was not detected".into(),
                );
            }
            CameraOutcome::OutOfView { .. } => CameraState::OutOfView,
            CameraOutcome::OutOfRange => CameraState::OutOfRange,
            CameraOutcome::Occluded { .. } => CameraState::Occluded,
            CameraOutcome::NoTag => CameraState::NoTag,
        };
        if state == self.cameras[i] {
            return Ok(());
        }
        self.cameras[i] = state;
        let (level, text) = match ev.outcome {
            CameraOutcome::Range { .. } => (LogLevel::Info, "sees the tag again".to_string()),
            CameraOutcome::OutOfView { off_axis_rad } => (
                LogLevel::Warning,
                format!(
                    "lost the tag: out of view ({:.1} deg off the zenith)",
                    off_axis_rad.to_degrees()
                ),
            ),
            CameraOutcome::OutOfRange => (
                LogLevel::Warning,
                format!("lost the tag: out of range ({:.2} m)", ev.true_range_m),
            ),
            CameraOutcome::Occluded { at_m, .. } => (
                LogLevel::Warning,
                format!("lost the tag: occluded at {at_m:.2} m"),
            ),
            CameraOutcome::NoTag | CameraOutcome::Dropout => {
                (LogLevel::Warning, "lost the tag: no tag in the world".to_string())
            }
        };
        self.event(ev.t_ns, level, source, text)
    }

    fn step(
        &mut self,
        out: &MrlStepOutput,
        pending: &[MrlInput],
        solvability: Option<SolvabilityVerdict>,
        truth: Option<&TruthFrame>,
    ) -> Result<(), RecordingError> {
        let t = out.t_ns;
        self.sink.write_mrl_inputs(&MrlInputsFrame {
            t_ns: t,
            step: self.steps,
            u_t_mps: vec3_from_na(&out.u_t),
            inputs: pending.to_vec(),
            beliefs_fnv1a: beliefs_fnv1a(out),
            solvability,
        })?;
        let truth_p = truth.map(|f| vec3_to_na(&f.uav.position_m));
        let frame = step_frame(out, self.steps, &self.header, &self.ids, truth_p.as_ref());
        self.sink.write_mrl_step(&frame)?;
        self.steps += 1;
        if let Some(fix) = &out.fix {
            self.last_q_t = Some(fix.fix.covariance);
        }
        self.step_events(out, truth_p.as_ref())
    }

    fn step_events(
        &mut self,
        out: &MrlStepOutput,
        truth: Option<&Vector3<f64>>,
    ) -> Result<(), RecordingError> {
        let t = out.t_ns;
        let ids = &self.ids;
        let name = |t: &Triad| {
            let [a, b, c] = t.robots.map(|r| ids.get(r - 1).copied().unwrap_or(r as u32));
            format!("f_{a}{b}{c} (#{})", t.number)
        };
        let mut events: Vec<(LogLevel, String, String)> = Vec::new();
        if let (Some(fix), Some(triad)) = (&out.fix, &out.triad)
            && fix.initialisation
        {
            let text = format!("estimators initialised from the fix of {}", name(triad));
            events.push((LogLevel::Info, "mrl".into(), text));
        }
        if let Some(triad) = &out.triad
            && self.last_triad != Some(triad.number)
        {
            let how = match out.triad_source {
                Some(TriadSource::Fallback) => "fallback to the nearest ranges",
                Some(TriadSource::Initialisation) => "initialisation",
                _ => "policy",
            };
            events.push((
                LogLevel::Info,
                "mrl".into(),
                format!("triad {} ({how})", name(triad)),
            ));
            self.last_triad = Some(triad.number);
        }
        if out.fix_failures.total() > 0 {
            let why = out.fix_error.as_ref().map_or("-".to_string(), |e| e.to_string());
            let text = format!("fix failed ({} attempt(s)): {why}", out.fix_failures.total());
            events.push((LogLevel::Warning, "mrl".into(), text));
        }
        for (k, e) in out.estimators.iter().enumerate() {
            let source = e.kind.name();
            for update in [&e.fix_update, &e.range_update].into_iter().flatten() {
                match update {
                    UpdateOutcome::Gated { nis, threshold } => events.push((
                        LogLevel::Warning,
                        source.into(),
                        format!("update gated: NIS {nis:.2} > {threshold:.2}"),
                    )),
                    UpdateOutcome::Failed(err) => {
                        events.push((LogLevel::Error, source.into(), format!("update failed: {err}")))
                    }
                    UpdateOutcome::Accepted(r) if r.recovered => events.push((
                        LogLevel::Warning,
                        source.into(),
                        "particles re-initialised (degenerate weights)".into(),
                    )),
                    UpdateOutcome::Accepted(_) => {}
                }
            }
            let (true, Some(truth), Some(track)) = (out.initialised, truth, self.tracking.get_mut(k)) else {
                continue;
            };
            match e.estimate.map(|est| (est.position - truth).norm()) {
                Some(err) if err <= TRACKED_THRESHOLD_M => {
                    track.above_since_ns = None;
                    if track.lost {
                        track.lost = false;
                        events.push((
                            LogLevel::Info,
                            source.into(),
                            format!("tracking again (error {err:.2} m)"),
                        ));
                    }
                }
                _ => {
                    let since = *track.above_since_ns.get_or_insert(t);
                    if !track.lost && t - since >= ns_from_s(LOST_AFTER_S) {
                        track.lost = true;
                        let text = format!(
                            "lost track: error above {TRACKED_THRESHOLD_M} m since t = {:.2} s",
                            s_from_ns(since)
                        );
                        events.push((LogLevel::Warning, source.into(), text));
                    }
                }
            }
        }
        for (level, source, text) in events {
            self.event(t, level, source, text)?;
        }
        Ok(())
    }

    fn metrics_frame(
        &self,
        t_ns: i64,
        out: &MrlStepOutput,
        truth: &TruthFrame,
        robots: &[RobotSnapshot],
    ) -> MetricsFrame {
        let truth_p = vec3_to_na(&truth.uav.position_m);
        let estimators = out
            .estimators
            .iter()
            .filter_map(|e| {
                let est = e.estimate?;
                let err = est.position - truth_p;
                let nis = [&e.fix_update, &e.range_update]
                    .into_iter()
                    .flatten()
                    .find_map(|u| match u {
                        UpdateOutcome::Accepted(r) => Some(r.nis),
                        UpdateOutcome::Gated { nis, .. } => Some(*nis),
                        UpdateOutcome::Failed(_) => None,
                    })
                    .filter(|v| v.is_finite());
                Some(EstimatorMetrics {
                    name: e.kind.name().to_string(),
                    error_m: vec3_from_na(&err),
                    nees: mahalanobis2(&err, &est.position_cov)
                        .ok()
                        .filter(|v| v.is_finite()),
                    nis: if out.t_ns == t_ns { nis } else { None },
                })
            })
            .collect();
        let robots = robots
            .iter()
            .zip(&truth.robots)
            .map(|(r, t)| RobotMetrics {
                robot_id: r.id,
                error_xy_m: [r.pose.x - t.x_m, r.pose.y - t.y_m],
                error_yaw_rad: robots::wrap_angle(r.pose.z - t.yaw_rad),
            })
            .collect();
        let estimate = out.active_estimate().map(|e| e.position);
        let geometry = triad_geometry(out);
        let dop_value = geometry
            .as_ref()
            .zip(estimate)
            .and_then(|((s, _, _), x)| dop(s, &x).ok());
        let solvability = geometry.as_ref().zip(estimate).and_then(|((s, c, sigma), x)| {
            TriadUncertainty::new(*s, *c, *sigma)
                .and_then(|t| solvability_exact(&t, &x))
                .ok()
        });
        MetricsFrame {
            t_ns,
            step: self.steps.saturating_sub(1),
            estimators,
            robots,
            dop: dop_value.filter(|v| v.is_finite()),
            sep_m: self
                .last_q_t
                .and_then(|q| sep_cholesky(&q).ok())
                .filter(|v| v.is_finite()),
            solvability: solvability.filter(|v| v.is_finite()),
            triad_number: out.triad.map(|t| t.number as u32),
        }
    }
}

/// The chosen triad's stations (as the step used them), their covariances and the largest
/// range sigma.
/// Stations, their covariances and the largest range sigma of a triad.
pub(super) type TriadGeometry = ([Vector3<f64>; 3], [Matrix3<f64>; 3], f64);

pub(super) fn triad_geometry(out: &MrlStepOutput) -> Option<TriadGeometry> {
    let triad = out.triad?;
    let [a, b, c] = triad.robots.map(|id| out.range_of(id));
    let (a, b, c) = (a?, b?, c?);
    let sigma = a.sigma_m.max(b.sigma_m).max(c.sigma_m);
    Some((
        [a.station, b.station, c.station],
        [a.station_cov, b.station_cov, c.station_cov],
        sigma,
    ))
}
