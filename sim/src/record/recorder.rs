//! [`RunRecorder`]: the recorder of a running simulation, with the event state machines of the
//! estimators' tracks and the cameras.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{SyncSender, sync_channel};
use std::thread::JoinHandle;

use nalgebra::{Matrix3, Vector3};
use recordings::{self as rec, LaserScanFrame, LogEvent, LogLevel, Pose3, RecordingError, RunHeader};

use crate::Simulation;
use crate::mrl::MrlInput;
use crate::scheduler::Periodic;
use robots::units::{ns_from_s, s_from_ns};

use super::*;

/// Whether an estimator is currently following the quadrotor (for the lost-track events).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct TrackState {
    pub(super) above_since_ns: Option<i64>,
    pub(super) lost: bool,
}

/// What a camera last reported, for its events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum CameraState {
    Ranging,
    OutOfView,
    OutOfRange,
    Occluded,
    NoTag,
}

/// Snapshots per batch sent to the writer thread.
pub(super) const BATCH_SNAPSHOTS: usize = 32;

/// Records a running [`Simulation`]: create with [`RunRecorder::start`] right after
/// [`Simulation::with_mrl_input_log`], call [`RunRecorder::record`] after every
/// [`Simulation::step`], and [`RunRecorder::finish`] at the end (also after an error or an
/// interruption: it completes both files).
pub struct RunRecorder {
    pub(super) tx: Option<SyncSender<Vec<Snapshot>>>,
    pub(super) worker: Option<JoinHandle<Result<u64, RecordingError>>>,
    pub(super) failed: Arc<AtomicBool>,
    pub(super) camera_height_m: f64,
    pub(super) lrf_height_m: f64,
    pub(super) sigma_l_m: f64,
    pub(super) state_task: Periodic,
    pub(super) map_task: Periodic,
    pub(super) scan_period_ns: i64,
    pub(super) scan_next_ns: Vec<i64>,
    pub(super) pending: Vec<MrlInput>,
    pub(super) batch: Vec<Snapshot>,
    pub(super) counts: FrameCounts,
    pub(super) last_t_ns: i64,
}

