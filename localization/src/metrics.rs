//! Run metrics: each estimator's error against the truth at every MRL step,
//! the posterior Cramér-Rao bound of the quadrotor position, the solvability
//! of the chosen triads, the triad switches and how they follow the policy's
//! order, the formation's turn, and the run [`Summary`] (JSON and a terminal
//! table).
//!
//! [`RunMetrics`] is fed one [`MrlStepOutput`] and the true quadrotor position
//! per MRL step (plus, optionally, robot pose and path errors), so a summary
//! can be recomputed from a recording of the node's outputs and the truth.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::LocalizationError;
use crate::estimator::{VelocityModel, mahalanobis2};
use crate::solvability::{TriadUncertainty, solvability_exact};
use crate::triad::TriadPolicy;
use nalgebra::{Matrix3, Vector2, Vector3};
use serde::Serialize;

use crate::mrl::{EstimatorKind, FixFailures, MrlConfig, MrlStepOutput, RangeUsed};
use robots::units::{ns_from_s, s_from_ns};

/// A step counts as tracked when the 3D error is at most this (m).
pub const TRACKED_THRESHOLD_M: f64 = 0.5;
/// An estimator is lost once its error has stayed above the tracked threshold
/// this long (s).
pub const LOST_AFTER_S: f64 = 2.0;
/// A triad counts as solvable at the truth when its `exact` solvability is at
/// least this.
pub const SOLVABLE_THRESHOLD: f64 = 0.97;

/// One step's solvability check ([`RunMetrics::observe_step_deferred`]): the chosen
/// triad's stations and covariances as the step's ranges carried them, the largest of
/// their range sigmas, and the true receiver position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolvabilityCheck {
    stations: [Vector3<f64>; 3],
    station_covs: [Matrix3<f64>; 3],
    sigma_m: f64,
    receiver: Vector3<f64>,
}

impl SolvabilityCheck {
    /// Whether the `exact` solvability (Ch. 7) is at least `threshold` (a triad the
    /// method rejects is not solvable).
    pub fn is_solvable(&self, threshold: f64) -> bool {
        self.solvability().is_ok_and(|s| s >= threshold)
    }

    /// The `exact` solvability `SM_abc(p_u)` of the step's triad at the true receiver
    /// (Ch. 7); errors where the method rejects the triad (collinear, ...).
    pub fn solvability(&self) -> Result<f64, LocalizationError> {
        TriadUncertainty::new(self.stations, self.station_covs, self.sigma_m)
            .and_then(|t| solvability_exact(&t, &self.receiver))
    }

    /// The check of `out`'s triad at `truth`: the stations and covariances of the step's
    /// ranges of its three robots and the largest of their range sigmas; `None` without a
    /// triad or a range of each of its robots.
    pub fn at_step(out: &MrlStepOutput, truth: &Vector3<f64>) -> Option<Self> {
        let triad = out.triad.as_ref()?;
        let [Some(a), Some(b), Some(c)] = triad.robots.map(|id| out.range_of(id)) else {
            return None;
        };
        Some(Self {
            stations: [a.station, b.station, c.station],
            station_covs: [a.station_cov, b.station_cov, c.station_cov],
            sigma_m: a.sigma_m.max(b.sigma_m).max(c.sigma_m),
            receiver: *truth,
        })
    }

    /// A fingerprint of the check with `threshold`, so that a recorded result can stand in
    /// for [`SolvabilityCheck::is_solvable`] where the inputs are the same bit for bit:
    /// [`Fnv1a`] over the bits of the stations, their covariances (row-major), the range
    /// sigma, the receiver and the threshold.
    pub fn fingerprint(&self, threshold: f64) -> u64 {
        let mut h = Fnv1a::new();
        for (p, c) in self.stations.iter().zip(&self.station_covs) {
            h.values(p.iter().copied());
            h.values(c.transpose().iter().copied());
        }
        h.values([self.sigma_m]);
        h.values(self.receiver.iter().copied());
        h.values([threshold]);
        h.finish()
    }
}

/// A step's solvability check as the metrics evaluated it: the fingerprint of its inputs
/// ([`SolvabilityCheck::fingerprint`], so that a replay with the same inputs can take the
/// result instead of recomputing it) and whether the step counted as solvable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SolvabilityVerdict {
    /// FNV-1a of the check's inputs and threshold.
    pub fingerprint: u64,
    /// Whether the step counted as solvable.
    pub solvable: bool,
}

/// FNV-1a (64 bit, offset basis `0xcbf29ce484222325`, prime `0x100000001b3`) over 64-bit
/// words: the fingerprints of the recordings (`sim::record::beliefs_fnv1a`,
/// [`SolvabilityCheck::fingerprint`]).
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a(u64);

impl Fnv1a {
    /// The empty hash.
    pub const fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    /// Hashes one word.
    pub fn word(&mut self, w: u64) {
        self.0 ^= w;
        self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
    }

    /// Hashes each value's IEEE-754 bits as a word.
    pub fn values(&mut self, values: impl IntoIterator<Item = f64>) {
        for v in values {
            self.word(v.to_bits());
        }
    }

