//! The MRL node and the run metrics without physics: synthetic robot poses and
//! noisy, jittered 5-7 Hz camera ranges of a quadrotor above static or moving
//! stations, fed in the order the simulator's loop feeds them.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::VecDeque;
use std::time::Instant;

use localization::estimator::{InitialState, VelocityModel};
use localization::triad::{TriadPolicy, all_triads};
use nalgebra::{Matrix3, Vector2, Vector3};
use rand::RngExt;
use rand_distr::{Distribution, Normal};
use sim::metrics::{ErrorStats, MetricsConfig, PositionCrlb, RunInfo, RunMetrics};
use sim::mrl::{
    EstimatorKind, FixFailureKind, FromWorld, MrlConfig, MrlInput, MrlNode, MrlStats, MrlStepOutput,
    StationTiming, UpdateOutcome,
};
use sim::rng::{SimRng, stream};

const TICK_NS: i64 = 2_000_000; // physics step
const STEP_TICKS: i64 = 5; // robot loop and MRL at 100 Hz
const STEP_NS: i64 = TICK_NS * STEP_TICKS;
const CAMERA_HEIGHT_M: f64 = 0.3;

fn s(t_ns: i64) -> f64 {
    t_ns as f64 * 1e-9
}

/// Truth of the quadrotor at every physics tick: position and the commanded
/// velocity `u_t`.
struct Truth {
    position: Vec<Vector3<f64>>,
    u: Vec<Vector3<f64>>,
}

/// A horizontal circle (centre may move with `centre_velocity`).
fn circle_truth(
    duration_s: f64,
    radius_m: f64,
    speed_mps: f64,
    height_m: f64,
    centre_velocity: Vector3<f64>,
) -> Truth {
    let ticks = (duration_s * 1e9 / TICK_NS as f64) as usize + 1;
    let w = speed_mps / radius_m;
    let (mut position, mut u) = (Vec::with_capacity(ticks), Vec::with_capacity(ticks));
    for k in 0..ticks {
        let t = s(k as i64 * TICK_NS);
        let c = centre_velocity * t;
        position.push(c + Vector3::new(radius_m * (w * t).cos(), radius_m * (w * t).sin(), height_m));
        u.push(centre_velocity + Vector3::new(-speed_mps * (w * t).sin(), speed_mps * (w * t).cos(), 0.0));
    }
    Truth { position, u }
}

/// A truth that follows the estimators' process model exactly (Eq. 5.1):
/// `p_k = p_{k-1} + u_k dt + N(0, R_pos)` at every MRL step, the command
/// steering it along a circle (`u` = circle velocity + 2/s times the offset,
/// known to the filters as the model requires). Held between steps.
fn process_model_truth(duration_s: f64, model: &VelocityModel, seed: u64) -> Truth {
    let mut rng = stream(seed, 0xAAAA);
    let n01 = Normal::new(0.0, 1.0).unwrap();
    let dt = s(STEP_NS);
    let r = model.r_position(dt);
    let sig = Vector3::new(r[(0, 0)].sqrt(), r[(1, 1)].sqrt(), r[(2, 2)].sqrt());
    let reference = circle_truth(duration_s, 0.6, 0.3, 1.5, Vector3::zeros());
    let ticks = reference.position.len();
    let mut p = reference.position[0];
    let mut u = reference.u[0];
    let (mut position, mut us) = (Vec::with_capacity(ticks), Vec::with_capacity(ticks));
    for k in 0..ticks {
        if k > 0 && k as i64 % STEP_TICKS == 0 {
            u = reference.u[k] + (reference.position[k] - p) * 2.0;
            let noise = Vector3::new(n01.sample(&mut rng), n01.sample(&mut rng), n01.sample(&mut rng));
            p += u * dt + sig.component_mul(&noise);
        }
        position.push(p);
        us.push(u);
    }
    Truth { position, u: us }
}

/// Robots, cameras and noise of a synthetic run.
struct Scenario {
    /// Station (camera centre) of every robot at a time (s).
    stations: Box<dyn Fn(f64) -> Vec<Vector3<f64>>>,
    /// Covariance the robots report with their poses.
    station_cov: Matrix3<f64>,
    /// Range noise sigma (m).
    sigma_l: f64,
    /// Camera rate bounds (Hz): each period is uniform in [1/max, 1/min].
    camera_hz: (f64, f64),
    /// Camera timestamps are multiples of this.
    camera_grid_ns: i64,
    /// Ranges are delivered this long after they are measured.
    camera_delay_ns: i64,
    /// All cameras fire first at this time (s); `None`: random phases.
    camera_phase_s: Option<f64>,
    seed: u64,
}

impl Scenario {
    fn static_triangle(seed: u64) -> Self {
        // Formation sides close to the thesis' 0.98 / 0.92 / 0.95 m.
        let p = [
            Vector3::new(0.55, 0.0, CAMERA_HEIGHT_M),
            Vector3::new(-0.27, 0.48, CAMERA_HEIGHT_M),
            Vector3::new(-0.27, -0.47, CAMERA_HEIGHT_M),
        ];
        Self {
            stations: Box::new(move |_| p.to_vec()),
            station_cov: Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 0.0)),
            sigma_l: 0.05,
            camera_hz: (5.0, 7.0),
            camera_grid_ns: TICK_NS,
            camera_delay_ns: 0,
            camera_phase_s: None,
            seed,
        }
    }

    fn n_robots(&self) -> usize {
        (self.stations)(0.0).len()
    }
}

struct RunResult {
    metrics: RunMetrics,
    outputs: Vec<MrlStepOutput>,
    inputs: Vec<MrlInput>,
    stats: MrlStats,
    /// Sum over fixes of |z - truth|² and of tr Q_t, and their count.
    fix_err_sq: f64,
    fix_trace_q: f64,
    fixes: usize,
    step_ns_total: u128,
    step_ns_max: u128,
    steps: usize,
}

