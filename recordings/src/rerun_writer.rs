//! [`RerunWriter`]: frames to a Rerun `.rrd` file (or a live viewer) with a blueprint:
//! the 3D scene under `world/`, time series under `metrics/`, events under `events`.
//!
//! Timelines: `sim_time` (a duration: simulated time since the start of the run, exact to the
//! nanosecond) and `step` (the MRL step counter; frames between two MRL steps carry the last
//! step). Rerun's wall-clock `log_time` timeline is switched off.

use std::path::{Path, PathBuf};

use rerun::blueprint::{
    Blueprint, ContainerLike, Horizontal, Spatial3DView, Tabs, TextLogView, TimePanel, TimeSeriesView,
    Vertical,
};
use rerun::components::{Colormap, FillMode};
use rerun::{
    Arrows3D, Boxes3D, ChannelDatatype, Color, ColorModel, Cylinders3D, Ellipsoids3D, GridMap, LineStrips3D,
    Points3D, Quaternion, RecordingStream, RecordingStreamBuilder, Scalars, SeriesLines, TextLog,
    Transform3D, ViewCoordinates, components::ImageFormat,
};

use crate::RecordingError;
use crate::frames::{
    CameraRangeFrame, FormationFrame, Frame, LaserScanFrame, LogEvent, LogLevel, MetricsFrame,
    MrlInputsFrame, MrlStepFrame, RobotEstimateFrame, RunHeader, SolvabilitySliceFrame, TriadChoice,
    TruthFrame, Vec3,
};
use crate::geometry::{covariance_ellipse_xy, covariance_ellipsoid, rotate, wall_box, yaw_to_quaternion};
use crate::sink::FrameSink;
use crate::style::{self, Rgba};
use crate::throttle::Throttle;

/// Entity paths of the Rerun recording.
pub mod entity {
    /// Root of the 3D scene (`ViewCoordinates::RIGHT_HAND_Z_UP`, static).
    pub const WORLD: &str = "world";
    /// Walls (static `Boxes3D`).
    pub const WALLS: &str = "world/walls";
    /// Floor patches (static `Boxes3D`).
    pub const FLOOR_PATCHES: &str = "world/floor_patches";
    /// The quadrotor's true pose (`Transform3D`); its body is `world/uav/truth/body`.
    pub const UAV_TRUTH: &str = "world/uav/truth";
    /// Camera range lines (`LineStrips3D`), one child per robot.
    pub const CAMERA_RAYS: &str = "world/camera_rays";
    /// The chosen triad (`LineStrips3D`, closed).
    pub const TRIAD: &str = "world/triad";
    /// The formation centre (`Points3D`) and `world/formation/heading` (`Arrows3D`).
    pub const FORMATION_CENTER: &str = "world/formation/center";
    /// Heading of the formation.
    pub const FORMATION_HEADING: &str = "world/formation/heading";
    /// Solvability slice at the quadrotor's height (`GridMap`).
    pub const SOLVABILITY: &str = "world/solvability";
    /// Root of the time series.
    pub const METRICS: &str = "metrics";
    /// Events (`TextLog`).
    pub const EVENTS: &str = "events";

    /// Robot `id`'s true pose (`Transform3D`); body at `.../body`.
    pub fn robot_truth(id: u32) -> String {
        format!("world/robots/robot_{id}/truth")
    }
    /// Robot `id`'s own estimate (`Transform3D`); body at `.../body`.
    pub fn robot_estimate(id: u32) -> String {
        format!("world/robots/robot_{id}/estimate")
    }
    /// Robot `id`'s 2-sigma x-y covariance ellipse (`Ellipsoids3D`, world coordinates).
    pub fn robot_covariance(id: u32) -> String {
        format!("world/robots/robot_{id}/covariance")
    }
    /// Robot `id`'s LRF points (`Points3D`, world coordinates).
    pub fn lrf(id: u32) -> String {
        format!("world/lrf/robot_{id}")
    }
    /// Robot `id`'s camera range line.
    pub fn camera_ray(id: u32) -> String {
        format!("world/camera_rays/robot_{id}")
    }
    /// An estimator's quadrotor position (`Points3D`).
    pub fn uav_estimate(name: &str) -> String {
        format!("world/uav/estimate/{name}")
    }
    /// An estimator's 2-sigma position ellipsoid (`Ellipsoids3D`).
    pub fn uav_covariance(name: &str) -> String {
        format!("world/uav/estimate/{name}/covariance")
    }
    /// An estimator's error along `axis` ("x", "y", "z"), m.
    pub fn error(name: &str, axis: &str) -> String {
        format!("metrics/error_m/{name}/{axis}")
    }
    /// `side` ("upper" or "lower") of an estimator's ±3σ band on its `axis` error, m:
    /// `±3 sqrt(P_aa)` of its position covariance.
    pub fn three_sigma(name: &str, axis: &str, side: &str) -> String {
        format!("metrics/three_sigma_m/{name}/{axis}/{side}")
    }
    /// `side` ("upper" or "lower") of the χ² band that a consistent estimator's NEES stays in
    /// 95 % of the time.
    pub fn nees_band(side: &str) -> String {
        format!("metrics/nees/chi2_95/{side}")
    }
    /// An estimator's NEES.
    pub fn nees(name: &str) -> String {
        format!("metrics/nees/{name}")
    }
    /// An estimator's NIS.
    pub fn nis(name: &str) -> String {
        format!("metrics/nis/{name}")
    }
    /// A robot's x-y position error norm, m.
    pub fn robot_error(id: u32) -> String {
        format!("metrics/robot_error_m/robot_{id}")
    }
    /// DOP.
    pub const DOP: &str = "metrics/dop";
    /// SEP, m.
    pub const SEP: &str = "metrics/sep_m";
    /// Solvability.
    pub const SOLVABILITY_VALUE: &str = "metrics/solvability";
    /// Table 9.1 number of the chosen triad.
    pub const TRIAD_NUMBER: &str = "metrics/triad";
}