    /// The hash.
    pub fn finish(self) -> u64 {
        self.0
    }
}

impl Default for Fnv1a {
    fn default() -> Self {
        Self::new()
    }
}

/// Thresholds, the process model of the bound and the triad order the switches are
/// judged against.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsConfig {
    /// See [`TRACKED_THRESHOLD_M`].
    pub tracked_threshold_m: f64,
    /// See [`LOST_AFTER_S`].
    pub lost_after_s: f64,
    /// See [`SOLVABLE_THRESHOLD`].
    pub solvable_threshold: f64,
    /// The estimators' process model (Eq. 5.1-5.5, 10.7), for the bound.
    pub process: VelocityModel,
    /// The DOP-threshold policy's `order` (Table 9.1 numbers), against which
    /// [`TriadOrderSummary`] counts the switches; `None` for a policy without one.
    pub triad_order: Option<Vec<usize>>,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self {
            tracked_threshold_m: TRACKED_THRESHOLD_M,
            lost_after_s: LOST_AFTER_S,
            solvable_threshold: SOLVABLE_THRESHOLD,
            process: VelocityModel::default(),
            triad_order: None,
        }
    }
}

impl MetricsConfig {
    /// The defaults with the process model and the triad order of `node`.
    pub fn for_node(node: &MrlConfig) -> Self {
        Self {
            process: node.process,
            triad_order: match &node.triad {
                TriadPolicy::DopThreshold { order, .. } => Some(order.clone()),
                _ => None,
            },
            ..Self::default()
        }
    }
}

/// A quantity per axis and in 3D, m. Non-finite values (no data) serialise as
/// JSON `null` (serde_json's handling of NaN).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Axes {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// 3D: for a root mean square, `sqrt(x² + y² + z²)` of the per-axis values; for a
    /// maximum, the largest 3D norm.
    pub xyz: f64,
}

impl Axes {
    /// Square roots of mean squares `sum / count` per axis and of their sum;
    /// NaN when `count` is 0.
    fn rms(sum_sq: &Vector3<f64>, count: u64) -> Self {
        if count == 0 {
            return Self {
                x: f64::NAN,
                y: f64::NAN,
                z: f64::NAN,
                xyz: f64::NAN,
            };
        }
        let m = sum_sq / count as f64;
        Self {
            x: m.x.sqrt(),
            y: m.y.sqrt(),
            z: m.z.sqrt(),
            xyz: (m.x + m.y + m.z).sqrt(),
        }
    }
}

/// Error statistics of one estimator over the MRL steps of a run.
///
/// Definitions (every observed step counts, one sample per step):
/// * `rmse_m`: root mean square of the error `estimate - truth` per axis, and
///   `sqrt(mean |e|²)` in 3D, over the steps with an estimate;
/// * `max_error_m`: largest `|e|` over those steps;
/// * `tracked_fraction`: steps with `|e| <= threshold` over all observed
///   steps (a step without an estimate, before initialisation, is not
///   tracked);
/// * `lost_at_s`: the start of the first stretch of consecutive steps with
///   `|e| > threshold` (or no estimate) that lasts at least `lost_after_s`,
///   i.e. the time `t_0` of its first step, once a step at `t >= t_0 +
///   lost_after_s` is still in the stretch; `None` if no stretch lasts that
///   long. Times are the step times in s (sim clock);
/// * `max_error_before_lost_m`: largest `|e_x|`, `|e_y|`, `|e_z|` and `|e|` over the
///   steps with an estimate before the first lost stretch begins (over all of them when the
///   run is never lost): the errors "in the tracked regions" (Sec. 10.3);
/// * `nees_mean`: mean over the steps with an estimate of
///   `e^T Σ_p^{-1} e` (3 for a consistent estimator); steps whose covariance
///   is not positive definite are left out.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorStats {
    threshold_m: f64,
    lost_after_ns: i64,
    steps: u64,
    estimated: u64,
    sum_sq: Vector3<f64>,
    max_m: f64,
    tracked: u64,
    above_since_ns: Option<i64>,
    lost_at_ns: Option<i64>,
    /// Maxima over the steps before the current stretch above the threshold.
    before_stretch: MaxAbs,
    /// Maxima over the current stretch above the threshold (before the loss).
    in_stretch: MaxAbs,
    nees_sum: f64,
    nees_count: u64,
}

impl ErrorStats {
    /// Empty statistics with a tracked threshold (m) and a lost duration (s).
    pub fn new(tracked_threshold_m: f64, lost_after_s: f64) -> Self {
        Self {
            threshold_m: tracked_threshold_m,
            lost_after_ns: ns_from_s(lost_after_s),
            steps: 0,
            estimated: 0,
            sum_sq: Vector3::zeros(),
            max_m: 0.0,
            tracked: 0,
            above_since_ns: None,
            lost_at_ns: None,
            before_stretch: MaxAbs::EMPTY,
            in_stretch: MaxAbs::EMPTY,
            nees_sum: 0.0,
            nees_count: 0,
        }
    }