fn config_for(sc: &Scenario) -> MrlConfig {
    let mut c = MrlConfig::new(sc.n_robots());
    c.pf_seed = sim::rng::stream_seed(sc.seed, sim::rng::ids::PARTICLE_FILTER);
    c
}

/// Runs the loop: cameras on physics ticks, then (every fifth tick) robot
/// poses and the MRL step, as the simulator orders them.
fn run(sc: &Scenario, truth: &Truth, config: MrlConfig, keep: bool) -> RunResult {
    let n = sc.n_robots();
    let mut node = MrlNode::new(config.clone()).unwrap();
    let mut metrics = RunMetrics::new(MetricsConfig::for_node(&config));
    let mut rngs: Vec<SimRng> = (0..n).map(|i| stream(sc.seed, 0x300 + i as u64)).collect();
    let noise = Normal::new(0.0, sc.sigma_l).unwrap();
    let mut next_camera: Vec<i64> = (0..n)
        .map(|i| {
            let t = sc
                .camera_phase_s
                .unwrap_or_else(|| rngs[i].random_range(0.0..1.0 / sc.camera_hz.0));
            (t * 1e9) as i64 / sc.camera_grid_ns * sc.camera_grid_ns
        })
        .collect();
    let mut pending: VecDeque<(i64, MrlInput)> = VecDeque::new();
    let mut res = RunResult {
        metrics: RunMetrics::new(MetricsConfig::default()),
        outputs: Vec::new(),
        inputs: Vec::new(),
        stats: MrlStats::default(),
        fix_err_sq: 0.0,
        fix_trace_q: 0.0,
        fixes: 0,
        step_ns_total: 0,
        step_ns_max: 0,
        steps: 0,
    };
    let feed = |node: &mut MrlNode, input: MrlInput, res: &mut RunResult| {
        if keep {
            res.inputs.push(input);
        }
        node.apply(&input).unwrap();
    };
    for (k, truth_p) in truth.position.iter().enumerate() {
        let t_ns = k as i64 * TICK_NS;
        let stations = (sc.stations)(s(t_ns));
        for i in 0..n {
            if t_ns >= next_camera[i] {
                let r = (truth_p - stations[i]).norm() + noise.sample(&mut rngs[i]);
                let input = MrlInput::Range {
                    robot_index: i,
                    t_ns,
                    range_m: r.max(0.0),
                    sigma_m: sc.sigma_l,
                };
                pending.push_back((t_ns + sc.camera_delay_ns, input));
                let period = 1.0 / rngs[i].random_range(sc.camera_hz.0..sc.camera_hz.1);
                let next = next_camera[i] + (period * 1e9) as i64;
                next_camera[i] = (next / sc.camera_grid_ns).max(1) * sc.camera_grid_ns;
            }
        }
        while pending.front().is_some_and(|(due, _)| *due <= t_ns) {
            let (_, input) = pending.pop_front().unwrap();
            feed(&mut node, input, &mut res);
        }
        if k as i64 % STEP_TICKS != 0 {
            continue;
        }
        for (i, p) in stations.iter().enumerate() {
            let input = MrlInput::RobotPose {
                robot_index: i,
                t_ns,
                position: *p,
                covariance: sc.station_cov,
            };
            feed(&mut node, input, &mut res);
        }
        let u_t = truth.u[k];
        if keep {
            res.inputs.push(MrlInput::Step { t_ns, u_t });
        }
        let start = Instant::now();
        let out = node.step(t_ns, u_t);
        let elapsed = start.elapsed().as_nanos();
        res.step_ns_total += elapsed;
        res.step_ns_max = res.step_ns_max.max(elapsed);
        res.steps += 1;
        if let Some(fix) = out.fix.as_ref().filter(|f| !f.initialisation) {
            res.fix_err_sq += (fix.fix.position - truth_p).norm_squared();
            res.fix_trace_q += fix.fix.covariance.trace();
            res.fixes += 1;
        }
        metrics.observe_step(out, truth_p);
        if keep {
            res.outputs.push(out.clone());
        }
    }
    res.metrics = metrics;
    res.stats = node.stats().clone();
    res
}

fn rmse3(res: &RunResult, kind: EstimatorKind) -> f64 {
    res.metrics.estimator(kind).unwrap().rmse().xyz
}