/// Simulated time the temporal data (time series, poses, estimates, rays, triad) is buffered
/// for before it is sent as columns, s: a live viewer sees it in bursts of this much simulated
/// time (a fraction of a second of wall time at the simulator's usual 100-200x real time).
/// Fewer, longer chunks are what keeps Rerun's cost down: every chunk costs its batcher and
/// encoder about as much as a few hundred rows sent as one column.
pub const SERIES_FLUSH_S: f64 = 20.0;

/// How long [`FrameSink::finish`] waits for a live viewer to take the remaining data.
pub const LIVE_FLUSH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// Where the Rerun stream goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunOutput {
    /// An `.rrd` file.
    File(PathBuf),
    /// A running viewer over gRPC; `None` is the default `rerun+http://127.0.0.1:9876/proxy`.
    Connect(Option<String>),
    /// Spawn a `rerun` viewer from `PATH` and stream to it.
    Spawn,
    /// Both a file and a running viewer.
    FileAndConnect {
        /// The `.rrd` file.
        path: PathBuf,
        /// The viewer's gRPC URL (`None`: the default).
        url: Option<String>,
    },
    /// Both a file and a `rerun` viewer spawned from `PATH` (or the one already listening on
    /// the default port).
    FileAndSpawn {
        /// The `.rrd` file.
        path: PathBuf,
    },
}

/// Options of the Rerun writer.
#[derive(Debug, Clone, PartialEq)]
pub struct RerunConfig {
    /// Where the stream goes.
    pub output: RerunOutput,
    /// Rate of covariance ellipsoids, triad drawing, Hz.
    pub scene_rate_hz: f64,
    /// Rate of the bodies' transforms (truth and robot estimates) and of the quadrotor
    /// estimates' points, Hz. The time series under `metrics/` are logged at the rate their
    /// frames come, in columns of [`SERIES_FLUSH_S`] of simulated time.
    pub pose_rate_hz: f64,
    /// Log every `lrf_stride`-th LRF beam (1 = all).
    pub lrf_stride: usize,
    /// Send the blueprint (3D view | time series over text log).
    pub blueprint: bool,
}

impl RerunConfig {
    /// Writes `path` with 10 Hz scenes, 25 Hz poses, every second LRF beam and the blueprint.
    pub fn file(path: impl Into<PathBuf>) -> Self {
        Self::with_output(RerunOutput::File(path.into()))
    }

    /// The default options (10 Hz scenes, 25 Hz poses, every second LRF beam, blueprint) for
    /// `output`.
    pub fn with_output(output: RerunOutput) -> Self {
        Self {
            output,
            scene_rate_hz: 10.0,
            pose_rate_hz: 25.0,
            lrf_stride: 2,
            blueprint: true,
        }
    }
}

/// The estimators whose error series get a view of their own in [`blueprint`]: the names
/// the MRL node gives its three estimators (`sim::mrl::EstimatorKind::name`). A run without
/// one of them leaves its tab empty.
pub const BLUEPRINT_ESTIMATORS: [&str; 3] = ["ekf", "pf", "range_ekf"];

