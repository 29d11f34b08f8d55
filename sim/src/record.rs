//! The recorder adapter: the simulation's state after each step as `recordings` frames (MCAP
//! and Rerun, written on a thread of their own), and the way back from a recording to MRL step
//! outputs and run metrics for `mrl report` and `mrl replay`.
//!
//! # What is recorded, when
//!
//! After every physics step, [`RunRecorder::record`] looks at the [`Simulation`] and sends:
//!
//! * at **every MRL step**: the node's input stream ([`MrlInputsFrame`]: the robot poses and
//!   camera ranges pushed since the previous step, then the step), the step record
//!   ([`MrlStepFrame`]: triad, fix `z_t` with `Q_t`, ranges with their stations, every
//!   estimator's update and belief) and the ground truth ([`TruthFrame`], with the quadrotor's
//!   setpoint). These three make a recording self-sufficient: `mrl replay` re-runs the node on
//!   the inputs, `mrl report` recomputes the run's metrics from the truth and the estimates.
//!   (Without an MRL node the truth is recorded at `state_rate_hz`.)
//! * at `[recording] state_rate_hz`: each robot's own estimate, the metrics (errors, DOP, SEP,
//!   solvability, NEES, NIS of the step) and the formation controller's state;
//! * each fresh LRF scan, at most at `scan_rate_hz` per robot;
//! * each camera range as it comes (with the station as the robot estimates it);
//! * at `map_rate_hz`: a 29 x 29 solvability slice (`exact` method, Ch. 7) of the chosen triad
//!   at the quadrotor estimate's height, computed on the writer thread;
//! * events as they happen: initialisation, triad switches, failed fixes, gated updates, PF
//!   re-initialisations, estimators losing and regaining the track, camera dropouts and the
//!   camera losing and finding the tag.
//!
//! On the simulation thread [`RunRecorder::record`] only copies what it needs into a snapshot
//! (the node's step output and inputs, the truth, the robots' estimates, camera events); the
//! snapshots go in batches to a writer thread that builds the frames and writes the MCAP
//! (protobuf, zstd), and hands copies of the frames to a second thread that feeds the
//! Rerun SDK. The queues are bounded, so a slow disk slows the run instead of filling the
//! memory. The frames depend only on the simulation, never on the wall clock or on thread
//! timing: the same world and seed give byte-identical MCAP files.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use localization::LocalizationError;
use localization::estimator::{Estimate, InitialState, UpdateReport, mahalanobis2};
use localization::formation::FormationStatus;
use localization::propagation::{dop, sep_cholesky};
use localization::solvability::{TriadUncertainty, solvability_exact};
use localization::triad::Triad;
use nalgebra::{Matrix3, Vector2, Vector3};
use recordings::{
    self as rec, Belief, CameraRangeFrame, EstimatorMetrics, EstimatorState, FixFailureCounts, FixInput,
    FloorPatchInfo, FormationFrame, FrameSink, LaserScanFrame, LogEvent, LogLevel, Mat3, MeasurementUsed,
    MetricsFrame, MrlInputRecord, MrlInputsFrame, MrlStepFrame, Pose3, RangeInput, RecordedCheck, Recording,
    RecordingError, RerunConfig, RerunOutput, RobotEstimateFrame, RobotInfo, RobotMetrics, RunHeader,
    SolvabilitySliceFrame, TriadChoice, TruthFrame, UpdateReportRecord, WallInfo,
};
use recordings::{McapWriter, RerunWriter};
use serde::{Deserialize, Serialize};
use worlds::{Override, World};

use crate::Simulation;
use crate::metrics::{
    Fnv1a, LOST_AFTER_S, MetricsConfig, RunInfo, RunMetrics, SolvabilityCheck, Summary, TRACKED_THRESHOLD_M,
};
use crate::mrl::{
    EstimatorKind, EstimatorOutput, FixFailures, FixOutput, MrlConfig, MrlInput, MrlStepOutput, RangeUsed,
    TriadSource, UpdateOutcome,
};
use crate::robot::wrap;
use crate::scheduler::{Periodic, ns_from_s, s_from_ns};
use crate::sensors::{CameraEvent, CameraOutcome};

/// Cells per side of the recorded solvability slice: 29 x 29 at the default 2 Hz costs the
/// writer thread what 41 x 41 at 1 Hz did (`exact` at 841 cells, about 0.2 ms a slice).
pub const SLICE_CELLS: u32 = 29;
/// The slice spans at least this far from the triad's centre, m.
pub const SLICE_MIN_HALF_WIDTH_M: f64 = 1.5;
/// Simulated time the queue to the writer thread holds at most, s: [`QUEUE_BATCHES`] batches
/// of at most [`BATCH_SPAN_S`] each. It is what a killed run (SIGKILL) loses besides the MCAP
/// writer's open chunks ([`recordings::McapConfig::chunk_span_s`]), so that it loses at most
/// 5 s of simulated time however far the (lowest-priority) writer thread lags.
pub const QUEUE_SPAN_S: f64 = QUEUE_BATCHES as f64 * BATCH_SPAN_S;
/// Batches the queue to the writer thread holds before the run waits.
pub const QUEUE_BATCHES: usize = 16;
/// Simulated time one batch of snapshots spans at most, s (it also ends at
/// [`BATCH_SNAPSHOTS`] snapshots).
pub const BATCH_SPAN_S: f64 = 0.125;
/// Identifies the settings document of [`RunSettings`].
pub const SETTINGS_FORMAT: &str = "mrl-run-settings 1";

fn vec3(v: &Vector3<f64>) -> rec::Vec3 {
    [v.x, v.y, v.z]
}