    /// One step at `t_ns` (non-decreasing) with the position error (`None`:
    /// no estimate) and its NEES (`None`: not available).
    pub fn observe(&mut self, t_ns: i64, error: Option<Vector3<f64>>, nees: Option<f64>) {
        self.steps += 1;
        let norm = error.map(|e| e.norm());
        if let Some(e) = error {
            self.estimated += 1;
            self.sum_sq += e.component_mul(&e);
            // A non-finite error makes the maximum NaN for good (`f64::max` would skip it, and a
            // NaN estimate would pass a `max_error_m <= bound` check).
            let n = e.norm();
            if !self.max_m.is_nan() && (n.is_nan() || n > self.max_m) {
                self.max_m = n;
            }
        }
        if let Some(n) = nees.filter(|n| n.is_finite()) {
            self.nees_sum += n;
            self.nees_count += 1;
        }
        let tracked = norm.is_some_and(|n| n <= self.threshold_m);
        if tracked {
            self.tracked += 1;
            self.above_since_ns = None;
        } else {
            let since = *self.above_since_ns.get_or_insert(t_ns);
            if self.lost_at_ns.is_none() && t_ns - since >= self.lost_after_ns {
                self.lost_at_ns = Some(since);
            }
        }
        // A stretch above the threshold is before the loss once a tracked step ends it; the
        // stretch that becomes the loss is not.
        if self.lost_at_ns.is_none()
            && let Some(e) = error
        {
            if tracked {
                self.before_stretch = self.before_stretch.merged(self.in_stretch);
                self.in_stretch = MaxAbs::EMPTY;
                self.before_stretch.observe(&e);
            } else {
                self.in_stretch.observe(&e);
            }
        }
    }

    /// Observed steps.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// RMSE per axis and 3D (NaN without an estimate).
    pub fn rmse(&self) -> Axes {
        Axes::rms(&self.sum_sq, self.estimated)
    }

    /// Largest 3D error, m (NaN without an estimate).
    pub fn max_error_m(&self) -> f64 {
        if self.estimated == 0 { f64::NAN } else { self.max_m }
    }

    /// Largest absolute error per axis and largest 3D error before the first lost stretch, m
    /// (NaN without an estimate before it).
    pub fn max_error_before_lost(&self) -> Axes {
        let m = if self.lost_at_ns.is_some() {
            self.before_stretch
        } else {
            self.before_stretch.merged(self.in_stretch)
        };
        m.axes()
    }

    /// Tracked steps over observed steps (NaN without steps).
    pub fn tracked_fraction(&self) -> f64 {
        if self.steps == 0 {
            f64::NAN
        } else {
            self.tracked as f64 / self.steps as f64
        }
    }

    /// Start of the first lost stretch, s.
    pub fn lost_at_s(&self) -> Option<f64> {
        self.lost_at_ns.map(s_from_ns)
    }

    /// Mean NEES.
    pub fn nees_mean(&self) -> Option<f64> {
        (self.nees_count > 0).then(|| self.nees_sum / self.nees_count as f64)
    }
}

/// Running maxima of `|e_x|`, `|e_y|`, `|e_z|` and `|e|`; a NaN makes its maximum NaN for good
/// (as [`ErrorStats::max_error_m`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct MaxAbs {
    /// x, y, z, 3D.
    max_m: [f64; 4],
    /// Whether any error was observed.
    any: bool,
}

impl MaxAbs {
    const EMPTY: Self = Self {
        max_m: [0.0; 4],
        any: false,
    };

    fn observe(&mut self, e: &Vector3<f64>) {
        let values = [e.x.abs(), e.y.abs(), e.z.abs(), e.norm()];
        self.merge_values(values);
        self.any = true;
    }

    fn merge_values(&mut self, values: [f64; 4]) {
        for (m, v) in self.max_m.iter_mut().zip(values) {
            if !m.is_nan() && (v.is_nan() || v > *m) {
                *m = v;
            }
        }
    }

    fn merged(mut self, other: Self) -> Self {
        if other.any {
            self.merge_values(other.max_m);
            self.any = true;
        }
        self
    }

    /// The maxima as [`Axes`] (NaN when nothing was observed).
    fn axes(&self) -> Axes {
        let [x, y, z, xyz] = if self.any { self.max_m } else { [f64::NAN; 4] };
        Axes { x, y, z, xyz }
    }
}

