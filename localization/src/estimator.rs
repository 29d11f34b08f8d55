//! The common interface of the MRL position estimators (Ch. 5): the
//! [`PositionEstimator`] trait, the velocity process model (Eq. 5.1-5.5), the
//! chi-square (NIS) gate and the types the EKF, the particle filter and the
//! range-level EKF share.
//!
//! The estimated state is the thesis' Eq. (5.3), `x = [p, v]` with `p` the
//! quadrotor position and `v` its velocity (world frame, m and m/s). Two
//! measurements exist:
//!
//! * a trilateration fix `z_t` (Eq. 5.6, 3.16) with its covariance `Q_t`
//!   (Eq. 6.1), observed through `H_t = [I 0]` (Eq. 5.8). The thesis' Ch. 5
//!   (around Alg. 3) says the opposite, "Q_t is constant but R_t propagates
//!   from p_i and l_iu"; its Ch. 6 names the propagated covariance Q_t, which
//!   is the consistent reading: `Q_t` comes from Eq. 6.1 at every fix and
//!   `R_t` is the process noise of Eq. 10.7;
//! * individual camera ranges `l_iu` to stations `p_i` (Ch. 4.3), observed
//!   through `h(x) = |p - p_i|` ([`RangeMeasurement`]).
//!
//! Every estimator is usable as `Box<dyn PositionEstimator>`, so a simulator
//! can run the EKF, the particle filter and the range EKF side by side on the
//! same data. Randomness (the particle filter's) comes from a generator seeded
//! by the caller at construction, so a run is deterministic from its seed.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::Deserialize;
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::LocalizationError;
use crate::propagation::{Fix, StationCovariances, trilaterate_with_covariance};
use crate::trilateration::TrilaterationConfig;

/// The MRL state `x = [x, y, z, ẋ, ẏ, ż]^T`, Eq. (5.3).
pub type StateVector = SVector<f64, 6>;
/// A 6x6 matrix over the state (covariance `Σ`, process matrix `A`, ...).
pub type StateMatrix = SMatrix<f64, 6, 6>;

/// The velocity process model of Eq. (5.1)-(5.5) with its process noise
/// `R_t` (Eq. 10.7).
///
/// The thesis writes `x_t = A x_{t-1} + B u_t + ε_t` with
/// `A = [[I, 0], [0, 0]]` (Eq. 5.4), `B = [[I dt], [I]]` (Eq. 5.5) and the
/// input `u_t` the commanded velocity (Eq. 5.2). So the position integrates the
/// *commanded* velocity, `p_t = p_{t-1} + u_t dt`, and the velocity state is
/// replaced by the command, `v_t = u_t`: the previous velocity estimate does not
/// enter the prediction and a position measurement never changes the velocity
/// estimate (there is no cross covariance between `p` and `v` after a
/// prediction). The code implements exactly that model.
///
/// `ε_t ~ N(0, R_t)`, `R_t = diag(σ_R²)` with `σ_R = 0.05` for all six
/// components (Eq. 10.7). The thesis applies `R_t` once per MRL step (100 Hz)
/// and does not say how it depends on the step length. Here the position block
/// is scaled by `dt / reference_dt_s` (a random walk, so the filter behaves the
/// same whatever rate it is predicted at) and the velocity block is not (the
/// velocity noise is a one-step perturbation of `v_t = u_t`, it does not
/// accumulate). At `dt = reference_dt_s = 0.01 s` this is the thesis' `R_t`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VelocityModel {
    /// Process standard deviations `σ_R` of `[x, y, z, ẋ, ẏ, ż]` per reference
    /// step, Eq. (10.7): position in m, velocity in m/s.
    pub sigma_r: [f64; 6],
    /// The step length at which `sigma_r` holds, s (the thesis' MRL runs at
    /// 100 Hz).
    pub reference_dt_s: f64,
}