impl RunRecorder {
    /// Opens the outputs of `options` (the MCAP header, the Rerun stream with its blueprint
    /// and static scene), starts the writer thread and records the state `sim` is in. `sim`
    /// should have been built with its MRL input log on ([`Simulation::with_mrl_input_log`]);
    /// without it the recording has no input stream and cannot be replayed.
    pub fn start(
        sim: &mut Simulation,
        header: RunHeader,
        options: &RecordOptions,
    ) -> Result<Self, RecordingError> {
        let world = sim.world();
        let rates = &world.recording;
        let n = sim.robots.len();
        let ids: Vec<u32> = sim.robots.iter().map(|r| r.id).collect();
        let camera_height_m = world.sensors.camera.mount_height_m;
        let (tx, rx) = sync_channel(QUEUE_BATCHES);
        let (opened_tx, opened_rx) = sync_channel(1);
        let failed = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&failed);
        let options = options.clone();
        let worker = std::thread::Builder::new()
            .name("mrl-recorder".into())
            .spawn(move || {
                // The writers are opened here, after the priority is lowered, so that the
                // threads they start (the Rerun writer's and the Rerun SDK's) inherit it.
                background_priority();
                let sink = match Tee::create(&header, &options) {
                    Ok(sink) => sink,
                    Err(e) => {
                        let _ = opened_tx.send(Err(e));
                        return Ok(0);
                    }
                };
                let _ = opened_tx.send(Ok(()));
                let builder = FrameBuilder {
                    sink,
                    ids,
                    camera_height_m,
                    steps: 0,
                    last_output: None,
                    last_triad: None,
                    last_q_t: None,
                    tracking: vec![TrackState::default(); header.estimators.len()],
                    cameras: vec![CameraState::Ranging; n],
                    header,
                };
                writer_thread(builder, rx, flag)
            })
            .map_err(|e| RecordingError::io("<recorder thread>", e))?;
        // A file that cannot be created is reported here, at once.
        match opened_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                let _ = worker.join();
                return Err(e);
            }
            Err(_) => {
                let _ = worker.join();
                let gone = std::io::Error::other("stopped while opening the files");
                return Err(RecordingError::io("<recorder thread>", gone));
            }
        }
        let mut recorder = Self {
            tx: Some(tx),
            worker: Some(worker),
            failed,
            camera_height_m: world.sensors.camera.mount_height_m,
            lrf_height_m: world.sensors.lrf.mount_height_m,
            sigma_l_m: world.sensors.camera.range_sigma_m,
            state_task: Periodic::new(rates.state_rate_hz, 0),
            map_task: Periodic::new(rates.map_rate_hz, 0),
            scan_period_ns: ns_from_s(1.0 / rates.scan_rate_hz),
            scan_next_ns: vec![0; n],
            pending: Vec::new(),
            batch: Vec::with_capacity(BATCH_SNAPSHOTS),
            counts: FrameCounts::default(),
            last_t_ns: 0,
        };
        recorder.record(sim)?;
        Ok(recorder)
    }

    /// The frames recorded so far (the events are counted by the writer thread: their number
    /// is in the counts [`RunRecorder::finish`] returns).
    pub fn counts(&self) -> FrameCounts {
        self.counts
    }

    /// Records the state `sim` is in after a step (see the module docs for what and when).
    /// Errors: the writer thread's first error (it stopped writing), or a writer thread that is
    /// gone.
    pub fn record(&mut self, sim: &mut Simulation) -> Result<(), RecordingError> {
        if self.failed.load(Ordering::Relaxed) {
            return Err(self.writer_error());
        }
        let t = sim.now_ns();
        self.last_t_ns = t;
        if let Some(node) = sim.mrl.as_mut() {
            node.take_inputs(&mut self.pending);
        }
        let state_due = self.state_task.due(t);
        let write_truth = if sim.mrl.is_some() {
            sim.mrl_stepped
        } else {
            state_due
        };
        let mut snap = Snapshot {
            t_ns: t,
            write_truth,
            ..Snapshot::default()
        };
        if write_truth || state_due {
            snap.truth = Some(truth_frame(sim));
            self.counts.truth += u64::from(write_truth);
        }
        for ev in &sim.camera_events {
            let Some(robot) = sim.robots.iter().find(|r| r.id == ev.robot_id) else {
                continue;
            };
            let p = robot.control.ekf.pose();
            snap.cameras.push(CameraSnapshot {
                event: *ev,
                station_xy_m: [p.x, p.y],
                station_cov: robot.control.ekf.position_covariance_xyz(),
            });
            self.counts.camera_ranges += u64::from(ev.range_m().is_some());
        }
        if sim.mrl_stepped
            && let Some(node) = sim.mrl.as_ref()
        {
            let Some(end) = self
                .pending
                .iter()
                .rposition(|i| matches!(i, MrlInput::Step { .. }))
            else {
                return Err(RecordingError::InvalidFrame {
                    frame: "MrlInputsFrame",
                    t_ns: t,
                    reason: "the MRL node stepped with its input log off (build the simulation with \
                             Simulation::with_mrl_input_log)"
                        .into(),
                });
            };
            let mut inputs: Vec<MrlInput> = self.pending.drain(..=end).collect();
            inputs.pop();
            snap.step = Some(Box::new(StepSnapshot {
                out: node.output().clone(),
                inputs,
                solvability: sim.mrl_solvability,
            }));
            self.counts.mrl_steps += 1;
            self.counts.mrl_inputs += 1;
        }
        if state_due {
            snap.robots = sim
                .robots
                .iter()
                .map(|r| RobotSnapshot {
                    id: r.id,
                    pose: r.control.ekf.pose(),
                    covariance: r.control.ekf.covariance(),
                })
                .collect();
            self.counts.robot_estimates += sim.robots.len() as u64;
            self.counts.metrics += u64::from(sim.mrl.as_ref().is_some_and(|n| n.stats().steps > 0));
            snap.formation = sim.formation_status;
            self.counts.formation += u64::from(snap.formation.is_some());
        }
        self.scans(sim, &mut snap.scans);
        if self.map_task.due(t) {
            snap.slice = self.slice_job(sim);
            self.counts.solvability += u64::from(snap.slice.is_some());
        }
        let empty = snap.truth.is_none()
            && snap.cameras.is_empty()
            && snap.step.is_none()
            && snap.robots.is_empty()
            && snap.scans.is_empty()
            && snap.slice.is_none();
        if !empty {
            self.batch.push(snap);
        }
        let span_ns = (BATCH_SPAN_S * robots::NS_PER_S as f64) as i64;
        if self.batch.len() >= BATCH_SNAPSHOTS || self.batch.first().is_some_and(|s| t - s.t_ns >= span_ns) {
            self.send()?;
        }
        Ok(())
    }

    /// Writes a final event at the time of the last recorded step, completes the files and
    /// waits for the writer threads. Returns the frame counts, or the writers' first error.
    pub fn finish(mut self, reason: &str) -> Result<FrameCounts, RecordingError> {
        self.batch.push(Snapshot {
            t_ns: self.last_t_ns,
            event: Some(LogEvent {
                t_ns: self.last_t_ns,
                level: LogLevel::Info,
                source: "run".into(),
                text: format!("{reason} at t = {:.3} s", s_from_ns(self.last_t_ns)),
            }),
            ..Snapshot::default()
        });
        let sent = self.send();
        let events = self.join()?;
        sent?;
        self.counts.events = events;
        Ok(self.counts)
    }

    fn send(&mut self) -> Result<(), RecordingError> {
        if self.batch.is_empty() {
            return Ok(());
        }
        let batch = std::mem::replace(&mut self.batch, Vec::with_capacity(BATCH_SNAPSHOTS));
        let Some(tx) = &self.tx else {
            return Err(RecordingError::Finished);
        };
        if tx.send(batch).is_err() {
            return Err(self.writer_error());
        }
        Ok(())
    }

    /// Closes the queue and waits for the writer; the events it wrote, or its error.
    fn join(&mut self) -> Result<u64, RecordingError> {
        self.tx = None;
        match self.worker.take() {
            Some(handle) => handle
                .join()
                .unwrap_or_else(|_| Err(RecordingError::Rerun("the recorder thread panicked".into()))),
            None => Ok(0),
        }
    }

    /// The writer thread's error (it stopped writing); joins it.
    fn writer_error(&mut self) -> RecordingError {
        match self.join() {
            Err(e) => e,
            Ok(_) => RecordingError::Finished,
        }
    }

    fn scans(&mut self, sim: &Simulation, out: &mut Vec<LaserScanFrame>) {
        let t = sim.now_ns();
        let half_step = ns_from_s(sim.dt_s()) / 2;
        for (i, p) in sim.perception.iter().enumerate() {
            let Some(unit) = p.lrf.as_ref().filter(|u| u.fresh) else {
                continue;
            };
            if t < self.scan_next_ns[i] {
                continue;
            }
            self.scan_next_ns[i] = t + self.scan_period_ns - half_step;
            let scan = &unit.scan;
            let s = scan.sensor_in_world;
            out.push(LaserScanFrame {
                t_ns: t,
                robot_id: scan.robot_id,
                world_from_sensor: Pose3::from_pose2(
                    &rec::Pose2 {
                        x_m: s.x,
                        y_m: s.y,
                        yaw_rad: s.z,
                    },
                    self.lrf_height_m,
                ),
                start_angle_rad: scan.first_angle_rad,
                angle_step_rad: scan.angle_step_rad,
                ranges_m: scan
                    .ranges_m
                    .iter()
                    .map(|r| r.map_or(f32::INFINITY, |r| r as f32))
                    .collect(),
            });
            self.counts.laser_scans += 1;
        }
    }

    /// The slice of the chosen triad (or of robots 1-3 when there are three and none is chosen
    /// yet) with the stations where the robots now think they are, at the height of the active
    /// estimate (of the true quadrotor before initialisation).
    fn slice_job(&self, sim: &Simulation) -> Option<SliceJob> {
        let node = sim.mrl.as_ref()?;
        let out = node.output();
        let indices = match (out.triad, sim.robots.len()) {
            (Some(t), _) => t.robots.map(|r| r - 1),
            (None, 3) => [0, 1, 2],
            _ => return None,
        };
        let mut stations = [Vector3::zeros(); 3];
        let mut covariances = [Matrix3::zeros(); 3];
        for (k, &i) in indices.iter().enumerate() {
            let robot = sim.robots.get(i)?;
            let p = robot.control.ekf.pose();
            stations[k] = Vector3::new(p.x, p.y, self.camera_height_m);
            covariances[k] = robot.control.ekf.position_covariance_xyz();
        }
        let centre = (stations[0] + stations[1] + stations[2]) / 3.0;
        let reach = stations
            .iter()
            .map(|s| (s - centre).xy().norm())
            .fold(0.0, f64::max);
        let z_m = match out.active_estimate() {
            Some(e) => e.position.z,
            None => {
                sim.quadrotor
                    .as_ref()
                    .and_then(|q| sim.physics().body_state(q.body))?
                    .position_m
                    .z
            }
        };
        Some(SliceJob {
            t_ns: sim.now_ns(),
            z_m,
            stations,
            covariances,
            sigma_l_m: self.sigma_l_m,
            centre_m: [centre.x, centre.y],
            half_width_m: SLICE_MIN_HALF_WIDTH_M.max(3.0 * reach),
        })
    }
}

impl Drop for RunRecorder {
    /// A recorder dropped without [`RunRecorder::finish`] (an early return) still completes
    /// its files; errors are lost then.
    fn drop(&mut self) {
        let _ = self.send();
        let _ = self.join();
    }
}
