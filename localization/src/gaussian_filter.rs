//! The Gaussian filters' shared core (Alg. 3): the belief over the state of Eq. (5.3) with
//! its EKF operations, the belief with its gate, and the one implementation of
//! [`PositionEstimator`] for the EKF and the range EKF.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::LocalizationError;
use crate::estimator::{
    ChiSquareGate, Estimate, GateConfig, InitialState, PositionEstimator, ProcessStep, RangeMeasurement,
    StateMatrix, StateVector, UpdateReport, VelocityModel, check_fix_input, symmetrize3,
};

/// A Gaussian belief over the 6D state with the EKF operations of Alg. 3,
/// shared by the EKF and the range EKF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GaussianBelief {
    /// Mean `x_t`.
    pub x: StateVector,
    /// Covariance `Σ_t`.
    pub p: StateMatrix,
}

impl GaussianBelief {
    /// From an initial state (validated by the caller).
    pub fn from_initial(initial: &InitialState) -> Self {
        Self {
            x: initial.state(),
            p: initial.covariance(),
        }
    }

    /// Alg. 3 steps 2-3: `x̄ = g(u, x)`, `Σ̄ = G Σ G^T + R_t` with `G = A`
    /// (Eq. 5.7), written out for `A = [[I, 0], [0, 0]]` (Eq. 5.4): the
    /// position moves by `u dt` and the velocity becomes `u`; `G Σ G^T` keeps
    /// the position block of `Σ` and zeroes the rest, so `Σ̄` is that block
    /// plus `R_pp` beside `R_vv`. The same values as the 6x6 products (a test
    /// in `estimator`), without their 400-odd multiplications: the MRL predicts
    /// both Gaussian filters at 100 Hz.
    pub fn predict(&mut self, step: &ProcessStep) {
        let position = self.x.fixed_rows::<3>(0) + step.shift;
        self.x.fixed_rows_mut::<3>(0).copy_from(&position);
        self.x.fixed_rows_mut::<3>(3).copy_from(&step.velocity);
        let p_pp = symmetrize3(&(self.p.fixed_view::<3, 3>(0, 0) + step.r_position));
        self.p = StateMatrix::zeros();
        self.p.fixed_view_mut::<3, 3>(0, 0).copy_from(&p_pp);
        self.p.fixed_view_mut::<3, 3>(3, 3).copy_from(&step.r_velocity);
    }

    /// Alg. 3 steps 4-6 for a linearised measurement of dimension `M`:
    /// innovation `nu = z - h(x̄)`, Jacobian `h_t`, measurement covariance `q`.
    /// Gates on the NIS first (state untouched when rejected), then applies the
    /// gain and the Joseph form `(I-KH) Σ (I-KH)^T + K Q K^T`, which keeps `Σ`
    /// symmetric positive definite where the thesis' `(I-KH) Σ̄` (step 6) can
    /// lose it to rounding. Returns the NIS.
    pub fn update<const M: usize>(
        &mut self,
        nu: &SVector<f64, M>,
        h_t: &SMatrix<f64, M, 6>,
        q: &SMatrix<f64, M, M>,
        gate: &ChiSquareGate,
    ) -> Result<f64, LocalizationError> {
        let ph_t = self.p * h_t.transpose();
        let s = h_t * ph_t + q;
        let s = (s + s.transpose()) * 0.5;
        let chol = s.cholesky().ok_or(LocalizationError::NotPositiveDefinite {
            what: "innovation covariance S",
        })?;
        let nis = nu.dot(&chol.solve(nu));
        if !nis.is_finite() {
            return Err(LocalizationError::NonFinite { what: "NIS" });
        }
        gate.check(nis, M)?;
        // K = Σ̄ H^T S^{-1}  (S symmetric, so K^T = S^{-1} H Σ̄).
        let k = chol.solve(&ph_t.transpose()).transpose();
        let i_kh = StateMatrix::identity() - k * h_t;
        self.x += k * nu;
        let p = i_kh * self.p * i_kh.transpose() + k * q * k.transpose();
        self.p = (p + p.transpose()) * 0.5;
        Ok(nis)
    }

    /// The fix update of Alg. 3 with `H_t = [I 0]` (Eq. 5.8); `q` validated.
    pub fn update_fix(
        &mut self,
        z: &Vector3<f64>,
        q: &Matrix3<f64>,
        gate: &ChiSquareGate,
    ) -> Result<f64, LocalizationError> {
        let mut h_t = SMatrix::<f64, 3, 6>::zeros();
        h_t.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
        let nu = z - self.x.fixed_rows::<3>(0);
        self.update(&nu, &h_t, q, gate)
    }