impl Default for VelocityModel {
    /// `σ_R = [0.05; 6]` (Eq. 10.7) at the 100 Hz MRL rate.
    fn default() -> Self {
        Self {
            sigma_r: [0.05; 6],
            reference_dt_s: 0.01,
        }
    }
}

impl VelocityModel {
    /// Checks that every sigma is finite and non-negative and the reference
    /// step is finite and positive.
    pub fn validate(&self) -> Result<(), LocalizationError> {
        for &s in &self.sigma_r {
            if !s.is_finite() || s < 0.0 {
                return Err(LocalizationError::InvalidParameter {
                    name: "sigma_r",
                    value: s,
                    reason: "must be finite and >= 0",
                });
            }
        }
        if !self.reference_dt_s.is_finite() || self.reference_dt_s <= 0.0 {
            return Err(LocalizationError::InvalidParameter {
                name: "reference_dt_s",
                value: self.reference_dt_s,
                reason: "must be finite and > 0",
            });
        }
        Ok(())
    }

    /// The process matrix `A`, Eq. (5.4); also the process Jacobian `G_t`,
    /// Eq. (5.7).
    pub fn a() -> StateMatrix {
        let mut a = StateMatrix::zeros();
        a.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
        a
    }

    /// The input matrix `B`, Eq. (5.5).
    pub fn b(dt_s: f64) -> SMatrix<f64, 6, 3> {
        let mut b = SMatrix::<f64, 6, 3>::zeros();
        b.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * dt_s));
        b.fixed_view_mut::<3, 3>(3, 0).fill_with_identity();
        b
    }

    /// The noise-free process model `g(u_t, x_{t-1}) = A x_{t-1} + B u_t`,
    /// Eq. (5.1).
    pub fn g(x: &StateVector, u_velocity: &Vector3<f64>, dt_s: f64) -> StateVector {
        Self::a() * x + Self::b(dt_s) * u_velocity
    }

    /// The position block of `R_t` for a step of `dt_s` seconds (see the type's
    /// doc for the `dt` scaling).
    pub fn r_position(&self, dt_s: f64) -> Matrix3<f64> {
        let scale = dt_s / self.reference_dt_s;
        Matrix3::from_diagonal(&Vector3::new(
            self.sigma_r[0] * self.sigma_r[0] * scale,
            self.sigma_r[1] * self.sigma_r[1] * scale,
            self.sigma_r[2] * self.sigma_r[2] * scale,
        ))
    }

    /// The velocity block of `R_t` (independent of `dt_s`).
    pub fn r_velocity(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::new(
            self.sigma_r[3] * self.sigma_r[3],
            self.sigma_r[4] * self.sigma_r[4],
            self.sigma_r[5] * self.sigma_r[5],
        ))
    }

    /// The process covariance `R_t` for a step of `dt_s` seconds, Eq. (5.1)
    /// and (10.7).
    pub fn r_t(&self, dt_s: f64) -> StateMatrix {
        let mut r = StateMatrix::zeros();
        r.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r_position(dt_s));
        r.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.r_velocity());
        r
    }

    /// The prediction with the commanded velocity `u_velocity` over `dt_s` seconds, Eq. (5.1),
    /// as every estimator applies it ([`ProcessStep`]). Errors for a non-finite command or a
    /// step that is negative or not finite.
    pub(crate) fn step(
        &self,
        u_velocity: &Vector3<f64>,
        dt_s: f64,
    ) -> Result<ProcessStep, LocalizationError> {
        check_predict_input(u_velocity, dt_s)?;
        Ok(ProcessStep {
            shift: u_velocity * dt_s,
            velocity: *u_velocity,
            r_position: self.r_position(dt_s),
            r_velocity: self.r_velocity(),
        })
    }
}