/// The posterior Cramér-Rao bound (PCRB, Tichavský et al. 1998) of the
/// quadrotor position, in information form, evaluated at the true positions.
///
/// Under the estimators' process model the position evolves as
/// `p_k = p_{k-1} + u dt + ε`, `ε ~ N(0, Q)`, `Q` the position block of
/// `R_t` for the step (Eq. 5.1, 10.7): the velocity state is replaced by the
/// command (Eq. 5.4), so it carries no information about the position and the
/// position block alone is exact (`F = I`). Per step:
///
/// `J_k = (Q + J_{k-1}^{-1})^{-1} + Σ_i H_i^T H_i / var_i`,
///
/// over the ranges that step delivered, `H_i` the unit line of sight from the
/// station to the true position and `var_i = σ_l² + H_i Σ_pi H_i^T`. The
/// recursion starts at the estimators' initial state, `J_0 = Σ_0^{-1}`, and
/// the bound is `J_k^{-1}`. Station errors are treated as independent per
/// range (they are slowly varying biases in a run, so this is not a strict
/// bound then).
///
/// Approximations: "at the true positions" holds for the target; `H_i` takes
/// the node's estimated station positions, `σ_l` the camera's sigma at the
/// measured range, and `Σ_0` the first fix's `Q_t`. Each range enters at its
/// own time within the step ([`PositionCrlb::advance`]): adding a step's ranges
/// after its whole `Q` would understate the bound; the receiver is taken at the
/// step's true position. And it is the bound for a target
/// moving as the process model says (the `sigma_R` random walk); the shipped
/// quadrotors follow their commands more closely, so the estimators can beat it.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionCrlb {
    process: ProcessNoise,
    info: Option<Matrix3<f64>>,
    sum_diag: Vector3<f64>,
    recorded: u64,
    /// Scratch of [`Self::advance`]: each fresh range's information, by its time in the step.
    order: Vec<RangeInfo>,
}

/// The process noise a [`PositionCrlb`] assumes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ProcessNoise {
    /// The estimators' model: the position block of `R_t` (Eq. 10.7).
    Model(VelocityModel),
    /// A white position noise of this variance per second and axis, m²/s.
    Rate(Vector3<f64>),
}

/// What one range adds to a [`PositionCrlb`]: its time into the step, the unit line of sight
/// from the station to the receiver and the range's variance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeInfo {
    /// Time into the step, s.
    pub at_s: f64,
    /// Unit line of sight.
    pub line_of_sight: Vector3<f64>,
    /// `σ_l² + u^T Σ_p u`, m².
    pub variance_m2: f64,
}

impl PositionCrlb {
    /// Not yet started.
    pub fn new(process: VelocityModel) -> Self {
        Self::with_noise(ProcessNoise::Model(process))
    }

    /// Not yet started, for a target whose position is a white random walk of
    /// `variance_per_s` (m²/s per axis) about its commanded motion.
    pub fn with_noise_rate(variance_per_s: Vector3<f64>) -> Self {
        Self::with_noise(ProcessNoise::Rate(variance_per_s))
    }

    fn with_noise(process: ProcessNoise) -> Self {
        Self {
            process,
            info: None,
            sum_diag: Vector3::zeros(),
            recorded: 0,
            order: Vec::with_capacity(8),
        }
    }

    /// (Re)starts at the prior covariance `Σ_0`; stays unstarted if `Σ_0` is
    /// not invertible.
    pub fn start(&mut self, prior_cov: &Matrix3<f64>) {
        self.info = prior_cov
            .try_inverse()
            .filter(|j| j.iter().all(|v| v.is_finite()));
    }

    /// True once started.
    pub fn is_started(&self) -> bool {
        self.info.is_some()
    }

    /// The process step: `J <- (Q(dt) + J^{-1})^{-1}`.
    pub fn predict(&mut self, dt_s: f64) {
        if dt_s <= 0.0 {
            return;
        }
        let q = match &self.process {
            ProcessNoise::Model(model) => model.r_position(dt_s),
            ProcessNoise::Rate(rate) => Matrix3::from_diagonal(&(rate * dt_s)),
        };
        self.info = self
            .info
            .and_then(|j| j.try_inverse())
            .and_then(|p| (p + q).try_inverse());
    }

    /// Adds one range from `station` (covariance `station_cov`, range sigma
    /// `sigma_m`) to the receiver at `truth`. Ignored when the receiver sits on
    /// the station or the variance is not positive.
    pub fn add_range(
        &mut self,
        truth: &Vector3<f64>,
        station: &Vector3<f64>,
        station_cov: &Matrix3<f64>,
        sigma_m: f64,
    ) {
        if let Some((u, var)) = Self::range_information(truth, station, station_cov, sigma_m) {
            self.add_information(&u, var);
        }
    }

    /// The unit line of sight and the variance of a range from `station` to `truth`; `None`
    /// when the receiver sits on the station or the variance is not positive.
    pub fn range_information(
        truth: &Vector3<f64>,
        station: &Vector3<f64>,
        station_cov: &Matrix3<f64>,
        sigma_m: f64,
    ) -> Option<(Vector3<f64>, f64)> {
        let d = truth - station;
        let l = d.norm();
        if l.is_nan() || l <= 0.0 {
            return None;
        }
        let u = d / l;
        let var = sigma_m * sigma_m + u.dot(&(station_cov * u));
        (var > 0.0 && var.is_finite()).then_some((u, var))
    }

    fn add_information(&mut self, u: &Vector3<f64>, var: f64) {
        if let Some(j) = self.info.as_mut() {
            *j += u * u.transpose() / var;
        }
    }

