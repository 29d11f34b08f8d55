//! The writer threads: the MCAP and Rerun outputs behind one sink, the solvability slices
//! computed on the writer thread, and the thread that feeds the Rerun SDK.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use localization::solvability::{TriadUncertainty, solvability_exact};
use nalgebra::{Matrix3, Vector3};
use recordings::{
    self as rec, CameraRangeFrame, FormationFrame, FrameSink, LaserScanFrame, LogEvent, MetricsFrame,
    MrlInputsFrame, MrlStepFrame, RecordingError, RerunConfig, RerunOutput, RobotEstimateFrame, RunHeader,
    SolvabilitySliceFrame, TruthFrame,
};
use recordings::{McapWriter, RerunWriter};
use serde::{Deserialize, Serialize};

use super::*;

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
pub(super) struct SliceJob {
    pub(super) t_ns: i64,
    pub(super) z_m: f64,
    pub(super) stations: [Vector3<f64>; 3],
    pub(super) covariances: [Matrix3<f64>; 3],
    pub(super) sigma_l_m: f64,
    pub(super) centre_m: [f64; 2],
    pub(super) half_width_m: f64,
}

impl SliceJob {
    /// `exact` solvability (Ch. 7) at the centre of every cell; 0 where it is undefined.
    pub(super) fn compute(&self) -> SolvabilitySliceFrame {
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
pub(super) enum RerunItem {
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
pub(super) const RERUN_BATCH: usize = 256;

/// The Rerun writer on a thread of its own: writes every batch in order, after the first error
/// only drains; always finishes the writer.
pub(super) fn rerun_thread(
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
pub(super) struct Tee {
    pub(super) mcap: Option<McapWriter>,
    pub(super) rerun_tx: Option<SyncSender<Vec<RerunItem>>>,
    pub(super) rerun: Option<JoinHandle<Result<(), RecordingError>>>,
    pub(super) rerun_failed: Arc<AtomicBool>,
    pub(super) batch: Vec<RerunItem>,
    pub(super) events: u64,
}

impl Tee {
    /// Opens both outputs (here, so that a file that cannot be created is reported at once).
    pub(super) fn create(header: &RunHeader, options: &RecordOptions) -> Result<Self, RecordingError> {
        let mcap = match &options.mcap_path {
            Some(path) => {
                let writer = McapWriter::create(path, header, &options.mcap)?;
                recordings::write_mcap_blueprint(path, header)?;
                Some(writer)
            }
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

/// The writer thread: builds and writes every snapshot in order; after the first error it
/// only drains the queue; always finishes the recorder (so the files are complete) and returns
/// the first error.
/// Lowers the calling thread's scheduling priority to the least (nice 19 on Linux), best
/// effort: the recording is background work. On a machine with fewer free cores than busy
/// threads the simulation loop then keeps its core and the writers take what is left (they
/// catch up at the bounded queue and at the end) instead of the scheduler sharing every core
/// evenly between the loop and four writer threads. Measured on rt_circle, 2 cores: see the
/// README's performance table. Nothing recorded depends on it.
pub(super) fn background_priority() {
    let _ = thread_priority::set_current_thread_priority(thread_priority::ThreadPriority::Min);
}

pub(super) fn writer_thread(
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