    /// One scalar range update, `h(x) = |p - p_i|`, `H = [u^T 0]`.
    /// Returns `Ok(None)` when the estimate sits on the station (no gradient).
    pub fn update_range(
        &mut self,
        m: &RangeMeasurement,
        gate: &ChiSquareGate,
    ) -> Result<Option<f64>, LocalizationError> {
        let p = Vector3::new(self.x[0], self.x[1], self.x[2]);
        let Some((r, u)) = m.predict(&p) else {
            return Ok(None);
        };
        let mut h_t = SMatrix::<f64, 1, 6>::zeros();
        h_t[(0, 0)] = u.x;
        h_t[(0, 1)] = u.y;
        h_t[(0, 2)] = u.z;
        let nu = SVector::<f64, 1>::new(m.range_m - r);
        let q = SMatrix::<f64, 1, 1>::new(m.variance_along(&u));
        self.update(&nu, &h_t, &q, gate).map(Some)
    }

    /// The belief as an [`Estimate`].
    pub fn estimate(&self) -> Estimate {
        Estimate {
            position: Vector3::new(self.x[0], self.x[1], self.x[2]),
            velocity: Vector3::new(self.x[3], self.x[4], self.x[5]),
            position_cov: self.p.fixed_view::<3, 3>(0, 0).into_owned(),
            velocity_cov: self.p.fixed_view::<3, 3>(3, 3).into_owned(),
        }
    }
}

/// A [`GaussianBelief`] with its NIS gate: the construction, restart, prediction and fix update
/// (Alg. 3) that the EKF and the range EKF share.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GaussianFilter {
    /// The gate of every update.
    pub gate: ChiSquareGate,
    /// The belief.
    pub belief: GaussianBelief,
}

impl GaussianFilter {
    /// A filter starting at `initial`, after checking the process model and `initial`.
    pub fn new(
        process: &VelocityModel,
        gate: &GateConfig,
        initial: &InitialState,
    ) -> Result<Self, LocalizationError> {
        process.validate()?;
        initial.validate()?;
        Ok(Self {
            gate: ChiSquareGate::new(gate)?,
            belief: GaussianBelief::from_initial(initial),
        })
    }

    /// Restarts from `initial`.
    pub fn reset(&mut self, initial: &InitialState) -> Result<(), LocalizationError> {
        initial.validate()?;
        self.belief = GaussianBelief::from_initial(initial);
        Ok(())
    }

    /// Alg. 3 steps 2-3 on the process model `process`.
    pub fn predict(
        &mut self,
        process: &VelocityModel,
        u_velocity: &Vector3<f64>,
        dt_s: f64,
    ) -> Result<(), LocalizationError> {
        let step = process.step(u_velocity, dt_s)?;
        self.belief.predict(&step);
        Ok(())
    }

    /// Alg. 3 steps 4-6 (Joseph form) for the fix `z` of covariance `q_t`, gated with 3 dof.
    pub fn update_fix(
        &mut self,
        z: &Vector3<f64>,
        q_t: &Matrix3<f64>,
    ) -> Result<UpdateReport, LocalizationError> {
        let q = check_fix_input(z, q_t)?;
        let nis = self.belief.update_fix(z, &q, &self.gate)?;
        Ok(UpdateReport::single(nis, 3))
    }
}

/// What sets the EKF and the range EKF apart, both a [`GaussianFilter`]: their name, process
/// model and use of ranges. [`PositionEstimator`] is implemented once for both on top of it.
pub(crate) trait GaussianEstimator: Send {
    /// [`PositionEstimator::name`].
    const NAME: &'static str;

    /// The filter.
    fn filter(&self) -> &GaussianFilter;

    /// The process model of the predictions (Eq. 5.1-5.5, 10.7) and the filter, to update.
    fn parts(&mut self) -> (&VelocityModel, &mut GaussianFilter);

    /// [`PositionEstimator::update_ranges`].
    fn update_with_ranges(&mut self, ranges: &[RangeMeasurement]) -> Result<UpdateReport, LocalizationError>;
}

impl<T: GaussianEstimator> PositionEstimator for T {
    fn name(&self) -> &'static str {
        T::NAME
    }

    fn reset(&mut self, initial: &InitialState) -> Result<(), LocalizationError> {
        self.parts().1.reset(initial)
    }

    /// Alg. 3 steps 2-3.
    fn predict(&mut self, u_velocity: &Vector3<f64>, dt_s: f64) -> Result<(), LocalizationError> {
        let (process, filter) = self.parts();
        filter.predict(process, u_velocity, dt_s)
    }

    /// Alg. 3 steps 4-6 (Joseph form), gated with 3 dof (a fix is a linear measurement, the
    /// same for both filters).
    fn update_fix(
        &mut self,
        z: &Vector3<f64>,
        q_t: &Matrix3<f64>,
    ) -> Result<UpdateReport, LocalizationError> {
        self.parts().1.update_fix(z, q_t)
    }

    fn update_ranges(&mut self, ranges: &[RangeMeasurement]) -> Result<UpdateReport, LocalizationError> {
        self.update_with_ranges(ranges)
    }

    fn estimate(&self) -> Estimate {
        self.filter().belief.estimate()
    }
}
