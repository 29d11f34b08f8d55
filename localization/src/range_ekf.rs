//! A range-level EKF: the MRL state (Eq. 5.3) updated with each camera range
//! `l_iu` directly, one scalar update per range, instead of with a
//! trilateration fix. Not in the thesis; it works with 1, 2, 3 or 5 robots and
//! through geometry where trilateration (Ch. 3) fails.

use serde::Deserialize;

use crate::LocalizationError;
use crate::estimator::{
    ChiSquareGate, GateConfig, InitialState, RangeMeasurement, StateMatrix, StateVector, UpdateReport,
    VelocityModel,
};
use crate::gaussian_filter::{GaussianBelief, GaussianEstimator, GaussianFilter};

/// Configuration of the [`RangeEkf`] (thesis defaults for the process model).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RangeEkfConfig {
    /// Process model and `σ_R` (Eq. 5.1-5.5, 10.7).
    pub process: VelocityModel,
    /// NIS gate, applied to each range (1 dof) and to fixes (3 dof).
    pub gate: GateConfig,
}

/// EKF on the velocity model (Eq. 5.1-5.5, prediction as Alg. 3) whose
/// measurement is a single range: `h(x) = |p - p_i|`,
/// `H = [u^T 0]` with `u = (p - p_i)/|p - p_i|`, measurement variance
/// `σ_l² + u^T Σ_pi u` (the station's position error along the line of sight,
/// first order). Each range is one gated scalar update (Joseph form),
/// relinearised at the belief the previous range left.
///
/// The thesis trilaterates a triad first (Alg. 2) and filters the fix; that
/// needs exactly three stations that are not collinear and a receiver off
/// their base plane. Ranges carry the same information without those
/// conditions: with fewer than three stations the filter still converges along
/// the observed directions and the process model carries the rest.
///
/// Its linearisation costs it little consistency: where the thesis' formation sees a
/// quadrotor 1.2 m above it, the mean NEES (100 000 runs) is 3.024 against 3.017 for the same
/// filter on exactly linear ranges with the same errors, and 3.004 with the gate open: the
/// 99.9 % gate on each range, which also drops consistent ranges, costs more than the
/// linearisation (`tests/estimator_consistency.rs`).
#[derive(Debug, Clone, PartialEq)]
pub struct RangeEkf {
    config: RangeEkfConfig,
    filter: GaussianFilter,
}

