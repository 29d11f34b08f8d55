//! The extended Kalman filter of the MRL on trilateration fixes (Ch. 5.2,
//! Alg. 3).

use serde::Deserialize;

use crate::LocalizationError;
use crate::estimator::{
    GateConfig, InitialState, RangeMeasurement, StateMatrix, StateVector, UpdateReport, VelocityModel,
    trilaterate_triad,
};
use crate::gaussian_filter::{GaussianEstimator, GaussianFilter};
use crate::trilateration::TrilaterationConfig;

/// Configuration of the [`Ekf`] (thesis defaults).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EkfConfig {
    /// Process model and `σ_R` (Eq. 5.1-5.5, 10.7).
    pub process: VelocityModel,
    /// NIS gate on the fixes (3 dof).
    pub gate: GateConfig,
    /// Trilateration used by [`PositionEstimator::update_ranges`](crate::estimator::PositionEstimator::update_ranges).
    pub trilateration: TrilaterationConfig,
}

/// The EKF of Alg. 3 on the velocity model (Eq. 5.1-5.5) with fixes
/// `z_t = f_abc + δ_t` (Eq. 5.6), `H_t = [I 0]` (Eq. 5.8).
///
/// With this model both `g` and `h` are linear, so the EKF is an exact Kalman
/// filter. Differences from Alg. 3: the covariance update uses the Joseph form
/// (symmetric positive definite by construction) and a chi-square gate rejects
/// fixes whose NIS exceeds the configured quantile.
#[derive(Debug, Clone, PartialEq)]
pub struct Ekf {
    config: EkfConfig,
    filter: GaussianFilter,
}

impl Ekf {
    /// A filter starting at `initial`.
    pub fn new(config: EkfConfig, initial: &InitialState) -> Result<Self, LocalizationError> {
        Ok(Self {
            filter: GaussianFilter::new(&config.process, &config.gate, initial)?,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &EkfConfig {
        &self.config
    }

    /// The full state mean `x_t = [p, v]`, Eq. (5.3).
    pub fn state(&self) -> StateVector {
        self.filter.belief.x
    }

    /// The full 6x6 state covariance `Σ_t`.
    pub fn covariance(&self) -> StateMatrix {
        self.filter.belief.p
    }
}

impl GaussianEstimator for Ekf {
    const NAME: &'static str = "ekf";

    fn filter(&self) -> &GaussianFilter {
        &self.filter
    }

    fn parts(&mut self) -> (&VelocityModel, &mut GaussianFilter) {
        (&self.config.process, &mut self.filter)
    }

    /// The thesis' MRL path for one triad: exactly three ranges are
    /// trilaterated (Alg. 2) with their covariance `Q_t` (Eq. 6.1, from each
    /// range's `station_cov` and `range_var_m2`) and the fix updates the filter
    /// (Alg. 3). So this fails where trilateration fails (collinear stations,
    /// spheres that do not meet, no real height), which is what
    /// [`RangeEkf`](crate::range_ekf::RangeEkf) avoids.
    ///
    /// Errors: [`LocalizationError::TooFewStations`] for fewer than three
    /// ranges, [`LocalizationError::Unsupported`] for more (choosing the triad
    /// is the caller's job, Ch. 8), the trilateration's errors, and those of
    /// [`PositionEstimator::update_fix`](crate::estimator::PositionEstimator::update_fix).
    fn update_with_ranges(&mut self, ranges: &[RangeMeasurement]) -> Result<UpdateReport, LocalizationError> {
        let fix = trilaterate_triad(ranges, &self.config.trilateration)?;
        self.filter.update_fix(&fix.position, &fix.covariance)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use nalgebra::{Matrix3, Vector3};

    use super::*;
    use crate::estimator::PositionEstimator;
    use crate::estimator::test_support::start;

    #[test]
    fn predict_adds_position_noise_and_resets_velocity_block_as_eq_5_4() {
        let mut ekf = Ekf::new(EkfConfig::default(), &start()).unwrap();
        ekf.predict(&Vector3::new(1.0, 0.0, 0.0), 0.01).unwrap();
        let x = ekf.state();
        let p = ekf.covariance();
        assert!(
            (x[0] - 0.01).abs() < 1e-15 && (x[3] - 1.0).abs() < 1e-15,
            "x = {x:?}"
        );
        // Σ_pp = 0.01 + 0.0025, Σ_vv = R_vv = 0.0025, Σ_pv = 0.
        assert!((p[(0, 0)] - 0.0125).abs() < 1e-15, "{}", p[(0, 0)]);
        assert!((p[(3, 3)] - 0.0025).abs() < 1e-15, "{}", p[(3, 3)]);
        assert_eq!(p[(0, 3)], 0.0);
    }

    #[test]
    fn covariance_stays_symmetric_positive_definite_over_many_updates() {
        let mut ekf = Ekf::new(EkfConfig::default(), &start()).unwrap();
        // A strongly anisotropic, correlated Q_t (near-planar geometry).
        let q = Matrix3::new(1e-4, 0.9e-4, 0.0, 0.9e-4, 1e-4, 0.0, 0.0, 0.0, 4.0);
        for k in 0..10_000 {
            ekf.predict(&Vector3::zeros(), 0.01).unwrap();
            let z = Vector3::new(0.0, 0.0, 1.5 + 0.001 * ((k % 7) as f64));
            ekf.update_fix(&z, &q).unwrap();
        }
        let p = ekf.covariance();
        assert_eq!(p, p.transpose(), "covariance not symmetric");
        let eig = p.symmetric_eigenvalues();
        assert!(eig.min() > 0.0, "eigenvalues {eig:?}");
    }

    #[test]
    fn rejects_non_finite_and_indefinite_input_without_changing_state() {
        let mut ekf = Ekf::new(EkfConfig::default(), &start()).unwrap();
        let before = ekf.clone();
        let q = Matrix3::identity() * 0.01;
        assert!(matches!(
            ekf.update_fix(&Vector3::new(f64::NAN, 0.0, 0.0), &q),
            Err(LocalizationError::NonFinite { .. })
        ));
        assert!(matches!(
            ekf.update_fix(&Vector3::zeros(), &(-q)),
            Err(LocalizationError::NotPositiveDefinite { .. })
        ));
        assert!(ekf.predict(&Vector3::zeros(), -0.01).is_err());
        assert_eq!(ekf, before);
    }
}
