//! UMB calibration in simulation (Sec. 4.1, Table 4.1): the robot drives the
//! eight runs of the three-wheel UMB procedure (`robots::UmbRun`) on its own,
//! uncalibrated odometry, the simulator measures where each run really ended,
//! and `robots::calibrate_umb` turns the end positions into the correction
//! factors `c_UMB` (diameters) and `E_b` (wheelbase).
//!
//! Each run starts at the origin facing +x with a fresh robot and follows a
//! [`robots::SegmentScript`] of its legs.
//!
//! [`umb_run_errors`] drives the same runs on the robot *as configured* (calibrated, with
//! encoder noise and wheel-contact wander) and returns where its odometry and its EKF think it
//! ended against where it really did: the simulated counterpart of the thesis' UMB tests
//! against OptiTrack (Fig. 4.12-4.14) from which Eq. (4.23) was taken.

use nalgebra::{Matrix3, Vector3};
use robots::{SegmentScript, UmbCalibration, UmbCorrection, UmbMeasurements, UmbRun};
use worlds::{Pose2, RobotSpec, World};

use crate::{SimError, Simulation};

/// Side of the calibration squares (m), Borenstein's 4 m shortened to the thesis' 2 m room.
pub const UMB_SIDE_M: f64 = 2.0;
/// Time to settle at the end of a run (s).
const SETTLE_S: f64 = 2.0;

/// The measured end of each run, and the calibration from them.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationResult {
    /// True end positions of the runs.
    pub measurements: UmbMeasurements,
    /// The factors estimated from them.
    pub calibration: UmbCalibration,
}

/// Builds a one-robot world for a UMB run of `spec` (copied from `world`: floor, sensors,
/// seed), starting at the origin facing +x with the given odometry correction, and drives the
/// run's script to its end plus [`SETTLE_S`].
fn drive_run(
    world: &World,
    spec: &RobotSpec,
    run: UmbRun,
    correction: UmbCorrection,
) -> Result<Simulation, SimError> {
    drive_run_with(world, spec, run, correction, &mut |_| {})
}

/// [`drive_run`], calling `after_step` after every physics step.
fn drive_run_with(
    world: &World,
    spec: &RobotSpec,
    run: UmbRun,
    correction: UmbCorrection,
    after_step: &mut dyn FnMut(&Simulation),
) -> Result<Simulation, SimError> {
    let segments = run
        .segments(&spec.geometry, UMB_SIDE_M)
        .map_err(|e| SimError::Robot {
            id: spec.id,
            error: e,
        })?;
    let mut run_world = world.clone();
    run_world.quadrotor = None;
    run_world.walls.clear();
    run_world.corridors.clear();
    let mut robot = spec.clone();
    robot.start_pose = Pose2 {
        x_m: 0.0,
        y_m: 0.0,
        yaw_rad: 0.0,
    };
    robot.pose = Some(robot.start_pose);
    robot.umb_correction = correction;
    run_world.robots = vec![robot];
    let script = SegmentScript::new(segments, Vector3::zeros());
    let mut sim = Simulation::new(&run_world)?;
    sim.robots[0].set_script(script.clone());
    // The steps of `Simulation::run_until(duration + SETTLE_S)`.
    let end_ns = robots::ns_from_s(script.duration_s() + SETTLE_S);
    let dt_ns = robots::ns_from_s(sim.dt_s());
    while sim.now_ns() + dt_ns <= end_ns {
        sim.step()?;
        after_step(&sim);
    }
    Ok(sim)
}

fn find_robot(world: &World, robot_id: u32) -> Result<&RobotSpec, SimError> {
    world
        .robot(robot_id)
        .ok_or_else(|| SimError::World(format!("no robot with id {robot_id}")))
}

/// Runs the UMB procedure on robot `robot_id` of `world` and calibrates it.
pub fn calibrate(world: &World, robot_id: u32) -> Result<CalibrationResult, SimError> {
    let spec = find_robot(world, robot_id)?;
    let mut ends = [[0.0; 2]; 8];
    for (end, run) in ends.iter_mut().zip(UmbRun::ALL.iter()) {
        let sim = drive_run(world, spec, *run, UmbCorrection::identity())?;
        let p = sim.truth().robots[0].position_m;
        *end = [p.x, p.y];
    }
    let measurements = UmbMeasurements {
        side_m: UMB_SIDE_M,
        square_cw_end_m: [ends[0], ends[2], ends[4]],
        square_ccw_end_m: [ends[1], ends[3], ends[5]],
        straight_end_m: ends[6],
        spin_end_m: ends[7],
    };
    let calibration = robots::calibrate_umb(&spec.geometry, &measurements).map_err(|e| SimError::Robot {
        id: robot_id,
        error: e,
    })?;
    Ok(CalibrationResult {
        measurements,
        calibration,
    })
}

/// The six UMB square runs (each wheel as the right wheel, CW and CCW, Fig. 4.7-4.8): the test
/// paths over which the thesis measured its odometry pose error `sigma_Q^n` (Eq. 4.23, Fig. 4.14).
pub const UMB_SQUARE_RUNS: [UmbRun; 6] = [
    UmbRun::ALL[0],
    UmbRun::ALL[1],
    UmbRun::ALL[2],
    UmbRun::ALL[3],
    UmbRun::ALL[4],
    UmbRun::ALL[5],
];