    /// The information of the step's `fresh` ranges measured at `truth`, in the order
    /// [`Self::advance`] adds it (by time into the step, then as given), into `out`.
    pub fn step_information(dt_s: f64, truth: &Vector3<f64>, fresh: &[RangeUsed], out: &mut Vec<RangeInfo>) {
        out.clear();
        let mut order: Vec<(f64, usize)> = fresh
            .iter()
            .enumerate()
            .map(|(i, r)| ((dt_s - r.age_s).clamp(0.0, dt_s.max(0.0)), i))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (at_s, i) in order {
            let r = &fresh[i];
            let (line_of_sight, variance_m2) =
                Self::range_information(truth, &r.station, &r.station_cov, r.sigma_m)
                    .unwrap_or((Vector3::zeros(), 0.0));
            out.push(RangeInfo {
                at_s,
                line_of_sight,
                variance_m2,
            });
        }
    }

    /// One step of `dt_s` with ranges' information in time order ([`Self::step_information`]):
    /// the process steps to each range's time, the range is added, and the process steps on
    /// to the step's end.
    pub fn advance_with(&mut self, dt_s: f64, ranges: &[RangeInfo]) {
        let mut elapsed = 0.0;
        for r in ranges {
            self.predict(r.at_s - elapsed);
            elapsed = r.at_s;
            if r.variance_m2 > 0.0 {
                self.add_information(&r.line_of_sight, r.variance_m2);
            }
        }
        self.predict(dt_s - elapsed);
    }

    /// One MRL step of `dt_s` with the `fresh` ranges measured inside it: the process steps
    /// to each range's time (`dt_s` less its age; a range older than the step counts at the
    /// step's start), the range is added, and the process steps on to the step's end. Q is
    /// linear in the time step, so without ranges this is one [`Self::predict`] of `dt_s`.
    pub fn advance(&mut self, dt_s: f64, truth: &Vector3<f64>, fresh: &[RangeUsed]) {
        let mut order = std::mem::take(&mut self.order);
        Self::step_information(dt_s, truth, fresh, &mut order);
        self.advance_with(dt_s, &order);
        self.order = order;
    }

    /// The current bound `J^{-1}` on the position covariance.
    pub fn bound(&self) -> Option<Matrix3<f64>> {
        self.info.and_then(|j| j.try_inverse())
    }

    /// Adds the current bound's diagonal to the run's average.
    pub fn record(&mut self) {
        if let Some(p) = self.bound() {
            self.sum_diag += p.diagonal();
            self.recorded += 1;
        }
    }

    /// `sqrt(mean over recorded steps of diag(J^{-1}))` per axis, and
    /// `sqrt(mean trace(J^{-1}))` in 3D: the RMS of the per-step bounds on the
    /// standard deviations, comparable with [`ErrorStats::rmse`].
    pub fn rms(&self) -> Axes {
        Axes::rms(&self.sum_diag, self.recorded)
    }
}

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

/// A change of the chosen triad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TriadSwitch {
    /// Step time, s.
    pub t_s: f64,
    /// Table 9.1 number.
    pub number: usize,
    /// Robot ids (1-based, ascending).
    pub robots: [usize; 3],
}

/// How a run's triad switches follow the DOP-threshold policy's `order` (Sec. 9.1: "the
/// first available formation is f123, the second f234 and so on"; Sec. 9.2: "the formation
/// selected is repeated each time the UAV makes a turn").
///
/// The order is read cyclically, `order[0], order[1], ..., order[n-1], order[0], ...`;
/// `passed` is the length of the longest start of that sequence which the entries of
/// [`Summary::triads`] (the first choice included) contain in sequence, not necessarily
/// adjacent (taken greedily, which finds the longest), and `out_of_order` counts the other
/// entries (a skip, a step back, a triad not in `order`, a brief stray choice). So
/// `passed >= 3` on linear_five says the run went through f123, f234 and f345 in that order;
/// `passed + out_of_order` is the number of entries, and `out_of_order = 0` says it chose
/// nothing else.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct TriadOrderSummary {
    /// Triads of the cyclic order passed in sequence.
    pub passed: u64,
    /// Entries that are not part of that sequence.
    pub out_of_order: u64,
}

impl TriadOrderSummary {
    /// Counts `switches` against `order` (see the type's docs).
    pub fn of(switches: &[TriadSwitch], order: &[usize]) -> Self {
        let mut passed = 0;
        if !order.is_empty() {
            for s in switches {
                if s.number == order[passed as usize % order.len()] {
                    passed += 1;
                }
            }
        }
        Self {
            passed,
            out_of_order: switches.len() as u64 - passed,
        }
    }
}

/// How far the formation turned over the run: the direction of robot 1 -> robot 2 (true
/// positions, at every MRL step), whose perpendicular is the formation heading psi_C
/// (Sec. 8.3), followed continuously (unwrapped; successive steps must differ by less than
/// half a turn, which they do at 100 Hz).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FormationTurn {
    /// Signed turn from the first step to the last, deg (counter-clockwise positive).
    pub turned_deg: f64,
    /// Largest |turn| from the first step at any step, deg.
    pub max_abs_turned_deg: f64,
}

/// The accumulator of [`FormationTurn`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct TurnTracker {
    last_rad: Option<f64>,
    turned_rad: f64,
    max_abs_turned_rad: f64,
}

impl TurnTracker {
    fn observe(&mut self, angle_rad: f64) {
        if let Some(last) = self.last_rad {
            let step = robots::wrap_angle(angle_rad - last);
            self.turned_rad += step;
            self.max_abs_turned_rad = self.max_abs_turned_rad.max(self.turned_rad.abs());
        }
        self.last_rad = Some(angle_rad);
    }