fn mat3(m: &Matrix3<f64>) -> Mat3 {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

fn na_vec3(v: &rec::Vec3) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

fn na_mat3(m: &Mat3) -> Matrix3<f64> {
    Matrix3::new(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    )
}

fn belief(e: &Estimate) -> Belief {
    Belief {
        position_m: vec3(&e.position),
        velocity_mps: vec3(&e.velocity),
        position_cov_m2: mat3(&e.position_cov),
        velocity_cov_m2ps2: mat3(&e.velocity_cov),
    }
}

fn initial_belief(s: &InitialState) -> Belief {
    Belief {
        position_m: vec3(&s.position),
        velocity_mps: vec3(&s.velocity),
        position_cov_m2: mat3(&s.position_cov),
        velocity_cov_m2ps2: mat3(&s.velocity_cov),
    }
}

fn estimator_kind(name: &str) -> Option<EstimatorKind> {
    [EstimatorKind::Ekf, EstimatorKind::Pf, EstimatorKind::RangeEkf]
        .into_iter()
        .find(|k| k.name() == name)
}

/// The fingerprint of every estimator's belief after a step, as documented on
/// [`MrlInputsFrame::beliefs_fnv1a`]: FNV-1a (64 bit) over 64-bit words, for each estimator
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
fn row_major(m: &Matrix3<f64>) -> impl Iterator<Item = f64> + '_ {
    (0..3).flat_map(move |r| (0..3).map(move |c| m[(r, c)]))
}

/// The run's settings as the header's `settings_json` stores them: the world file's own text
/// and the overrides of the command line, so that `mrl replay` rebuilds exactly the node the
/// run had ([`RunSettings::mrl_config`]); plus a readable digest of the MRL configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSettings {
    /// [`SETTINGS_FORMAT`].
    pub format: String,
    /// The world file as given on the command line.
    pub world_file: String,
    /// Its text.
    pub world_toml: String,
    /// The `--set KEY=VALUE` overrides applied to the text, in order.
    #[serde(default)]
    pub overrides: Vec<String>,
    /// The seed the run used (the world's or `--seed`).
    pub seed: u64,
    /// The simulated duration asked for, s.
    pub duration_s: f64,
    /// Digest of the MRL configuration (not read back; for people and other tools).
    pub mrl: Option<MrlDigest>,
}

/// The main MRL settings in plain words.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MrlDigest {
    /// Estimators, in order.
    pub estimators: Vec<String>,
    /// The one feeding the controllers.
    pub active: String,
    /// MRL rate, Hz.
    pub rate_hz: f64,
    /// Particles of the particle filter.
    pub particles: usize,
    /// Seed of the particle filter's stream.
    pub pf_seed: u64,
    /// `σ_R` (Eq. 10.7).
    pub sigma_r: [f64; 6],
    /// Range window, s.
    pub range_window_s: f64,
    /// NIS gate probability.
    pub gate_probability: f64,
}

impl RunSettings {
    /// The settings of a run of `world` (already carrying the command line's seed and
    /// duration) read from `world_file` whose text is `world_toml`, with `overrides` applied.
    pub fn new(
        world_file: &str,
        world_toml: &str,
        overrides: &[Override],
        world: &World,
        mrl: Option<&MrlConfig>,
    ) -> Self {
        Self {
            format: SETTINGS_FORMAT.to_string(),
            world_file: world_file.to_string(),
            world_toml: world_toml.to_string(),
            overrides: overrides.iter().map(Override::as_arg).collect(),
            seed: world.settings.seed,
            duration_s: world.settings.duration_s,
            mrl: mrl.map(|c| MrlDigest {
                estimators: c.estimators.iter().map(|k| k.name().to_string()).collect(),
                active: c.active.name().to_string(),
                rate_hz: c.rate_hz,
                particles: c.particles,
                pf_seed: c.pf_seed,
                sigma_r: c.process.sigma_r,
                range_window_s: c.range_window_s,
                gate_probability: c.gate.probability,
            }),
        }
    }

    /// As JSON for [`RunHeader::settings_json`].
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_else(|_| "{}".to_string())
    }

    /// Reads the settings of a recording's header. Errors: [`RecordingError::InvalidHeader`]
    /// when they are not settings this module wrote.
    pub fn from_header(header: &RunHeader) -> Result<Self, RecordingError> {
        let s: Self =
            serde_json::from_str(&header.settings_json).map_err(|e| RecordingError::InvalidHeader {
                reason: format!("settings_json is not an mrl run's settings: {e}"),
            })?;
        if s.format != SETTINGS_FORMAT {
            return Err(RecordingError::InvalidHeader {
                reason: format!("settings format {:?}, expected {SETTINGS_FORMAT:?}", s.format),
            });
        }
        Ok(s)
    }

    /// The world of the run (its text parsed again with the run's overrides, seed and
    /// duration).
    pub fn world(&self) -> Result<World, RecordingError> {
        let overrides = self
            .overrides
            .iter()
            .map(|arg| Override::from_arg(arg))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| RecordingError::InvalidHeader {
                reason: format!("a recorded override does not parse: {e}"),
            })?;
        let mut world =
            World::from_str_with(&self.world_toml, &self.world_file, &overrides).map_err(|e| {
                RecordingError::InvalidHeader {
                    reason: format!("the recorded world does not parse: {e}"),
                }
            })?;
        world.settings.seed = self.seed;
        world.settings.duration_s = self.duration_s;
        Ok(world)
    }

    /// The MRL node configuration of the run, exactly as [`Simulation::new`] built it.
    pub fn mrl_config(&self) -> Result<MrlConfig, RecordingError> {
        let world = self.world()?;
        MrlConfig::from_world(&world.localization, world.robots.len(), world.settings.seed).map_err(|e| {
            RecordingError::InvalidHeader {
                reason: format!("the recorded MRL settings are invalid: {e}"),
            }
        })
    }
}