/// The layout sent with every recording: the 3D view on the left; on the right, one plot per
/// quantity so that no axis mixes units: each estimator's error per axis with its ±3σ band (a
/// tab each, a plot per axis), the NEES of all estimators with the χ² 95 % band, DOP with the
/// solvability at the UAV, the triad in use, and the event log. The time panel opens on `sim_time`, the timeline the time series are logged on
/// (on `step` they would show nothing).
pub fn blueprint() -> Blueprint {
    let view3d: ContainerLike = Spatial3DView::new("scene").with_origin("/world").into();
    let errors: Vec<ContainerLike> = BLUEPRINT_ESTIMATORS
        .iter()
        .map(|name| {
            let axes: Vec<ContainerLike> = AXES
                .iter()
                .map(|axis| {
                    TimeSeriesView::new(format!("{name} {axis} error with ±3σ [m]"))
                        .with_origin("/metrics")
                        .with_contents([
                            format!("+ /{}", entity::error(name, axis)),
                            format!("+ /metrics/three_sigma_m/{name}/{axis}/**"),
                        ])
                        .into()
                })
                .collect();
            Vertical::new(axes)
                .with_name(format!("{name} error per axis [m]"))
                .into()
        })
        .collect();
    let errors: ContainerLike = Tabs::new(errors).into();
    let nees: ContainerLike = TimeSeriesView::new("NEES with its χ² 95 % band (3 DOF)")
        .with_origin("/metrics/nees")
        .into();
    let dop: ContainerLike = TimeSeriesView::new("DOP and solvability at the UAV")
        .with_origin("/metrics")
        .with_contents([
            format!("+ /{}", entity::DOP),
            format!("+ /{}", entity::SOLVABILITY_VALUE),
        ])
        .into();
    let triad: ContainerLike = TimeSeriesView::new("triad in use (Table 9.1 number)")
        .with_origin(format!("/{}", entity::TRIAD_NUMBER))
        .into();
    let log: ContainerLike = TextLogView::new("events").with_origin("/events").into();
    let right: ContainerLike = Vertical::new([errors, nees, dop, triad, log])
        .with_row_shares([0.45, 0.2, 0.13, 0.1, 0.12])
        .into();
    Blueprint::new(Horizontal::new([view3d, right]).with_column_shares([0.6, 0.4]))
        .with_time_panel(TimePanel::new().with_timeline("sim_time"))
}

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

/// The temporal rows of one entity with one instance per row, buffered and sent as columns
/// (a row costs Rerun's SDK and batcher about 15 us; a column of many rows costs about as much
/// as one row). Their colours and radii are static, logged once.
#[derive(Debug, Clone)]
struct Rows<T> {
    path: String,
    t_ns: Vec<i64>,
    step: Vec<i64>,
    data: Vec<T>,
}

impl<T> Rows<T> {
    fn new(path: String) -> Self {
        Self {
            path,
            t_ns: Vec::new(),
            step: Vec::new(),
            data: Vec::new(),
        }
    }

    fn push(&mut self, t_ns: i64, step: i64, value: T) {
        self.t_ns.push(t_ns);
        self.step.push(step);
        self.data.push(value);
    }

    /// The two time columns of the buffered rows (and empties them).
    fn times(&mut self) -> [rerun::TimeColumn; 2] {
        [
            rerun::TimeColumn::new_duration_nanos("sim_time", self.t_ns.drain(..)),
            rerun::TimeColumn::new_sequence("step", self.step.drain(..)),
        ]
    }
}

/// One time series under `metrics/`, buffered until it is sent as columns.
#[derive(Debug, Clone, Default)]
struct Series {
    path: String,
    t_ns: Vec<i64>,
    step: Vec<i64>,
    value: Vec<f64>,
}

/// Indices into [`RerunWriter::series`]: per estimator error x, y, z, NEES, NIS, the upper
/// ±3σ band on x, y, z and the lower one; per robot the position error; then DOP, SEP,
/// solvability, triad, and the NEES band's lower and upper edge.
const PER_ESTIMATOR: usize = 11;
/// Offset of the upper ±3σ band on x within an estimator's series (then y, z, then lower x, y, z).
const BAND_OFFSET: usize = 5;
const AXES: [&str; 3] = ["x", "y", "z"];

/// The two-sided 95 % interval of a χ² with 3 degrees of freedom, the NEES of a consistent
/// estimator's 3D position at one step (Bar-Shalom's single-run test; statrs' inverse CDF).
fn nees_band_95() -> [f64; 2] {
    use statrs::distribution::{ChiSquared, ContinuousCDF};
    ChiSquared::new(3.0).map_or([f64::NAN; 2], |chi2| {
        [chi2.inverse_cdf(0.025), chi2.inverse_cdf(0.975)]
    })
}

