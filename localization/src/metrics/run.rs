//! The accumulator of a run's metrics.

use std::collections::BTreeMap;

use nalgebra::{Vector2, Vector3};
use robots::units::s_from_ns;

use super::turn::TurnTracker;
use super::{
    ErrorStats, EstimatorSummary, MatchedBound, MetricsConfig, PositionCrlb, RobotSummary, RunInfo,
    SolvabilityCheck, SolvabilityVerdict, Summary, TriadOrderSummary, TriadSwitch, UavSummary,
};
use crate::estimator::mahalanobis2;
use crate::mrl::{EstimatorKind, FixFailures, MrlStepOutput, RangeUsed};

/// Root mean square of a scalar.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Rms {
    sum_sq: f64,
    count: u64,
}

impl Rms {
    fn add(&mut self, e: f64) {
        self.sum_sq += e * e;
        self.count += 1;
    }

    fn value(&self) -> Option<f64> {
        (self.count > 0).then(|| (self.sum_sq / self.count as f64).sqrt())
    }
}

/// Per-estimator counters taken from the step outputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct UpdateCounts {
    fix_updates: u64,
    range_updates: u64,
    gated: u64,
}

/// Accumulates a run's metrics from the node's step outputs and the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct RunMetrics {
    config: MetricsConfig,
    estimators: BTreeMap<EstimatorKind, (ErrorStats, UpdateCounts)>,
    crlb: PositionCrlb,
    /// The bound's steps, to evaluate it again with the process noise fitted to the run.
    matched: MatchedBound,
    /// Scratch: the step's fresh ranges for the CRLB.
    fresh: Vec<RangeUsed>,
    steps: u64,
    solvable_steps: u64,
    fixes: u64,
    fix_failures: FixFailures,
    triads: Vec<TriadSwitch>,
    robots: BTreeMap<usize, Rms>,
    uav_path: Rms,
    pub(super) formation_turn: TurnTracker,
    initialised_at_ns: Option<i64>,
}

impl RunMetrics {
    /// Empty metrics.
    pub fn new(config: MetricsConfig) -> Self {
        Self {
            crlb: PositionCrlb::new(config.process),
            matched: MatchedBound::default(),
            fresh: Vec::with_capacity(8),
            config,
            estimators: BTreeMap::new(),
            steps: 0,
            solvable_steps: 0,
            fixes: 0,
            fix_failures: FixFailures::default(),
            triads: Vec::new(),
            robots: BTreeMap::new(),
            uav_path: Rms::default(),
            formation_turn: TurnTracker::default(),
            initialised_at_ns: None,
        }
    }

    /// One MRL step's output with the true quadrotor position at its time.
    ///
    /// Errors and NEES per estimator ([`ErrorStats`]); the bound
    /// ([`PositionCrlb`]) restarted at `out.initial`, predicted over
    /// `out.dt_s` and given the step's fresh ranges (each range once, as the
    /// range EKF sees them) with the stations as the node used them; the
    /// `exact` solvability (Ch. 7) of the chosen triad at the truth, with the
    /// stations and covariances of the step's ranges and the largest of their
    /// range sigmas (a step without a triad counts as not solvable); a triad
    /// switch when the triad's number changes.
    ///
    /// Returns the step's solvability check as its [`SolvabilityVerdict`] (`None` without a
    /// check), for the recording.
    pub fn observe_step(&mut self, out: &MrlStepOutput, truth: &Vector3<f64>) -> Option<SolvabilityVerdict> {
        let check = self.observe_step_deferred(out, truth)?;
        let threshold = self.config.solvable_threshold;
        let solvable = check.is_solvable(threshold);
        self.count_solvable(u64::from(solvable));
        Some(SolvabilityVerdict {
            fingerprint: check.fingerprint(threshold),
            solvable,
        })
    }

    /// [`RunMetrics::observe_step`] without its solvability check, which it returns
    /// instead (`None`: the step has no usable triad, not solvable): the caller
    /// evaluates it where it likes (another thread: it is the dearest part of a step)
    /// and adds the solvable ones with [`RunMetrics::count_solvable`]. A count, so the
    /// order does not matter.
    pub fn observe_step_deferred(
        &mut self,
        out: &MrlStepOutput,
        truth: &Vector3<f64>,
    ) -> Option<SolvabilityCheck> {
        self.steps += 1;
        if out.initialised && self.initialised_at_ns.is_none() {
            self.initialised_at_ns = Some(out.t_ns);
        }
        for e in &out.estimators {
            let (stats, counts) = self.estimators.entry(e.kind).or_insert_with(|| {
                (
                    ErrorStats::new(self.config.tracked_threshold_m, self.config.lost_after_s),
                    UpdateCounts::default(),
                )
            });
            match &e.estimate {
                Some(est) => {
                    let err = est.position - truth;
                    let nees = mahalanobis2(&err, &est.position_cov).ok();
                    stats.observe(out.t_ns, Some(err), nees);
                }
                None => stats.observe(out.t_ns, None, None),
            }
            counts.fix_updates += u64::from(e.fix_update.is_some());
            counts.range_updates += u64::from(e.range_update.is_some());
            counts.gated += [&e.fix_update, &e.range_update]
                .iter()
                .filter(|u| u.as_ref().is_some_and(|u| u.is_gated()))
                .count() as u64;
        }

        if let Some(initial) = &out.initial {
            // The initial state carries this step's ranges (none is fresh).
            self.crlb.start(&initial.position_cov);
            self.matched.start(&initial.position_cov);
        } else if out.initialised && self.crlb.is_started() {
            self.fresh.clear();
            self.fresh.extend(out.ranges.iter().filter(|r| r.fresh).copied());
            self.crlb.advance(out.dt_s, truth, &self.fresh);
            self.matched.step(out.dt_s, truth, &self.fresh);
        }
        if out.initialised && self.crlb.is_started() {
            self.crlb.record();
            self.matched.record();
        }
        self.matched
            .observe_motion(out.initialised, out.dt_s, &out.u_t, truth);

        let check = SolvabilityCheck::at_step(out, truth);
        if let Some(triad) = &out.triad
            && self.triads.last().is_none_or(|last| last.number != triad.number)
        {
            self.triads.push(TriadSwitch {
                t_s: s_from_ns(out.t_ns),
                number: triad.number,
                robots: triad.robots,
            });
        }
        self.fixes += u64::from(out.fix.is_some());
        self.fix_failures.merge(&out.fix_failures);
        check
    }