#[test]
fn all_estimators_track_a_circle_above_three_static_robots_within_the_fix_error() {
    let sc = Scenario::static_triangle(7);
    let truth = circle_truth(60.0, 0.6, 0.3, 1.5, Vector3::zeros());
    let res = run(&sc, &truth, config_for(&sc), false);
    // Bound from Q_t: a filter fed independent fixes is no worse than a
    // single fix, whose RMS error is sqrt(mean tr Q_t) when Q_t is right.
    let fix_rmse = (res.fix_err_sq / res.fixes as f64).sqrt();
    let q_rms = (res.fix_trace_q / res.fixes as f64).sqrt();
    let mean_step_us = res.step_ns_total as f64 / res.steps as f64 / 1e3;
    println!(
        "{} fixes ({:.2} Hz), raw fix RMSE {fix_rmse:.4} m, sqrt(mean tr Q_t) {q_rms:.4} m, \
         step mean {mean_step_us:.1} us, max {:.1} us",
        res.fixes,
        res.fixes as f64 / 60.0,
        res.step_ns_max as f64 / 1e3
    );
    // The budget for 100x real time with 3 robots and a 1000-particle PF.
    assert!(mean_step_us < 50.0, "mean MRL step {mean_step_us} us");
    assert!(
        (0.8..1.25).contains(&(fix_rmse / q_rms)),
        "raw fix RMSE {fix_rmse} vs propagated {q_rms}: Q_t (Eq. 6.1) inconsistent"
    );
    // Each range is in at most one fix and a fix takes one range of each
    // camera: the fix rate is at most the mean camera rate, 2/ln(7/5) = 5.94 Hz.
    let camera_hz = 2.0 / (7.0f64 / 5.0).ln();
    let fix_hz = res.fixes as f64 / 60.0;
    assert!(
        (0.9 * camera_hz..=camera_hz).contains(&fix_hz),
        "fix rate {fix_hz} Hz, expected just below the camera rate {camera_hz} Hz"
    );
    for kind in [EstimatorKind::Ekf, EstimatorKind::Pf, EstimatorKind::RangeEkf] {
        let e = res.metrics.estimator(kind).unwrap();
        println!(
            "{}: rmse {:?}, max {:.3}, tracked {:.4}, nees {:?}",
            kind.name(),
            e.rmse(),
            e.max_error_m(),
            e.tracked_fraction(),
            e.nees_mean()
        );
        assert!(
            e.rmse().xyz < q_rms,
            "{} RMSE {} >= single-fix error {q_rms}",
            kind.name(),
            e.rmse().xyz
        );
        assert!(
            e.tracked_fraction() > 0.99,
            "{} tracked {}",
            kind.name(),
            e.tracked_fraction()
        );
        assert_eq!(e.lost_at_s(), None);
    }
    let st = &res.stats;
    assert_eq!(st.fix_failures.total(), 0, "{:?}", st.fix_failures);
    assert_eq!(st.ranges_overwritten, 0);
}

/// Stations on a formation moving at 0.5 m/s; the quadrotor circles its
/// centre. The fix's ranges are up to ~0.2 s old, so taking the robot's
/// newest pose misplaces a station by up to 0.1 m.
#[test]
fn ranges_are_paired_with_the_station_pose_at_their_own_time() {
    let v = Vector3::new(0.5, 0.0, 0.0);
    let base = [
        Vector3::new(0.55, 0.0, CAMERA_HEIGHT_M),
        Vector3::new(-0.27, 0.48, CAMERA_HEIGHT_M),
        Vector3::new(-0.27, -0.47, CAMERA_HEIGHT_M),
    ];
    let mut sc = Scenario::static_triangle(11);
    sc.stations = Box::new(move |t| base.iter().map(|p| p + v * t).collect());
    sc.sigma_l = 0.01;
    sc.station_cov = Matrix3::from_diagonal(&Vector3::new(1e-6, 1e-6, 0.0));
    let truth = circle_truth(40.0, 0.6, 0.3, 1.5, v);
    let aligned = run(&sc, &truth, config_for(&sc), false);
    let mut latest_cfg = config_for(&sc);
    latest_cfg.station_timing = StationTiming::Latest;
    let latest = run(&sc, &truth, latest_cfg, false);
    for kind in [EstimatorKind::Ekf, EstimatorKind::RangeEkf] {
        let (a, l) = (rmse3(&aligned, kind), rmse3(&latest, kind));
        println!(
            "{}: RMSE at range time {a:.4} m, with latest pose {l:.4} m",
            kind.name()
        );
    }
    let (a, l) = (
        rmse3(&aligned, EstimatorKind::Ekf),
        rmse3(&latest, EstimatorKind::Ekf),
    );
    // Aligned, the fixes are as good as their propagated Q_t says, and the
    // EKF is about one fix: with sigma_l = 0.01 m the prior at a fix (the
    // thesis' R_t over ~17 steps, 0.2 m) is ten times wider than Q_t, so the
    // filter is the latest fix carried forward by u_t.
    let q_rms = (aligned.fix_trace_q / aligned.fixes as f64).sqrt();
    let fix_a = (aligned.fix_err_sq / aligned.fixes as f64).sqrt();
    assert!(
        (0.8..1.25).contains(&(fix_a / q_rms)),
        "aligned fixes {fix_a} vs Q_t {q_rms}"
    );
    assert!(
        a < 1.15 * q_rms,
        "aligned EKF RMSE {a} vs single-fix sqrt(mean tr Q_t) {q_rms}"
    );
    assert!(
        l > 1.3 * a,
        "latest-pose EKF RMSE {l} not measurably above aligned {a}"
    );
    let fix_l = (latest.fix_err_sq / latest.fixes as f64).sqrt();
    println!("raw fix RMSE: aligned {fix_a:.4} m, latest {fix_l:.4} m");
    assert!(
        fix_l > 1.3 * fix_a,
        "raw fixes: latest {fix_l} vs aligned {fix_a}"
    );
}

/// A fast quadrotor (1 m/s): without compensation the fix lags by its ranges'
/// mean age (tens of ms, centimetres at 1 m/s).
#[test]
fn motion_compensation_removes_the_fix_latency() {
    let mut sc = Scenario::static_triangle(13);
    sc.sigma_l = 0.01;
    sc.station_cov = Matrix3::from_diagonal(&Vector3::new(1e-6, 1e-6, 0.0));
    let truth = circle_truth(30.0, 0.8, 1.0, 1.5, Vector3::zeros());
    let on = run(&sc, &truth, config_for(&sc), true);
    let mut off_cfg = config_for(&sc);
    off_cfg.compensate_motion = false;
    let off = run(&sc, &truth, off_cfg, false);
    let mean_age: f64 = on
        .outputs
        .iter()
        .filter_map(|o| o.fix.map(|f| f.mean_range_age_s))
        .sum::<f64>()
        / on.fixes.max(1) as f64;
    let fix_on = (on.fix_err_sq / on.fixes as f64).sqrt();
    let fix_off = (off.fix_err_sq / off.fixes as f64).sqrt();
    println!(
        "mean range age of a fix {:.1} ms; raw fix RMSE compensated {fix_on:.4} m, not {fix_off:.4} m; \
         EKF {:.4} vs {:.4}",
        mean_age * 1e3,
        rmse3(&on, EstimatorKind::Ekf),
        rmse3(&off, EstimatorKind::Ekf)
    );
    assert!((0.02..0.12).contains(&mean_age), "mean range age {mean_age} s");
    assert!(
        fix_off > 1.5 * fix_on,
        "uncompensated {fix_off} vs compensated {fix_on}"
    );
    assert!(rmse3(&off, EstimatorKind::Ekf) > 1.5 * rmse3(&on, EstimatorKind::Ekf));
}

