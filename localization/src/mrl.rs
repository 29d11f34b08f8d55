//! The multi-robot localisation (MRL) node: robot poses and asynchronous
//! camera ranges in, triad choice, trilateration fix `z_t` with `Q_t`
//! (Alg. 2, Eq. 6.1) and the EKF, particle filter and range-level EKF run side
//! by side out (Ch. 5, 6, 8).
//!
//! The node is a plain struct fed by the simulator's loop (or by a replay):
//! [`MrlNode::push_robot_pose`] every robot-loop tick, [`MrlNode::push_range`]
//! whenever a camera produces a range, and [`MrlNode::step`] at the MRL rate
//! (100 Hz). Nothing else enters a step: the same inputs in the same order
//! give the same outputs bit for bit (the particle filter's stream is seeded
//! from the configuration), which is what `mrl replay` relies on.
//! [`MrlInput`] names the three inputs for recordings.
//!
//! How the asynchronous ranges are aligned to a step (pose interpolation, motion
//! compensation, fresh ranges only) and how the triad is chosen: `docs/mrl-node.md`.

mod config;
mod history;
mod output;
mod scorer;

use crate::LocalizationError;
use crate::ekf::{Ekf, EkfConfig};
use crate::estimator::{Estimate, GateConfig, InitialState, PositionEstimator, RangeMeasurement};
use crate::particle_filter::{ParticleFilter, ParticleFilterConfig};
use crate::propagation::{Fix, StationCovariances, trilaterate_with_covariance};
use crate::range_ekf::{RangeEkf, RangeEkfConfig};
use crate::triad::{Triad, TriadIter, TriadSelector, nearest_triad, triad_count};
use nalgebra::{Matrix3, Vector3};

pub use config::{DEFAULT_POSE_HISTORY_LEN, EstimatorKind, MrlConfig, StationTiming};
pub use history::{Lerp, PushError, StationSample, TimeRing};
pub use output::{
    EstimatorOutput, FixFailureKind, FixFailures, FixOutput, MrlStepOutput, RangeUsed, TriadSource,
    UpdateOutcome,
};

use robots::units::{ns_from_s, s_from_ns};
use scorer::StepScorer;

/// One input of the node, in the order the loop delivered it (for recordings
/// and `mrl replay`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MrlInput {
    /// [`MrlNode::push_robot_pose`].
    RobotPose {
        /// Robot index (robot id - 1).
        robot_index: usize,
        /// Pose time, ns.
        t_ns: i64,
        /// Station position `[x, y, camera mount height]`, m.
        position: Vector3<f64>,
        /// Its covariance, m².
        covariance: Matrix3<f64>,
    },
    /// [`MrlNode::push_range`].
    Range {
        /// Robot index (robot id - 1).
        robot_index: usize,
        /// Measurement time, ns.
        t_ns: i64,
        /// Range, m.
        range_m: f64,
        /// Range standard deviation, m.
        sigma_m: f64,
    },
    /// [`MrlNode::step`].
    Step {
        /// Step time, ns.
        t_ns: i64,
        /// Commanded quadrotor velocity, m/s.
        u_t: Vector3<f64>,
    },
}

impl MrlInput {
    /// The input's time, ns.
    pub fn t_ns(&self) -> i64 {
        match *self {
            Self::RobotPose { t_ns, .. } | Self::Range { t_ns, .. } | Self::Step { t_ns, .. } => t_ns,
        }
    }
}

/// Running counters of a node.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MrlStats {
    /// Steps taken.
    pub steps: u64,
    /// Fixes computed (including the initialising one).
    pub fixes: u64,
    /// Failed fix attempts by kind.
    pub fix_failures: FixFailures,
    /// Steps at which the policy found no usable triad and the node fell back
    /// to the nearest ranges.
    pub triad_fallbacks: u64,
    /// Ranges accepted by [`MrlNode::push_range`].
    pub ranges_received: u64,
    /// Ranges refused by [`MrlNode::push_range`] (bad robot, non-finite).
    pub ranges_refused: u64,
    /// Ranges replaced by a newer one of the same robot before any step saw
    /// them.
    pub ranges_overwritten: u64,
    /// Ranges that left the window without being part of a fix attempt.
    pub ranges_expired_unused: u64,
    /// Poses refused by [`MrlNode::push_robot_pose`] (bad robot, non-finite,
    /// out of order).
    pub poses_refused: u64,
    /// Steps whose time was before the previous step's (not predicted).
    pub time_reversals: u64,
    /// Per estimator, in configuration order.
    pub estimators: Vec<EstimatorStats>,
}