fn series_paths(header: &RunHeader) -> Vec<Series> {
    let mut paths = Vec::new();
    for name in &header.estimators {
        for axis in AXES {
            paths.push(entity::error(name, axis));
        }
        paths.push(entity::nees(name));
        paths.push(entity::nis(name));
        for side in ["upper", "lower"] {
            for axis in AXES {
                paths.push(entity::three_sigma(name, axis, side));
            }
        }
    }
    for r in &header.robots {
        paths.push(entity::robot_error(r.id));
    }
    for p in [
        entity::DOP,
        entity::SEP,
        entity::SOLVABILITY_VALUE,
        entity::TRIAD_NUMBER,
    ] {
        paths.push(p.to_string());
    }
    paths.push(entity::nees_band("lower"));
    paths.push(entity::nees_band("upper"));
    paths
        .into_iter()
        .map(|path| Series {
            path,
            ..Series::default()
        })
        .collect()
}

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

    fn log_static_scene(&mut self) -> Result<(), RecordingError> {
        let rec = self.rec()?;
        rec.log_static(entity::WORLD, &ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(rr)?;
        if !self.header.walls.is_empty() {
            let (mut centers, mut halves, mut quats) = (vec![], vec![], vec![]);
            for w in &self.header.walls {
                let (c, h, yaw) = wall_box(w);
                centers.push(f32v(&c));
                halves.push(f32v(&h));
                quats.push(quat(&yaw_to_quaternion(yaw)));
            }
            let boxes = Boxes3D::from_centers_and_half_sizes(centers, halves)
                .with_quaternions(quats)
                .with_colors([colour(style::WALL)])
                .with_fill_mode(FillMode::Solid);
            rec.log_static(entity::WALLS, &boxes).map_err(rr)?;
        }
        if !self.header.floor_patches.is_empty() {
            let centers: Vec<[f32; 3]> = self
                .header
                .floor_patches
                .iter()
                .map(|p| {
                    f32v(&[
                        0.5 * (p.min_m[0] + p.max_m[0]),
                        0.5 * (p.min_m[1] + p.max_m[1]),
                        0.001,
                    ])
                })
                .collect();
            let halves: Vec<[f32; 3]> = self
                .header
                .floor_patches
                .iter()
                .map(|p| {
                    f32v(&[
                        0.5 * (p.max_m[0] - p.min_m[0]),
                        0.5 * (p.max_m[1] - p.min_m[1]),
                        0.001,
                    ])
                })
                .collect();
            let labels: Vec<String> = self
                .header
                .floor_patches
                .iter()
                .map(|p| format!("mu {}", p.mu))
                .collect();
            let boxes = Boxes3D::from_centers_and_half_sizes(centers, halves)
                .with_colors([colour(style::FLOOR_PATCH)])
                .with_fill_mode(FillMode::Solid)
                .with_labels(labels);
            rec.log_static(entity::FLOOR_PATCHES, &boxes).map_err(rr)?;
        }
        for r in &self.header.robots {
            for (path, c) in [
                (entity::robot_truth(r.id), style::TRUTH),
                (entity::robot_estimate(r.id), style::ROBOT_ESTIMATE),
            ] {
                let body = Cylinders3D::from_lengths_and_radii([r.height_m as f32], [r.radius_m as f32])
                    .with_centers([[0.0, 0.0, 0.5 * r.height_m as f32]])
                    .with_colors([colour(c)]);
                rec.log_static(format!("{path}/body"), &body).map_err(rr)?;
                let heading = Arrows3D::from_vectors([[r.radius_m as f32, 0.0, 0.0]])
                    .with_origins([[0.0, 0.0, r.height_m as f32 + 0.01]])
                    .with_colors([colour(style::LRF)]);
                rec.log_static(format!("{path}/heading"), &heading).map_err(rr)?;
            }
        }
        let arm = self.header.uav_arm_length_m as f32;
        let s = std::f32::consts::FRAC_1_SQRT_2 * arm;
        let arms = LineStrips3D::new([[[-s, -s, 0.0], [s, s, 0.0]], [[-s, s, 0.0], [s, -s, 0.0]]])
            .with_colors([colour(style::TRUTH)])
            .with_radii([0.01]);
        rec.log_static(format!("{}/body", entity::UAV_TRUTH), &arms)
            .map_err(rr)?;
        let rotors = Points3D::new([[s, s, 0.02], [-s, s, 0.02], [-s, -s, 0.02], [s, -s, 0.02]])
            .with_radii([0.3 * arm])
            .with_colors([colour([80, 80, 80, 160])]);
        rec.log_static(format!("{}/rotors", entity::UAV_TRUTH), &rotors)
            .map_err(rr)?;
        // Styles of the entities sent as columns (positions only).
        let triad = LineStrips3D::update_fields()
            .with_colors([colour(style::TRIAD)])
            .with_radii([0.01]);
        rec.log_static(entity::TRIAD, &triad).map_err(rr)?;
        for r in &self.header.robots {
            let style = Ellipsoids3D::update_fields().with_colors([colour(style::ROBOT_ESTIMATE)]);
            rec.log_static(entity::robot_covariance(r.id), &style)
                .map_err(rr)?;
        }
        let band = colour(style::BAND);
        for side in ["upper", "lower"] {
            let name = format!("χ² 95 % {side}");
            let line = SeriesLines::new()
                .with_colors([band])
                .with_names([name])
                .with_widths([1.0]);
            rec.log_static(entity::nees_band(side), &line).map_err(rr)?;
        }
        for (i, name) in self.header.estimators.iter().enumerate() {
            for axis in AXES {
                let error = SeriesLines::new()
                    .with_colors([colour(style::estimator_colour(i))])
                    .with_names([format!("{name} {axis} error")]);
                rec.log_static(entity::error(name, axis), &error).map_err(rr)?;
                for (side, sign) in [("upper", "+"), ("lower", "−")] {
                    let line = SeriesLines::new()
                        .with_colors([band])
                        .with_names([format!("{sign}3σ")])
                        .with_widths([1.0]);
                    rec.log_static(entity::three_sigma(name, axis, side), &line)
                        .map_err(rr)?;
                }
            }
            let c = colour(style::estimator_colour(i));
            let nees = SeriesLines::new().with_colors([c]).with_names([name.clone()]);
            rec.log_static(entity::nees(name), &nees).map_err(rr)?;
            let points = Points3D::update_fields().with_colors([c]).with_radii([0.03]);
            rec.log_static(entity::uav_estimate(name), &points).map_err(rr)?;
            let ellipsoid = Ellipsoids3D::update_fields().with_colors([c]);
            rec.log_static(entity::uav_covariance(name), &ellipsoid)
                .map_err(rr)?;
        }
        Ok(())
    }

    fn log_triad(&mut self, t_ns: i64) -> Result<(), RecordingError> {
        match (&self.triad, &self.last_truth) {
            (Some(triad), Some(truth)) => {
                let mut pts: Vec<[f32; 3]> = triad
                    .robots
                    .iter()
                    .filter_map(|id| self.header.robots.iter().position(|r| r.id == *id))
                    .map(|i| [truth.robots[i].x_m as f32, truth.robots[i].y_m as f32, 0.02])
                    .collect();
                if let Some(first) = pts.first().copied() {
                    pts.push(first);
                }
                let [a, b, c] = triad.robots;
                let label = format!("f_{a}{b}{c} (#{})", triad.number);
                self.triad_rows.push(t_ns, self.step, (pts, label));
                Ok(())
            }
            _ => {
                // Rare (no triad): send what is buffered first so the clear comes after it.
                self.flush_series()?;
                self.at(t_ns)?
                    .log(entity::TRIAD, &LineStrips3D::clear_fields())
                    .map_err(rr)
            }
        }
    }

    /// Samples the NEES band's two edges at `t_ns`.
    fn sample_nees_band(&mut self, t_ns: i64) {
        let base = self.header.estimators.len() * PER_ESTIMATOR + self.header.robots.len() + 4;
        let [lower, upper] = nees_band_95();
        self.sample(base, t_ns, Some(lower));
        self.sample(base + 1, t_ns, Some(upper));
    }

    /// True at the first metrics frame and at the first one of each flush period (and the
    /// [`FrameSink::finish`] adds the last), so the NEES band spans the run.
    fn nees_band_due(&mut self, t_ns: i64) -> bool {
        let due = self
            .nees_band_at_ns
            .is_none_or(|at| t_ns < at || t_ns - at >= (SERIES_FLUSH_S * robots::NS_PER_S as f64) as i64);
        if due {
            self.nees_band_at_ns = Some(t_ns);
        }
        self.last_metrics_ns = Some(t_ns);
        due
    }

    /// Buffers one sample of series `index` (non-finite and missing values are skipped).
    fn sample(&mut self, index: usize, t_ns: i64, value: Option<f64>) {
        if let (Some(v), Some(series)) = (value.filter(|v| v.is_finite()), self.series.get_mut(index)) {
            series.t_ns.push(t_ns);
            series.step.push(self.step);
            series.value.push(v);
        }
    }

    /// Sends the buffered rows and samples when [`SERIES_FLUSH_S`] of simulated time passed
    /// since the last time (or time went back).
    fn maybe_flush(&mut self, t_ns: i64) -> Result<(), RecordingError> {
        if t_ns < self.series_flushed_ns
            || t_ns - self.series_flushed_ns >= (SERIES_FLUSH_S * robots::NS_PER_S as f64) as i64
        {
            self.series_flushed_ns = t_ns;
            self.flush_series()?;
        }
        Ok(())
    }

    /// Sends every buffered row and sample as columns (one chunk per entity).
    fn flush_series(&mut self) -> Result<(), RecordingError> {
        let rec = self.rec.as_ref().ok_or(RecordingError::Finished)?;
        for rows in &mut self.transforms {
            if rows.data.is_empty() {
                continue;
            }
            let times = rows.times();
            let (translations, rotations): (Vec<[f32; 3]>, Vec<Quaternion>) = rows.data.drain(..).unzip();
            let columns = Transform3D::update_fields()
                .with_many_translation(translations)
                .with_many_quaternion(rotations)
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(rows.path.as_str(), times, columns).map_err(rr)?;
        }
        for rows in &mut self.ellipsoids {
            if rows.data.is_empty() {
                continue;
            }
            let times = rows.times();
            let (mut centres, mut halves, mut quats) = (vec![], vec![], vec![]);
            for (c, h, q) in rows.data.drain(..) {
                centres.push(c);
                halves.push(h);
                quats.push(q);
            }
            let columns = Ellipsoids3D::update_fields()
                .with_centers(centres)
                .with_half_sizes(halves)
                .with_quaternions(quats)
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(rows.path.as_str(), times, columns).map_err(rr)?;
        }
        for rows in &mut self.points {
            if rows.data.is_empty() {
                continue;
            }
            let times = rows.times();
            let columns = Points3D::update_fields()
                .with_positions(rows.data.drain(..))
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(rows.path.as_str(), times, columns).map_err(rr)?;
        }
        for rows in &mut self.rays {
            if rows.data.is_empty() {
                continue;
            }
            let times = rows.times();
            let (mut strips, mut colours, mut radii) = (vec![], vec![], vec![]);
            for (a, b, c, r) in rows.data.drain(..) {
                strips.push([a, b]);
                colours.push(c);
                radii.push(r);
            }
            let columns = LineStrips3D::update_fields()
                .with_strips(strips)
                .with_colors(colours)
                .with_radii(radii)
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(rows.path.as_str(), times, columns).map_err(rr)?;
        }
        if !self.triad_rows.data.is_empty() {
            let rows = &mut self.triad_rows;
            let times = rows.times();
            let (strips, labels): (Vec<Vec<[f32; 3]>>, Vec<String>) = rows.data.drain(..).unzip();
            let columns = LineStrips3D::update_fields()
                .with_strips(strips)
                .with_labels(labels)
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(rows.path.as_str(), times, columns).map_err(rr)?;
        }
        for series in &mut self.series {
            if series.value.is_empty() {
                continue;
            }
            let times = [
                rerun::TimeColumn::new_duration_nanos("sim_time", series.t_ns.drain(..)),
                rerun::TimeColumn::new_sequence("step", series.step.drain(..)),
            ];
            let columns = Scalars::new(series.value.drain(..))
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(series.path.as_str(), times, columns)
                .map_err(rr)?;
        }
        Ok(())
    }
}