/// One prediction of the velocity process model, Eq. (5.1)-(5.5) with `R_t` of Eq. (10.7): the
/// position moves by `u_t dt` and its covariance grows by the position block of `R_t`; the
/// velocity becomes `u_t` with the velocity block of `R_t` as its covariance (Eq. 5.4: the
/// previous velocity does not enter).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ProcessStep {
    /// `u_t dt`, m (Eq. 5.5).
    pub shift: Vector3<f64>,
    /// `v_t = u_t`, m/s (Eq. 5.4).
    pub velocity: Vector3<f64>,
    /// The position block of `R_t` for the step, m².
    pub r_position: Matrix3<f64>,
    /// The velocity block of `R_t`, (m/s)².
    pub r_velocity: Matrix3<f64>,
}

/// Configuration of the Mahalanobis (NIS) gate.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GateConfig {
    /// Probability mass of the chi-square distribution inside the gate: a
    /// measurement whose NIS exceeds the `probability` quantile is rejected.
    /// `1.0` disables the gate. The thesis has no gate; 0.999 rejects one in a
    /// thousand consistent measurements.
    pub probability: f64,
}

impl Default for GateConfig {
    /// A 99.9 % gate.
    fn default() -> Self {
        Self { probability: 0.999 }
    }
}

/// Largest number of degrees of freedom whose gate threshold is precomputed.
pub const MAX_GATE_DOF: usize = 16;

/// A chi-square gate on the normalised innovation squared
/// `NIS = ν^T S^{-1} ν` (Bar-Shalom's validation gate). The thesis filters have
/// no outlier rejection; a single wrong camera range would pull the estimate
/// away, so all estimators here gate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChiSquareGate {
    probability: f64,
    thresholds: [f64; MAX_GATE_DOF],
}

impl ChiSquareGate {
    /// Precomputes the thresholds (statrs `ChiSquared::inverse_cdf`) for 1 to
    /// [`MAX_GATE_DOF`] degrees of freedom (others are computed when asked for). `probability` must lie in (0, 1];
    /// 1 gives infinite thresholds (no gating).
    pub fn new(config: &GateConfig) -> Result<Self, LocalizationError> {
        let p = config.probability;
        if p.is_nan() || p <= 0.0 || p > 1.0 {
            return Err(LocalizationError::InvalidParameter {
                name: "gate.probability",
                value: p,
                reason: "must lie in (0, 1]",
            });
        }
        let mut thresholds = [f64::INFINITY; MAX_GATE_DOF];
        if p < 1.0 {
            for (k, t) in thresholds.iter_mut().enumerate() {
                let chi2 =
                    ChiSquared::new((k + 1) as f64).map_err(|_| LocalizationError::InvalidParameter {
                        name: "gate dof",
                        value: (k + 1) as f64,
                        reason: "statrs rejected the chi-square dof",
                    })?;
                *t = chi2.inverse_cdf(p);
            }
        }
        Ok(Self {
            probability: p,
            thresholds,
        })
    }

    /// The configured probability.
    pub fn probability(&self) -> f64 {
        self.probability
    }

    /// The NIS threshold for `dof` degrees of freedom: precomputed for 1 to
    /// [`MAX_GATE_DOF`], computed here beyond (more ranges in one update than
    /// the formation of the thesis has); infinite for `dof` 0 or an open gate.
    pub fn threshold(&self, dof: usize) -> f64 {
        if (1..=MAX_GATE_DOF).contains(&dof) {
            self.thresholds[dof - 1]
        } else if dof == 0 || self.probability >= 1.0 {
            f64::INFINITY
        } else {
            ChiSquared::new(dof as f64).map_or(f64::INFINITY, |chi2| chi2.inverse_cdf(self.probability))
        }
    }

    /// `Ok(())` if `nis` lies inside the gate for `dof`, else
    /// [`LocalizationError::Gated`]. A NaN NIS is rejected.
    pub fn check(&self, nis: f64, dof: usize) -> Result<(), LocalizationError> {
        let threshold = self.threshold(dof);
        if nis <= threshold {
            Ok(())
        } else {
            Err(LocalizationError::Gated { nis, threshold })
        }
    }
}