/// Running counters of one estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorStats {
    /// Which estimator.
    pub kind: EstimatorKind,
    /// Fix updates accepted.
    pub fixes_accepted: u64,
    /// Fix updates gated out.
    pub fixes_gated: u64,
    /// Ranges accepted (range EKF).
    pub ranges_accepted: u64,
    /// Ranges rejected by the gate or at a station (range EKF).
    pub ranges_rejected: u64,
    /// Particle filter re-initialisations after degenerate weights.
    pub recoveries: u64,
    /// Predictions or updates refused with an error other than the gate.
    pub errors: u64,
}

/// The newest range of one robot.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RangeSlot {
    t_ns: i64,
    range_m: f64,
    sigma_m: f64,
    /// Not yet given to the range-level estimator (not yet valid at a step).
    fresh: bool,
    /// Not yet part of a fix attempt.
    for_fix: bool,
    /// Seen valid by at least one step.
    seen: bool,
}

/// One estimator, concretely typed (so the particle cloud stays reachable).
#[derive(Debug, Clone)]
enum AnyEstimator {
    Ekf(Ekf),
    Pf(Box<ParticleFilter>),
    RangeEkf(RangeEkf),
}

impl AnyEstimator {
    fn as_dyn(&self) -> &dyn PositionEstimator {
        match self {
            Self::Ekf(e) => e,
            Self::Pf(e) => e.as_ref(),
            Self::RangeEkf(e) => e,
        }
    }

    fn as_dyn_mut(&mut self) -> &mut dyn PositionEstimator {
        match self {
            Self::Ekf(e) => e,
            Self::Pf(e) => e.as_mut(),
            Self::RangeEkf(e) => e,
        }
    }
}

/// Per-step scratch, one entry per robot, allocated once.
#[derive(Debug, Clone)]
struct Scratch {
    valid: Vec<bool>,
    station: Vec<Vector3<f64>>,
    displacement: Vec<Vector3<f64>>,
    station_cov: Vec<Matrix3<f64>>,
    sigma_m: Vec<f64>,
    /// Range in use (compensated), infinity where not valid (for Eq. 8.2).
    range_m: Vec<f64>,
    /// Valid robot indices in output order.
    order: Vec<usize>,
    measurements: Vec<RangeMeasurement>,
    candidates: Vec<(f64, Triad)>,
    attempted: Vec<bool>,
}

impl Scratch {
    /// Robot `i`'s current range with its station pose and variances, as the range updates
    /// take it.
    fn range_measurement(&self, i: usize) -> RangeMeasurement {
        RangeMeasurement {
            station: self.station[i],
            station_cov: self.station_cov[i],
            range_m: self.range_m[i],
            range_var_m2: self.sigma_m[i] * self.sigma_m[i],
        }
    }
}

/// The MRL node; see the [module docs](self) for the timing model.
#[derive(Debug, Clone)]
pub struct MrlNode {
    config: MrlConfig,
    window_ns: i64,
    poses: Vec<TimeRing<StationSample>>,
    ranges: Vec<Option<RangeSlot>>,
    /// Integral of the commanded velocity, `D(t)`, at past step times.
    displacement: TimeRing<Vector3<f64>>,
    displacement_now: Vector3<f64>,
    last_t_ns: Option<i64>,
    estimators: Vec<AnyEstimator>,
    active: usize,
    selector: TriadSelector,
    initialised: bool,
    /// The configured initial state still has to be reported.
    report_initial: bool,
    scratch: Scratch,
    output: MrlStepOutput,
    stats: MrlStats,
    /// Every input since the last [`MrlNode::take_inputs`], when logging is on.
    input_log: Option<Vec<MrlInput>>,
}