/// A stream to an `.rrd` file and a viewer's gRPC proxy at once (`None`: the default URL).
fn file_and_grpc(
    builder: RecordingStreamBuilder,
    path: &Path,
    url: Option<String>,
) -> Result<RecordingStream, RecordingError> {
    create_parent(path)?;
    let url = url.unwrap_or_else(default_viewer_url);
    let uri = viewer_reachable(&url)?;
    let rec = builder.buffered().map_err(rr)?;
    rec.set_sinks((file_sink(path)?, rerun::sink::GrpcSink::new(uri)));
    Ok(rec)
}

/// Where a viewer started with `rerun` listens.
fn default_viewer_url() -> String {
    format!("rerun+http://127.0.0.1:{}/proxy", rerun::DEFAULT_SERVER_PORT)
}

/// How long [`viewer_reachable`] waits for a TCP connection to the viewer.
const VIEWER_CONNECT_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);

/// The viewer's proxy URI, once a TCP connection to it succeeded. Rerun's gRPC sink retries a
/// connection forever and holds 100 messages meanwhile; the 101st blocks the logging thread, so
/// a run streaming to a viewer that is not there would hang. Checked before the run instead.
fn viewer_reachable(url: &str) -> Result<rerun::external::re_uri::ProxyUri, RecordingError> {
    use std::net::{TcpStream, ToSocketAddrs};
    let rerun::external::re_uri::RedapUri::Proxy(uri) =
        url.parse::<rerun::external::re_uri::RedapUri>().map_err(rr)?
    else {
        return Err(RecordingError::Rerun(format!("{url} is not a /proxy gRPC URL")));
    };
    let host = uri.origin.host.to_string();
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let unreachable = |why: String| {
        RecordingError::Rerun(format!(
            "no Rerun viewer at {url} ({why}): start one with `rerun`, or use --spawn"
        ))
    };
    let addrs = (host, uri.origin.port)
        .to_socket_addrs()
        .map_err(|e| unreachable(e.to_string()))?;
    let mut last = "the host has no address".to_string();
    for addr in addrs {
        match TcpStream::connect_timeout(&addr, VIEWER_CONNECT_TIMEOUT) {
            Ok(_) => return Ok(uri),
            Err(e) => last = e.to_string(),
        }
    }
    Err(unreachable(last))
}