/// The run header of `sim` (robots, walls, estimators) with `settings_json`.
pub fn run_header(sim: &Simulation, settings_json: String) -> RunHeader {
    let world = sim.world();
    let config = sim.mrl.as_ref().map(|n| n.config());
    RunHeader {
        world_name: world.settings.name.clone(),
        seed: world.settings.seed,
        robots: world
            .robots
            .iter()
            .map(|r| RobotInfo {
                id: r.id,
                radius_m: r.chassis.radius_m,
                height_m: r.chassis.height_m,
            })
            .collect(),
        walls: world
            .wall_segments()
            .iter()
            .map(|w| WallInfo {
                start_m: w.start_m,
                end_m: w.end_m,
                thickness_m: w.thickness_m,
                height_m: w.height_m,
            })
            .collect(),
        floor_patches: world
            .floor
            .patches
            .iter()
            .map(|p| FloorPatchInfo {
                min_m: p.min_m,
                max_m: p.max_m,
                mu: p.mu,
            })
            .collect(),
        uav_arm_length_m: world.quadrotor.as_ref().map_or(0.15, |q| q.params.arm_length_m),
        estimators: config.map_or_else(Vec::new, |c| {
            c.estimators.iter().map(|k| k.name().to_string()).collect()
        }),
        active_estimator: config.map_or_else(String::new, |c| c.active.name().to_string()),
        settings_json,
    }
}

/// Where a [`RunRecorder`] writes.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordOptions {
    /// The MCAP file, if any.
    pub mcap_path: Option<PathBuf>,
    /// The Rerun output (file, viewer or both), if any.
    pub rerun: Option<RerunOutput>,
    /// Options of the MCAP writer.
    pub mcap: rec::McapConfig,
}

/// How many frames of each kind a run recorded (what the MCAP's channels must hold).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FrameCounts {
    /// [`TruthFrame`]s.
    pub truth: u64,
    /// [`RobotEstimateFrame`]s (all robots).
    pub robot_estimates: u64,
    /// [`LaserScanFrame`]s (all robots).
    pub laser_scans: u64,
    /// [`CameraRangeFrame`]s.
    pub camera_ranges: u64,
    /// [`MrlStepFrame`]s.
    pub mrl_steps: u64,
    /// [`MrlInputsFrame`]s.
    pub mrl_inputs: u64,
    /// [`MetricsFrame`]s.
    pub metrics: u64,
    /// [`FormationFrame`]s.
    pub formation: u64,
    /// [`SolvabilitySliceFrame`]s.
    pub solvability: u64,
    /// [`LogEvent`]s.
    pub events: u64,
}

/// A slice of the solvability map, computed on the writer thread.
#[derive(Debug, Clone)]
struct SliceJob {
    t_ns: i64,
    z_m: f64,
    stations: [Vector3<f64>; 3],
    covariances: [Matrix3<f64>; 3],
    sigma_l_m: f64,
    centre_m: [f64; 2],
    half_width_m: f64,
}

impl SliceJob {
    /// `exact` solvability (Ch. 7) at the centre of every cell; 0 where it is undefined.
    fn compute(&self) -> SolvabilitySliceFrame {
        let n = SLICE_CELLS;
        let cell = 2.0 * self.half_width_m / f64::from(n);
        let origin = [
            self.centre_m[0] - self.half_width_m,
            self.centre_m[1] - self.half_width_m,
        ];
        let triad = TriadUncertainty::new(self.stations, self.covariances, self.sigma_l_m).ok();
        let mut values = Vec::with_capacity((n * n) as usize);
        for row in 0..n {
            for col in 0..n {
                let p = Vector3::new(
                    origin[0] + (f64::from(col) + 0.5) * cell,
                    origin[1] + (f64::from(row) + 0.5) * cell,
                    self.z_m,
                );
                let v = triad
                    .as_ref()
                    .and_then(|t| solvability_exact(t, &p).ok())
                    .filter(|v| v.is_finite())
                    .unwrap_or(0.0);
                values.push(v as f32);
            }
        }
        SolvabilitySliceFrame {
            t_ns: self.t_ns,
            z_m: self.z_m,
            origin_m: origin,
            cell_size_m: cell,
            columns: n,
            rows: n,
            values,
        }
    }
}

/// A frame for the Rerun writer thread.
#[derive(Debug, Clone)]
enum RerunItem {
    Truth(TruthFrame),
    RobotEstimate(RobotEstimateFrame),
    Scan(LaserScanFrame),
    Camera(CameraRangeFrame),
    Step(Box<MrlStepFrame>),
    Metrics(MetricsFrame),
    Formation(FormationFrame),
    Slice(Box<SolvabilitySliceFrame>),
    Event(LogEvent),
}

/// Frames per batch sent to the Rerun writer thread.
const RERUN_BATCH: usize = 256;

/// The Rerun writer on a thread of its own: writes every batch in order, after the first error
/// only drains; always finishes the writer.
fn rerun_thread(
    mut w: RerunWriter,
    rx: Receiver<Vec<RerunItem>>,
    failed: Arc<AtomicBool>,
) -> Result<(), RecordingError> {
    let mut first = Ok(());
    for batch in rx {
        if first.is_err() {
            continue;
        }
        for item in batch {
            let r = match item {
                RerunItem::Truth(f) => w.write_truth(&f),
                RerunItem::RobotEstimate(f) => w.write_robot_estimate(&f),
                RerunItem::Scan(f) => w.write_laser_scan(&f),
                RerunItem::Camera(f) => w.write_camera_range(&f),
                RerunItem::Step(f) => w.write_mrl_step(&f),
                RerunItem::Metrics(f) => w.write_metrics(&f),
                RerunItem::Formation(f) => w.write_formation(&f),
                RerunItem::Slice(f) => w.write_solvability(&f),
                RerunItem::Event(e) => w.write_event(&e),
            };
            if let Err(e) = r {
                failed.store(true, Ordering::Relaxed);
                first = Err(e);
                break;
            }
        }
    }
    let finished = w.finish();
    first.and(finished)
}