/// Where a UMB run ended: the odometry and the robot EKF against the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UmbRunError {
    /// Dead-reckoning pose minus true pose `[dx_m, dy_m, dpsi_rad]` (heading wrapped), the error
    /// of Fig. 4.14 that Eq. (4.23) summarises.
    pub odometry_error: Vector3<f64>,
    /// Robot EKF pose minus true pose, same layout.
    pub ekf_error: Vector3<f64>,
    /// The robot EKF's covariance `Sigma_pi` at the end of the run.
    pub ekf_covariance: Matrix3<f64>,
    /// The odometry error over the whole run, sampled after every physics step from the start:
    /// its sum and sum of squares per component and the number of samples. Fig. 4.14-4.15 fit
    /// a Gaussian to such a time series ("due to the error being incremental, the Gaussian fit
    /// is not exact"), so this, pooled over runs, is what Eq. (4.23) summarises.
    pub odometry_error_over_run: ErrorSeries,
}

/// Sums of an error time series: `Σ e`, `Σ e²` per component and the sample count.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorSeries {
    /// `Σ e` per component.
    pub sum: Vector3<f64>,
    /// `Σ e²` per component.
    pub sum_sq: Vector3<f64>,
    /// Number of samples.
    pub count: u64,
}

impl ErrorSeries {
    fn push(&mut self, e: &Vector3<f64>) {
        self.sum += e;
        self.sum_sq += e.component_mul(e);
        self.count += 1;
    }

    /// Pools several series into one.
    pub fn pooled<'a>(series: impl IntoIterator<Item = &'a ErrorSeries>) -> ErrorSeries {
        series
            .into_iter()
            .fold(ErrorSeries::default(), |a, b| ErrorSeries {
                sum: a.sum + b.sum,
                sum_sq: a.sum_sq + b.sum_sq,
                count: a.count + b.count,
            })
    }

    /// Standard deviation of the samples per component (about their mean).
    pub fn std(&self) -> Vector3<f64> {
        let n = self.count.max(1) as f64;
        let mean = self.sum / n;
        (self.sum_sq / n - mean.component_mul(&mean)).map(|v| v.max(0.0).sqrt())
    }
}

impl UmbRunError {
    /// Normalised estimation error squared of the EKF's pose, `e^T Sigma^-1 e` (chi-square with
    /// 3 DOF, mean 3, for an honest filter). Infinite if `Sigma` is singular.
    pub fn ekf_nees(&self) -> f64 {
        self.ekf_covariance.try_inverse().map_or(f64::INFINITY, |inv| {
            (self.ekf_error.transpose() * inv * self.ekf_error)[(0, 0)]
        })
    }
}

/// `pose - truth` of the first robot, `[dx_m, dy_m, dpsi_rad]` (heading wrapped).
fn pose_error(sim: &Simulation, pose: Vector3<f64>) -> Vector3<f64> {
    let truth = sim.truth().robots[0];
    let mut e = pose - Vector3::new(truth.position_m.x, truth.position_m.y, truth.yaw_rad);
    e.z = robots::wrap_angle(e.z);
    e
}

/// The first robot of `world` (the `umb_calibration` world) as the Eq. (4.23) comparison runs it:
/// encoder noise on, its Table 4.1 deviations corrected exactly (`c_UMB`, `E_b` set to the true
/// factors, as a perfect UMB calibration would), and the wheel-contact model on or off (its
/// `radius_sigma` as the world gives it). Used by `tests/wheel_contact.rs` and
/// `examples/umb_sweep.rs`.
pub fn calibrated_umb_world(mut world: World, wheel_contact: bool) -> World {
    world.sensors.encoder.noise = true;
    if let Some(robot) = world.robots.first_mut() {
        robot.umb_correction = UmbCorrection {
            c_umb: robot.deviations.diameter_factor,
            e_b: robot.deviations.arm_factor,
        };
        robot.wheel_contact.enabled = wheel_contact;
    }
    world
}

/// Drives `runs` with robot `robot_id` of `world` *as configured* (its own UMB correction,
/// encoder noise, wheel contact and seed) and returns the end-of-run errors: the simulated
/// counterpart of the thesis' UMB tests against OptiTrack (Fig. 4.12-4.14).
pub fn umb_run_errors(world: &World, robot_id: u32, runs: &[UmbRun]) -> Result<Vec<UmbRunError>, SimError> {
    let spec = find_robot(world, robot_id)?;
    runs.iter()
        .map(|run| {
            let mut series = ErrorSeries::default();
            let sim = drive_run_with(world, spec, *run, spec.umb_correction.clone(), &mut |sim| {
                series.push(&pose_error(sim, sim.robots[0].control.odometry_pose));
            })?;
            let robot = &sim.robots[0];
            Ok(UmbRunError {
                odometry_error: pose_error(&sim, robot.control.odometry_pose),
                ekf_error: pose_error(&sim, robot.control.ekf.pose()),
                ekf_covariance: robot.control.ekf.covariance(),
                odometry_error_over_run: series,
            })
        })
        .collect()
}

/// [`umb_run_errors`] for every seed of `seeds` (the world's seed replaced), in seed order, the
/// seeds split over two threads.
pub fn umb_run_errors_over_seeds(
    world: &World,
    robot_id: u32,
    runs: &[UmbRun],
    seeds: &[u64],
) -> Result<Vec<UmbRunError>, SimError> {
    std::thread::scope(|scope| {
        let handles: Vec<_> = seeds
            .chunks(seeds.len().div_ceil(2).max(1))
            .map(|chunk| {
                scope.spawn(move || -> Result<Vec<UmbRunError>, SimError> {
                    let mut out = Vec::new();
                    for &seed in chunk {
                        let mut w = world.clone();
                        w.settings.seed = seed;
                        out.extend(umb_run_errors(&w, robot_id, runs)?);
                    }
                    Ok(out)
                })
            })
            .collect();
        let mut all = Vec::new();
        for h in handles {
            let part = h
                .join()
                .map_err(|_| SimError::World("a UMB run thread panicked".into()))??;
            all.extend(part);
        }
        Ok(all)
    })
}
