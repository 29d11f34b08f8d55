//! Synthetic runs for the recording tests: an rt_circle-like run (3 robots, 100 Hz truth,
//! robot estimates and MRL steps, 10 Hz scans of 667 beams, 6 Hz cameras, 20 Hz formation,
//! 2 Hz solvability slices) with full-precision noisy values.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use localization::estimator::{Estimate, UpdateReport};
use localization::mrl::{FixFailures, UpdateOutcome};
use localization::propagation::Fix;
use recordings::geometry::{mat3_to_na, vec3_to_na};
use recordings::prelude::*;

/// A tiny deterministic generator (xorshift64*), so the tests need no RNG crate.
pub struct Noise(u64);

impl Noise {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Roughly normal, zero mean, standard deviation `sigma`.
    pub fn normal(&mut self, sigma: f64) -> f64 {
        let s: f64 = (0..4).map(|_| self.uniform()).sum::<f64>() - 2.0;
        s * sigma * 3f64.sqrt()
    }
}

pub const ESTIMATORS: [&str; 3] = ["ekf", "pf", "range_ekf"];

pub fn header() -> RunHeader {
    RunHeader {
        world_name: "rt_circle".into(),
        seed: 42,
        robots: (1..=3)
            .map(|id| RobotInfo {
                id,
                radius_m: 0.2,
                height_m: 0.25,
            })
            .collect(),
        walls: vec![
            WallInfo {
                start_m: [-3.0, -3.0],
                end_m: [3.0, -3.0],
                thickness_m: 0.1,
                height_m: 1.0,
            },
            WallInfo {
                start_m: [3.0, -3.0],
                end_m: [3.0, 3.0],
                thickness_m: 0.1,
                height_m: 1.0,
            },
        ],
        floor_patches: vec![FloorPatchInfo {
            min_m: [0.5, 0.5],
            max_m: [1.5, 1.0],
            mu: 0.2,
        }],
        uav_arm_length_m: 0.12,
        estimators: ESTIMATORS.iter().map(|s| s.to_string()).collect(),
        active_estimator: "ekf".into(),
        settings_json: r#"{"mrl_rate_hz":100,"pf":{"particles":500,"seed":7}}"#.into(),
    }
}

fn sym(n: &mut Noise, scale: f64) -> Mat3 {
    let a = [n.normal(1.0), n.normal(1.0), n.normal(1.0)];
    let mut m = [[0.0; 3]; 3];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = scale * (a[r] * a[c] * 0.3 + if r == c { 1.0 } else { 0.0 });
        }
    }
    m
}

/// A slowly varying symmetric positive definite covariance: a fixed shape scaled by a smooth
/// factor, with a small relative jitter on every entry (what a filter's covariance looks like
/// from step to step).
fn smooth_cov(n: &mut Noise, shape: &Mat3, scale: f64) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in r..3 {
            let v = shape[r][c] * scale * (1.0 + n.normal(1e-3));
            m[r][c] = v;
            m[c][r] = v;
        }
    }
    m
}

/// An AR(1) error: `e <- 0.98 e + w`, with stationary standard deviation about `sigma`.
fn ar1(n: &mut Noise, e: &mut Vec3, sigma: f64) -> Vec3 {
    for v in e.iter_mut() {
        *v = 0.98 * *v + n.normal(sigma * 0.2);
    }
    *e
}

fn v3(n: &mut Noise, base: Vec3, sigma: f64) -> Vec3 {
    [
        base[0] + n.normal(sigma),
        base[1] + n.normal(sigma),
        base[2] + n.normal(sigma),
    ]
}

fn belief(n: &mut Noise, p: Vec3) -> Estimate {
    Estimate {
        position: vec3_to_na(&v3(n, p, 0.03)),
        velocity: vec3_to_na(&v3(n, [0.1, 0.0, 0.0], 0.01)),
        position_cov: mat3_to_na(&sym(n, 1e-3)),
        velocity_cov: mat3_to_na(&sym(n, 2.5e-3)),
    }
}