/// One camera range `l_iu` (Ch. 4.3) from a station (a robot's camera) to the
/// quadrotor's tag, with the uncertainty of the station position.
///
/// Measurement model `h(x) = |p - p_i|`, variance
/// `σ_l² + u^T Σ_pi u` with `u = (p - p_i)/|p - p_i|` the line of sight: the
/// station's position error only matters along the line of sight (first order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeMeasurement {
    /// Station position `p_i` (the camera centre), world frame, m.
    pub station: Vector3<f64>,
    /// Covariance `Σ_pi` of the station position, m².
    pub station_cov: Matrix3<f64>,
    /// Measured range `l_iu`, m.
    pub range_m: f64,
    /// Variance `σ_l²` of the range itself, m².
    pub range_var_m2: f64,
}

impl RangeMeasurement {
    /// Checks finiteness and non-negative variances.
    pub fn validate(&self) -> Result<(), LocalizationError> {
        if !self.station.iter().all(|v| v.is_finite()) {
            return Err(LocalizationError::NonFinite {
                what: "range station",
            });
        }
        if !self.station_cov.iter().all(|v| v.is_finite()) {
            return Err(LocalizationError::NonFinite {
                what: "range station_cov",
            });
        }
        if !self.range_m.is_finite() {
            return Err(LocalizationError::NonFinite { what: "range_m" });
        }
        if !self.range_var_m2.is_finite() || self.range_var_m2 < 0.0 {
            return Err(LocalizationError::InvalidParameter {
                name: "range_var_m2",
                value: self.range_var_m2,
                reason: "must be finite and >= 0",
            });
        }
        Ok(())
    }

    /// Predicted range `|p - p_i|` and unit line of sight `u` from the station
    /// to `position`; `None` when `position` (nearly) coincides with the
    /// station, where `h` has no gradient.
    pub fn predict(&self, position: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let d = position - self.station;
        let r = d.norm();
        if r > 1e-9 { Some((r, d / r)) } else { None }
    }

    /// Total variance `σ_l² + u^T Σ_pi u` along the line of sight `u`.
    pub fn variance_along(&self, u: &Vector3<f64>) -> f64 {
        self.range_var_m2 + (u.transpose() * self.station_cov * u)[(0, 0)]
    }
}

/// The belief an estimator starts from: the same four values as the [`Estimate`] it reports,
/// so a reported belief restarts a filter as it is.
pub type InitialState = Estimate;

impl Estimate {
    /// Starts at a first fix `z` with its covariance `q_t`, at rest with the
    /// process model's velocity covariance (what the thesis' filters start from:
    /// the first trilateration).
    pub fn from_fix(z: &Vector3<f64>, q_t: &Matrix3<f64>, model: &VelocityModel) -> Self {
        Self {
            position: *z,
            velocity: Vector3::zeros(),
            position_cov: *q_t,
            velocity_cov: model.r_velocity(),
        }
    }

    /// Checks finiteness and that both covariances are symmetric positive
    /// semi-definite enough to be factored (positive definite position block;
    /// the velocity block may be zero).
    pub fn validate(&self) -> Result<(), LocalizationError> {
        if !self
            .position
            .iter()
            .chain(self.velocity.iter())
            .all(|v| v.is_finite())
        {
            return Err(LocalizationError::NonFinite {
                what: "initial state",
            });
        }
        if !self
            .position_cov
            .iter()
            .chain(self.velocity_cov.iter())
            .all(|v| v.is_finite())
        {
            return Err(LocalizationError::NonFinite {
                what: "initial covariance",
            });
        }
        if symmetrize3(&self.position_cov).cholesky().is_none() {
            return Err(LocalizationError::NotPositiveDefinite {
                what: "initial position covariance",
            });
        }
        Ok(())
    }

    /// The state vector `[p, v]`.
    pub fn state(&self) -> StateVector {
        let mut x = StateVector::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&self.position);
        x.fixed_rows_mut::<3>(3).copy_from(&self.velocity);
        x
    }

    /// The block-diagonal state covariance.
    pub fn covariance(&self) -> StateMatrix {
        let mut p = StateMatrix::zeros();
        p.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&symmetrize3(&self.position_cov));
        p.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&symmetrize3(&self.velocity_cov));
        p
    }
}