#[test]
fn ranges_older_than_the_window_are_ignored() {
    // Cameras delivering 0.25 s late: no range is ever valid.
    let mut sc = Scenario::static_triangle(3);
    sc.camera_delay_ns = 250_000_000;
    let truth = circle_truth(5.0, 0.6, 0.3, 1.5, Vector3::zeros());
    let res = run(&sc, &truth, config_for(&sc), true);
    assert!(res.outputs.iter().all(|o| o.ranges.is_empty() && o.fix.is_none()));
    assert!(!res.outputs.last().unwrap().initialised);
    let st = &res.stats;
    assert!(st.ranges_received > 50, "{}", st.ranges_received);
    assert!(
        st.ranges_expired_unused + 3 >= st.ranges_received,
        "expired {} of {}",
        st.ranges_expired_unused,
        st.ranges_received
    );
    // 0.15 s late: within the 0.2 s window, used.
    sc.camera_delay_ns = 150_000_000;
    let res = run(&sc, &truth, config_for(&sc), true);
    assert!(res.outputs.last().unwrap().initialised);
    assert!(
        res.outputs
            .iter()
            .flat_map(|o| &o.ranges)
            .all(|r| r.age_s >= 0.15 - 1e-9)
    );

    // The boundary: age == window is valid, one nanosecond more is not.
    let mut cfg = MrlConfig::new(3);
    cfg.initial = Some(InitialState {
        position: Vector3::new(0.0, 0.0, 1.5),
        velocity: Vector3::zeros(),
        position_cov: Matrix3::identity() * 0.01,
        velocity_cov: Matrix3::identity() * 0.0025,
    });
    let mut node = MrlNode::new(cfg).unwrap();
    node.push_robot_pose(0, 0, Vector3::new(0.5, 0.0, 0.3), Matrix3::zeros())
        .unwrap();
    node.push_range(0, 5_000_000, 1.3, 0.05).unwrap();
    let window_ns = 200_000_000;
    assert!(
        node.step(5_000_000 + window_ns, Vector3::zeros())
            .range_of(1)
            .is_some()
    );
    assert!(
        node.step(5_000_001 + window_ns, Vector3::zeros())
            .range_of(1)
            .is_none()
    );
    assert_eq!(node.stats().ranges_expired_unused, 1);
}

#[test]
fn collinear_stations_are_counted_as_collinear_fix_failures() {
    let p = [
        Vector3::new(-0.9, 0.0, CAMERA_HEIGHT_M),
        Vector3::new(0.0, 0.0, CAMERA_HEIGHT_M),
        Vector3::new(0.9, 0.0, CAMERA_HEIGHT_M),
    ];
    let mut sc = Scenario::static_triangle(5);
    sc.stations = Box::new(move |_| p.to_vec());
    let truth = circle_truth(10.0, 0.3, 0.2, 1.5, Vector3::zeros());
    // No initial state: every initialising attempt fails.
    let res = run(&sc, &truth, config_for(&sc), true);
    let f = res.stats.fix_failures;
    println!("fix failures without initial state: {f:?}");
    assert!(f.collinear >= 20, "{f:?}");
    assert_eq!((f.no_intersection, f.no_real_height, f.other), (0, 0, 0));
    assert_eq!(res.stats.fixes, 0);
    assert!(!res.outputs.last().unwrap().initialised);
    // With an initial state the policy finds no usable triad (DOP fails), the
    // node falls back to the nearest ranges and counts the failure; the range
    // EKF keeps running on the ranges.
    let mut cfg = config_for(&sc);
    cfg.initial = Some(InitialState {
        position: truth.position[0],
        velocity: Vector3::zeros(),
        position_cov: Matrix3::identity() * 0.01,
        velocity_cov: Matrix3::identity() * 0.0025,
    });
    let res = run(&sc, &truth, cfg, true);
    let f = res.stats.fix_failures;
    println!(
        "with initial state: {f:?}, fallbacks {}",
        res.stats.triad_fallbacks
    );
    assert!(f.collinear >= 20 && f.total() == f.collinear, "{f:?}");
    assert!(res.stats.triad_fallbacks > 0);
    let range_updates = res
        .outputs
        .iter()
        .filter(|o| matches!(o.estimators[2].range_update, Some(UpdateOutcome::Accepted(_))))
        .count();
    assert!(range_updates > 100, "range EKF updates {range_updates}");
    let summary_failures = res.metrics.summary(&run_info()).fix_failures;
    assert_eq!(summary_failures, f, "metrics count what the node counts");
}