impl MrlNode {
    /// A node for `config` (validated). The estimators are built here; with no
    /// configured initial state they wait for the first fix.
    pub fn new(config: MrlConfig) -> Result<Self, LocalizationError> {
        config.validate()?;
        let n = config.n_robots;
        let placeholder = InitialState {
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            position_cov: Matrix3::identity(),
            velocity_cov: config.process.r_velocity(),
        };
        let initial = config.initial.unwrap_or(placeholder);
        let mut estimators = Vec::with_capacity(config.estimators.len());
        for kind in &config.estimators {
            estimators.push(match kind {
                EstimatorKind::Ekf => AnyEstimator::Ekf(Ekf::new(
                    EkfConfig {
                        process: config.process,
                        gate: config.gate,
                        trilateration: config.trilateration,
                    },
                    &initial,
                )?),
                EstimatorKind::Pf => AnyEstimator::Pf(Box::new(ParticleFilter::new(
                    ParticleFilterConfig {
                        process: config.process,
                        gate: config.gate,
                        particles: config.particles,
                        refill: config.refill,
                    },
                    &initial,
                    config.pf_seed,
                )?)),
                EstimatorKind::RangeEkf => AnyEstimator::RangeEkf(RangeEkf::new(
                    RangeEkfConfig {
                        process: config.process,
                        gate: config.gate,
                    },
                    &initial,
                )?),
            });
        }
        let active = config
            .estimators
            .iter()
            .position(|k| *k == config.active)
            .unwrap_or(0);
        // A selector needs three robots; with fewer there is never a triad.
        let selector = TriadSelector::new(config.triad.clone(), n.max(3))?;
        let steps_in_window = (config.range_window_s * config.rate_hz).ceil() as usize;
        let mut output = MrlStepOutput::before_first_step(&config.estimators, active);
        output.ranges.reserve(n);
        let stats = MrlStats {
            estimators: config
                .estimators
                .iter()
                .map(|&kind| EstimatorStats {
                    kind,
                    fixes_accepted: 0,
                    fixes_gated: 0,
                    ranges_accepted: 0,
                    ranges_rejected: 0,
                    recoveries: 0,
                    errors: 0,
                })
                .collect(),
            ..MrlStats::default()
        };
        let fill = StationSample {
            position: Vector3::zeros(),
            covariance: Matrix3::zeros(),
        };
        Ok(Self {
            window_ns: ns_from_s(config.range_window_s),
            poses: vec![TimeRing::new(config.pose_history_len, fill); n],
            ranges: vec![None; n],
            displacement: TimeRing::new(steps_in_window + 4, Vector3::zeros()),
            displacement_now: Vector3::zeros(),
            last_t_ns: None,
            estimators,
            active,
            selector,
            initialised: config.initial.is_some(),
            report_initial: config.initial.is_some(),
            scratch: Scratch {
                valid: vec![false; n],
                station: vec![Vector3::zeros(); n.max(3)],
                displacement: vec![Vector3::zeros(); n],
                station_cov: vec![Matrix3::zeros(); n],
                sigma_m: vec![0.0; n],
                range_m: vec![f64::INFINITY; n.max(3)],
                order: Vec::with_capacity(n),
                measurements: Vec::with_capacity(n),
                candidates: Vec::with_capacity(triad_count(n)),
                attempted: vec![false; n],
            },
            output,
            stats,
            input_log: None,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MrlConfig {
        &self.config
    }

    /// Running counters.
    pub fn stats(&self) -> &MrlStats {
        &self.stats
    }

    /// True once the estimators have an initial state.
    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// Switches the input log on (from the next input) or off (dropping what it holds). With
    /// it on, every call of `push_robot_pose`, `push_range` and `step` is logged as an
    /// [`MrlInput`], refused ones included, for recordings to drain with
    /// [`MrlNode::take_inputs`].
    pub fn set_input_log(&mut self, on: bool) {
        self.input_log = on.then(|| self.input_log.take().unwrap_or_default());
    }

    /// Moves the logged inputs, oldest first, to the end of `out` (nothing when logging is off).
    pub fn take_inputs(&mut self, out: &mut Vec<MrlInput>) {
        if let Some(log) = &mut self.input_log {
            out.append(log);
        }
    }

    fn log_input(&mut self, input: MrlInput) {
        if let Some(log) = &mut self.input_log {
            log.push(input);
        }
    }

    /// The output of the last step.
    pub fn output(&self) -> &MrlStepOutput {
        &self.output
    }

    /// The active estimator's current belief (what feeds the controllers);
    /// `None` before initialisation.
    pub fn active_estimate(&self) -> Option<Estimate> {
        self.initialised
            .then(|| self.estimators[self.active].as_dyn().estimate())
    }

    /// The particle filter's particles, if it runs (for plots).
    pub fn particles(&self) -> Option<Vec<Vector3<f64>>> {
        self.estimators.iter().find_map(|e| match e {
            AnyEstimator::Pf(pf) => Some(pf.particles().collect()),
            _ => None,
        })
    }

    fn refuse(what: &'static str) -> LocalizationError {
        LocalizationError::NonFinite { what }
    }

    fn check_robot(&self, robot_index: usize) -> Result<(), LocalizationError> {
        if robot_index < self.config.n_robots {
            Ok(())
        } else {
            Err(LocalizationError::InvalidParameter {
                name: "robot_index",
                value: robot_index as f64,
                reason: "no such robot (indices are robot id - 1)",
            })
        }
    }

    /// Records robot `robot_index`'s station pose at `t_ns`: the camera centre
    /// `[x, y, mount height]` and its covariance `Σ_pi` (3x3, z variance may
    /// be 0). Poses must come in time order (a pose at the newest time
    /// replaces it). Errors (node unchanged): unknown robot, non-finite input,
    /// a pose older than the newest.
    pub fn push_robot_pose(
        &mut self,
        robot_index: usize,
        t_ns: i64,
        position: Vector3<f64>,
        covariance: Matrix3<f64>,
    ) -> Result<(), LocalizationError> {
        self.log_input(MrlInput::RobotPose {
            robot_index,
            t_ns,
            position,
            covariance,
        });
        let checked = self.check_robot(robot_index).and_then(|()| {
            if position.iter().chain(covariance.iter()).all(|v| v.is_finite()) {
                Ok(())
            } else {
                Err(Self::refuse("robot pose"))
            }
        });
        let pushed = checked.and_then(|()| {
            self.poses[robot_index]
                .push(t_ns, StationSample { position, covariance })
                .map_err(|_| LocalizationError::InvalidParameter {
                    name: "pose t_ns",
                    value: t_ns as f64,
                    reason: "older than the robot's newest pose",
                })
        });
        if pushed.is_err() {
            self.stats.poses_refused += 1;
        }
        pushed
    }

    /// Records a camera range of robot `robot_index` measured at `t_ns`, with
    /// standard deviation `sigma_m`. A robot keeps only its newest range.
    /// Errors (node unchanged): unknown robot, non-finite or negative range or
    /// sigma.
    pub fn push_range(
        &mut self,
        robot_index: usize,
        t_ns: i64,
        range_m: f64,
        sigma_m: f64,
    ) -> Result<(), LocalizationError> {
        self.log_input(MrlInput::Range {
            robot_index,
            t_ns,
            range_m,
            sigma_m,
        });
        let checked = self.check_robot(robot_index).and_then(|()| {
            if range_m.is_finite() && range_m >= 0.0 && sigma_m.is_finite() && sigma_m >= 0.0 {
                Ok(())
            } else {
                Err(Self::refuse("camera range or sigma (must be finite and >= 0)"))
            }
        });
        if checked.is_err() {
            self.stats.ranges_refused += 1;
            return checked;
        }
        if let Some(old) = &self.ranges[robot_index]
            && !old.seen
        {
            self.stats.ranges_overwritten += 1;
        }
        self.ranges[robot_index] = Some(RangeSlot {
            t_ns,
            range_m,
            sigma_m,
            fresh: true,
            for_fix: true,
            seen: false,
        });
        self.stats.ranges_received += 1;
        Ok(())
    }

    /// Applies one recorded input; returns the step output for a step.
    pub fn apply(&mut self, input: &MrlInput) -> Result<Option<&MrlStepOutput>, LocalizationError> {
        match *input {
            MrlInput::RobotPose {
                robot_index,
                t_ns,
                position,
                covariance,
            } => self
                .push_robot_pose(robot_index, t_ns, position, covariance)
                .map(|()| None),
            MrlInput::Range {
                robot_index,
                t_ns,
                range_m,
                sigma_m,
            } => self
                .push_range(robot_index, t_ns, range_m, sigma_m)
                .map(|()| None),
            MrlInput::Step { t_ns, u_t } => Ok(Some(self.step(t_ns, u_t))),
        }
    }

    /// One MRL step at `t_ns` with the commanded quadrotor velocity `u_t`
    /// (Eq. 5.2): predict every estimator to `t_ns`, choose the triad,
    /// trilaterate, propagate `Q_t` (Eq. 6.1) and update (see the module
    /// docs). Does not allocate.
    pub fn step(&mut self, t_ns: i64, u_t: Vector3<f64>) -> &MrlStepOutput {
        self.log_input(MrlInput::Step { t_ns, u_t });
        self.stats.steps += 1;
        let dt_s = match self.last_t_ns {
            Some(prev) if t_ns > prev => s_from_ns(t_ns - prev),
            Some(prev) if t_ns < prev => {
                self.stats.time_reversals += 1;
                0.0
            }
            _ => 0.0,
        };
        self.begin_output(t_ns, dt_s, u_t);
        if dt_s > 0.0 && u_t.iter().all(|v| v.is_finite()) {
            self.displacement_now += u_t * dt_s;
        }
        if self.last_t_ns.is_none_or(|prev| t_ns > prev) {
            // Time is increasing here, so the push cannot be refused.
            let _ = self.displacement.push(t_ns, self.displacement_now);
            self.last_t_ns = Some(t_ns);
        }

        if self.initialised {
            for (k, e) in self.estimators.iter_mut().enumerate() {
                if e.as_dyn_mut().predict(&u_t, dt_s).is_err() {
                    self.stats.estimators[k].errors += 1;
                }
            }
        }
        let receiver = self
            .initialised
            .then(|| self.estimators[self.active].as_dyn().estimate().position);
        self.collect_ranges(t_ns, receiver);

        let mut initialised_now = false;
        if self.report_initial {
            self.report_initial = false;
            self.output.initial = self.config.initial;
        }
        if !self.initialised {
            initialised_now = self.try_initialise();
        }
        if self.initialised {
            self.update_with_ranges();
            if !initialised_now {
                self.update_with_fix();
            }
        }

        self.output.initialised = self.initialised;
        for (e, out) in self.estimators.iter().zip(self.output.estimators.iter_mut()) {
            out.estimate = self.initialised.then(|| e.as_dyn().estimate());
        }
        &self.output
    }

    fn begin_output(&mut self, t_ns: i64, dt_s: f64, u_t: Vector3<f64>) {
        let out = &mut self.output;
        out.t_ns = t_ns;
        out.dt_s = dt_s;
        out.u_t = u_t;
        out.initial = None;
        out.triad = None;
        out.triad_source = None;
        out.fix = None;
        out.fix_failures = FixFailures::default();
        out.fix_error = None;
        out.ranges.clear();
        for e in &mut out.estimators {
            e.fix_update = None;
            e.range_update = None;
        }
    }

    /// Drops expired ranges and fills the scratch and `output.ranges` with
    /// the valid ones, their stations at their own times and (with motion
    /// compensation and a `receiver` estimate) their ranges moved to `t_ns`.
    fn collect_ranges(&mut self, t_ns: i64, receiver: Option<Vector3<f64>>) {
        let s = &mut self.scratch;
        s.order.clear();
        for i in 0..self.config.n_robots {
            s.valid[i] = false;
            s.range_m[i] = f64::INFINITY;
            let Some(slot) = self.ranges[i] else { continue };
            let age_ns = t_ns - slot.t_ns;
            if age_ns > self.window_ns {
                if slot.for_fix {
                    self.stats.ranges_expired_unused += 1;
                }
                self.ranges[i] = None;
                continue;
            }
            if age_ns < 0 {
                continue;
            }
            let pose = match self.config.station_timing {
                StationTiming::AtRangeTime => self.poses[i].at(slot.t_ns),
                StationTiming::Latest => self.poses[i].latest().map(|(_, p)| p),
            };
            let Some(pose) = pose else { continue };
            let displacement = if self.config.compensate_motion {
                self.displacement
                    .at(slot.t_ns)
                    .map_or(Vector3::zeros(), |d| self.displacement_now - d)
            } else {
                Vector3::zeros()
            };
            let mut range_used_m = slot.range_m;
            if let Some(x) = receiver {
                let los = x - pose.position;
                let l = los.norm();
                if l > 0.0 {
                    range_used_m = (slot.range_m + los.dot(&displacement) / l).max(0.0);
                }
            }
            s.valid[i] = true;
            s.displacement[i] = displacement;
            s.station[i] = pose.position;
            s.station_cov[i] = pose.covariance;
            s.sigma_m[i] = slot.sigma_m;
            s.range_m[i] = range_used_m;
            s.order.push(i);
        }
        // Keys are unique (robot index), so the unstable sort is deterministic.
        let ranges = &self.ranges;
        s.order
            .sort_unstable_by_key(|&i| (ranges[i].map_or(i64::MAX, |r| r.t_ns), i));
        for &i in &s.order {
            let Some(slot) = self.ranges[i].as_mut() else {
                continue;
            };
            self.output.ranges.push(RangeUsed {
                robot: i + 1,
                t_ns: slot.t_ns,
                age_s: s_from_ns(t_ns - slot.t_ns),
                range_m: slot.range_m,
                sigma_m: slot.sigma_m,
                range_used_m: s.range_m[i],
                displacement_m: s.displacement[i],
                station: s.station[i],
                station_cov: s.station_cov[i],
                fresh: slot.fresh,
                in_fix: false,
            });
            slot.seen = true;
        }
    }

    /// The fix of `triad` from the scratch (stations, ranges, covariances).
    fn trilaterate(&self, triad: &Triad) -> Result<Fix, LocalizationError> {
        let [a, b, c] = triad.indices();
        let s = &self.scratch;
        let q = StationCovariances {
            stations: [s.station_cov[a], s.station_cov[b], s.station_cov[c]],
            range_var_m2: [a, b, c].map(|i| s.sigma_m[i] * s.sigma_m[i]),
        };
        trilaterate_with_covariance(
            &[s.station[a], s.station[b], s.station[c]],
            &[s.range_m[a], s.range_m[b], s.range_m[c]],
            &q,
            &self.config.trilateration,
        )
    }

    fn fix_output(&self, triad: Triad, fix: &Fix, initialisation: bool) -> FixOutput {
        let ages = triad
            .indices()
            .map(|i| self.output.range_of(i + 1).map_or(0.0, |r| r.age_s));
        FixOutput {
            triad,
            fix: *fix,
            mean_range_age_s: (ages[0] + ages[1] + ages[2]) / 3.0,
            max_range_age_s: ages[0].max(ages[1]).max(ages[2]),
            initialisation,
        }
    }

    fn count_failure(&mut self, error: LocalizationError) {
        let kind = FixFailureKind::of(&error);
        self.stats.fix_failures.add(kind);
        self.output.fix_failures.add(kind);
        self.output.fix_error = Some(error);
    }

    /// Marks robot `i`'s range as part of a fix attempt.
    fn mark_in_fix(&mut self, i: usize) {
        if let Some(slot) = self.ranges[i].as_mut() {
            slot.for_fix = false;
        }
        if let Some(r) = self.output.ranges.iter_mut().find(|r| r.robot == i + 1) {
            r.in_fix = true;
        }
    }

    /// Before initialisation: tries triads of fresh valid ranges by increasing
    /// sum of ranges; the first fix that succeeds initialises every estimator.
    fn try_initialise(&mut self) -> bool {
        let n = self.config.n_robots;
        let s = &mut self.scratch;
        s.candidates.clear();
        for triad in TriadIter::new(n) {
            let usable = triad
                .indices()
                .iter()
                .all(|&i| s.valid[i] && self.ranges[i].is_some_and(|r| r.for_fix));
            if usable {
                let sum: f64 = triad.indices().iter().map(|&i| s.range_m[i]).sum();
                s.candidates.push((sum, triad));
            }
        }
        s.candidates
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.number.cmp(&b.1.number)));
        s.attempted.iter_mut().for_each(|a| *a = false);
        let mut done = false;
        for k in 0..self.scratch.candidates.len() {
            let triad = self.scratch.candidates[k].1;
            for i in triad.indices() {
                self.scratch.attempted[i] = true;
            }
            let fix = match self.trilaterate(&triad) {
                Ok(fix) => fix,
                Err(e) => {
                    self.count_failure(e);
                    continue;
                }
            };
            let initial = InitialState::from_fix(&fix.position, &fix.covariance, &self.config.process);
            let initial = self.refine_initial(initial, &triad);
            if let Err(e) = self.reset_all(&initial) {
                self.count_failure(e);
                continue;
            }
            self.stats.fixes += 1;
            self.initialised = true;
            self.selector.reset();
            self.output.initial = Some(initial);
            self.output.triad = Some(triad);
            self.output.triad_source = Some(TriadSource::Initialisation);
            self.output.fix = Some(self.fix_output(triad, &fix, true));
            // The initial state carries these ranges: no estimator sees them again.
            for i in triad.indices() {
                if let Some(slot) = self.ranges[i].as_mut() {
                    slot.fresh = false;
                }
                if let Some(r) = self.output.ranges.iter_mut().find(|r| r.robot == i + 1) {
                    r.fresh = false;
                }
            }
            done = true;
            break;
        }
        for i in 0..n {
            if self.scratch.attempted[i] {
                self.mark_in_fix(i);
            }
        }
        done
    }

    /// Track initiation with every range at hand: the belief of the initialising fix (Eq. 5.10
    /// takes the first fix; the thesis says no more) refined by the fresh valid ranges of the
    /// robots outside `triad`, by the range EKF's sequential range updates (no gate). With five
    /// robots the first fix alone can be 2-3 sigma off along its weak direction (circle_moving,
    /// seed 1: 0.58 m at DOP 2.4, which the 0.5 m tracking bound counted as a lost moment); the
    /// two other ranges halve the rms error of the initial state (`tests/mrl_node.rs`). The
    /// ranges used here are marked used, so no estimator sees them twice. Without other ranges,
    /// or if the update fails, the fix's belief is returned unchanged.
    fn refine_initial(&mut self, initial: InitialState, triad: &Triad) -> InitialState {
        let in_triad = triad.indices();
        let s = &mut self.scratch;
        let valid = &s.valid;
        let usable = |robot: usize| !in_triad.contains(&(robot - 1)) && valid[robot - 1];
        s.measurements.clear();
        for r in self.output.ranges.iter().filter(|r| r.fresh && usable(r.robot)) {
            let i = r.robot - 1;
            let m = s.range_measurement(i);
            s.measurements.push(m);
        }
        if s.measurements.is_empty() {
            return initial;
        }
        // No gate: the fix's own covariance is linearised and can be overconfident (a fix
        // 4.7 sigma off in `tests/mrl_node.rs`), and every range here is as fresh as the fix's.
        let config = RangeEkfConfig {
            process: self.config.process,
            gate: GateConfig { probability: 1.0 },
        };
        let Ok(mut belief) = RangeEkf::new(config, &initial) else {
            return initial;
        };
        if belief.update_ranges(&s.measurements).is_err() {
            return initial;
        }
        for r in self
            .output
            .ranges
            .iter_mut()
            .filter(|r| r.fresh && usable(r.robot))
        {
            r.fresh = false;
            if let Some(slot) = self.ranges[r.robot - 1].as_mut() {
                slot.fresh = false;
            }
        }
        let e = belief.estimate();
        InitialState {
            position: e.position,
            position_cov: e.position_cov,
            ..initial
        }
    }

    fn reset_all(&mut self, initial: &InitialState) -> Result<(), LocalizationError> {
        initial.validate()?;
        for e in &mut self.estimators {
            e.as_dyn_mut().reset(initial)?;
        }
        Ok(())
    }

    /// The range-level EKF's update with every fresh valid range.
    fn update_with_ranges(&mut self) {
        let s = &mut self.scratch;
        s.measurements.clear();
        for r in self.output.ranges.iter_mut().filter(|r| r.fresh) {
            let i = r.robot - 1;
            let m = s.range_measurement(i);
            s.measurements.push(m);
            if let Some(slot) = self.ranges[i].as_mut() {
                slot.fresh = false;
            }
        }
        if s.measurements.is_empty() {
            return;
        }
        for (k, e) in self.estimators.iter_mut().enumerate() {
            if !matches!(e, AnyEstimator::RangeEkf(_)) {
                continue;
            }
            let outcome = UpdateOutcome::from_result(e.as_dyn_mut().update_ranges(&s.measurements));
            let st = &mut self.stats.estimators[k];
            match &outcome {
                UpdateOutcome::Accepted(r) => {
                    st.ranges_accepted += r.accepted as u64;
                    st.ranges_rejected += r.rejected as u64;
                }
                UpdateOutcome::Gated { .. } => st.ranges_rejected += s.measurements.len() as u64,
                UpdateOutcome::Failed(_) => st.errors += 1,
            }
            self.output.estimators[k].range_update = Some(outcome);
        }
    }

    /// Triad choice, fix and the EKF / PF updates.
    fn update_with_fix(&mut self) {
        let n = self.config.n_robots;
        if self.scratch.order.len() < 3 {
            return;
        }
        let receiver = self.estimators[self.active].as_dyn().estimate().position;
        let scorer = StepScorer {
            valid: &self.scratch.valid,
            station_cov: &self.scratch.station_cov,
            sigma_m: &self.scratch.sigma_m,
            trilateration: self.config.trilateration,
        };
        let selected = self
            .selector
            .select(&self.scratch.station[..n], &receiver, &scorer);
        let (triad, source) = match selected {
            Ok(t) => (t, TriadSource::Policy),
            Err(_) => match nearest_triad(&self.scratch.range_m[..n]) {
                Ok(t) => {
                    self.stats.triad_fallbacks += 1;
                    (t, TriadSource::Fallback)
                }
                Err(_) => return,
            },
        };
        self.output.triad = Some(triad);
        self.output.triad_source = Some(source);
        let all_new = triad
            .indices()
            .iter()
            .all(|&i| self.ranges[i].is_some_and(|r| r.for_fix));
        if !all_new {
            return;
        }
        for i in triad.indices() {
            self.mark_in_fix(i);
        }
        let fix = match self.trilaterate(&triad) {
            Ok(fix) => fix,
            Err(e) => {
                self.count_failure(e);
                return;
            }
        };
        self.stats.fixes += 1;
        self.output.fix = Some(self.fix_output(triad, &fix, false));
        for (k, e) in self.estimators.iter_mut().enumerate() {
            if matches!(e, AnyEstimator::RangeEkf(_)) {
                continue;
            }
            let outcome =
                UpdateOutcome::from_result(e.as_dyn_mut().update_fix(&fix.position, &fix.covariance));
            let st = &mut self.stats.estimators[k];
            match &outcome {
                UpdateOutcome::Accepted(r) => {
                    st.fixes_accepted += 1;
                    st.recoveries += u64::from(r.recovered);
                }
                UpdateOutcome::Gated { .. } => st.fixes_gated += 1,
                UpdateOutcome::Failed(_) => st.errors += 1,
            }
            self.output.estimators[k].fix_update = Some(outcome);
        }
    }
}