/// What an estimator believes after a step (and, as [`InitialState`], what it starts from).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Estimated position `p_u` (the MRL output `x_t`, Table 5.1), m.
    pub position: Vector3<f64>,
    /// Estimated velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Covariance of the position, m².
    pub position_cov: Matrix3<f64>,
    /// Covariance of the velocity, (m/s)².
    pub velocity_cov: Matrix3<f64>,
}

/// What one measurement update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateReport {
    /// Normalised innovation squared of the accepted measurements, summed over
    /// accepted ranges. The range EKF computes each range's NIS against the
    /// belief it updated (sequential updates), so its sum is chi-square with
    /// `dof` degrees of freedom for a consistent filter; the particle filter
    /// takes every range's NIS against the same predicted belief, so its terms
    /// are correlated through that prior: their mean is still `dof`, but the
    /// sum is not chi-square.
    pub nis: f64,
    /// Degrees of freedom of `nis`: 3 for a fix, the number of accepted ranges.
    pub dof: usize,
    /// Measurements used (1 for a fix).
    pub accepted: usize,
    /// Measurements rejected by the gate (or, for ranges, at a station).
    pub rejected: usize,
    /// Particle filter only: the effective sample size `(Σw)² / Σw²` of the
    /// importance weights before resampling, in (0, M].
    pub ess: Option<f64>,
    /// Particle filter only: the weights were degenerate (no particle was
    /// compatible with the measurement) and the particle set was reinitialised.
    pub recovered: bool,
}

impl UpdateReport {
    /// A report for one accepted measurement of `dof` dimensions.
    pub fn single(nis: f64, dof: usize) -> Self {
        Self {
            nis,
            dof,
            accepted: 1,
            rejected: 0,
            ess: None,
            recovered: false,
        }
    }
}

/// A position estimator of the MRL (Ch. 5): the EKF (Alg. 3), the particle
/// filter (Alg. 4) or the range-level EKF. Object safe, so a simulator can hold
/// `Box<dyn PositionEstimator>` and run them side by side.
///
/// A measurement rejected by the NIS gate returns
/// [`LocalizationError::Gated`] and leaves the belief as it was; invalid input
/// returns a typed error and leaves it unchanged too.
pub trait PositionEstimator: Send {
    /// A short name for logs and recordings ("ekf", "pf", "range_ekf").
    fn name(&self) -> &'static str;

    /// Restarts from `initial` (the particle filter redraws its particles and
    /// keeps its random stream going).
    fn reset(&mut self, initial: &InitialState) -> Result<(), LocalizationError>;

    /// Prediction with the commanded velocity `u_velocity` over `dt_s` seconds,
    /// Eq. (5.1) (Alg. 3 steps 2-3, Alg. 4 step 5).
    fn predict(&mut self, u_velocity: &Vector3<f64>, dt_s: f64) -> Result<(), LocalizationError>;

    /// Update with a trilateration fix `z` (Eq. 3.16) of covariance `q_t`
    /// (Eq. 6.1), `H_t = [I 0]` (Eq. 5.8).
    fn update_fix(&mut self, z: &Vector3<f64>, q_t: &Matrix3<f64>)
    -> Result<UpdateReport, LocalizationError>;

    /// Update with camera ranges from any number of stations. What each
    /// estimator does with them is documented on its implementation.
    fn update_ranges(&mut self, ranges: &[RangeMeasurement]) -> Result<UpdateReport, LocalizationError>;

    /// The current belief.
    fn estimate(&self) -> Estimate;

    /// Normalised estimation error squared of the position,
    /// `(p - p_true)^T Σ_p^{-1} (p - p_true)` (chi-square with 3 dof for a
    /// consistent estimator).
    fn nees(&self, truth_position: &Vector3<f64>) -> Result<f64, LocalizationError> {
        let est = self.estimate();
        mahalanobis2(&(est.position - truth_position), &est.position_cov)
    }
}