/// The two writers of a run: the MCAP writer called in place (on the frame builder's
/// thread), the Rerun writer fed copies of the frames on a second thread, so the two encode
/// side by side. (`recordings::Recorder` does the same on one thread.)
struct Tee {
    mcap: Option<McapWriter>,
    rerun_tx: Option<SyncSender<Vec<RerunItem>>>,
    rerun: Option<JoinHandle<Result<(), RecordingError>>>,
    rerun_failed: Arc<AtomicBool>,
    batch: Vec<RerunItem>,
    events: u64,
}

impl Tee {
    /// Opens both outputs (here, so that a file that cannot be created is reported at once).
    fn create(header: &RunHeader, options: &RecordOptions) -> Result<Self, RecordingError> {
        let mcap = match &options.mcap_path {
            Some(path) => Some(McapWriter::create(path, header, &options.mcap)?),
            None => None,
        };
        let rerun_failed = Arc::new(AtomicBool::new(false));
        let (rerun_tx, rerun) = match &options.rerun {
            Some(output) => {
                let writer = RerunWriter::create(header, &RerunConfig::with_output(output.clone()))?;
                let (tx, rx) = sync_channel(64);
                let flag = Arc::clone(&rerun_failed);
                let handle = std::thread::Builder::new()
                    .name("mrl-rerun".into())
                    .spawn(move || rerun_thread(writer, rx, flag))
                    .map_err(|e| RecordingError::io("<rerun thread>", e))?;
                (Some(tx), Some(handle))
            }
            None => (None, None),
        };
        Ok(Self {
            mcap,
            rerun_tx,
            rerun,
            rerun_failed,
            batch: Vec::with_capacity(RERUN_BATCH),
            events: 0,
        })
    }

    fn queue_rerun(&mut self, item: impl FnOnce() -> RerunItem) -> Result<(), RecordingError> {
        if self.rerun_tx.is_none() {
            return Ok(());
        }
        if self.rerun_failed.load(Ordering::Relaxed) {
            return Err(self.join_rerun().err().unwrap_or(RecordingError::Finished));
        }
        self.batch.push(item());
        if self.batch.len() >= RERUN_BATCH {
            self.send_rerun()?;
        }
        Ok(())
    }

    fn send_rerun(&mut self) -> Result<(), RecordingError> {
        if self.batch.is_empty() {
            return Ok(());
        }
        let batch = std::mem::replace(&mut self.batch, Vec::with_capacity(RERUN_BATCH));
        let sent = self.rerun_tx.as_ref().map(|tx| tx.send(batch));
        if let Some(Err(_)) = sent {
            return Err(self.join_rerun().err().unwrap_or(RecordingError::Finished));
        }
        Ok(())
    }

    fn join_rerun(&mut self) -> Result<(), RecordingError> {
        self.rerun_tx = None;
        match self.rerun.take() {
            Some(h) => h
                .join()
                .unwrap_or_else(|_| Err(RecordingError::Rerun("the Rerun writer thread panicked".into()))),
            None => Ok(()),
        }
    }

    fn mcap(&mut self) -> Option<&mut McapWriter> {
        self.mcap.as_mut()
    }
}

impl FrameSink for Tee {
    fn write_truth(&mut self, f: &TruthFrame) -> Result<(), RecordingError> {
        if let Some(m) = self.mcap() {
            m.write_truth(f)?;
        }
        self.queue_rerun(|| RerunItem::Truth(f.clone()))
    }
    fn write_robot_estimate(&mut self, f: &RobotEstimateFrame) -> Result<(), RecordingError> {
        if let Some(m) = self.mcap() {
            m.write_robot_estimate(f)?;
        }
        self.queue_rerun(|| RerunItem::RobotEstimate(*f))
    }
    fn write_laser_scan(&mut self, f: &LaserScanFrame) -> Result<(), RecordingError> {
        if let Some(m) = self.mcap() {
            m.write_laser_scan(f)?;
        }
        self.queue_rerun(|| RerunItem::Scan(f.clone()))
    }
    fn write_camera_range(&mut self, f: &CameraRangeFrame) -> Result<(), RecordingError> {
        if let Some(m) = self.mcap() {
            m.write_camera_range(f)?;
        }
        self.queue_rerun(|| RerunItem::Camera(*f))
    }
    fn write_mrl_step(&mut self, f: &MrlStepFrame) -> Result<(), RecordingError> {
        if let Some(m) = self.mcap() {
            m.write_mrl_step(f)?;
        }
        self.queue_rerun(|| RerunItem::Step(Box::new(f.clone())))
    }
    fn write_mrl_inputs(&mut self, f: &MrlInputsFrame) -> Result<(), RecordingError> {
        match self.mcap() {
            Some(m) => m.write_mrl_inputs(f),
            None => Ok(()),
        }
    }
    fn write_metrics(&mut self, f: &MetricsFrame) -> Result<(), RecordingError> {
        if let Some(m) = self.mcap() {
            m.write_metrics(f)?;
        }
        self.queue_rerun(|| RerunItem::Metrics(f.clone()))
    }
    fn write_formation(&mut self, f: &FormationFrame) -> Result<(), RecordingError> {
        if let Some(m) = self.mcap() {
            m.write_formation(f)?;
        }
        self.queue_rerun(|| RerunItem::Formation(*f))
    }
    fn write_solvability(&mut self, f: &SolvabilitySliceFrame) -> Result<(), RecordingError> {
        if let Some(m) = self.mcap() {
            m.write_solvability(f)?;
        }
        self.queue_rerun(|| RerunItem::Slice(Box::new(f.clone())))
    }
    fn write_event(&mut self, e: &LogEvent) -> Result<(), RecordingError> {
        self.events += 1;
        if let Some(m) = self.mcap() {
            m.write_event(e)?;
        }
        self.queue_rerun(|| RerunItem::Event(e.clone()))
    }
    /// Finishes both writers (the Rerun one even if the MCAP one fails); the first error.
    /// Closes the Rerun writer's queue first, so that its thread finishes the `.rrd` while
    /// this one finishes the MCAP, then waits for it.
    fn finish(&mut self) -> Result<(), RecordingError> {
        let sent = self.send_rerun();
        self.rerun_tx = None;
        let mcap = match self.mcap() {
            Some(m) => m.finish(),
            None => Ok(()),
        };
        let rerun = self.join_rerun();
        mcap.and(sent).and(rerun)
    }
}