/// The belief of an estimator tracking `p` with the AR(1) error `e` and the covariance
/// shapes `shapes`, at time `t`.
fn tracking_belief(n: &mut Noise, p: Vec3, v: Vec3, e: &mut Vec3, shapes: &(Mat3, Mat3), t: f64) -> Estimate {
    let err = ar1(n, e, 0.03);
    let scale = 1.0 + 0.3 * (0.5 * t).sin();
    Estimate {
        position: vec3_to_na(&[p[0] + err[0], p[1] + err[1], p[2] + err[2]]),
        velocity: vec3_to_na(&v3(n, v, 0.01)),
        position_cov: mat3_to_na(&smooth_cov(n, &shapes.0, scale)),
        velocity_cov: mat3_to_na(&smooth_cov(n, &shapes.1, 1.0)),
    }
}

/// Every frame of a synthetic run, in write order.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyFrame {
    Truth(TruthFrame),
    RobotEstimate(RobotEstimateFrame),
    Scan(LaserScanFrame),
    Camera(CameraRangeFrame),
    Step(MrlStepFrame),
    Metrics(MetricsFrame),
    Formation(FormationFrame),
    Solvability(SolvabilitySliceFrame),
    Event(LogEvent),
}

impl AnyFrame {
    pub fn write(&self, sink: &mut dyn FrameSink) -> Result<(), RecordingError> {
        match self {
            Self::Truth(f) => sink.write_truth(f),
            Self::RobotEstimate(f) => sink.write_robot_estimate(f),
            Self::Scan(f) => sink.write_laser_scan(f),
            Self::Camera(f) => sink.write_camera_range(f),
            Self::Step(f) => sink.write_mrl_step(f),
            Self::Metrics(f) => sink.write_metrics(f),
            Self::Formation(f) => sink.write_formation(f),
            Self::Solvability(f) => sink.write_solvability(f),
            Self::Event(f) => sink.write_event(f),
        }
    }
}