/// `e^T S^{-1} e` for a symmetric positive definite `s` (its symmetric part),
/// by the `L D L^T` factorisation written out for 3x3: `S = L D L^T` with
/// unit lower-triangular `L`, `L y = e`, and `e^T S^{-1} e = Σ y_i² / d_i`.
/// The same pivots as a Cholesky factorisation (`d_i` are the squares of its
/// diagonal), without its square roots and loops: the MRL takes this for every
/// estimator's NEES and gate at every step. A pivot that is not positive (or
/// NaN) is [`LocalizationError::NotPositiveDefinite`], as for Cholesky.
pub fn mahalanobis2(e: &Vector3<f64>, s: &Matrix3<f64>) -> Result<f64, LocalizationError> {
    let s = symmetrize3(s);
    let not_pd = LocalizationError::NotPositiveDefinite {
        what: "covariance in Mahalanobis distance",
    };
    let d0 = s[(0, 0)];
    if d0.is_nan() || d0 <= 0.0 {
        return Err(not_pd);
    }
    let (l10, l20) = (s[(1, 0)] / d0, s[(2, 0)] / d0);
    let d1 = s[(1, 1)] - s[(1, 0)] * l10;
    if d1.is_nan() || d1 <= 0.0 {
        return Err(not_pd);
    }
    let s21 = s[(2, 1)] - s[(2, 0)] * l10;
    let l21 = s21 / d1;
    let d2 = s[(2, 2)] - s[(2, 0)] * l20 - s21 * l21;
    if d2.is_nan() || d2 <= 0.0 {
        return Err(not_pd);
    }
    let y0 = e.x;
    let y1 = e.y - l10 * y0;
    let y2 = e.z - l20 * y0 - l21 * y1;
    Ok(y0 * y0 / d0 + y1 * y1 / d1 + y2 * y2 / d2)
}

/// `(m + m^T) / 2`.
pub fn symmetrize3(m: &Matrix3<f64>) -> Matrix3<f64> {
    (m + m.transpose()) * 0.5
}

/// `Ok` when every entry is finite.
pub(crate) fn ensure_finite<const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
    what: &'static str,
) -> Result<(), LocalizationError> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(LocalizationError::NonFinite { what })
    }
}

/// Validates the input of a prediction.
fn check_predict_input(u_velocity: &Vector3<f64>, dt_s: f64) -> Result<(), LocalizationError> {
    ensure_finite(u_velocity, "u_velocity")?;
    if !dt_s.is_finite() || dt_s < 0.0 {
        return Err(LocalizationError::InvalidParameter {
            name: "dt_s",
            value: dt_s,
            reason: "must be finite and >= 0",
        });
    }
    Ok(())
}

/// Validates a fix and its covariance; returns the symmetrised `Q_t`.
pub(crate) fn check_fix_input(
    z: &Vector3<f64>,
    q_t: &Matrix3<f64>,
) -> Result<Matrix3<f64>, LocalizationError> {
    ensure_finite(z, "fix z_t")?;
    ensure_finite(q_t, "fix covariance Q_t")?;
    let q = symmetrize3(q_t);
    if q.cholesky().is_none() {
        return Err(LocalizationError::NotPositiveDefinite {
            what: "fix covariance Q_t",
        });
    }
    Ok(q)
}