    fn turn(&self) -> Option<FormationTurn> {
        self.last_rad.map(|_| FormationTurn {
            turned_deg: self.turned_rad.to_degrees(),
            max_abs_turned_deg: self.max_abs_turned_rad.to_degrees(),
        })
    }
}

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
    formation_turn: TurnTracker,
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

    /// One sample of the true positions of robots 1 and 2 (m), for [`FormationTurn`].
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

/// What the summary needs besides the metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// World name.
    pub world: String,
    /// World seed.
    pub seed: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
    /// The active estimator.
    pub active_estimator: EstimatorKind,
}

/// One estimator in the summary (see [`ErrorStats`] for the definitions).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EstimatorSummary {
    /// RMSE per axis and 3D, m.
    pub rmse_m: Axes,
    /// Largest 3D error, m.
    pub max_error_m: f64,
    /// Largest absolute error per axis and in 3D before the first lost stretch, m.
    pub max_error_before_lost_m: Axes,
    /// Share of steps with 3D error <= 0.5 m.
    pub tracked_fraction: f64,
    /// Start of the first 2 s stretch above 0.5 m, s.
    pub lost_at_s: Option<f64>,
    /// Mean NEES (3 when consistent).
    pub nees_mean: Option<f64>,
    /// `rmse_m.xyz / matched_crlb_rms_m.xyz`: about 1 or a little above for an efficient,
    /// well-tuned estimator (NaN, so null, without either).
    pub rmse_over_matched_crlb: f64,
    /// Steps with a fix update.
    pub fix_updates: u64,
    /// Steps with a range update.
    pub range_updates: u64,
    /// Updates rejected whole by the gate.
    pub gated_updates: u64,
    /// `rmse_m.xyz` over the bound's `crlb_rms_m.xyz` (null without either).
    pub rmse_over_crlb: f64,
}

/// One robot in the summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RobotSummary {
    /// Robot id (1-based).
    pub id: usize,
    /// RMS of its pose error samples, m.
    pub pose_rmse_m: Option<f64>,
}

/// The quadrotor in the summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct UavSummary {
    /// RMS distance from its reference point at each step (the path's time-indexed
    /// setpoint, so lagging along the path counts), m.
    pub path_rmse_m: Option<f64>,
}

/// The `summary.json` of a run without localisation (no quadrotor, fewer than three robots,
/// or `[localization] enabled = false`): the fields of [`Summary`] that apply to it, and
/// `localization: false`. The estimator, bound, fix, triad, solvability, quadrotor and MRL
/// step fields have nothing to describe and are absent.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlainSummary {
    /// World name.
    pub world: String,
    /// World seed.
    pub seed: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time, s.
    pub wall_time_s: f64,
    /// `sim_time_s / wall_time_s`.
    pub real_time_factor: f64,
    /// Always `false`: the run had no MRL node.
    pub localization: bool,
    /// The `--set KEY=VALUE` overrides the world was run with, as in [`Summary::overrides`].
    pub overrides: Vec<String>,
}

/// The run summary written as JSON at the end of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// World name.
    pub world: String,
    /// World seed.
    pub seed: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time, s.
    pub wall_time_s: f64,
    /// `sim_time_s / wall_time_s`.
    pub real_time_factor: f64,
    /// `"ekf"`, `"pf"` or `"range_ekf"`.
    pub active_estimator: String,
    /// Per estimator, sorted by name.
    pub estimators: BTreeMap<String, EstimatorSummary>,
    /// RMS of the position bound ([`PositionCrlb::rms`]), m.
    pub crlb_rms_m: Axes,
    /// The same bound with the process noise fitted to this run's own truth instead of the
    /// estimators' `sigma_R` ([`MatchedBound`]), m.
    pub matched_crlb_rms_m: Axes,
    /// That fitted noise: the standard deviation per axis of the truth's one-step motion
    /// about `u_t dt`, scaled to one second (`sqrt(Σ e² / Σ dt)`; `xyz` their root sum of
    /// squares), m/√s.
    pub fitted_process_noise_m_per_sqrt_s: Axes,
    /// Share of steps whose triad is solvable (>= 0.97) at the truth.
    pub solvable_fraction: f64,
    /// Failed fixes by kind.
    pub fix_failures: FixFailures,
    /// Triad switches.
    pub triads: Vec<TriadSwitch>,
    /// How the switches follow the DOP-threshold policy's order (absent for other policies).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub triad_order: Option<TriadOrderSummary>,
    /// How far the formation (robot 1 -> robot 2) turned (absent with fewer than two robots).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub formation_turn: Option<FormationTurn>,
    /// Robots, by id.
    pub robots: Vec<RobotSummary>,
    /// The quadrotor.
    pub uav: UavSummary,
    /// MRL steps observed.
    pub mrl_steps: u64,
    /// Time of the first MRL step with an estimate, s (null: never initialised).
    pub initialised_at_s: Option<f64>,
    /// Fixes computed.
    pub fixes: u64,
    /// The `--set KEY=VALUE` overrides the world was run with, in order (see
    /// `worlds::Override::as_arg`); empty for the world as written.
    pub overrides: Vec<String>,
}

