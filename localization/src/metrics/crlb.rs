//! The posterior Cramér-Rao bound of the quadrotor position.

use nalgebra::{Matrix3, Vector3};

use super::Axes;
use crate::estimator::VelocityModel;
use crate::mrl::RangeUsed;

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
    /// standard deviations, comparable with [`ErrorStats::rmse`](super::ErrorStats::rmse).
    pub fn rms(&self) -> Axes {
        Axes::rms(&self.sum_diag, self.recorded)
    }
}