/// Trilaterates exactly three ranges into a fix `z_t` with covariance `Q_t`
/// (Alg. 2 and Eq. 6.1, via [`trilaterate_with_covariance`]):
/// the thesis' way from one triad's ranges to a filter measurement.
///
/// Errors: [`LocalizationError::TooFewStations`] for fewer than three ranges,
/// [`LocalizationError::Unsupported`] for more (triad selection, Ch. 8, is the
/// caller's), and the errors of the trilateration.
pub fn trilaterate_triad(
    ranges: &[RangeMeasurement],
    config: &TrilaterationConfig,
) -> Result<Fix, LocalizationError> {
    let [a, b, c] = match ranges {
        [a, b, c] => [a, b, c],
        _ if ranges.len() < 3 => {
            return Err(LocalizationError::TooFewStations {
                needed: 3,
                got: ranges.len(),
            });
        }
        _ => {
            return Err(LocalizationError::Unsupported {
                what: "trilaterating more than three ranges (choose a triad first, Ch. 8)",
            });
        }
    };
    for m in [a, b, c] {
        m.validate()?;
    }
    let stations = [a.station, b.station, c.station];
    let ranges_m = [a.range_m, b.range_m, c.range_m];
    let q = StationCovariances {
        stations: [a.station_cov, b.station_cov, c.station_cov],
        range_var_m2: [a.range_var_m2, b.range_var_m2, c.range_var_m2],
    };
    trilaterate_with_covariance(&stations, &ranges_m, &q, config)
}

/// What the estimators' unit tests share.
#[cfg(test)]
pub(crate) mod test_support {
    use nalgebra::{Matrix3, Vector3};

    use super::InitialState;