impl Summary {
    /// The per-estimator table for the terminal (the active estimator marked
    /// with `*`, the bound as the last row).
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:<11} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8} {:>8} {:>7}",
            "estimator", "rmse_x", "rmse_y", "rmse_z", "rmse_3d", "max", "tracked", "lost_at", "nees"
        );
        for (name, e) in &self.estimators {
            let mark = if *name == self.active_estimator { "*" } else { "" };
            let lost = e.lost_at_s.map_or("-".to_string(), |t| format!("{t:.2}"));
            let nees = e.nees_mean.map_or("-".to_string(), |n| format!("{n:.2}"));
            let _ = writeln!(
                s,
                "{:<11} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>7.1}% {:>8} {:>7}",
                format!("{name}{mark}"),
                e.rmse_m.x,
                e.rmse_m.y,
                e.rmse_m.z,
                e.rmse_m.xyz,
                e.max_error_m,
                100.0 * e.tracked_fraction,
                lost,
                nees
            );
        }
        let c = &self.crlb_rms_m;
        let _ = writeln!(
            s,
            "{:<11} {:>7.3} {:>7.3} {:>7.3} {:>7.3}",
            "crlb", c.x, c.y, c.z, c.xyz
        );
        let f = &self.fix_failures;
        let _ = writeln!(
            s,
            "fixes {} (failed: collinear {}, no intersection {}, no real height {}, other {}), \
             solvable {:.1}%, {} triad switch(es), {:.1}x real time",
            self.fixes,
            f.collinear,
            f.no_intersection,
            f.no_real_height,
            f.other,
            100.0 * self.solvable_fraction,
            self.triads.len(),
            self.real_time_factor
        );
        s
    }

    /// Prints [`Summary::table`] to standard output.
    pub fn print_table(&self) {
        print!("{}", self.table());
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn axes_rms_is_nan_without_samples() {
        let a = Axes::rms(&Vector3::zeros(), 0);
        assert!(a.x.is_nan() && a.xyz.is_nan());
        let json = serde_json::to_string(&a).unwrap();
        assert_eq!(json, r#"{"x":null,"y":null,"z":null,"xyz":null}"#);
    }

    fn range_aged(age_s: f64, station: Vector3<f64>) -> RangeUsed {
        RangeUsed {
            robot: 1,
            t_ns: 0,
            age_s,
            range_m: 1.0,
            sigma_m: 0.05,
            range_used_m: 1.0,
            displacement_m: Vector3::zeros(),
            station,
            station_cov: Matrix3::identity() * 1e-4,
            fresh: true,
            in_fix: false,
        }
    }

    #[test]
    fn the_matched_bound_fits_the_truths_noise_and_replays_the_bound_with_it() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let sigma_per_sqrt_s = Vector3::new(0.02, 0.03, 0.01);
        let stations = [
            Vector3::new(0.0, 0.0, 0.3),
            Vector3::new(1.0, 0.0, 0.3),
            Vector3::new(0.5, 0.9, 0.3),
        ];
        let (dt_s, u) = (0.01, Vector3::new(0.1, 0.0, 0.0));
        let mut truth = Vector3::new(0.2, 0.1, 1.5);
        let prior = Matrix3::identity() * 0.01;
        let mut matched = MatchedBound::default();
        let mut steps = Vec::new();
        matched.start(&prior);
        matched.observe_motion(true, dt_s, &u, &truth);
        for k in 0..20_000 {
            for c in 0..3 {
                let n = Normal::new(0.0, sigma_per_sqrt_s[c] * dt_s.sqrt()).unwrap();
                truth[c] += u[c] * dt_s + n.sample(&mut rng);
            }
            let mut r = range_aged(0.004, stations[k % 3]);
            r.robot = k % 3 + 1;
            matched.step(dt_s, &truth, &[r]);
            matched.record();
            matched.observe_motion(true, dt_s, &u, &truth);
            steps.push((truth, r));
        }
        let fit = matched.fitted_noise();
        for (c, got) in [fit.x, fit.y, fit.z].into_iter().enumerate() {
            let want = sigma_per_sqrt_s[c];
            assert!(
                (got / want - 1.0).abs() < 0.02,
                "axis {c}: fitted {got} against {want}"
            );
        }
        let q = Vector3::new(fit.x * fit.x, fit.y * fit.y, fit.z * fit.z);
        let mut by_hand = PositionCrlb::with_noise_rate(q);
        by_hand.start(&prior);
        for (t, r) in &steps {
            by_hand.advance(dt_s, t, std::slice::from_ref(r));
            by_hand.record();
        }
        assert_eq!(matched.rms(), by_hand.rms());
        // A target that moves exactly as commanded: a zero fit, the static bound, which falls
        // as the ranges add up.
        let hover = Vector3::new(0.2, 0.1, 1.5);
        let still = |steps: usize| {
            let mut m = MatchedBound::default();
            m.start(&prior);
            for k in 0..steps {
                m.observe_motion(true, dt_s, &Vector3::zeros(), &hover);
                m.step(dt_s, &hover, &[range_aged(0.004, stations[k % 3])]);
                m.record();
            }
            (m.fitted_noise().xyz, m.rms().xyz)
        };
        let ((fit_30, rms_30), (fit_300, rms_300)) = (still(30), still(300));
        assert_eq!((fit_30, fit_300), (0.0, 0.0));
        assert!(
            rms_300.is_finite() && rms_300 < 0.8 * rms_30,
            "static bound {rms_300} after 300 steps, {rms_30} after 30"
        );
    }

    #[test]
    fn the_crlb_takes_each_range_at_its_own_time_in_the_step() {
        let truth = Vector3::new(0.2, 0.1, 1.5);
        let stations = [Vector3::new(0.0, 0.0, 0.3), Vector3::new(1.0, 0.0, 0.3)];
        let started = || {
            let mut c = PositionCrlb::new(VelocityModel::default());
            c.start(&(Matrix3::identity() * 0.01));
            c
        };
        // Ranges 5 ms and 2 ms old in a 10 ms step (given out of order): predict 5 ms, add the
        // older, predict 3 ms, add the newer, predict 2 ms.
        let fresh = [range_aged(0.002, stations[1]), range_aged(0.005, stations[0])];
        let mut advanced = started();
        advanced.advance(0.01, &truth, &fresh);
        let mut by_hand = started();
        by_hand.predict(0.005);
        by_hand.add_range(&truth, &stations[0], &fresh[1].station_cov, 0.05);
        by_hand.predict(0.003);
        by_hand.add_range(&truth, &stations[1], &fresh[0].station_cov, 0.05);
        by_hand.predict(0.002);
        let (a, h) = (advanced.bound().unwrap(), by_hand.bound().unwrap());
        assert!((a - h).amax() < 1e-15 * h.amax(), "{a} against {h}");
        // Adding both after the whole step's Q gives a smaller (looser) bound.
        let mut at_end = started();
        at_end.predict(0.01);
        for r in &fresh {
            at_end.add_range(&truth, &r.station, &r.station_cov, r.sigma_m);
        }
        assert!(at_end.bound().unwrap().trace() < h.trace() * (1.0 - 1e-6));
        // Without ranges it is one prediction of the step; a range older than the step counts
        // at its start.
        let (mut none, mut one) = (started(), started());
        none.advance(0.01, &truth, &[]);
        one.predict(0.01);
        assert_eq!(none.bound(), one.bound());
        let (mut old, mut first) = (started(), started());
        old.advance(0.01, &truth, &[range_aged(0.5, stations[0])]);
        first.add_range(&truth, &stations[0], &fresh[1].station_cov, 0.05);
        first.predict(0.01);
        assert_eq!(old.bound(), first.bound());
    }

    fn switches(numbers: &[usize]) -> Vec<TriadSwitch> {
        numbers
            .iter()
            .enumerate()
            .map(|(i, &number)| TriadSwitch {
                t_s: i as f64,
                number,
                robots: [1, 2, 3],
            })
            .collect()
    }

    #[test]
    fn triad_order_counts_the_order_passed_and_the_strays() {
        let order = [1, 7, 10, 2, 4];
        let count = |numbers: &[usize]| {
            let o = TriadOrderSummary::of(&switches(numbers), &order);
            (o.passed, o.out_of_order)
        };
        assert_eq!(count(&[1, 7, 10]), (3, 0));
        assert_eq!(count(&[]), (0, 0));
        // A stray choice before f123 (linear_five's start-up on some seeds) does not undo the
        // pass, but counts.
        assert_eq!(count(&[2, 1, 7, 10]), (3, 1));
        // Starting elsewhere than order[0], skipping f234, stepping back.
        assert_eq!(count(&[7, 10]), (0, 2));
        assert_eq!(count(&[1, 10]), (1, 1));
        assert_eq!(count(&[1, 7, 1, 7, 10]), (3, 2));
        // Cyclic: the last of the order is followed by the first.
        assert_eq!(count(&[1, 7, 10, 2, 4, 1, 7]), (7, 0));
    }

    #[test]
    fn formation_turn_unwraps_across_pi_and_keeps_the_largest() {
        let mut m = RunMetrics::new(MetricsConfig::default());
        let origin = Vector2::zeros();
        // From 170 deg through 180 to 210 deg (+40), then back to 190 deg.
        for deg in (170..=210).chain([190]) {
            let a = f64::from(deg).to_radians();
            m.observe_formation(&origin, &Vector2::new(a.cos(), a.sin()));
        }
        let turn = m.formation_turn.turn().unwrap();
        assert!(
            (turn.turned_deg - 20.0).abs() < 1e-9,
            "turned {} deg, expected 20",
            turn.turned_deg
        );
        assert!(
            (turn.max_abs_turned_deg - 40.0).abs() < 1e-9,
            "largest turn {} deg, expected 40",
            turn.max_abs_turned_deg
        );
        assert_eq!(
            RunMetrics::new(MetricsConfig::default()).formation_turn.turn(),
            None
        );
    }
}