#[test]
fn fix_failures_are_classified_by_kind() {
    let stations = [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(0.5, 0.866_025_403_784_438_6, 0.0),
    ];
    let attempt = |ranges: [f64; 3]| {
        let mut node = MrlNode::new(MrlConfig::new(3)).unwrap();
        for (i, p) in stations.iter().enumerate() {
            node.push_robot_pose(i, 0, *p, Matrix3::identity() * 1e-4)
                .unwrap();
            node.push_range(i, 0, ranges[i], 0.05).unwrap();
        }
        let out = node.step(0, Vector3::zeros());
        (out.fix_failures, out.fix_error.clone(), out.initialised)
    };
    let (f, e, init) = attempt([0.1, 0.1, 0.1]);
    assert_eq!((f.no_intersection, f.total(), init), (1, 1, false), "{e:?}");
    // Pairwise the spheres meet (0.55 + 0.55 > 1) but the circumradius
    // 1/sqrt(3) = 0.577 exceeds the ranges: no point on all three.
    let (f, e, _) = attempt([0.55, 0.55, 0.55]);
    assert_eq!((f.no_real_height, f.total()), (1, 1), "{e:?}");
    assert_eq!(
        FixFailureKind::of(e.as_ref().unwrap()),
        FixFailureKind::NoRealHeight
    );
    let (f, _, init) = attempt([1.2, 1.2, 1.2]);
    assert_eq!((f.total(), init), (0, true));
}

fn run_info() -> RunInfo {
    RunInfo {
        world: "synthetic".into(),
        seed: 1,
        sim_time_s: 10.0,
        wall_time_s: 0.1,
        active_estimator: EstimatorKind::Ekf,
    }
}

/// The PCRB of `sim::metrics` is a bound for a target that moves as the
/// process model says. With a truth that does (random walk of `σ_R` per step
/// around a commanded circle) and ranges stamped at step times, the range EKF
/// should come close to it. On the smooth circle (no process noise) the filter
/// does better than the bound computed with the model's `R_t`.
#[test]
fn range_ekf_rmse_is_close_to_the_posterior_crlb() {
    let mut sc = Scenario::static_triangle(21);
    sc.camera_grid_ns = STEP_NS;
    sc.station_cov = Matrix3::zeros();
    let config = config_for(&sc);
    let truth = process_model_truth(120.0, &config.process, 21);
    let mut cfg = config.clone();
    cfg.estimators = vec![EstimatorKind::RangeEkf, EstimatorKind::Ekf];
    cfg.active = EstimatorKind::RangeEkf;
    let res = run(&sc, &truth, cfg.clone(), false);
    let crlb = res.metrics.crlb().rms();
    let r = res.metrics.estimator(EstimatorKind::RangeEkf).unwrap();
    let ratio = r.rmse().xyz / crlb.xyz;
    println!(
        "model-matched truth: range EKF RMSE {:?}, CRLB {:?}, ratio {ratio:.3}, NEES {:?}; EKF RMSE {:.4}",
        r.rmse(),
        crlb,
        r.nees_mean(),
        rmse3(&res, EstimatorKind::Ekf)
    );
    assert!((0.9..1.3).contains(&ratio), "range EKF / CRLB = {ratio}");
    assert!(
        rmse3(&res, EstimatorKind::Ekf) > r.rmse().xyz,
        "the fix EKF uses a subset of the ranges, it cannot beat the range EKF here"
    );

    let smooth = circle_truth(120.0, 0.6, 0.3, 1.5, Vector3::zeros());
    let res = run(&sc, &smooth, cfg, false);
    let crlb = res.metrics.crlb().rms();
    let r = res.metrics.estimator(EstimatorKind::RangeEkf).unwrap();
    let ratio_smooth = r.rmse().xyz / crlb.xyz;
    println!(
        "smooth circle: range EKF RMSE {:.4}, CRLB {:.4}, ratio {ratio_smooth:.3}, NEES {:?}",
        r.rmse().xyz,
        crlb.xyz,
        r.nees_mean()
    );
    assert!(ratio_smooth < 1.0, "smooth circle ratio {ratio_smooth}");
}

#[test]
fn same_inputs_give_bit_identical_outputs_and_replay_reproduces_them() {
    let sc = Scenario::static_triangle(17);
    let truth = circle_truth(10.0, 0.6, 0.3, 1.5, Vector3::zeros());
    let a = run(&sc, &truth, config_for(&sc), true);
    let b = run(&sc, &truth, config_for(&sc), true);
    assert_eq!(a.inputs, b.inputs);
    assert!(a.outputs == b.outputs, "two runs differ");
    // Replay from the recorded inputs alone.
    let mut node = MrlNode::new(config_for(&sc)).unwrap();
    let mut replayed = Vec::new();
    for input in &a.inputs {
        if let Some(out) = node.apply(input).unwrap() {
            replayed.push(out.clone());
        }
    }
    assert_eq!(replayed.len(), a.outputs.len());
    let first_diff = replayed.iter().zip(&a.outputs).position(|(x, y)| x != y);
    assert_eq!(first_diff, None, "replay differs at step {first_diff:?}");
    let pf = a.outputs.last().unwrap().estimators[1].estimate.unwrap().position;
    assert!(pf.iter().all(|v| v.is_finite()));
    // A different PF seed changes the PF and nothing else.
    let mut cfg = config_for(&sc);
    cfg.pf_seed ^= 1;
    let c = run(&sc, &truth, cfg, true);
    let last = (a.outputs.last().unwrap(), c.outputs.last().unwrap());
    assert_eq!(
        last.0.estimators[0], last.1.estimators[0],
        "EKF depends on the PF seed"
    );
    assert_ne!(last.0.estimators[1], last.1.estimators[1], "PF ignores its seed");
}