/// The frames of `seconds` of simulated time.
pub fn frames(seconds: f64) -> Vec<AnyFrame> {
    let mut n = Noise::new(7);
    let mut out = Vec::new();
    let ticks = (seconds * 100.0).round() as u64;
    let mut last_camera = [-1i64; 3];
    let mut est_err = [[0.0; 3]; 3];
    let shapes: Vec<(Mat3, Mat3)> = (0..3).map(|_| (sym(&mut n, 1e-3), sym(&mut n, 2.5e-3))).collect();
    let robot_shapes: Vec<Mat3> = (0..3)
        .map(|_| {
            let mut c = sym(&mut n, 1e-4);
            c[2][2] = 3e-4;
            c
        })
        .collect();
    let mut robot_err = [[0.0; 3]; 3];
    let mut triad = TriadChoice {
        robots: [1, 2, 3],
        number: 1,
    };
    for k in 0..ticks {
        let t_ns = k as i64 * 10_000_000;
        let t = t_ns as f64 * 1e-9;
        let w = 0.2 * t;
        let uav = [1.5 * w.cos(), 1.5 * w.sin(), 1.2 + 0.05 * (3.0 * w).sin()];
        let robots: Vec<Pose2> = (0..3)
            .map(|i| {
                let a = w * 0.5 + f64::from(i) * 2.0944;
                Pose2 {
                    x_m: 0.55 * a.cos() + 0.1 * t.sin(),
                    y_m: 0.55 * a.sin(),
                    yaw_rad: geometry_wrap(a + std::f64::consts::FRAC_PI_2),
                }
            })
            .collect();
        out.push(AnyFrame::Truth(TruthFrame {
            t_ns,
            robots: robots.clone(),
            uav: Pose3 {
                position_m: uav,
                orientation_xyzw: [n.normal(0.01), n.normal(0.01), (0.5 * w).sin(), (0.5 * w).cos()],
            },
            uav_velocity_mps: [-0.3 * w.sin(), 0.3 * w.cos(), 0.0],
            uav_setpoint_m: Some(uav),
        }));
        for (i, p) in robots.iter().enumerate() {
            let cov = smooth_cov(&mut n, &robot_shapes[i], 1.0 + 0.5 * (0.1 * t).sin());
            let e = ar1(&mut n, &mut robot_err[i], 0.01);
            out.push(AnyFrame::RobotEstimate(RobotEstimateFrame {
                t_ns,
                robot_id: i as u32 + 1,
                pose: Pose2 {
                    x_m: p.x_m + e[0],
                    y_m: p.y_m + e[1],
                    yaw_rad: p.yaw_rad + e[2],
                },
                covariance: cov,
            }));
        }
        for (i, p) in robots.iter().enumerate() {
            // 10 Hz scans, robots staggered by one tick.
            if k % 10 == i as u64 {
                let ranges_m = (0..667)
                    .map(|b| {
                        if b % 97 == 13 {
                            f32::INFINITY
                        } else {
                            (2.5 + 0.8 * (f64::from(b) * 0.013 + t).sin() + n.normal(0.01)) as f32
                        }
                    })
                    .collect();
                out.push(AnyFrame::Scan(LaserScanFrame {
                    t_ns,
                    robot_id: i as u32 + 1,
                    world_from_sensor: Pose3::from_pose2(p, 0.2),
                    start_angle_rad: -2.0 * std::f64::consts::FRAC_PI_3,
                    angle_step_rad: 4.0 * std::f64::consts::FRAC_PI_3 / 666.0,
                    ranges_m,
                }));
            }
        }
        let mut step_ranges = Vec::new();
        for (i, p) in robots.iter().enumerate() {
            // 6 Hz cameras, each robot with its own phase.
            let slot = ((t + 0.05 * i as f64) * 6.0).floor() as i64;
            if slot != last_camera[i] {
                last_camera[i] = slot;
                let station = [p.x_m, p.y_m, 0.3];
                let d = [uav[0] - station[0], uav[1] - station[1], uav[2] - station[2]];
                let range = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() + n.normal(0.05);
                let frame = CameraRangeFrame {
                    t_ns,
                    robot_id: i as u32 + 1,
                    range_m: range,
                    range_var_m2: 0.0025,
                    station_m: station,
                    station_cov_m2: smooth_cov(&mut n, &robot_shapes[i], 1.0),
                };
                step_ranges.push(RangeInput {
                    robot_id: frame.robot_id,
                    station_m: frame.station_m,
                    station_cov_m2: frame.station_cov_m2,
                    range_m: frame.range_m,
                    range_var_m2: frame.range_var_m2,
                    fresh: true,
                    measured_t_ns: t_ns,
                });
                out.push(AnyFrame::Camera(frame));
            }
        }
        if k % 700 == 350 {
            triad = TriadChoice {
                robots: [1, 2, 3],
                number: 1 + (k / 700) as u32 % 2,
            };
        }
        let fix = (k % 37 != 5).then(|| Fix {
            position: vec3_to_na(&v3(&mut n, uav, 0.05)),
            covariance: mat3_to_na(&smooth_cov(&mut n, &shapes[0].0, 2.5)),
        });
        let uav_velocity = [-0.3 * w.sin(), 0.3 * w.cos(), 0.0];
        let estimators: Vec<EstimatorState> = ESTIMATORS
            .iter()
            .enumerate()
            .map(|(j, name)| {
                let b = tracking_belief(&mut n, uav, uav_velocity, &mut est_err[j], &shapes[j], t);
                let (measurement, outcome) = match (*name, &fix) {
                    ("range_ekf", _) if !step_ranges.is_empty() => (
                        MeasurementUsed::Ranges,
                        Some(UpdateOutcome::Accepted(UpdateReport {
                            nis: n.uniform() * 3.0,
                            dof: step_ranges.len(),
                            accepted: step_ranges.len(),
                            rejected: 0,
                            ess: None,
                            recovered: false,
                        })),
                    ),
                    ("range_ekf", _) | (_, None) => (MeasurementUsed::None, None),
                    (_, Some(_)) if k % 211 == 17 => (
                        MeasurementUsed::Fix,
                        Some(UpdateOutcome::Gated {
                            nis: if (k / 211) % 2 == 0 {
                                f64::NAN
                            } else {
                                25.0 + n.uniform()
                            },
                            threshold: 16.266_236_196_238_13,
                        }),
                    ),
                    (nm, Some(_)) => (
                        MeasurementUsed::Fix,
                        Some(UpdateOutcome::Accepted(UpdateReport {
                            nis: n.uniform() * 6.0,
                            dof: 3,
                            accepted: 1,
                            rejected: 0,
                            ess: (nm == "pf").then(|| 200.0 + 300.0 * n.uniform()),
                            recovered: false,
                        })),
                    ),
                };
                EstimatorState {
                    name: name.to_string(),
                    reset: (k == 0).then(|| belief(&mut n, uav)),
                    predicted: k > 0,
                    measurement,
                    outcome,
                    belief: Some(b),
                    nees: (k % 53 != 0).then(|| n.uniform() * 8.0),
                }
            })
            .collect();
        out.push(AnyFrame::Step(MrlStepFrame {
            t_ns,
            step: k,
            dt_s: 0.01,
            u_t_mps: v3(&mut n, [-0.3 * w.sin(), 0.3 * w.cos(), 0.0], 0.001),
            triad: (k > 3).then_some(triad),
            fix,
            fix_failures: FixFailures {
                collinear: u64::from(k % 37 == 5),
                ..FixFailures::default()
            },
            ranges: step_ranges,
            estimators: estimators.clone(),
        }));
        out.push(AnyFrame::Metrics(MetricsFrame {
            t_ns,
            step: k,
            estimators: estimators
                .iter()
                .map(|e| EstimatorMetrics {
                    name: e.name.clone(),
                    error_m: {
                        let p = e.belief.expect("initialised").position;
                        [p[0] - uav[0], p[1] - uav[1], p[2] - uav[2]]
                    },
                    nees: e.nees,
                    nis: e.nis().filter(|v| v.is_finite()),
                })
                .collect(),
            robots: (1..=3)
                .map(|id| RobotMetrics {
                    robot_id: id,
                    error_xy_m: [n.normal(0.01), n.normal(0.01)],
                    error_yaw_rad: n.normal(0.01),
                })
                .collect(),
            dop: Some(1.5 + n.uniform()),
            sep_m: Some(0.05 + 0.01 * n.uniform()),
            solvability: Some(0.9 + 0.1 * n.uniform()),
            triad_number: Some(triad.number),
        }));
        if k % 5 == 0 {
            out.push(AnyFrame::Formation(FormationFrame {
                t_ns,
                center_m: [0.1 * t.sin(), 0.0],
                heading_rad: geometry_wrap(w),
                u_c: [0.1 * t.cos(), 0.0, 0.01],
                solvability: Some(0.95),
            }));
        }
        if k % 50 == 0 {
            let (columns, rows) = (40u32, 30u32);
            out.push(AnyFrame::Solvability(SolvabilitySliceFrame {
                t_ns,
                z_m: uav[2],
                origin_m: [-2.0, -1.5],
                cell_size_m: 0.1,
                columns,
                rows,
                values: (0..columns * rows)
                    .map(|c| (0.5 + 0.5 * (f64::from(c) * 0.01 + t).sin()) as f32)
                    .collect(),
            }));
        }
        if k % 250 == 3 {
            out.push(AnyFrame::Event(LogEvent {
                t_ns,
                level: if k % 500 == 3 {
                    LogLevel::Info
                } else {
                    LogLevel::Warning
                },
                source: "mrl".into(),
                text: format!("triad f_123 kept at step {k} ✓"),
            }));
        }
    }
    out
}

