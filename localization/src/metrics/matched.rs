//! The position bound with the process noise fitted to the run's truth.

use nalgebra::{Matrix3, Vector3};

use super::{Axes, PositionCrlb, RangeInfo};
use crate::mrl::RangeUsed;

/// The position bound of [`PositionCrlb`] for the process noise that the run's own truth shows,
/// rather than the estimators' `sigma_R`: a bound that an estimator tuned to the real motion
/// should sit just above.
///
/// The noise is fitted as a white random walk about the commanded motion: per axis,
/// `q = Σ e_k² / Σ dt_k` over the MRL steps after initialisation, `e_k` the truth's motion over
/// the step less `u_t dt_k` (the process model's prediction, Eq. 5.1-5.4). This is the
/// `examples/process_noise_fit.rs` measurement at the one-step horizon. The bound's steps are
/// kept (each step's time and ranges' information, in [`PositionCrlb::advance`]'s order) and
/// evaluated again with `Q = diag(q) dt` at the end, since `q` is known only then.
///
/// The quadrotor's motion about its command is not white: it lags the command smoothly, so the
/// one-step residuals understate the drift over longer horizons, and with it the bound (see the
/// README's note on the matched bound).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MatchedBound {
    events: Vec<BoundEvent>,
    ranges: Vec<RangeInfo>,
    scratch: Vec<RangeInfo>,
    /// A step without ranges whose [`Self::record`] may still follow: it joins a
    /// [`BoundEvent::Quiet`] run once that is known, so the log grows with the ranges (about
    /// 20 a second), not with the steps (100 a second).
    pending_quiet_dt_s: Option<f64>,
    previous_truth: Option<Vector3<f64>>,
    sum_e2: Vector3<f64>,
    sum_dt_s: f64,
}

/// One entry of a [`MatchedBound`]'s log.
#[derive(Debug, Clone, PartialEq)]
enum BoundEvent {
    /// (Re)start at this prior covariance.
    Start(Box<Matrix3<f64>>),
    /// A step of `dt_s` with `ranges` (indices into the log's ranges).
    Step { dt_s: f64, ranges: std::ops::Range<u32> },
    /// `count` steps of `dt_s` without ranges, each followed by a record if `recorded`.
    Quiet { dt_s: f64, count: u32, recorded: bool },
    /// The bound is recorded here.
    Record,
}

impl MatchedBound {
    /// (Re)starts the bound at `prior_cov`.
    pub fn start(&mut self, prior_cov: &Matrix3<f64>) {
        self.flush_quiet();
        self.events.push(BoundEvent::Start(Box::new(*prior_cov)));
    }

    /// One step of the bound, as [`PositionCrlb::advance`] takes it.
    pub fn step(&mut self, dt_s: f64, truth: &Vector3<f64>, fresh: &[RangeUsed]) {
        self.flush_quiet();
        PositionCrlb::step_information(dt_s, truth, fresh, &mut self.scratch);
        if self.scratch.is_empty() {
            self.pending_quiet_dt_s = Some(dt_s);
            return;
        }
        let first = self.ranges.len() as u32;
        self.ranges.extend_from_slice(&self.scratch);
        self.events.push(BoundEvent::Step {
            dt_s,
            ranges: first..self.ranges.len() as u32,
        });
    }

    /// The bound is recorded at this step.
    pub fn record(&mut self) {
        match self.pending_quiet_dt_s.take() {
            Some(dt_s) => self.push_quiet(dt_s, true),
            None => self.events.push(BoundEvent::Record),
        }
    }

    fn flush_quiet(&mut self) {
        if let Some(dt_s) = self.pending_quiet_dt_s.take() {
            self.push_quiet(dt_s, false);
        }
    }

    /// Appends one step without ranges to the log, extending the last run when it matches.
    fn push_quiet(&mut self, dt_s: f64, recorded: bool) {
        if let Some(BoundEvent::Quiet {
            dt_s: run_dt_s,
            count,
            recorded: run_recorded,
        }) = self.events.last_mut()
            && run_dt_s.to_bits() == dt_s.to_bits()
            && *run_recorded == recorded
            && *count < u32::MAX
        {
            *count += 1;
            return;
        }
        self.events.push(BoundEvent::Quiet {
            dt_s,
            count: 1,
            recorded,
        });
    }

    /// Adds a step's motion residual, the truth's motion since the last step against the
    /// commanded `u_t dt_s`, once the node is `initialised`.
    pub fn observe_motion(&mut self, initialised: bool, dt_s: f64, u_t: &Vector3<f64>, truth: &Vector3<f64>) {
        if let Some(previous) = self.previous_truth
            && initialised
            && dt_s > 0.0
            && u_t.iter().all(|v| v.is_finite())
        {
            let e = truth - previous - u_t * dt_s;
            self.sum_e2 += e.component_mul(&e);
            self.sum_dt_s += dt_s;
        }
        self.previous_truth = Some(*truth);
    }

    /// The fitted variance per second and axis (NaN without steps).
    fn variance_per_s(&self) -> Vector3<f64> {
        if self.sum_dt_s > 0.0 {
            self.sum_e2 / self.sum_dt_s
        } else {
            Vector3::repeat(f64::NAN)
        }
    }

    /// The fitted noise, m/√s.
    pub fn fitted_noise(&self) -> Axes {
        let q = self.variance_per_s();
        Axes {
            x: q.x.sqrt(),
            y: q.y.sqrt(),
            z: q.z.sqrt(),
            xyz: q.sum().sqrt(),
        }
    }

    /// The bound's RMS with the fitted noise (NaN without steps). A zero fit (a target that
    /// moves exactly as commanded, such as a hover held perfectly) gives the static bound,
    /// which falls as the ranges add up.
    pub fn rms(&self) -> Axes {
        let q = self.variance_per_s();
        if !(q.iter().all(|v| v.is_finite() && *v >= 0.0)) {
            return Axes::rms(&Vector3::zeros(), 0);
        }
        let mut crlb = PositionCrlb::with_noise_rate(q);
        for event in &self.events {
            match event {
                BoundEvent::Start(prior) => crlb.start(prior),
                BoundEvent::Step { dt_s, ranges } => {
                    let ranges = ranges.start as usize..ranges.end as usize;
                    crlb.advance_with(*dt_s, &self.ranges[ranges]);
                }
                BoundEvent::Quiet {
                    dt_s,
                    count,
                    recorded,
                } => {
                    for _ in 0..*count {
                        crlb.advance_with(*dt_s, &[]);
                        if *recorded {
                            crlb.record();
                        }
                    }
                }
                BoundEvent::Record => crlb.record(),
            }
        }
        if let Some(dt_s) = self.pending_quiet_dt_s {
            crlb.advance_with(dt_s, &[]);
        }
        crlb.rms()
    }
}