/// The `.rrd` file sink, without the footer's chunk manifest: Rerun's encoder keeps every chunk's
/// metadata in memory until the footer is written, which grew a run's memory by about 80 MB per
/// simulated hour. The file is valid RRD without it (the viewer and `rerun rrd verify` read it);
/// `rerun rrd optimize` adds a manifest afterwards.
fn file_sink(path: &Path) -> Result<rerun::sink::FileSink, RecordingError> {
    rerun::sink::FileSink::with_options(path, rerun::sink::FileSinkOptions { write_footer: false })
        .map_err(rr)
}

fn create_parent(path: &Path) -> Result<(), RecordingError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| RecordingError::io(dir, e))?;
    }
    Ok(())
}

impl FrameSink for RerunWriter {
    fn write_truth(&mut self, frame: &TruthFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        if !self.truth_views.due(frame.t_ns) {
            match &mut self.last_truth {
                Some(last) => last.clone_from(frame),
                None => self.last_truth = Some(frame.clone()),
            }
            return Ok(());
        }
        let (t, step) = (frame.t_ns, self.step);
        for (rows, p) in self.transforms.iter_mut().zip(&frame.robots) {
            rows.push(
                t,
                step,
                (
                    [p.x_m as f32, p.y_m as f32, 0.0],
                    quat(&yaw_to_quaternion(p.yaw_rad)),
                ),
            );
        }
        if let Some(rows) = self.transforms.get_mut(self.header.robots.len()) {
            rows.push(
                t,
                step,
                (f32v(&frame.uav.position_m), quat(&frame.uav.orientation_xyzw)),
            );
        }
        self.last_truth = Some(frame.clone());
        self.maybe_flush(t)
    }