    /// Adds `n` steps whose [`SolvabilityCheck`] held.
    pub fn count_solvable(&mut self, n: u64) {
        self.solvable_steps += n;
    }

    /// The solvable-step threshold of the checks.
    pub fn solvable_threshold(&self) -> f64 {
        self.config.solvable_threshold
    }

    /// One sample of robot `robot_id`'s (1-based) pose error, m (e.g. the
    /// planar distance between its pose estimate and the truth).
    pub fn observe_robot_pose_error(&mut self, robot_id: usize, error_m: f64) {
        self.robots.entry(robot_id).or_default().add(error_m);
    }

    /// One sample of the quadrotor's distance from its reference point at this time (the
    /// path's time-indexed setpoint, so lagging along the path counts), m.
    pub fn observe_uav_path_error(&mut self, error_m: f64) {
        self.uav_path.add(error_m);
    }

    /// One sample of the true positions of robots 1 and 2 (m), for
    /// [`FormationTurn`](super::FormationTurn).
    pub fn observe_formation(&mut self, robot1_m: &Vector2<f64>, robot2_m: &Vector2<f64>) {
        let v12 = robot2_m - robot1_m;
        self.formation_turn.observe(v12.y.atan2(v12.x));
    }

    /// The error statistics of one estimator.
    pub fn estimator(&self, kind: EstimatorKind) -> Option<&ErrorStats> {
        self.estimators.get(&kind).map(|(s, _)| s)
    }

    /// The bound.
    pub fn crlb(&self) -> &PositionCrlb {
        &self.crlb
    }

    /// Observed MRL steps.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Share of steps whose chosen triad is solvable at the truth (NaN
    /// without steps).
    pub fn solvable_fraction(&self) -> f64 {
        if self.steps == 0 {
            f64::NAN
        } else {
            self.solvable_steps as f64 / self.steps as f64
        }
    }

    /// The triad switches so far.
    pub fn triads(&self) -> &[TriadSwitch] {
        &self.triads
    }

    /// The run summary.
    pub fn summary(&self, run: &RunInfo) -> Summary {
        let matched_rms = self.matched.rms();
        let crlb_rms_m = self.crlb.rms();
        let estimators = self
            .estimators
            .iter()
            .map(|(kind, (s, c))| {
                (
                    kind.name().to_string(),
                    EstimatorSummary {
                        rmse_m: s.rmse(),
                        max_error_m: s.max_error_m(),
                        max_error_before_lost_m: s.max_error_before_lost(),
                        tracked_fraction: s.tracked_fraction(),
                        lost_at_s: s.lost_at_s(),
                        nees_mean: s.nees_mean(),
                        rmse_over_matched_crlb: s.rmse().xyz / matched_rms.xyz,
                        fix_updates: c.fix_updates,
                        range_updates: c.range_updates,
                        gated_updates: c.gated,
                        rmse_over_crlb: s.rmse().xyz / crlb_rms_m.xyz,
                    },
                )
            })
            .collect();
        Summary {
            world: run.world.clone(),
            seed: run.seed,
            sim_time_s: run.sim_time_s,
            wall_time_s: run.wall_time_s,
            real_time_factor: run.sim_time_s / run.wall_time_s,
            active_estimator: run.active_estimator.name().to_string(),
            estimators,
            crlb_rms_m,
            matched_crlb_rms_m: matched_rms,
            fitted_process_noise_m_per_sqrt_s: self.matched.fitted_noise(),
            solvable_fraction: self.solvable_fraction(),
            fix_failures: self.fix_failures,
            triads: self.triads.clone(),
            triad_order: self
                .config
                .triad_order
                .as_deref()
                .map(|order| TriadOrderSummary::of(&self.triads, order)),
            formation_turn: self.formation_turn.turn(),
            robots: self
                .robots
                .iter()
                .map(|(&id, r)| RobotSummary {
                    id,
                    pose_rmse_m: r.value(),
                })
                .collect(),
            uav: UavSummary {
                path_rmse_m: self.uav_path.value(),
            },
            mrl_steps: self.steps,
            initialised_at_s: self.initialised_at_ns.map(s_from_ns),
            fixes: self.fixes,
            overrides: Vec::new(),
        }
    }
}