/// One robot's own estimate at a state-rate instant.
#[derive(Debug, Clone, Copy)]
struct RobotSnapshot {
    id: u32,
    /// `(x, y, yaw)`.
    pose: Vector3<f64>,
    /// Covariance of `(x, y, yaw)`.
    covariance: Matrix3<f64>,
}

/// A camera event with the station as the robot estimated it then.
#[derive(Debug, Clone, Copy)]
struct CameraSnapshot {
    event: CameraEvent,
    station_xy_m: [f64; 2],
    station_cov: Matrix3<f64>,
}

/// An MRL step as the recorder takes it: the node's output, its inputs since the previous
/// step, and the metrics' solvability check of the step (fingerprint and result).
type StepSnapshot = (MrlStepOutput, Vec<MrlInput>, Option<(u64, bool)>);

/// What one physics step left to record, copied cheaply on the simulation thread; the frames
/// are built from it on the writer thread.
#[derive(Debug, Clone, Default)]
struct Snapshot {
    t_ns: i64,
    /// The truth now (when it is recorded or the metrics need it).
    truth: Option<TruthFrame>,
    /// Whether `truth` is written as a frame.
    write_truth: bool,
    cameras: Vec<CameraSnapshot>,
    /// The node's output and its inputs since the previous step, when it stepped.
    step: Option<Box<StepSnapshot>>,
    /// The robots' estimates, at the state rate.
    robots: Vec<RobotSnapshot>,
    /// The formation controller's state, at the state rate.
    formation: Option<FormationStatus>,
    scans: Vec<LaserScanFrame>,
    slice: Option<SliceJob>,
    /// The final event (the run's end).
    event: Option<LogEvent>,
}

/// Builds the frames from the snapshots on the writer thread and writes them.
struct FrameBuilder {
    sink: Tee,
    header: RunHeader,
    ids: Vec<u32>,
    camera_height_m: f64,
    steps: u64,
    last_output: Option<MrlStepOutput>,
    last_triad: Option<usize>,
    last_q_t: Option<Matrix3<f64>>,
    tracking: Vec<TrackState>,
    cameras: Vec<CameraState>,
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

