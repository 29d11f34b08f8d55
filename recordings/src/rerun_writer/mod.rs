//! [`RerunWriter`]: frames to a Rerun `.rrd` file (or a live viewer) with a blueprint:
//! the 3D scene under `world/`, time series under `metrics/`, events under `events`.
//!
//! Timelines: `sim_time` (a duration: simulated time since the start of the run, exact to the
//! nanosecond) and `step` (the MRL step counter; frames between two MRL steps carry the last
//! step). Rerun's wall-clock `log_time` timeline is switched off.
//!
//! Parts: [`entity`] (the entity paths), `config` (the output and options), `layout` (the
//! blueprint), `scene` (the static scene and the triad), `series` (the rows buffered and sent
//! as columns), `output` (the file and gRPC sinks), `sink` (each frame to its entities).

mod config;
pub mod entity;
mod layout;
mod output;
mod scene;
mod series;
mod sink;

use rerun::{Color, Quaternion, RecordingStream, RecordingStreamBuilder};

pub use config::{RerunConfig, RerunOutput};
pub use layout::{BLUEPRINT_ESTIMATORS, blueprint};

use crate::RecordingError;
use crate::frames::{RunHeader, TriadChoice, TruthFrame, Vec3};
#[cfg(doc)]
use crate::sink::FrameSink;
use crate::style::Rgba;
use crate::throttle::Throttle;
use output::{create_parent, default_viewer_url, file_and_grpc, file_sink, viewer_reachable};
use series::{Rows, Series, series_paths};

/// Simulated time the temporal data (time series, poses, estimates, rays, triad) is buffered
/// for before it is sent as columns, s: a live viewer sees it in bursts of this much simulated
/// time (a fraction of a second of wall time at the simulator's usual 100-200x real time).
/// Fewer, longer chunks are what keeps Rerun's cost down: every chunk costs its batcher and
/// encoder about as much as a few hundred rows sent as one column.
pub const SERIES_FLUSH_S: f64 = 20.0;

/// How long [`FrameSink::finish`] waits for a live viewer to take the remaining data.
pub const LIVE_FLUSH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// Writes one run to Rerun. Create with [`RerunWriter::create`], feed frames through
/// [`FrameSink`], then call [`FrameSink::finish`] (flushes and closes the file).
pub struct RerunWriter {
    rec: Option<RecordingStream>,
    header: RunHeader,
    config: RerunConfig,
    step: i64,
    last_truth: Option<TruthFrame>,
    triad: Option<TriadChoice>,
    scene: Throttle,
    truth_views: Throttle,
    robot_views: Vec<Throttle>,
    robot_ellipses: Vec<Throttle>,
    uav_views: Throttle,
    scratch: Vec<[f32; 3]>,
    series: Vec<Series>,
    series_flushed_ns: i64,
    /// When the NEES band was last sampled, and the last metrics frame's time.
    nees_band_at_ns: Option<i64>,
    last_metrics_ns: Option<i64>,
    /// `world -> robot_<i>` truth, then the quadrotor's, then each robot's estimate.
    transforms: Vec<Rows<([f32; 3], Quaternion)>>,
    /// Each robot's covariance ellipse, then each estimator's ellipsoid.
    ellipsoids: Vec<Rows<Ellipsoid>>,
    /// Each estimator's quadrotor position.
    points: Vec<Rows<[f32; 3]>>,
    /// Each robot's camera ray: start, end, colour, radius.
    rays: Vec<Rows<Ray>>,
    /// The triad's closed line and its label.
    triad_rows: Rows<(Vec<[f32; 3]>, String)>,
}

/// A camera ray: start, end, colour, radius.
type Ray = ([f32; 3], [f32; 3], Color, f32);

/// A single ellipsoid: centre, half sizes, orientation.
type Ellipsoid = ([f32; 3], [f32; 3], Quaternion);

fn rr(e: impl std::fmt::Display) -> RecordingError {
    RecordingError::Rerun(e.to_string())
}

fn colour(c: Rgba) -> Color {
    Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3])
}

fn f32v(v: &Vec3) -> [f32; 3] {
    [v[0] as f32, v[1] as f32, v[2] as f32]
}

fn quat(q: &[f64; 4]) -> Quaternion {
    Quaternion::from_xyzw([q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32])
}