/// Sec. 9.1: five static robots (Eq. 9.1-9.5), the quadrotor flying along x
/// at 1 m/s (2 m above the cameras), DOP threshold 3 with order
/// {1, 7, 10, 2, 4, 3, 8, 9, 6, 5}, starting on f123 as in the thesis (all
/// cameras fire first at t = 0, so the first fix is the nearest triad f123).
#[test]
fn dop_threshold_switches_triads_along_the_sec_9_1_line() {
    let p = [
        Vector3::new(-4.4947, -3.4600, 0.0),
        Vector3::new(0.0, 3.4600, 0.0),
        Vector3::new(7.4911, -2.5950, 0.0),
        Vector3::new(14.9822, 1.7300, 0.0),
        Vector3::new(22.4734, -5.1900, 0.0),
    ];
    let mut sc = Scenario::static_triangle(9);
    sc.stations = Box::new(move |_| p.to_vec());
    sc.camera_phase_s = Some(0.0);
    let duration = 30.0;
    let ticks = (duration * 1e9 / TICK_NS as f64) as usize + 1;
    let truth_at = |t: f64| Vector3::new(-4.0 + t, 0.0, 2.0);
    let truth = Truth {
        position: (0..ticks).map(|k| truth_at(s(k as i64 * TICK_NS))).collect(),
        u: vec![Vector3::new(1.0, 0.0, 0.0); ticks],
    };
    let mut cfg = config_for(&sc);
    cfg.triad = TriadPolicy::sec_9_1();
    let res = run(&sc, &truth, cfg, false);
    let switches = res.metrics.triads();
    println!("DOP-threshold switches: {switches:?}");
    let numbers: Vec<usize> = switches.iter().map(|t| t.number).collect();
    assert_eq!(numbers, vec![1, 7, 10], "expected f123 -> f234 -> f345");
    assert_eq!(switches[1].robots, [2, 3, 4]);
    // Each switch happens where the current triad's DOP reaches 3. The policy
    // evaluates it at the estimate, and there the DOP grows only ~0.2 per
    // metre of x while a z error of 0.1 m shifts it by about as much: allow
    // 1 s (1 m) after the crossing at the truth.
    let crossing = |number: usize| {
        let t = all_triads(5)[number - 1];
        let st = t.stations(&p).unwrap();
        (0..3000)
            .map(|k| k as f64 * 0.01)
            .find(|&t| localization::propagation::dop(&st, &truth_at(t)).unwrap() >= 3.0)
            .unwrap()
    };
    for (k, from) in [(1, 1), (2, 7)] {
        let expected = crossing(from);
        println!(
            "switch from triad {from}: at {:.2} s, DOP crosses 3 at {expected:.2} s",
            switches[k].t_s
        );
        let late = switches[k].t_s - expected;
        assert!((-0.2..1.0).contains(&late), "{} vs {expected}", switches[k].t_s);
    }
    let e = res.metrics.estimator(EstimatorKind::Ekf).unwrap();
    println!("EKF rmse {:?} tracked {}", e.rmse(), e.tracked_fraction());
    assert!(e.tracked_fraction() > 0.99, "{}", e.tracked_fraction());

    // The nearest policy follows the quadrotor too and ends on f345.
    let mut cfg = config_for(&sc);
    cfg.triad = TriadPolicy::Nearest;
    let res = run(&sc, &truth, cfg, false);
    let numbers: Vec<usize> = res.metrics.triads().iter().map(|t| t.number).collect();
    println!("nearest switches: {:?}", res.metrics.triads());
    assert_eq!(numbers.first(), Some(&1), "{numbers:?}");
    assert_eq!(numbers.last(), Some(&10), "{numbers:?}");
}

#[test]
fn error_statistics_are_exact_on_a_hand_made_sequence() {
    let mut e = ErrorStats::new(0.5, 2.0);
    let ms = 1_000_000;
    // (t_ms, error) ; None = no estimate yet.
    let seq: Vec<(i64, Option<Vector3<f64>>)> = vec![
        (0, None),
        (500, Some(Vector3::new(0.3, 0.0, 0.0))),
        (1000, Some(Vector3::new(0.0, 0.6, 0.0))), // above, 1.5 s stretch: not lost
        (1500, Some(Vector3::new(0.0, 0.0, 0.8))),
        (2000, Some(Vector3::new(0.0, 0.0, 0.9))),
        (2500, Some(Vector3::new(0.4, 0.0, 0.0))), // back: 0.4 <= 0.5
        (3000, Some(Vector3::new(0.0, 0.0, 0.5))), // exactly 0.5: tracked
        (3500, Some(Vector3::new(0.6, 0.0, 0.0))), // stretch starts at 3.5 s
        (4000, Some(Vector3::new(0.6, 0.0, 0.0))),
        (4500, Some(Vector3::new(0.6, 0.0, 0.0))),
        (5000, Some(Vector3::new(0.6, 0.0, 0.0))),
        (5500, Some(Vector3::new(0.6, 0.0, 0.0))), // 5.5 - 3.5 = 2 s: lost at 3.5
        (6000, Some(Vector3::new(0.1, 0.0, 0.0))),
    ];
    for (t, err) in &seq {
        e.observe(t * ms, *err, err.map(|v| v.norm_squared() / 0.01));
        if *t == 5000 {
            assert_eq!(e.lost_at_s(), None, "1.5 s above is not lost");
        }
    }
    assert_eq!(e.steps(), 13);
    assert_eq!(e.lost_at_s(), Some(3.5));
    // Tracked: 0.3, 0.4, 0.5, 0.1 -> 4 of 13 steps (the step without estimate counts).
    assert_eq!(e.tracked_fraction(), 4.0 / 13.0);
    let sx: f64 = 0.09 + 0.16 + 5.0 * 0.36 + 0.01;
    let sy: f64 = 0.36;
    let sz: f64 = 0.64 + 0.81 + 0.25;
    let r = e.rmse();
    assert!((r.x - (sx / 12.0).sqrt()).abs() < 1e-15, "{r:?}");
    assert!((r.y - (sy / 12.0).sqrt()).abs() < 1e-15, "{r:?}");
    assert!((r.z - (sz / 12.0).sqrt()).abs() < 1e-15, "{r:?}");
    assert!((r.xyz - ((sx + sy + sz) / 12.0).sqrt()).abs() < 1e-15, "{r:?}");
    assert_eq!(e.max_error_m(), 0.9);
    let nees = e.nees_mean().unwrap();
    assert!((nees - (sx + sy + sz) / 0.01 / 12.0).abs() < 1e-9, "{nees}");
}