    fn write(&mut self, snap: Snapshot) -> Result<(), RecordingError> {
        if let (Some(truth), true) = (&snap.truth, snap.write_truth) {
            self.sink.write_truth(truth)?;
        }
        for cam in &snap.cameras {
            self.camera(cam)?;
        }
        if let Some(step) = snap.step {
            let (out, inputs, solvability) = *step;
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
                covariance: mat3(&robot.covariance),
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
                u_c: vec3(&status.u_c),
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
                    station_cov_m2: mat3(&cam.station_cov),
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
        solvability: Option<(u64, bool)>,
        truth: Option<&TruthFrame>,
    ) -> Result<(), RecordingError> {
        let t = out.t_ns;
        let mut inputs = Vec::with_capacity(pending.len());
        for input in pending {
            match *input {
                MrlInput::RobotPose {
                    robot_index,
                    t_ns,
                    position,
                    covariance,
                } => inputs.push(MrlInputRecord::Pose {
                    robot_index: robot_index as u32,
                    t_ns,
                    station_m: vec3(&position),
                    station_cov_m2: mat3(&covariance),
                }),
                MrlInput::Range {
                    robot_index,
                    t_ns,
                    range_m,
                    sigma_m,
                } => inputs.push(MrlInputRecord::Range {
                    robot_index: robot_index as u32,
                    t_ns,
                    range_m,
                    sigma_m,
                }),
                MrlInput::Step { t_ns, .. } => {
                    return Err(RecordingError::InvalidFrame {
                        frame: "MrlInputsFrame",
                        t_ns,
                        reason: "the MRL node stepped twice between two recorded steps".into(),
                    });
                }
            }
        }
        self.sink.write_mrl_inputs(&MrlInputsFrame {
            t_ns: t,
            step: self.steps,
            u_t_mps: vec3(&out.u_t),
            inputs,
            beliefs_fnv1a: beliefs_fnv1a(out),
            solvability: solvability.map(|(inputs_fnv1a, solvable)| RecordedCheck {
                inputs_fnv1a,
                solvable,
            }),
        })?;
        let truth_p = truth.map(|f| na_vec3(&f.uav.position_m));
        let frame = step_frame(out, self.steps, &self.header, &self.ids, truth_p.as_ref());
        self.sink.write_mrl_step(&frame)?;
        self.steps += 1;
        if let Some(fix) = &out.fix {
            self.last_q_t = Some(fix.covariance);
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
        let truth_p = na_vec3(&truth.uav.position_m);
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
                    error_m: vec3(&err),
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
                error_yaw_rad: wrap(r.pose.z - t.yaw_rad),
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
type TriadGeometry = ([Vector3<f64>; 3], [Matrix3<f64>; 3], f64);

fn triad_geometry(out: &MrlStepOutput) -> Option<TriadGeometry> {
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

/// The writer thread: builds and writes every snapshot in order; after the first error it
/// only drains the queue; always finishes the recorder (so the files are complete) and returns
/// the first error.
/// Lowers the calling thread's scheduling priority to the least (nice 19 on Linux), best
/// effort: the recording is background work. On a machine with fewer free cores than busy
/// threads the simulation loop then keeps its core and the writers take what is left (they
/// catch up at the bounded queue and at the end) instead of the scheduler sharing every core
/// evenly between the loop and four writer threads. Measured on rt_circle, 2 cores: see the
/// README's performance table. Nothing recorded depends on it.
fn background_priority() {
    let _ = thread_priority::set_current_thread_priority(thread_priority::ThreadPriority::Min);
}

fn writer_thread(
    mut builder: FrameBuilder,
    rx: Receiver<Vec<Snapshot>>,
    failed: Arc<AtomicBool>,
) -> Result<u64, RecordingError> {
    let mut first = Ok(());
    for batch in rx {
        if first.is_err() {
            continue;
        }
        for snap in batch {
            if let Err(e) = builder.write(snap) {
                failed.store(true, Ordering::Relaxed);
                first = Err(e);
                break;
            }
        }
    }
    let finished = builder.sink.finish();
    first.and(finished).map(|()| builder.sink.events)
}

/// Whether an estimator is currently following the quadrotor (for the lost-track events).
#[derive(Debug, Clone, Copy, Default)]
struct TrackState {
    above_since_ns: Option<i64>,
    lost: bool,
}

/// What a camera last reported, for its events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CameraState {
    Ranging,
    OutOfView,
    OutOfRange,
    Occluded,
    NoTag,
}

/// Snapshots per batch sent to the writer thread.
const BATCH_SNAPSHOTS: usize = 32;

/// Records a running [`Simulation`]: create with [`RunRecorder::start`] right after
/// [`Simulation::with_mrl_input_log`], call [`RunRecorder::record`] after every
/// [`Simulation::step`], and [`RunRecorder::finish`] at the end (also after an error or an
/// interruption: it completes both files).
pub struct RunRecorder {
    tx: Option<SyncSender<Vec<Snapshot>>>,
    worker: Option<JoinHandle<Result<u64, RecordingError>>>,
    failed: Arc<AtomicBool>,
    camera_height_m: f64,
    lrf_height_m: f64,
    sigma_l_m: f64,
    state_task: Periodic,
    map_task: Periodic,
    scan_period_ns: i64,
    scan_next_ns: Vec<i64>,
    pending: Vec<MrlInput>,
    batch: Vec<Snapshot>,
    counts: FrameCounts,
    last_t_ns: i64,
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
            let p = robot.ekf.pose();
            snap.cameras.push(CameraSnapshot {
                event: *ev,
                station_xy_m: [p.x, p.y],
                station_cov: robot.ekf.position_covariance_xyz(),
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
            snap.step = Some(Box::new((node.output().clone(), inputs, sim.mrl_solvability)));
            self.counts.mrl_steps += 1;
            self.counts.mrl_inputs += 1;
        }
        if state_due {
            snap.robots = sim
                .robots
                .iter()
                .map(|r| RobotSnapshot {
                    id: r.id,
                    pose: r.ekf.pose(),
                    covariance: r.ekf.covariance(),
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
        let span_ns = (BATCH_SPAN_S * 1e9) as i64;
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
            let p = robot.ekf.pose();
            stations[k] = Vector3::new(p.x, p.y, self.camera_height_m);
            covariances[k] = robot.ekf.position_covariance_xyz();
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

/// The ground truth of `sim` now, with the quadrotor's setpoint (identity pose and no setpoint
/// when the world has no quadrotor).
pub fn truth_frame(sim: &Simulation) -> TruthFrame {
    let truth = sim.truth();
    let (uav, velocity) = match &truth.quadrotor {
        Some(q) => {
            let c = q.world_from_body.coords;
            (
                Pose3 {
                    position_m: vec3(&q.position_m),
                    orientation_xyzw: [c.x, c.y, c.z, c.w],
                },
                vec3(&q.velocity_mps),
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
            .map(|q| vec3(&q.setpoint.position_m)),
    }
}

fn outcome_record(u: &UpdateOutcome) -> rec::UpdateOutcome {
    match u {
        UpdateOutcome::Accepted(r) => rec::UpdateOutcome::Accepted(UpdateReportRecord {
            nis: r.nis,
            dof: r.dof as u32,
            accepted: r.accepted as u32,
            rejected: r.rejected as u32,
            ess: r.ess,
            recovered: r.recovered,
        }),
        UpdateOutcome::Gated { nis, threshold } => rec::UpdateOutcome::Gated {
            nis: *nis,
            threshold: *threshold,
        },
        UpdateOutcome::Failed(e) => rec::UpdateOutcome::Failed { error: e.to_string() },
    }
}

fn counts_record(f: &FixFailures) -> FixFailureCounts {
    let c = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
    FixFailureCounts {
        collinear: c(f.collinear),
        no_intersection: c(f.no_intersection),
        no_real_height: c(f.no_real_height),
        other: c(f.other),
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
    let reset = out.initial.as_ref().map(initial_belief);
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
                reset,
                predicted: out.initialised && !initialising,
                measurement,
                outcome: update.map_or(rec::UpdateOutcome::NotUpdated, outcome_record),
                belief: e.estimate.as_ref().map(belief),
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
        u_t_mps: vec3(&out.u_t),
        triad: out.triad.map(|t| TriadChoice {
            robots: t.robots.map(id),
            number: t.number as u32,
        }),
        fix: out.fix.map(|f| FixInput {
            z_m: vec3(&f.position),
            q_t_m2: mat3(&f.covariance),
        }),
        ranges: out
            .ranges
            .iter()
            .map(|r| RangeInput {
                robot_id: id(r.robot),
                station_m: vec3(&r.station),
                station_cov_m2: mat3(&r.station_cov),
                range_m: r.range_used_m,
                range_var_m2: r.sigma_m * r.sigma_m,
                fresh: r.fresh,
                measured_t_ns: r.t_ns,
            })
            .collect(),
        fix_failures: counts_record(&out.fix_failures),
        estimators,
    }
}

fn recorded_failure() -> LocalizationError {
    LocalizationError::InvalidParameter {
        name: "recorded update",
        value: f64::NAN,
        reason: "failed in the recorded run (its message is in the recording)",
    }
}

fn outcome_from_record(u: &rec::UpdateOutcome) -> Option<UpdateOutcome> {
    match u {
        rec::UpdateOutcome::NotUpdated => None,
        rec::UpdateOutcome::Accepted(r) => Some(UpdateOutcome::Accepted(UpdateReport {
            nis: r.nis,
            dof: r.dof as usize,
            accepted: r.accepted as usize,
            rejected: r.rejected as usize,
            ess: r.ess,
            recovered: r.recovered,
        })),
        rec::UpdateOutcome::Gated { nis, threshold } => Some(UpdateOutcome::Gated {
            nis: *nis,
            threshold: *threshold,
        }),
        rec::UpdateOutcome::Failed { .. } => Some(UpdateOutcome::Failed(recorded_failure())),
    }
}

/// The MRL step output a step record stands for, as far as the metrics need it (beliefs,
/// updates, the initial state, triad, fix, failure counts, ranges with their stations). Not
/// recorded, left at zero: the fix's range ages, the ranges' displacements and `in_fix`, the
/// error of a failed update (replaced by a generic one).
pub fn step_output(frame: &MrlStepFrame, header: &RunHeader) -> MrlStepOutput {
    let node_robot = |id: u32| {
        header
            .robots
            .iter()
            .position(|r| r.id == id)
            .map_or(id as usize, |i| i + 1)
    };
    let triad = frame.triad.map(|t| {
        let mut robots = t.robots.map(node_robot);
        robots.sort_unstable();
        Triad {
            robots,
            number: t.number as usize,
        }
    });
    let initial = frame
        .estimators
        .iter()
        .find_map(|e| e.reset)
        .map(|b| InitialState {
            position: na_vec3(&b.position_m),
            velocity: na_vec3(&b.velocity_mps),
            position_cov: na_mat3(&b.position_cov_m2),
            velocity_cov: na_mat3(&b.velocity_cov_m2ps2),
        });
    let initialising = initial.is_some() && frame.estimators.iter().all(|e| !e.predicted);
    let estimators: Vec<EstimatorOutput> = frame
        .estimators
        .iter()
        .map(|e| {
            let update = outcome_from_record(&e.outcome);
            EstimatorOutput {
                kind: estimator_kind(&e.name).unwrap_or(EstimatorKind::Ekf),
                estimate: e.belief.map(|b| Estimate {
                    position: na_vec3(&b.position_m),
                    velocity: na_vec3(&b.velocity_mps),
                    position_cov: na_mat3(&b.position_cov_m2),
                    velocity_cov: na_mat3(&b.velocity_cov_m2ps2),
                }),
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
            }
        })
        .collect();
    let f = &frame.fix_failures;
    MrlStepOutput {
        t_ns: frame.t_ns,
        dt_s: frame.dt_s,
        u_t: na_vec3(&frame.u_t_mps),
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
        fix: frame.fix.map(|x| FixOutput {
            triad: triad.unwrap_or(Triad {
                robots: [1, 2, 3],
                number: 1,
            }),
            position: na_vec3(&x.z_m),
            covariance: na_mat3(&x.q_t_m2),
            mean_range_age_s: 0.0,
            max_range_age_s: 0.0,
            initialisation: initialising,
        }),
        fix_failures: FixFailures {
            collinear: u64::from(f.collinear),
            no_intersection: u64::from(f.no_intersection),
            no_real_height: u64::from(f.no_real_height),
            other: u64::from(f.other),
        },
        fix_error: None,
        ranges: frame
            .ranges
            .iter()
            .map(|r| RangeUsed {
                robot: node_robot(r.robot_id),
                t_ns: r.measured_t_ns,
                age_s: s_from_ns(frame.t_ns - r.measured_t_ns),
                range_m: r.range_m,
                // sqrt(fl(s * s)) == s for every double without over- or underflow.
                sigma_m: r.range_var_m2.sqrt(),
                range_used_m: r.range_m,
                displacement_m: Vector3::zeros(),
                station: na_vec3(&r.station_m),
                station_cov: na_mat3(&r.station_cov_m2),
                fresh: r.fresh,
                in_fix: false,
            })
            .collect(),
        estimators,
        active: header
            .estimators
            .iter()
            .position(|n| *n == header.active_estimator)
            .unwrap_or(0),
    }
}

/// The MRL input of a recorded input (robot indices as the node counts them).
pub fn node_input(input: &MrlInputRecord) -> MrlInput {
    match *input {
        MrlInputRecord::Pose {
            robot_index,
            t_ns,
            station_m,
            station_cov_m2,
        } => MrlInput::RobotPose {
            robot_index: robot_index as usize,
            t_ns,
            position: na_vec3(&station_m),
            covariance: na_mat3(&station_cov_m2),
        },
        MrlInputRecord::Range {
            robot_index,
            t_ns,
            range_m,
            sigma_m,
        } => MrlInput::Range {
            robot_index: robot_index as usize,
            t_ns,
            range_m,
            sigma_m,
        },
    }
}

/// Recomputes a run's metrics from a recording, feeding [`RunMetrics`] exactly what the run fed
/// it: per MRL step the step output (recorded, [`step_output`], or replayed) with the recorded
/// true quadrotor position at the step's time, the quadrotor's distance from its recorded
/// setpoint, and each robot's pose error from the station pose the robot last pushed to the
/// node (its EKF pose at the step when the robot loop and the MRL run at the same rate, as in
/// every shipped world) against the recorded truth.
pub struct RecordedMetrics<'a> {
    truth: &'a [TruthFrame],
    robot_ids: Vec<u32>,
    next_truth: usize,
    last_pose: Vec<Option<[f64; 2]>>,
    metrics: RunMetrics,
}

impl<'a> RecordedMetrics<'a> {
    /// Empty metrics over `recording`'s truth (its `truth` must have been read).
    pub fn new(recording: &'a Recording, config: MetricsConfig) -> Self {
        Self {
            truth: &recording.truth,
            robot_ids: recording.header.robots.iter().map(|r| r.id).collect(),
            next_truth: 0,
            last_pose: vec![None; recording.header.robots.len()],
            metrics: RunMetrics::new(config),
        }
    }

    /// One step: `out` is the output of the step at `out.t_ns`, `inputs` its input frame (for
    /// the robots' poses). Errors: no truth frame at the step's time.
    pub fn observe(
        &mut self,
        out: &MrlStepOutput,
        inputs: Option<&MrlInputsFrame>,
    ) -> Result<(), RecordingError> {
        if let Some(check) = self.observe_deferred(out, inputs)? {
            let solvable = check.is_solvable(self.metrics.solvable_threshold());
            self.metrics.count_solvable(u64::from(solvable));
        }
        Ok(())
    }

    /// [`RecordedMetrics::observe`] with the step's solvability check returned instead of
    /// evaluated ([`RunMetrics::observe_step_deferred`]); add the solvable ones with
    /// [`RecordedMetrics::count_solvable`].
    pub fn observe_deferred(
        &mut self,
        out: &MrlStepOutput,
        inputs: Option<&MrlInputsFrame>,
    ) -> Result<Option<SolvabilityCheck>, RecordingError> {
        let t = out.t_ns;
        while self.truth.get(self.next_truth).is_some_and(|f| f.t_ns < t) {
            self.next_truth += 1;
        }
        let truth = self
            .truth
            .get(self.next_truth)
            .filter(|f| f.t_ns == t)
            .ok_or_else(|| RecordingError::InvalidFrame {
                frame: "MrlStepFrame",
                t_ns: t,
                reason: "the recording has no truth frame at the time of this MRL step".into(),
            })?;
        if let Some(inputs) = inputs {
            for input in &inputs.inputs {
                if let MrlInputRecord::Pose {
                    robot_index,
                    station_m,
                    ..
                } = input
                    && let Some(slot) = self.last_pose.get_mut(*robot_index as usize)
                {
                    *slot = Some([station_m[0], station_m[1]]);
                }
            }
        }
        let uav = na_vec3(&truth.uav.position_m);
        let mut check = self.metrics.observe_step_deferred(out, &uav);
        // The run's own result where this check has its inputs, bit for bit.
        let threshold = self.metrics.solvable_threshold();
        if let (Some(c), Some(recorded)) = (&check, inputs.and_then(|f| f.solvability))
            && c.fingerprint(threshold) == recorded.inputs_fnv1a
        {
            self.metrics.count_solvable(u64::from(recorded.solvable));
            check = None;
        }
        if let Some(sp) = &truth.uav_setpoint_m {
            self.metrics.observe_uav_path_error((uav - na_vec3(sp)).norm());
        }
        let mut robot12 = [None, None];
        for ((id, pose), t) in self.robot_ids.iter().zip(&self.last_pose).zip(&truth.robots) {
            if let Some([x, y]) = pose {
                let error = (Vector2::new(*x, *y) - Vector2::new(t.x_m, t.y_m)).norm();
                self.metrics.observe_robot_pose_error(*id as usize, error);
            }
            if let Some(slot) = (*id as usize).checked_sub(1).and_then(|i| robot12.get_mut(i)) {
                *slot = Some(Vector2::new(t.x_m, t.y_m));
            }
        }
        if let [Some(r1), Some(r2)] = robot12 {
            self.metrics.observe_formation(&r1, &r2);
        }
        Ok(check)
    }

    /// Adds `n` steps whose solvability check held.
    pub fn count_solvable(&mut self, n: u64) {
        self.metrics.count_solvable(n);
    }

    /// The solvable-step threshold of the checks.
    pub fn solvable_threshold(&self) -> f64 {
        self.metrics.solvable_threshold()
    }

    /// The accumulated metrics.
    pub fn metrics(&self) -> &RunMetrics {
        &self.metrics
    }

    /// The summary, as the run would have written it.
    pub fn summary(&self, run: &RunInfo) -> Summary {
        self.metrics.summary(run)
    }
}

/// The simulated end of a recorded run: the latest time of its truth and events, s.
pub fn recorded_end_s(recording: &Recording) -> f64 {
    let t = recording
        .truth
        .iter()
        .map(|f| f.t_ns)
        .chain(recording.events.iter().map(|e| e.t_ns))
        .chain(recording.mrl_inputs.iter().map(|f| f.t_ns))
        .max()
        .unwrap_or(0);
    s_from_ns(t)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_changes_with_one_bit_of_a_belief() {
        let est = Estimate {
            position: Vector3::new(1.0, 2.0, 3.0),
            velocity: Vector3::zeros(),
            position_cov: Matrix3::identity(),
            velocity_cov: Matrix3::identity(),
        };
        let mut out = MrlStepOutput {
            t_ns: 0,
            dt_s: 0.0,
            u_t: Vector3::zeros(),
            initialised: true,
            initial: None,
            triad: None,
            triad_source: None,
            fix: None,
            fix_failures: FixFailures::default(),
            fix_error: None,
            ranges: vec![],
            estimators: vec![EstimatorOutput {
                kind: EstimatorKind::Ekf,
                estimate: Some(est),
                fix_update: None,
                range_update: None,
            }],
            active: 0,
        };
        let a = beliefs_fnv1a(&out);
        if let Some(e) = out.estimators[0].estimate.as_mut() {
            e.position.x = f64::from_bits(e.position.x.to_bits() + 1);
        }
        let b = beliefs_fnv1a(&out);
        out.estimators[0].estimate = None;
        let c = beliefs_fnv1a(&out);
        assert_ne!(a, b, "one ulp must change the fingerprint");
        assert_ne!(a, c);
        assert_ne!(b, c);
    }

    #[test]
    fn range_sigma_survives_its_square() {
        let mut s = 0.05f64;
        for _ in 0..10_000 {
            assert_eq!((s * s).sqrt().to_bits(), s.to_bits(), "sigma {s:e}");
            s = s * 1.000_731 + 1e-7;
        }
    }
}