fn geometry_wrap(a: f64) -> f64 {
    robots::wrap_angle(a)
}

/// Counts frames by kind.
pub fn counts(frames: &[AnyFrame]) -> BTreeMap<&'static str, usize> {
    let mut c = BTreeMap::new();
    for f in frames {
        let k = match f {
            AnyFrame::Truth(_) => "truth",
            AnyFrame::RobotEstimate(_) => "robot_estimate",
            AnyFrame::Scan(_) => "scan",
            AnyFrame::Camera(_) => "camera",
            AnyFrame::Step(_) => "step",
            AnyFrame::Metrics(_) => "metrics",
            AnyFrame::Formation(_) => "formation",
            AnyFrame::Solvability(_) => "solvability",
            AnyFrame::Event(_) => "event",
        };
        *c.entry(k).or_insert(0) += 1;
    }
    c
}

/// A fresh path for a test output file.
pub fn out_path(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("recordings-tests");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{}-{name}", std::process::id()))
}

/// Writes `frames` to an in-memory MCAP and returns the bytes.
pub fn mcap_bytes(frames: &[AnyFrame], config: &McapConfig) -> Vec<u8> {
    let mut w = McapWriter::new(std::io::Cursor::new(Vec::new()), &header(), config).unwrap();
    for f in frames {
        f.write(&mut w).unwrap();
    }
    w.finish().unwrap();
    w.into_inner().unwrap().into_inner()
}