impl RerunWriter {
    /// Opens the output, sends the blueprint and logs the static scene (coordinates, walls,
    /// floor patches, bodies).
    pub fn create(header: &RunHeader, config: &RerunConfig) -> Result<Self, RecordingError> {
        header.validate()?;
        let rate_ok = |r: f64| r.is_finite() && r > 0.0;
        if !rate_ok(config.scene_rate_hz) || !rate_ok(config.pose_rate_hz) || config.lrf_stride == 0 {
            return Err(RecordingError::InvalidHeader {
                reason: "RerunConfig needs scene_rate_hz > 0, pose_rate_hz > 0 and lrf_stride >= 1".into(),
            });
        }
        // `enabled(true)`: the config decides, not the `RERUN` environment variable.
        let mut builder = RecordingStreamBuilder::new("mrl")
            .enabled(true)
            .recording_name(format!("{} seed {}", header.world_name, header.seed));
        if config.blueprint {
            builder = builder.with_blueprint(blueprint());
        }
        let rec = match &config.output {
            RerunOutput::File(path) => {
                create_parent(path)?;
                builder.set_sinks((file_sink(path)?,)).map_err(rr)?
            }
            RerunOutput::Connect(url) => {
                let url = url.clone().unwrap_or_else(default_viewer_url);
                viewer_reachable(&url)?;
                builder.connect_grpc_opts(url).map_err(rr)?
            }
            RerunOutput::Spawn => builder.spawn().map_err(rr)?,
            RerunOutput::FileAndConnect { path, url } => file_and_grpc(builder, path, url.clone())?,
            RerunOutput::FileAndSpawn { path } => {
                let info = rerun::spawn(&rerun::SpawnOptions::default()).map_err(rr)?;
                let url = format!("rerun+http://127.0.0.1:{}/proxy", info.port);
                file_and_grpc(builder, path, Some(url))?
            }
        };
        rec.set_log_time_enabled(false);
        let mut w = Self {
            rec: Some(rec),
            header: header.clone(),
            config: config.clone(),
            step: 0,
            last_truth: None,
            triad: None,
            scene: Throttle::new(config.scene_rate_hz),
            truth_views: Throttle::new(config.pose_rate_hz),
            robot_views: vec![Throttle::new(config.pose_rate_hz); header.robots.len()],
            robot_ellipses: vec![Throttle::new(config.scene_rate_hz); header.robots.len()],
            uav_views: Throttle::new(config.pose_rate_hz),
            scratch: Vec::new(),
            series: series_paths(header),
            series_flushed_ns: 0,
            nees_band_at_ns: None,
            last_metrics_ns: None,
            transforms: header
                .robots
                .iter()
                .map(|r| entity::robot_truth(r.id))
                .chain(std::iter::once(entity::UAV_TRUTH.to_string()))
                .chain(header.robots.iter().map(|r| entity::robot_estimate(r.id)))
                .map(Rows::new)
                .collect(),
            ellipsoids: header
                .robots
                .iter()
                .map(|r| entity::robot_covariance(r.id))
                .chain(header.estimators.iter().map(|n| entity::uav_covariance(n)))
                .map(Rows::new)
                .collect(),
            points: header
                .estimators
                .iter()
                .map(|n| entity::uav_estimate(n))
                .map(Rows::new)
                .collect(),
            rays: header
                .robots
                .iter()
                .map(|r| Rows::new(entity::camera_ray(r.id)))
                .collect(),
            triad_rows: Rows::new(entity::TRIAD.to_string()),
        };
        w.log_static_scene()?;
        Ok(w)
    }

    /// The run header this writer was created with.
    pub fn header(&self) -> &RunHeader {
        &self.header
    }

    fn rec(&self) -> Result<&RecordingStream, RecordingError> {
        self.rec.as_ref().ok_or(RecordingError::Finished)
    }

    /// Sets both timelines for what is logged next.
    fn at(&self, t_ns: i64) -> Result<&RecordingStream, RecordingError> {
        let rec = self.rec()?;
        rec.set_time("sim_time", std::time::Duration::from_nanos(t_ns.max(0) as u64));
        rec.set_time_sequence("step", self.step);
        Ok(rec)
    }
}