    /// At rest 1.5 m above the origin, with position and velocity standard deviations of
    /// 0.1 m and 0.05 m/s.
    pub(crate) fn start() -> InitialState {
        InitialState {
            position: Vector3::new(0.0, 0.0, 1.5),
            velocity: Vector3::zeros(),
            position_cov: Matrix3::identity() * 0.01,
            velocity_cov: Matrix3::identity() * 0.0025,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::gaussian_filter::GaussianBelief;

    /// A reproducible stream of uniform draws in [-0.5, 0.5).
    fn centred_uniforms(seed: u64) -> impl FnMut() -> f64 {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
        move || rng.random::<f64>() - 0.5
    }

    #[test]
    fn gate_thresholds_exist_beyond_the_precomputed_dof() {
        let gate = ChiSquareGate::new(&GateConfig { probability: 0.999 }).unwrap();
        for dof in [MAX_GATE_DOF + 1, 40] {
            let want = ChiSquared::new(dof as f64).unwrap().inverse_cdf(0.999);
            assert_eq!(gate.threshold(dof), want, "dof {dof}");
        }
        assert!(gate.threshold(MAX_GATE_DOF + 1) > gate.threshold(MAX_GATE_DOF));
        assert_eq!(gate.threshold(0), f64::INFINITY);
        let open = ChiSquareGate::new(&GateConfig { probability: 1.0 }).unwrap();
        assert_eq!(open.threshold(MAX_GATE_DOF + 1), f64::INFINITY);
    }

    #[test]
    fn mahalanobis2_matches_the_cholesky_solve_and_rejects_what_cholesky_rejects() {
        let mut next = centred_uniforms(0x9e37_79b9_7f4a_7c15);
        for _ in 0..200 {
            let l = Matrix3::from_fn(|_, _| next());
            let s = l * l.transpose() + Matrix3::identity() * 1e-3;
            let e = Vector3::new(next(), next(), next());
            let want = e.dot(&s.cholesky().unwrap().solve(&e));
            let got = mahalanobis2(&e, &s).unwrap();
            assert!((got - want).abs() <= 1e-9 * want.max(1.0), "{got} vs {want}");
        }
        let e = Vector3::new(1.0, 2.0, 3.0);
        for bad in [
            Matrix3::zeros(),
            Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0)),
            Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0), // indefinite
            Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, f64::NAN)),
        ] {
            assert!(bad.cholesky().is_none());
            assert!(matches!(
                mahalanobis2(&e, &bad),
                Err(LocalizationError::NotPositiveDefinite { .. })
            ));
        }
    }

    #[test]
    fn the_written_out_prediction_equals_the_matrix_products_of_eq_5_7() {
        let model = VelocityModel::default();
        let mut next = centred_uniforms(0x2545_f491_4f6c_dd1d);
        for _ in 0..50 {
            let x = StateVector::from_fn(|_, _| next());
            let l = StateMatrix::from_fn(|_, _| next());
            let p = l * l.transpose();
            let u = Vector3::new(next(), next(), next());
            let dt = 0.01 * (1.0 + next());
            let mut belief = GaussianBelief { x, p };
            belief.predict(&model.step(&u, dt).unwrap());
            let g = VelocityModel::a();
            let x_eq = VelocityModel::g(&x, &u, dt);
            let p_eq = g * p * g.transpose() + model.r_t(dt);
            let p_eq = (p_eq + p_eq.transpose()) * 0.5;
            assert_eq!(belief.x, x_eq);
            assert_eq!(belief.p, p_eq);
        }
    }

    #[test]
    fn process_model_integrates_commanded_velocity_and_replaces_velocity() {
        let x = StateVector::from_column_slice(&[1.0, 2.0, 3.0, 9.0, 9.0, 9.0]);
        let u = Vector3::new(0.5, -1.0, 0.25);
        let next = VelocityModel::g(&x, &u, 0.1);
        let expected = StateVector::from_column_slice(&[1.05, 1.9, 3.025, 0.5, -1.0, 0.25]);
        assert!(
            (next - expected).norm() < 1e-12,
            "g = {next:?}, expected {expected:?}"
        );
    }

    #[test]
    fn process_noise_is_thesis_sigma_r_at_reference_step_and_scales_position_with_dt() {
        let model = VelocityModel::default();
        let r = model.r_t(0.01);
        for k in 0..6 {
            assert!((r[(k, k)] - 0.0025).abs() < 1e-15, "R[{k}{k}] = {}", r[(k, k)]);
        }
        let r2 = model.r_t(0.02);
        assert!((r2[(0, 0)] - 0.005).abs() < 1e-15, "R_pp(2 dt) = {}", r2[(0, 0)]);
        assert!((r2[(3, 3)] - 0.0025).abs() < 1e-15, "R_vv(2 dt) = {}", r2[(3, 3)]);
    }

    #[test]
    fn gate_thresholds_match_chi_square_quantiles() {
        let gate = ChiSquareGate::new(&GateConfig::default()).unwrap();
        // Tabulated 99.9 % quantiles of chi-square(1) and chi-square(3).
        assert!((gate.threshold(1) - 10.828).abs() < 1e-3, "{}", gate.threshold(1));
        assert!((gate.threshold(3) - 16.266).abs() < 1e-3, "{}", gate.threshold(3));
        assert!(gate.check(16.0, 3).is_ok());
        assert!(matches!(
            gate.check(16.5, 3),
            Err(LocalizationError::Gated { .. })
        ));
        assert!(gate.check(f64::NAN, 3).is_err());
        let open = ChiSquareGate::new(&GateConfig { probability: 1.0 }).unwrap();
        assert!(open.check(1e300, 3).is_ok());
        assert!(ChiSquareGate::new(&GateConfig { probability: 0.0 }).is_err());
    }

    #[test]
    fn joseph_update_matches_closed_form_scalar_kalman_gain() {
        let model = VelocityModel::default();
        let init = InitialState {
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            position_cov: Matrix3::identity() * 0.04,
            velocity_cov: model.r_velocity(),
        };
        let mut b = GaussianBelief::from_initial(&init);
        let gate = ChiSquareGate::new(&GateConfig { probability: 1.0 }).unwrap();
        let z = Vector3::new(0.1, -0.2, 0.3);
        let q = Matrix3::identity() * 0.01;
        let nis = b.update_fix(&z, &q, &gate).unwrap();
        // Per axis: gain 0.04/0.05 = 0.8, posterior variance 0.04*0.01/0.05 = 0.008.
        let est = b.estimate();
        assert!((est.position - z * 0.8).norm() < 1e-12, "{:?}", est.position);
        assert!((est.position_cov[(0, 0)] - 0.008).abs() < 1e-12);
        assert!((nis - z.norm_squared() / 0.05).abs() < 1e-12, "nis {nis}");
    }
}