    fn write_robot_estimate(&mut self, frame: &RobotEstimateFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        let Some(j) = self.header.robots.iter().position(|r| r.id == frame.robot_id) else {
            return Ok(());
        };
        let (t, step) = (frame.t_ns, self.step);
        let n = self.header.robots.len();
        let p = &frame.pose;
        if self.robot_views[j].due(t)
            && let Some(rows) = self.transforms.get_mut(n + 1 + j)
        {
            rows.push(
                t,
                step,
                (
                    [p.x_m as f32, p.y_m as f32, 0.0],
                    quat(&yaw_to_quaternion(p.yaw_rad)),
                ),
            );
        }
        if self.robot_ellipses[j].due(t)
            && let Ok(e) = covariance_ellipse_xy(
                &frame.covariance,
                style::COVARIANCE_SIGMAS,
                style::ROBOT_ELLIPSE_THICKNESS_M,
            )
            && let Some(rows) = self.ellipsoids.get_mut(j)
        {
            rows.push(
                t,
                step,
                (
                    [p.x_m as f32, p.y_m as f32, 0.01],
                    f32v(&e.half_sizes_m),
                    quat(&e.orientation_xyzw),
                ),
            );
        }
        self.maybe_flush(t)
    }

    fn write_laser_scan(&mut self, frame: &LaserScanFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        let mut pts = std::mem::take(&mut self.scratch);
        pts.clear();
        let pose = &frame.world_from_sensor;
        for (i, &r) in frame.ranges_m.iter().enumerate().step_by(self.config.lrf_stride) {
            if r.is_finite() {
                let a = frame.start_angle_rad + frame.angle_step_rad * i as f64;
                let r = f64::from(r);
                let local = [r * a.cos(), r * a.sin(), 0.0];
                let w = rotate(&pose.orientation_xyzw, &local);
                pts.push(f32v(&[
                    w[0] + pose.position_m[0],
                    w[1] + pose.position_m[1],
                    w[2] + pose.position_m[2],
                ]));
            }
        }
        let result = self.at(frame.t_ns).and_then(|rec| {
            let points = Points3D::new(pts.iter().copied())
                .with_colors([colour(style::LRF)])
                .with_radii([0.01]);
            rec.log(entity::lrf(frame.robot_id), &points).map_err(rr)
        });
        self.scratch = pts;
        result
    }

    fn write_camera_range(&mut self, frame: &CameraRangeFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        let s = frame.station_m;
        let target = self.last_truth.as_ref().map(|t| t.uav.position_m);
        let end = crate::geometry::camera_ray_end(&s, frame.range_m, target);
        let in_triad = self.triad.is_some_and(|t| t.robots.contains(&frame.robot_id));
        let (c, radius) = if in_triad {
            (style::RAY_IN_TRIAD, 0.008)
        } else {
            (style::RAY_OTHER, 0.004)
        };
        if let Some(j) = self.header.robots.iter().position(|r| r.id == frame.robot_id) {
            self.rays[j].push(frame.t_ns, self.step, (f32v(&s), f32v(&end), colour(c), radius));
        }
        self.maybe_flush(frame.t_ns)
    }

    fn write_mrl_step(&mut self, frame: &MrlStepFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        self.step = i64::try_from(frame.step).unwrap_or(i64::MAX);
        let scene = self.scene.due(frame.t_ns);
        let points = self.uav_views.due(frame.t_ns);
        let (t, step) = (frame.t_ns, self.step);
        let n = self.header.robots.len();
        for (i, e) in frame.estimators.iter().enumerate() {
            let Some(belief) = &e.belief else { continue };
            if let Some(k) = self.header.estimators.iter().position(|n| *n == e.name) {
                let base = k * PER_ESTIMATOR + BAND_OFFSET;
                for axis in 0..3 {
                    let three_sigma = 3.0 * belief.position_cov_m2[axis][axis].sqrt();
                    self.sample(base + axis, t, Some(three_sigma));
                    self.sample(base + 3 + axis, t, Some(-three_sigma));
                }
            }
            if points && let Some(rows) = self.points.get_mut(i) {
                rows.push(t, step, f32v(&belief.position_m));
            }
            if scene
                && let Ok(ell) = covariance_ellipsoid(&belief.position_cov_m2, style::COVARIANCE_SIGMAS)
                && let Some(rows) = self.ellipsoids.get_mut(n + i)
            {
                rows.push(
                    t,
                    step,
                    (
                        f32v(&belief.position_m),
                        f32v(&ell.half_sizes_m),
                        quat(&ell.orientation_xyzw),
                    ),
                );
            }
        }
        self.maybe_flush(t)?;
        let changed = frame.triad != self.triad;
        self.triad = frame.triad;
        if changed || scene {
            self.log_triad(frame.t_ns)?;
        }
        Ok(())
    }