impl RangeEkf {
    /// A filter starting at `initial`.
    pub fn new(config: RangeEkfConfig, initial: &InitialState) -> Result<Self, LocalizationError> {
        Ok(Self {
            filter: GaussianFilter::new(&config.process, &config.gate, initial)?,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &RangeEkfConfig {
        &self.config
    }

    /// The full state mean `[p, v]`.
    pub fn state(&self) -> StateVector {
        self.filter.belief.x
    }

    /// The full 6x6 state covariance.
    pub fn covariance(&self) -> StateMatrix {
        self.filter.belief.p
    }
}

impl GaussianEstimator for RangeEkf {
    const NAME: &'static str = "range_ekf";

    fn filter(&self) -> &GaussianFilter {
        &self.filter
    }

    fn parts(&mut self) -> (&VelocityModel, &mut GaussianFilter) {
        (&self.config.process, &mut self.filter)
    }

    /// One gated scalar update per range, in the given order. Ranges whose NIS
    /// exceeds the 1-dof threshold, or whose station coincides with the
    /// estimate, are skipped and counted in `rejected`; the report's `nis` sums
    /// the accepted ones (`dof` = accepted count).
    ///
    /// Errors (belief unchanged): [`LocalizationError::TooFewStations`] for an
    /// empty slice, the validation errors of [`RangeMeasurement::validate`], and
    /// [`LocalizationError::Gated`] (smallest NIS) when no range is accepted.
    fn update_with_ranges(&mut self, ranges: &[RangeMeasurement]) -> Result<UpdateReport, LocalizationError> {
        sequential_range_update(&mut self.filter.belief, ranges, &self.filter.gate)
    }
}

/// Sequential scalar range updates on a Gaussian belief (see
/// [`RangeEkf`]'s `update_ranges`); the belief changes only on success.
pub(crate) fn sequential_range_update(
    belief: &mut GaussianBelief,
    ranges: &[RangeMeasurement],
    gate: &ChiSquareGate,
) -> Result<UpdateReport, LocalizationError> {
    if ranges.is_empty() {
        return Err(LocalizationError::TooFewStations { needed: 1, got: 0 });
    }
    for m in ranges {
        m.validate()?;
    }
    let mut work = *belief;
    let mut report = UpdateReport {
        nis: 0.0,
        dof: 0,
        accepted: 0,
        rejected: 0,
        ess: None,
        recovered: false,
    };
    let mut smallest_gated: Option<(f64, f64)> = None;
    for m in ranges {
        match work.update_range(m, gate) {
            Ok(Some(nis)) => {
                report.nis += nis;
                report.dof += 1;
                report.accepted += 1;
            }
            Ok(None) => report.rejected += 1,
            Err(LocalizationError::Gated { nis, threshold }) => {
                report.rejected += 1;
                if smallest_gated.is_none_or(|(n, _)| nis < n) {
                    smallest_gated = Some((nis, threshold));
                }
            }
            Err(e) => return Err(e),
        }
    }
    if report.accepted == 0 {
        return Err(match smallest_gated {
            Some((nis, threshold)) => LocalizationError::Gated { nis, threshold },
            None => LocalizationError::IllConditioned {
                what: "distance from the estimate to every station",
                value: 0.0,
            },
        });
    }
    *belief = work;
    Ok(report)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use nalgebra::{Matrix3, Vector3};

    use super::*;
    use crate::ekf::{Ekf, EkfConfig};
    use crate::estimator::PositionEstimator;

    fn range_to(station: Vector3<f64>, truth: &Vector3<f64>) -> RangeMeasurement {
        RangeMeasurement {
            station,
            station_cov: Matrix3::identity() * 1e-4,
            range_m: (truth - station).norm(),
            range_var_m2: 0.0025,
        }
    }

    fn start(at: Vector3<f64>) -> InitialState {
        InitialState {
            position: at,
            velocity: Vector3::zeros(),
            position_cov: Matrix3::identity() * 0.09,
            velocity_cov: Matrix3::identity() * 0.0025,
        }
    }

    #[test]
    fn converges_with_collinear_stations_where_trilateration_fails() {
        // Three robots on a line: Alg. 2 rejects the triad (Eq. 3.12); the
        // range EKF still converges. The ranges fix x and the distance from
        // the line; the rotation about the line is unobservable and stays
        // where the prior put it (here y = 0, as the truth).
        let stations = [
            Vector3::new(-1.0, 0.0, 0.0),
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
        ];
        let truth = Vector3::new(0.3, 0.0, 1.5);
        let ranges: Vec<_> = stations.iter().map(|s| range_to(*s, &truth)).collect();
        let mut ekf = Ekf::new(EkfConfig::default(), &start(Vector3::new(0.0, 0.0, 1.2))).unwrap();
        assert!(matches!(
            ekf.update_ranges(&ranges),
            Err(LocalizationError::Collinear { .. })
        ));
        let mut rekf = RangeEkf::new(RangeEkfConfig::default(), &start(Vector3::new(0.0, 0.0, 1.2))).unwrap();
        for _ in 0..200 {
            rekf.predict(&Vector3::zeros(), 0.01).unwrap();
            rekf.update_ranges(&ranges).unwrap();
        }
        let err = (rekf.estimate().position - truth).norm();
        assert!(err < 0.05, "error {err} m after 200 noise-free range steps");
    }

    #[test]
    fn single_range_moves_estimate_only_along_line_of_sight() {
        let station = Vector3::zeros();
        let init = start(Vector3::new(0.0, 0.0, 1.0));
        let mut rekf = RangeEkf::new(RangeEkfConfig::default(), &init).unwrap();
        let m = RangeMeasurement {
            station,
            station_cov: Matrix3::zeros(),
            range_m: 1.3,
            range_var_m2: 0.0025,
        };
        let report = rekf.update_ranges(&[m]).unwrap();
        let p = rekf.estimate().position;
        // Isotropic prior: the update is along u = +z only. Gain 0.09/0.0925.
        let expected_z = 1.0 + 0.3 * 0.09 / 0.0925;
        assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12, "{p:?}");
        assert!(
            (p.z - expected_z).abs() < 1e-12,
            "z {} expected {expected_z}",
            p.z
        );
        assert_eq!((report.accepted, report.rejected, report.dof), (1, 0, 1));
        assert!((report.nis - 0.09 / 0.0925).abs() < 1e-12, "nis {}", report.nis);
    }

    #[test]
    fn gates_one_bad_range_and_uses_the_others() {
        let stations = [
            Vector3::new(0.5, 0.0, 0.0),
            Vector3::new(-0.25, 0.43, 0.0),
            Vector3::new(-0.25, -0.43, 0.0),
        ];
        let truth = Vector3::new(0.0, 0.0, 1.5);
        let mut init = start(truth);
        init.position_cov = Matrix3::identity() * 1e-4;
        let mut rekf = RangeEkf::new(RangeEkfConfig::default(), &init).unwrap();
        let mut ranges: Vec<_> = stations.iter().map(|s| range_to(*s, &truth)).collect();
        ranges[1].range_m += 10.0 * ranges[1].range_var_m2.sqrt();
        let report = rekf.update_ranges(&ranges).unwrap();
        assert_eq!((report.accepted, report.rejected), (2, 1), "{report:?}");
        let err = (rekf.estimate().position - truth).norm();
        assert!(err < 1e-9, "good ranges moved the estimate by {err}");
        // All bad: Gated, belief unchanged.
        let before = rekf.clone();
        for r in &mut ranges {
            r.range_m += 1.0;
        }
        assert!(matches!(
            rekf.update_ranges(&ranges),
            Err(LocalizationError::Gated { .. })
        ));
        assert_eq!(rekf, before);
        assert!(matches!(
            rekf.update_ranges(&[]),
            Err(LocalizationError::TooFewStations { needed: 1, got: 0 })
        ));
    }
}