#[test]
fn crlb_converges_to_the_scalar_riccati_fixed_point() {
    let model = VelocityModel::default();
    let mut b = PositionCrlb::new(model);
    b.start(&Matrix3::identity());
    let (sigma, steps) = (0.05, 3000);
    let truth = Vector3::new(0.0, 0.0, 1.5);
    for _ in 0..steps {
        b.predict(0.01);
        // Station straight below: information along z only.
        b.add_range(&truth, &Vector3::zeros(), &Matrix3::zeros(), sigma);
    }
    let p = b.bound().unwrap();
    let (q, r) = (0.0025, sigma * sigma);
    // 1/P = 1/(P + q) + 1/r  =>  P = (-q + sqrt(q² + 4 q r)) / 2.
    let fixed = (-q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
    assert!(
        (p[(2, 2)] - fixed).abs() < 1e-12 * fixed,
        "{} vs {fixed}",
        p[(2, 2)]
    );
    let random_walk = 1.0 + steps as f64 * q;
    assert!(
        (p[(0, 0)] - random_walk).abs() < 1e-9,
        "{} vs {random_walk}",
        p[(0, 0)]
    );
}

#[test]
fn summary_json_has_the_documented_fields_in_sorted_order() {
    let sc = Scenario::static_triangle(19);
    let truth = circle_truth(3.0, 0.6, 0.3, 1.5, Vector3::zeros());
    let mut cfg = config_for(&sc);
    cfg.estimators = vec![EstimatorKind::RangeEkf, EstimatorKind::Pf, EstimatorKind::Ekf];
    let mut res = run(&sc, &truth, cfg, false);
    res.metrics.observe_robot_pose_error(2, 0.03);
    res.metrics
        .observe_formation(&Vector2::zeros(), &Vector2::new(1.0, 0.0));
    res.metrics.observe_robot_pose_error(1, 0.04);
    res.metrics.observe_uav_path_error(0.1);
    let summary = res.metrics.summary(&run_info());
    let json = serde_json::to_string(&summary).unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    for key in [
        "world",
        "seed",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "active_estimator",
        "estimators",
        "crlb_rms_m",
        "solvable_fraction",
        "fix_failures",
        "triads",
        "robots",
        "uav",
        "initialised_at_s",
        "formation_turn",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {json}");
    }
    // The triad order is counted only against a DOP-threshold policy's order.
    assert!(v.get("triad_order").is_none(), "{json}");
    assert!(v["initialised_at_s"].as_f64().is_some_and(|t| t < 1.0), "{json}");
    assert!(
        v["estimators"]["ekf"]["rmse_over_crlb"]
            .as_f64()
            .is_some_and(|r| r > 0.0),
        "{json}"
    );
    assert_eq!(v["real_time_factor"], 100.0);
    assert_eq!(v["active_estimator"], "ekf");
    let names: Vec<&str> = v["estimators"]
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    assert!(json.find("\"ekf\":").unwrap() < json.find("\"pf\":").unwrap());
    assert!(json.find("\"pf\":").unwrap() < json.find("\"range_ekf\":").unwrap());
    assert_eq!(names.len(), 3);
    for field in [
        "rmse_m",
        "max_error_m",
        "tracked_fraction",
        "lost_at_s",
        "nees_mean",
    ] {
        assert!(v["estimators"]["ekf"].get(field).is_some(), "{field}");
    }
    for axis in ["x", "y", "z", "xyz"] {
        assert!(v["estimators"]["pf"]["rmse_m"][axis].is_f64(), "{axis}");
        assert!(v["crlb_rms_m"][axis].is_f64(), "{axis}");
    }
    for kind in ["collinear", "no_intersection", "no_real_height"] {
        assert!(v["fix_failures"][kind].is_u64(), "{kind}");
    }
    let t0 = &v["triads"][0];
    assert_eq!(t0["number"], 1);
    assert_eq!(t0["robots"], serde_json::json!([1, 2, 3]));
    assert!(t0["t_s"].is_f64());
    assert_eq!(v["robots"][0]["id"], 1);
    assert_eq!(v["robots"][1]["pose_rmse_m"], 0.03);
    assert_eq!(v["uav"]["path_rmse_m"], 0.1);
    assert!(v["estimators"]["ekf"]["lost_at_s"].is_null());
    let solvable = v["solvable_fraction"].as_f64().unwrap();
    assert!(solvable > 0.9, "solvable fraction {solvable}");
    let table = summary.table();
    println!("{table}");
    assert!(table.contains("ekf*") && table.contains("crlb"), "{table}");
}

#[test]
fn every_shipped_world_with_localization_builds_a_node() {
    let mut built = 0;
    for name in worlds::SHIPPED_WORLDS {
        let path = worlds::shipped_world_path(name);
        let text = std::fs::read_to_string(&path).unwrap();
        let world = worlds::World::from_str(&text, name).unwrap();
        if !world.localization.enabled || world.robots.len() < 3 {
            continue;
        }
        let config =
            MrlConfig::from_world(&world.localization, world.robots.len(), world.settings.seed).unwrap();
        let node = MrlNode::new(config).unwrap();
        assert_eq!(node.config().n_robots, world.robots.len(), "{name}");
        built += 1;
    }
    assert!(built >= 5, "only {built} shipped worlds run the MRL");
}

/// The initial state of `n` static robots on a 1.5 m circle seeing the quadrotor at `truth`
/// with noisy ranges (all at the same instant), and the initialising fix.
fn first_step(n: usize, truth: &Vector3<f64>, seed: u64) -> (InitialState, Vector3<f64>, Matrix3<f64>) {
    let mut rng = stream(seed, sim::rng::ids::CAMERA);
    let noise = Normal::new(0.0, 0.05).unwrap();
    let mut node = MrlNode::new(MrlConfig::new(n)).unwrap();
    for i in 0..n {
        let a = std::f64::consts::TAU * i as f64 / n as f64;
        let station = Vector3::new(1.5 * a.cos(), 1.5 * a.sin(), CAMERA_HEIGHT_M);
        node.push_robot_pose(i, 0, station, Matrix3::identity() * 1e-6)
            .unwrap();
        let range = (truth - station).norm() + noise.sample(&mut rng);
        node.push_range(i, 5_000_000, range, 0.05).unwrap();
    }
    let out = node.step(10_000_000, Vector3::zeros());
    let fix = out.fix.as_ref().expect("initialising fix");
    assert!(fix.initialisation);
    (
        out.initial.expect("initial state"),
        fix.fix.position,
        fix.fix.covariance,
    )
}

#[test]
fn initialisation_refines_the_first_fix_with_the_other_robots_ranges() {
    let truth = Vector3::new(0.3, -0.2, 1.8);
    let seeds = 300;
    let (mut sq_initial, mut sq_fix, mut nees) = (0.0, 0.0, 0.0);
    for seed in 0..seeds {
        let (initial, fix, fix_cov) = first_step(5, &truth, seed);
        sq_initial += (initial.position - truth).norm_squared();
        sq_fix += (fix - truth).norm_squared();
        let e = initial.position - truth;
        nees += (e.transpose() * initial.position_cov.try_inverse().unwrap() * e)[(0, 0)];
        assert!(
            initial.position_cov.trace() < fix_cov.trace(),
            "seed {seed}: initial trace {} not below the fix's {}",
            initial.position_cov.trace(),
            fix_cov.trace()
        );
    }
    let (rms_initial, rms_fix) = ((sq_initial / seeds as f64).sqrt(), (sq_fix / seeds as f64).sqrt());
    let nees = nees / seeds as f64;
    println!("5 robots: initial rms {rms_initial:.3} m, fix rms {rms_fix:.3} m, initial NEES {nees:.2}");
    // Two more ranges constrain the fix's weak direction.
    assert!(
        rms_initial < 0.7 * rms_fix,
        "initial {rms_initial} vs fix {rms_fix}"
    );
    // And the refined covariance is honest (mean NEES of 300 draws: 3 +- 0.3 at 2 sigma).
    assert!((2.5..=3.6).contains(&nees), "initial NEES {nees}");
    // With three robots there is nothing else to refine with: the fix is the initial state.
    let (initial, fix, fix_cov) = first_step(3, &truth, 7);
    assert_eq!(initial.position, fix);
    assert_eq!(initial.position_cov, fix_cov);
}

/// A non-finite error is not hidden: the maximum becomes NaN (written as null in summary.json)
/// and the step counts as not tracked, so a "within 0.5 m the whole run" check fails on it.
#[test]
fn a_nan_error_makes_the_maximum_nan_and_is_not_tracked() {
    let mut e = ErrorStats::new(0.5, 2.0);
    let ms = 1_000_000;
    e.observe(0, Some(Vector3::new(0.1, 0.0, 0.0)), None);
    e.observe(10 * ms, Some(Vector3::new(f64::NAN, 0.0, 0.0)), None);
    e.observe(20 * ms, Some(Vector3::new(0.2, 0.0, 0.0)), None);
    assert!(e.max_error_m().is_nan(), "max {}", e.max_error_m());
    assert_eq!(e.tracked_fraction(), 2.0 / 3.0);
}

/// The errors "in the tracked regions" (Sec. 10.3): the maxima per axis before the stretch that
/// becomes the loss, a shorter stretch above the threshold included.
#[test]
fn the_maximum_before_the_loss_leaves_out_the_lost_stretch_only() {
    let ms = 1_000_000;
    let steps = [
        (0, None),
        (500, Some(Vector3::new(0.3, -0.1, 0.0))),
        (1000, Some(Vector3::new(0.0, -0.6, 0.0))), // above for 1 s: not lost, so before the loss
        (2000, Some(Vector3::new(0.0, 0.0, 0.2))),
        (3500, Some(Vector3::new(-0.9, 0.0, 0.0))), // the stretch that becomes the loss at 3.5 s
        (5500, Some(Vector3::new(0.0, 0.0, 0.7))),
        (6000, Some(Vector3::new(0.0, 0.0, 0.1))), // after the loss: left out
    ];
    let mut e = ErrorStats::new(0.5, 2.0);
    for (t, err) in steps {
        e.observe(t * ms, err, None);
    }
    assert_eq!(e.lost_at_s(), Some(3.5));
    let m = e.max_error_before_lost();
    assert_eq!(
        (m.x, m.y, m.z, m.xyz),
        (0.3, 0.6, 0.2, 0.6),
        "maxima before the loss at 3.5 s"
    );

    // Never lost: a last stretch above the threshold that is too short to be a loss counts.
    let mut e = ErrorStats::new(0.5, 2.0);
    for (t, err) in &steps[..5] {
        e.observe(t * ms, *err, None);
    }
    assert_eq!(e.lost_at_s(), None);
    let m = e.max_error_before_lost();
    assert_eq!((m.x, m.xyz), (0.9, 0.9), "never lost: every step counts");
    assert!(
        ErrorStats::new(0.5, 2.0).max_error_before_lost().x.is_nan(),
        "no estimate: NaN"
    );
}