    /// The input stream is for replays; the viewer has no use for it (checked, not logged).
    fn write_mrl_inputs(&mut self, frame: &MrlInputsFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)
    }

    fn write_metrics(&mut self, frame: &MetricsFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        self.step = i64::try_from(frame.step).unwrap_or(i64::MAX);
        let t = frame.t_ns;
        for e in &frame.estimators {
            let Some(k) = self.header.estimators.iter().position(|n| *n == e.name) else {
                continue;
            };
            let base = k * PER_ESTIMATOR;
            for (axis, v) in e.error_m.iter().enumerate() {
                self.sample(base + axis, t, Some(*v));
            }
            self.sample(base + 3, t, e.nees);
            self.sample(base + 4, t, e.nis);
        }
        let robots_base = self.header.estimators.len() * PER_ESTIMATOR;
        for r in &frame.robots {
            if let Some(j) = self.header.robots.iter().position(|h| h.id == r.robot_id) {
                self.sample(robots_base + j, t, Some(r.error_xy_m[0].hypot(r.error_xy_m[1])));
            }
        }
        let base = robots_base + self.header.robots.len();
        self.sample(base, t, frame.dop);
        self.sample(base + 1, t, frame.sep_m);
        self.sample(base + 2, t, frame.solvability);
        self.sample(base + 3, t, frame.triad_number.map(f64::from));
        // The band is constant: a point per flush period draws it across the plot.
        if self.nees_band_due(t) {
            self.sample_nees_band(t);
        }
        self.maybe_flush(t)
    }

    fn write_formation(&mut self, frame: &FormationFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        let rec = self.at(frame.t_ns)?;
        let c = [frame.center_m[0] as f32, frame.center_m[1] as f32, 0.02];
        rec.log(
            entity::FORMATION_CENTER,
            &Points3D::new([c])
                .with_colors([colour(style::FORMATION)])
                .with_radii([0.04]),
        )
        .map_err(rr)?;
        let (s, co) = frame.heading_rad.sin_cos();
        rec.log(
            entity::FORMATION_HEADING,
            &Arrows3D::from_vectors([[0.3 * co as f32, 0.3 * s as f32, 0.0]])
                .with_origins([c])
                .with_colors([colour(style::FORMATION)]),
        )
        .map_err(rr)
    }

    fn write_solvability(&mut self, frame: &SolvabilitySliceFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        let data = grid_image_top_row_first(frame);
        let format =
            ImageFormat::from_color_model([frame.columns, frame.rows], ColorModel::L, ChannelDatatype::U8);
        let grid = GridMap::new(data, format, frame.cell_size_m as f32)
            .with_translation([
                frame.origin_m[0] as f32,
                frame.origin_m[1] as f32,
                frame.z_m as f32,
            ])
            .with_colormap(Colormap::Viridis)
            .with_opacity(0.6);
        self.at(frame.t_ns)?.log(entity::SOLVABILITY, &grid).map_err(rr)
    }

    fn write_event(&mut self, event: &LogEvent) -> Result<(), RecordingError> {
        self.rec()?;
        event.validate(&self.header)?;
        let level = match event.level {
            LogLevel::Debug => "DEBUG",
            LogLevel::Info => "INFO",
            LogLevel::Warning => "WARN",
            LogLevel::Error => "ERROR",
        };
        let text = if event.source.is_empty() {
            event.text.clone()
        } else {
            format!("[{}] {}", event.source, event.text)
        };
        self.at(event.t_ns)?
            .log(entity::EVENTS, &TextLog::new(text).with_level(level))
            .map_err(rr)
    }

    fn finish(&mut self) -> Result<(), RecordingError> {
        if self.rec.is_none() {
            return Ok(());
        }
        if let Some(t_ns) = self.last_metrics_ns.filter(|t| Some(*t) != self.nees_band_at_ns) {
            self.sample_nees_band(t_ns);
        }
        let flushed = self.flush_series();
        let Some(rec) = self.rec.take() else {
            return flushed;
        };
        // A file flush waits as long as it takes; a viewer that went away must not hang the
        // simulator, so live outputs get a bounded flush.
        match self.config.output {
            RerunOutput::File(_) => rec.flush_blocking().map_err(rr)?,
            _ => rec.flush_with_timeout(LIVE_FLUSH_TIMEOUT).map_err(rr)?,
        }
        rec.finalize_deferred_sinks();
        drop(rec);
        flushed
    }
}

/// The slice as `GridMap` image bytes (solvability 0-1 as 0-255). The slice's rows run from its
/// origin (lowest y) upwards, as in `foxglove.Grid` and ROS maps; a Rerun image buffer is read
/// top row first, with the translation at its lower-left corner, so the rows go in reverse
/// (as Rerun's own ROS `OccupancyGrid` importer does).
fn grid_image_top_row_first(frame: &SolvabilitySliceFrame) -> Vec<u8> {
    let columns = frame.columns as usize;
    if columns == 0 {
        return Vec::new();
    }
    frame
        .values
        .chunks(columns)
        .rev()
        .flatten()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod grid_tests {
    use super::*;

    #[test]
    fn grid_image_puts_the_slice_highest_row_first() {
        // 3 columns, 2 rows: row 0 (lowest y) all 0, row 1 (highest y) 1, 0.5, 0.
        let frame = SolvabilitySliceFrame {
            t_ns: 0,
            z_m: 1.0,
            origin_m: [-1.0, -1.0],
            cell_size_m: 0.5,
            columns: 3,
            rows: 2,
            values: vec![0.0, 0.0, 0.0, 1.0, 0.5, 0.0],
        };
        assert_eq!(grid_image_top_row_first(&frame), vec![255, 128, 0, 0, 0, 0]);
    }
}
