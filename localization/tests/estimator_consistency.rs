//! Convergence, statistical consistency (NEES), gating and determinism of the
//! three MRL estimators (EKF, particle filter, range EKF) on a hovering and a
//! circling target seen by three stations with noisy ranges.
//!
//! Measurements are made the way the MRL makes them: each station's position
//! is known with error `Σ_pi`, each camera range has error `σ_l`, and the EKF
//! and the particle filter get the trilateration fix `z_t` with its
//! covariance `Q_t` (Alg. 2, Eq. 6.1) while the range EKF gets the ranges.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use localization::LocalizationError;
use localization::ekf::{Ekf, EkfConfig};
use localization::estimator::{
    GateConfig, InitialState, PositionEstimator, RangeMeasurement, VelocityModel, trilaterate_triad,
};
use localization::particle_filter::{ParticleFilter, ParticleFilterConfig, Refill};
use localization::propagation::Fix;
use localization::range_ekf::{RangeEkf, RangeEkfConfig};
use localization::trilateration::TrilaterationConfig;
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};
use statrs::distribution::{Binomial, ChiSquared, ContinuousCDF, DiscreteCDF};

/// MRL period, s (100 Hz).
const DT_S: f64 = 0.01;
/// Camera range standard deviation, m (Ch. 4.3: about 0.05 m).
const SIGMA_L_M: f64 = 0.05;
/// Station position standard deviation per axis, m.
const SIGMA_STATION_M: f64 = 0.01;
/// Monte Carlo runs of the NEES tests, seeds `0..SEEDS` (the range EKF's:
/// [`RANGE_EKF_SEEDS`]).
///
/// Measured with 1000 seeds from bases 0 / 1000 / 2000 (hover; the circle is within 0.02):
/// mean final NEES of the EKF 3.026 / 3.072 / 2.902, of the particle filter 3.090 / 3.140 /
/// 2.972, of the range EKF 3.252 / 2.935 / 2.954. With 200 seeds, bases 0-40000 give
/// 2.81-3.11 (EKF) and 2.82-3.55 (range EKF): a 95 % band over six tests fails one of them for
/// about one base in four even for consistent filters, hence 1000 seeds from 0 and
/// [`BAND_CONFIDENCE`].
const SEEDS: u64 = 1000;

/// Two-sided confidence of the NEES and NIS bands.
const BAND_CONFIDENCE: f64 = 0.99;

/// Monte Carlo runs of the range EKF's NEES tests, seeds `0..RANGE_EKF_SEEDS`: ten times
/// [`SEEDS`] (a run, data included, takes about 80 us), because its first 1000 seeds are a
/// one-in-a-hundred draw of range errors: the same errors fed to an exactly linear Kalman filter
/// ([`linear_ranges`]) give a mean NEES of 3.234 there, above the 1000-seed band's 3.203, so
/// no estimator could pass that band on them (the range EKF had 3.252 and a 10 % allowance).
/// Measured, hover (the circle is within 0.003): over seeds 0..10000 the range EKF 3.043, the
/// EKF 3.041 and the particle filter 3.108 on the same seeds (band [2.937, 3.063]); over
/// 0..100000 the range EKF 3.024 (s.e. 0.008), on linear ranges 3.017 (so 0.007 is the
/// linearisation), and with the gate open 3.004 and 2.997: the rest, about 0.02, is the
/// per-range gate, which drops 0.1 % of these consistent ranges and with them the
/// corrections they carried (the EKF's 3-dof gate, one test per fix, costs it 0.008). The
/// same after-effect, which [`mean_gated_nis_band`] ignores, puts the mean NIS over
/// 0..100000 at 0.9898 (0.9895 on linear ranges) against the gate-truncated expectation
/// 0.9883: 0.0015, about half the 10000-seed NIS band's half-width. With its station variance
/// dropped (`σ_l²` alone, 4 % too small) the range EKF has 3.110 over 0..10000 and fails;
/// over 0..1000 it had 3.325, which the 10 % allowance let through.
const RANGE_EKF_SEEDS: u64 = 10_000;

/// The formation of Ch. 10 (sides 0.98, 0.92, 0.95 m), centroid at the
/// origin, cameras 0.3 m above the floor.
fn stations() -> [Vector3<f64>; 3] {
    let (l12, l13, l23): (f64, f64, f64) = (0.98, 0.92, 0.95);
    let x3 = (l12 * l12 + l13 * l13 - l23 * l23) / (2.0 * l12);
    let y3 = (l13 * l13 - x3 * x3).sqrt();
    let p = [
        Vector3::new(0.0, 0.0, 0.3),
        Vector3::new(l12, 0.0, 0.3),
        Vector3::new(x3, y3, 0.3),
    ];
    let c = (p[0] + p[1] + p[2]) / 3.0;
    p.map(|s| s - Vector3::new(c.x, c.y, 0.0))
}

#[derive(Debug, Clone, Copy)]
enum Motion {
    /// Hovering at (0, 0, 1.5).
    Hover,
    /// A horizontal circle of radius 0.4 m at 0.5 rad/s around (0, 0, 1.5).
    Circle,
}

impl Motion {
    fn nominal(self, t_s: f64) -> Vector3<f64> {
        let c = Vector3::new(0.0, 0.0, 1.5);
        match self {
            Motion::Hover => c,
            Motion::Circle => c + Vector3::new(0.4 * (0.5 * t_s).cos(), 0.4 * (0.5 * t_s).sin(), 0.0),
        }
    }

    /// The commanded velocity over the step ending at `t_s` (the secant, so
    /// integrating it reproduces the path exactly).
    fn command(self, t_s: f64) -> Vector3<f64> {
        (self.nominal(t_s) - self.nominal(t_s - DT_S)) / DT_S
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Ekf,
    Pf,
    RangeEkf,
    /// The range EKF fed [`linear_ranges`]: an exactly linear Kalman filter.
    RangeEkfOnLinearRanges,
}

impl Kind {
    /// Updated with the ranges rather than with the fixes.
    fn takes_ranges(self) -> bool {
        matches!(self, Kind::RangeEkf | Kind::RangeEkfOnLinearRanges)
    }
}

struct Scenario {
    motion: Motion,
    /// Process model the filters assume; the truth also follows it when
    /// `truth_follows_model` (position random walk of `R_pp`).
    model: VelocityModel,
    truth_follows_model: bool,
    steps: usize,
    update_every: usize,
    /// Initial offset of the estimate from the truth (None: start at the
    /// first fix with its covariance).
    initial_offset: Option<Vector3<f64>>,
    /// How the EKF's and the PF's fixes are made.
    fixes: FixSource,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FixSource {
    /// Trilateration of the noisy ranges (Alg. 2) with its `Q_t` (Eq. 6.1).
    Trilaterated,
    /// The trilateration of the noisy ranges with `Q_t` evaluated at the
    /// truth instead of at the fix.
    TrilateratedTruthQ,
    /// `z_t ~ N(truth, Q_t)` with `Q_t` of the geometry at the truth: the
    /// measurement model the filters assume, without the trilateration's
    /// second-order bias (see `trilaterated_fixes_bias_the_height_low_...`).
    Gaussian,
}

#[derive(Debug, Default)]
struct Outcome {
    final_nees: f64,
    final_error_m: f64,
    /// Sum of squared errors of the estimate / of the raw fixes over the
    /// last third of the updates.
    late_sq_err_est: f64,
    late_sq_err_fix: f64,
    late_count: usize,
    gated: usize,
    updates: usize,
    trilateration_failures: usize,
    final_position: Vector3<f64>,
    final_error: Vector3<f64>,
    /// Sum of the accepted updates' NIS and of their degrees of freedom.
    nis_sum: f64,
    nis_dof: usize,
}

fn normal3(rng: &mut Xoshiro256PlusPlus, sigma: f64) -> Vector3<f64> {
    Vector3::new(
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
    ) * sigma
}

/// Noisy ranges from the three stations to `truth`, with the station
/// positions as the robots know them.
fn measure(rng: &mut Xoshiro256PlusPlus, truth: &Vector3<f64>) -> [RangeMeasurement; 3] {
    stations().map(|s| {
        let known = s + normal3(rng, SIGMA_STATION_M);
        let noise: f64 = StandardNormal.sample(rng);
        RangeMeasurement {
            station: known,
            station_cov: Matrix3::identity() * SIGMA_STATION_M.powi(2),
            range_m: (truth - s).norm() + SIGMA_L_M * noise,
            range_var_m2: SIGMA_L_M.powi(2),
        }
    })
}

/// How far [`linear_ranges`] moves each station back along its line of sight, m.
const FAR_M: f64 = 1.0e4;

/// `ranges` with each station moved [`FAR_M`] back along its true line of sight to `truth`
/// and the range lengthened to match, each keeping its realised error `range_m - |truth -
/// station|` (the range noise and the station error along the line of sight) and its
/// variances. From that far `|p - p_i|` is linear in `p` across the belief (its curvature
/// `|dp_perp|^2 / (2 FAR_M)` is 1e-7 m at 5 cm) with the true line of sight as its gradient,
/// wherever the estimate is: the range EKF on these ranges is a linear Kalman filter with the
/// covariances of the true geometry, fed the same errors.
fn linear_ranges(ranges: &[RangeMeasurement; 3], truth: &Vector3<f64>) -> [RangeMeasurement; 3] {
    let true_stations = stations();
    std::array::from_fn(|i| {
        let m = ranges[i];
        let line_of_sight = (truth - true_stations[i]).normalize();
        RangeMeasurement {
            station: truth - line_of_sight * FAR_M,
            range_m: FAR_M + m.range_m - (truth - m.station).norm(),
            ..m
        }
    })
}

fn fix(ranges: &[RangeMeasurement; 3]) -> Result<Fix, LocalizationError> {
    trilaterate_triad(ranges, &TrilaterationConfig::default())
}

/// `Q_t` of the formation's geometry at `truth` (exact ranges).
fn q_at(truth: &Vector3<f64>) -> Matrix3<f64> {
    let exact = stations().map(|s| RangeMeasurement {
        station: s,
        station_cov: Matrix3::identity() * SIGMA_STATION_M.powi(2),
        range_m: (truth - s).norm(),
        range_var_m2: SIGMA_L_M.powi(2),
    });
    fix(&exact).unwrap().covariance
}

/// A fix drawn from `N(truth, Q_t)`.
fn gaussian_fix(rng: &mut Xoshiro256PlusPlus, truth: &Vector3<f64>) -> Fix {
    let covariance = q_at(truth);
    let l = covariance.cholesky().unwrap().l();
    Fix {
        position: truth + l * normal3(rng, 1.0),
        covariance,
    }
}

fn make(kind: Kind, model: VelocityModel, initial: &InitialState, seed: u64) -> Box<dyn PositionEstimator> {
    match kind {
        Kind::Ekf => Box::new(
            Ekf::new(
                EkfConfig {
                    process: model,
                    ..Default::default()
                },
                initial,
            )
            .unwrap(),
        ),
        Kind::Pf => Box::new(
            ParticleFilter::new(
                ParticleFilterConfig {
                    process: model,
                    ..Default::default()
                },
                initial,
                seed ^ 0x5eed_0f9f,
            )
            .unwrap(),
        ),
        Kind::RangeEkf | Kind::RangeEkfOnLinearRanges => Box::new(
            RangeEkf::new(
                RangeEkfConfig {
                    process: model,
                    ..Default::default()
                },
                initial,
            )
            .unwrap(),
        ),
    }
}

fn run(kind: Kind, scenario: &Scenario, seed: u64) -> Outcome {
    run_with(scenario, seed, |model, init| make(kind, model, init, seed), kind)
}

fn run_with(
    scenario: &Scenario,
    seed: u64,
    build: impl FnOnce(VelocityModel, &InitialState) -> Box<dyn PositionEstimator>,
    kind: Kind,
) -> Outcome {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let walk = scenario.model.r_position(DT_S).cholesky().map(|c| c.l());
    let mut truth = scenario.motion.nominal(0.0);
    let first = match scenario.fixes {
        FixSource::Trilaterated | FixSource::TrilateratedTruthQ => fix(&measure(&mut rng, &truth)).unwrap(),
        FixSource::Gaussian => gaussian_fix(&mut rng, &truth),
    };
    let initial = match scenario.initial_offset {
        None => InitialState::from_fix(&first.position, &first.covariance, &scenario.model),
        Some(offset) => InitialState {
            position: truth + offset,
            velocity: Vector3::zeros(),
            position_cov: Matrix3::identity() * offset.norm_squared(),
            velocity_cov: scenario.model.r_velocity(),
        },
    };
    let mut est = build(scenario.model, &initial);
    let mut out = Outcome::default();
    let late_from = scenario.steps - scenario.steps / 3;
    for k in 1..=scenario.steps {
        let t = k as f64 * DT_S;
        let u = scenario.motion.command(t);
        truth += u * DT_S;
        if scenario.truth_follows_model
            && let Some(l) = walk
        {
            truth += l * normal3(&mut rng, 1.0);
        }
        est.predict(&u, DT_S).unwrap();
        if k % scenario.update_every != 0 {
            continue;
        }
        let ranges = measure(&mut rng, &truth);
        let z = match scenario.fixes {
            FixSource::Trilaterated => fix(&ranges),
            FixSource::Gaussian => Ok(gaussian_fix(&mut rng, &truth)),
            FixSource::TrilateratedTruthQ => fix(&ranges).map(|f| Fix {
                position: f.position,
                covariance: q_at(&truth),
            }),
        };
        let result = match kind {
            Kind::RangeEkf => est.update_ranges(&ranges),
            Kind::RangeEkfOnLinearRanges => est.update_ranges(&linear_ranges(&ranges, &truth)),
            _ => match &z {
                Ok(f) => est.update_fix(&f.position, &f.covariance),
                Err(_) => {
                    out.trilateration_failures += 1;
                    continue;
                }
            },
        };
        out.updates += 1;
        match result {
            Ok(report) => {
                out.gated += report.rejected;
                out.nis_sum += report.nis;
                out.nis_dof += report.dof;
            }
            Err(LocalizationError::Gated { .. }) => out.gated += 1,
            Err(e) => panic!("update failed: {e}"),
        }
        if k >= late_from
            && let Ok(f) = &z
        {
            out.late_sq_err_est += (est.estimate().position - truth).norm_squared();
            out.late_sq_err_fix += (f.position - truth).norm_squared();
            out.late_count += 1;
        }
    }
    out.final_nees = est.nees(&truth).unwrap();
    out.final_position = est.estimate().position;
    out.final_error = out.final_position - truth;
    out.final_error_m = out.final_error.norm();
    out
}

/// Two-sided [`BAND_CONFIDENCE`] band of the mean of `n` independent chi-square(`dof`)
/// variables: `n * mean` is chi-square(`n dof`).
fn mean_chi2_band(n: u64, dof: u64) -> (f64, f64) {
    let chi2 = ChiSquared::new((n * dof) as f64).unwrap();
    let tail = (1.0 - BAND_CONFIDENCE) / 2.0;
    (
        chi2.inverse_cdf(tail) / n as f64,
        chi2.inverse_cdf(1.0 - tail) / n as f64,
    )
}

/// Two-sided [`BAND_CONFIDENCE`] band of the mean of `n` independent NIS values of `dof`
/// degrees of freedom that passed the gate at `gate_probability`: chi-square(`dof`)
/// truncated at the gate's threshold `t` (the gated ones are not counted). Its moments are
/// `E[X | X <= t] = dof F_{dof+2}(t) / F_dof(t)` and `E[X^2 | X <= t] = dof (dof + 2)
/// F_{dof+4}(t) / F_dof(t)`; the band is the normal approximation (n is large).
fn mean_gated_nis_band(n: usize, dof: u64, gate_probability: f64) -> (f64, f64) {
    let f = |k: u64, x: f64| ChiSquared::new(k as f64).unwrap().cdf(x);
    let t = ChiSquared::new(dof as f64).unwrap().inverse_cdf(gate_probability);
    let k = dof as f64;
    let mean = k * f(dof + 2, t) / f(dof, t);
    let var = k * (k + 2.0) * f(dof + 4, t) / f(dof, t) - mean * mean;
    let z = statrs::distribution::Normal::standard().inverse_cdf(1.0 - (1.0 - BAND_CONFIDENCE) / 2.0);
    let half = z * (var / n as f64).sqrt();
    (mean - half, mean + half)
}

/// A scenario whose truth follows the filters' process model exactly, with a
/// position random walk of 5 mm per 10 ms (so the target stays near its
/// path), fixes at 20 Hz drawn from the model the filters assume (the range
/// EKF gets the noisy ranges, which its model matches to first order).
fn consistent(motion: Motion) -> Scenario {
    Scenario {
        motion,
        model: VelocityModel {
            sigma_r: [0.005, 0.005, 0.005, 0.05, 0.05, 0.05],
            ..Default::default()
        },
        truth_follows_model: true,
        steps: 300,
        update_every: 5,
        initial_offset: None,
        fixes: FixSource::Gaussian,
    }
}

/// The mean final NEES over [`SEEDS`] runs ([`RANGE_EKF_SEEDS`] for the range EKF) lies in
/// the chi-square band, and the mean NIS of every accepted update of those runs in the band
/// of the gated chi-square: a wrong innovation covariance fails the second even where the
/// NEES passes.
fn assert_nees_and_nis_in_bands(kind: Kind, motion: Motion) {
    let scenario = consistent(motion);
    let seeds = if kind.takes_ranges() {
        RANGE_EKF_SEEDS
    } else {
        SEEDS
    };
    let outcomes: Vec<_> = (0..seeds).map(|s| run(kind, &scenario, s)).collect();
    let mean = outcomes.iter().map(|o| o.final_nees).sum::<f64>() / seeds as f64;
    let (lo, hi) = mean_chi2_band(seeds, 3);
    let failures: usize = outcomes.iter().map(|o| o.trilateration_failures).sum();
    let gated: usize = outcomes.iter().map(|o| o.gated).sum();
    let updates: usize = outcomes.iter().map(|o| o.updates).sum();
    // A fix update's NIS has 3 dof; the range EKF's is the sum of one 1-dof NIS per range.
    let nis_dof_each: u64 = if kind.takes_ranges() { 1 } else { 3 };
    let nis_sum: f64 = outcomes.iter().map(|o| o.nis_sum).sum();
    let nis_samples = outcomes.iter().map(|o| o.nis_dof).sum::<usize>() / nis_dof_each as usize;
    let mean_nis = nis_sum / nis_samples as f64;
    let (nis_lo, nis_hi) = mean_gated_nis_band(nis_samples, nis_dof_each, GateConfig::default().probability);
    println!(
        "{kind:?} {motion:?}: mean NEES {mean:.3}, band [{lo:.3}, {hi:.3}]; mean NIS {mean_nis:.4} \
         ({nis_dof_each} dof, {nis_samples} values), band [{nis_lo:.4}, {nis_hi:.4}]; \
         {gated}/{updates} gated, {failures} trilateration failures"
    );
    assert!(
        (lo..=hi).contains(&mean),
        "{kind:?} {motion:?}: mean NEES over {seeds} seeds {mean:.3} outside [{lo:.3}, {hi:.3}]"
    );
    assert!(
        (nis_lo..=nis_hi).contains(&mean_nis),
        "{kind:?} {motion:?}: mean NIS {mean_nis:.4} outside [{nis_lo:.4}, {nis_hi:.4}]"
    );
}

#[test]
fn ekf_nees_and_nis_lie_in_chi_square_bands_hovering() {
    assert_nees_and_nis_in_bands(Kind::Ekf, Motion::Hover);
}

#[test]
fn ekf_nees_and_nis_lie_in_chi_square_bands_on_circle() {
    assert_nees_and_nis_in_bands(Kind::Ekf, Motion::Circle);
}

#[test]
fn pf_nees_and_nis_lie_in_chi_square_bands_hovering() {
    assert_nees_and_nis_in_bands(Kind::Pf, Motion::Hover);
}

#[test]
fn pf_nees_and_nis_lie_in_chi_square_bands_on_circle() {
    assert_nees_and_nis_in_bands(Kind::Pf, Motion::Circle);
}

#[test]
fn range_ekf_nees_and_nis_lie_in_chi_square_bands_hovering() {
    assert_nees_and_nis_in_bands(Kind::RangeEkf, Motion::Hover);
}

#[test]
fn range_ekf_nees_and_nis_lie_in_chi_square_bands_on_circle() {
    assert_nees_and_nis_in_bands(Kind::RangeEkf, Motion::Circle);
}

/// Largest mean NEES difference, seed by seed, between the range EKF and the same filter on
/// [`linear_ranges`]: 1 % of the 3 dof. Measured (hover / circle): +0.0086 / +0.0095 (s.e.
/// 0.0019) over 10000 seeds, +0.0067 / +0.0069 (s.e. 0.0006) over 100000; +0.076 with the
/// station variance dropped from the range EKF's measurement model.
const LINEARISATION_NEES_EXCESS: f64 = 0.03;

/// What the range EKF's linearisation of `|p - p_i|` (prediction and Jacobian at the
/// estimate, relinearised after each range) costs its consistency: on the same seeds and
/// range errors with the stations moved far back along the true lines of sight
/// ([`linear_ranges`]), the same filter is an exactly linear Kalman filter. That one's mean
/// NEES lies in the chi-square band (the scenario's ranges are what the model says; over the
/// first [`SEEDS`] alone it is 3.234, above that band's 3.203: see [`RANGE_EKF_SEEDS`]), and
/// the range EKF's NEES differs from it by less than [`LINEARISATION_NEES_EXCESS`] on average.
#[test]
fn range_ekf_nees_is_that_of_a_linear_filter_on_the_same_range_errors() {
    for motion in [Motion::Hover, Motion::Circle] {
        let scenario = consistent(motion);
        let (nonlinear, linear): (Vec<f64>, Vec<f64>) = (0..RANGE_EKF_SEEDS)
            .map(|s| {
                (
                    run(Kind::RangeEkf, &scenario, s).final_nees,
                    run(Kind::RangeEkfOnLinearRanges, &scenario, s).final_nees,
                )
            })
            .unzip();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let diff: Vec<f64> = nonlinear.iter().zip(&linear).map(|(a, b)| a - b).collect();
        let excess = mean(&diff);
        let n = diff.len() as f64;
        let se = (diff.iter().map(|d| (d - excess).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
        let (lo, hi) = mean_chi2_band(RANGE_EKF_SEEDS, 3);
        let linear_mean = mean(&linear);
        println!(
            "{motion:?}: mean NEES of the range EKF {:.4}, on linear ranges {linear_mean:.4} (band \
             [{lo:.3}, {hi:.3}]; first {SEEDS} seeds {:.3} and {:.3}); excess {excess:+.4} (s.e. {se:.4})",
            mean(&nonlinear),
            mean(&nonlinear[..SEEDS as usize]),
            mean(&linear[..SEEDS as usize]),
        );
        assert!(
            (lo..=hi).contains(&linear_mean),
            "{motion:?}: linear filter's mean NEES {linear_mean:.4} outside [{lo:.3}, {hi:.3}]"
        );
        assert!(
            excess.abs() < LINEARISATION_NEES_EXCESS,
            "{motion:?}: range EKF's NEES exceeds the linear filter's by {excess:.4} (s.e. {se:.4})"
        );
    }
}

/// Thesis defaults (σ_R = 0.05, 100 Hz fixes), a target exactly on its path,
/// the estimate started 0.52 m off: every estimator converges and then beats
/// the raw trilateration.
fn assert_converges_and_beats_trilateration(kind: Kind, motion: Motion) {
    let scenario = Scenario {
        motion,
        model: VelocityModel::default(),
        truth_follows_model: false,
        steps: 600,
        update_every: 1,
        initial_offset: Some(Vector3::new(0.3, -0.3, 0.3)),
        fixes: FixSource::Trilaterated,
    };
    let runs = 20;
    let (mut sq_est, mut sq_fix, mut n, mut final_sq) = (0.0, 0.0, 0, 0.0);
    for seed in 0..runs {
        let o = run(kind, &scenario, 1000 + seed);
        sq_est += o.late_sq_err_est;
        sq_fix += o.late_sq_err_fix;
        n += o.late_count;
        final_sq += o.final_error_m.powi(2);
    }
    let rms_est = (sq_est / n as f64).sqrt();
    let rms_fix = (sq_fix / n as f64).sqrt();
    let rms_final = (final_sq / runs as f64).sqrt();
    println!(
        "{kind:?} {motion:?}: RMS error {rms_est:.4} m vs trilateration {rms_fix:.4} m, \
         final RMS {rms_final:.4} m"
    );
    assert!(
        rms_est < 0.8 * rms_fix,
        "{kind:?} {motion:?}: filtered RMS {rms_est:.4} m not below 0.8 x fix RMS {rms_fix:.4} m"
    );
    assert!(
        rms_final < rms_fix,
        "{kind:?} {motion:?}: final RMS error {rms_final:.4} m, trilateration {rms_fix:.4} m"
    );
}

#[test]
fn ekf_converges_and_beats_trilateration_hovering_and_on_circle() {
    assert_converges_and_beats_trilateration(Kind::Ekf, Motion::Hover);
    assert_converges_and_beats_trilateration(Kind::Ekf, Motion::Circle);
}

#[test]
fn pf_converges_and_beats_trilateration_hovering_and_on_circle() {
    assert_converges_and_beats_trilateration(Kind::Pf, Motion::Hover);
    assert_converges_and_beats_trilateration(Kind::Pf, Motion::Circle);
}

#[test]
fn range_ekf_converges_and_beats_trilateration_hovering_and_on_circle() {
    assert_converges_and_beats_trilateration(Kind::RangeEkf, Motion::Hover);
    assert_converges_and_beats_trilateration(Kind::RangeEkf, Motion::Circle);
}

#[test]
fn thesis_refill_is_overconfident_which_is_why_it_is_not_the_default() {
    let scenario = consistent(Motion::Hover);
    let thesis = |model: VelocityModel, init: &InitialState, seed: u64| -> Box<dyn PositionEstimator> {
        Box::new(
            ParticleFilter::new(
                ParticleFilterConfig {
                    process: model,
                    refill: Refill::ThesisMean,
                    gate: GateConfig { probability: 1.0 },
                    ..Default::default()
                },
                init,
                seed,
            )
            .unwrap(),
        )
    };
    let mean = (0..SEEDS)
        .map(|s| run_with(&scenario, s, |m, i| thesis(m, i, s), Kind::Pf).final_nees)
        .sum::<f64>()
        / SEEDS as f64;
    let (_, hi) = mean_chi2_band(SEEDS, 3);
    println!("thesis refill: mean NEES {mean:.3}, upper band {hi:.3}");
    assert!(mean > hi, "thesis refill mean NEES {mean:.3} not above {hi:.3}");
}

/// After convergence on the consistent hover, a fix 10 sigma off (NIS 100
/// against the innovation covariance) is rejected and the belief is kept;
/// consistent fixes pass at the gate's rate.
#[test]
fn gate_rejects_ten_sigma_outlier_and_accepts_normal_data() {
    for kind in [Kind::Ekf, Kind::Pf, Kind::RangeEkf] {
        let mut scenario = consistent(Motion::Hover);
        scenario.steps = 2000;
        scenario.update_every = 1;
        let o = run(kind, &scenario, 77);
        // Rejections of consistent data (fixes, or single ranges for the
        // range EKF): at most the 99.99 % quantile of Binomial(n, 0.001).
        let trials = o.updates * if kind == Kind::RangeEkf { 3 } else { 1 };
        let bound = Binomial::new(0.001, trials as u64).unwrap().inverse_cdf(0.9999);
        println!(
            "{kind:?}: {} of {trials} consistent measurements gated (bound {bound})",
            o.gated
        );
        assert!(o.gated as u64 <= bound, "{kind:?}: {} gated > {bound}", o.gated);
    }

    let model = consistent(Motion::Hover).model;
    let truth = Motion::Hover.nominal(0.0);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let first = gaussian_fix(&mut rng, &truth);
    let init = InitialState::from_fix(&first.position, &first.covariance, &model);
    for kind in [Kind::Ekf, Kind::Pf, Kind::RangeEkf] {
        let mut est = make(kind, model, &init, 5);
        for _ in 0..50 {
            est.predict(&Vector3::zeros(), DT_S).unwrap();
            let f = gaussian_fix(&mut rng, &truth);
            est.update_fix(&f.position, &f.covariance).unwrap();
        }
        est.predict(&Vector3::zeros(), DT_S).unwrap();
        let before = est.estimate();
        let q = first.covariance;
        let l = (before.position_cov + q).cholesky().unwrap().l();
        let outlier = before.position + l * Vector3::new(10.0, 0.0, 0.0);
        match est.update_fix(&outlier, &q) {
            Err(LocalizationError::Gated { nis, threshold }) => {
                assert!((nis - 100.0).abs() < 1e-6, "{kind:?}: NIS {nis}, expected 100");
                assert!(
                    (threshold - 16.266).abs() < 1e-3,
                    "{kind:?}: threshold {threshold}"
                );
            }
            other => panic!("{kind:?}: 10-sigma outlier not gated: {other:?}"),
        }
        assert_eq!(
            est.estimate(),
            before,
            "{kind:?}: rejected fix changed the belief"
        );
        // A fix at 1 sigma passes.
        let inlier = before.position + l * Vector3::new(1.0, 0.0, 0.0);
        let report = est.update_fix(&inlier, &q).unwrap();
        assert!((report.nis - 1.0).abs() < 1e-6, "{kind:?}: NIS {}", report.nis);
    }
}

#[test]
fn pf_reports_effective_sample_size_within_zero_and_m() {
    let model = consistent(Motion::Circle).model;
    let truth = Motion::Circle.nominal(0.0);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(21);
    let first = gaussian_fix(&mut rng, &truth);
    let init = InitialState::from_fix(&first.position, &first.covariance, &model);
    let config = ParticleFilterConfig {
        process: model,
        ..Default::default()
    };
    let m = config.particles as f64;
    let mut pf = ParticleFilter::new(config, &init, 21).unwrap();
    let mut t_truth = truth;
    let (mut min_ess, mut max_ess) = (f64::INFINITY, 0.0_f64);
    let (mut ratio_sum, mut n) = (0.0, 0);
    for k in 1..=200 {
        let u = Motion::Circle.command(k as f64 * DT_S);
        t_truth += u * DT_S;
        pf.predict(&u, DT_S).unwrap();
        let before = pf.estimate();
        let f = gaussian_fix(&mut rng, &t_truth);
        let report = match pf.update_fix(&f.position, &f.covariance) {
            Err(LocalizationError::Gated { .. }) => continue,
            other => other.unwrap(),
        };
        let ess = report.ess.expect("the PF reports its ESS");
        assert!(ess > 0.0 && ess <= m, "ESS {ess} outside (0, {m}]");
        min_ess = min_ess.min(ess);
        max_ess = max_ess.max(ess);
        // Expected ESS of Gaussian weights N(z | x, Q') over a Gaussian
        // cloud N(m, P), d = z - m:
        // E[w]^2 / E[w^2] = det(Q') / det(P + Q') / sqrt(det(Q'/2) / det(P + Q'/2))
        //                   * exp(-d^T (P + Q')^-1 d + d^T (P + Q'/2)^-1 d / 2).
        let r = model.r_position(DT_S);
        let p = before.position_cov - r; // the cloud, without the pending noise
        let qp = f.covariance + r;
        let d = f.position - before.position;
        let (a, b) = (p + qp, p + qp * 0.5);
        let expected = m * qp.determinant()
            / a.determinant()
            / ((qp * 0.5).determinant() / b.determinant()).sqrt()
            * (-d.dot(&(a.try_inverse().unwrap() * d)) + 0.5 * d.dot(&(b.try_inverse().unwrap() * d))).exp();
        ratio_sum += ess / expected;
        n += 1;
    }
    let ratio = ratio_sum / n as f64;
    println!(
        "ESS over {n} updates in [{min_ess:.1}, {max_ess:.1}] of {m}; mean ESS / Gaussian prediction {ratio:.4}"
    );
    assert!((ratio - 1.0).abs() < 0.05, "measured / predicted ESS {ratio:.4}");
}

#[test]
fn same_seed_gives_bit_identical_estimates() {
    let scenario = consistent(Motion::Circle);
    for kind in [Kind::Ekf, Kind::Pf, Kind::RangeEkf] {
        let a = run(kind, &scenario, 42);
        let b = run(kind, &scenario, 42);
        assert_eq!(
            a.final_position, b.final_position,
            "{kind:?}: two runs with seed 42 differ"
        );
        assert_eq!(a.final_nees.to_bits(), b.final_nees.to_bits());
    }
    // The PF's own stream matters: same data, different filter seed.
    let run_pf = |filter_seed: u64| {
        run_with(&scenario, 42, |m, i| make(Kind::Pf, m, i, filter_seed), Kind::Pf).final_position
    };
    assert_eq!(run_pf(1), run_pf(1));
    assert_ne!(run_pf(1), run_pf(2), "PF estimate does not depend on its seed");
}

/// The range EKF works with 1, 2, 3 and 5 stations. With 5 it beats 3;
/// with one station the distance to it converges to the steady state of the
/// scalar Kalman filter while the unobserved directions wander (their
/// covariance grows with every prediction).
#[test]
fn range_ekf_uses_any_number_of_stations() {
    let truth = Vector3::new(0.1, -0.05, 1.5);
    let five = {
        let s = stations();
        [
            s[0],
            s[1],
            s[2],
            Vector3::new(0.0, -1.0, 0.3),
            Vector3::new(-1.0, 0.5, 0.3),
        ]
    };
    let model = VelocityModel::default();
    let runs = 50;
    // (RMS error vector per axis, RMS error of the distance to station 1)
    let rms_with = |n: usize| {
        let (mut sq, mut sq_los) = (Vector3::zeros(), 0.0);
        for seed in 0..runs {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(300 + seed);
            let init = InitialState {
                position: truth + normal3(&mut rng, 0.1),
                velocity: Vector3::zeros(),
                position_cov: Matrix3::identity() * 0.01,
                velocity_cov: model.r_velocity(),
            };
            let mut est = RangeEkf::new(RangeEkfConfig::default(), &init).unwrap();
            for _ in 0..300 {
                est.predict(&Vector3::zeros(), DT_S).unwrap();
                let ranges: Vec<_> = five[..n]
                    .iter()
                    .map(|s| {
                        let noise: f64 = StandardNormal.sample(&mut rng);
                        RangeMeasurement {
                            station: s + normal3(&mut rng, SIGMA_STATION_M),
                            station_cov: Matrix3::identity() * SIGMA_STATION_M.powi(2),
                            range_m: (truth - s).norm() + SIGMA_L_M * noise,
                            range_var_m2: SIGMA_L_M.powi(2),
                        }
                    })
                    .collect();
                est.update_ranges(&ranges).unwrap();
            }
            let e = est.estimate().position - truth;
            sq += e.component_mul(&e);
            let radial = (est.estimate().position - five[0]).norm() - (truth - five[0]).norm();
            sq_los += radial * radial;
        }
        ((sq / runs as f64).map(f64::sqrt), (sq_los / runs as f64).sqrt())
    };
    let (r1, r1_los) = rms_with(1);
    let (r2, _) = rms_with(2);
    let (r3, _) = rms_with(3);
    let (r5, _) = rms_with(5);
    // Scalar steady state along the line of sight: process variance R per
    // step, measurement variance Q; prior a = (R + sqrt(R^2 + 4 R Q)) / 2,
    // posterior a - R.
    let r = model.sigma_r[0].powi(2);
    let q = SIGMA_L_M.powi(2) + SIGMA_STATION_M.powi(2);
    let expected_los = ((r + (r * r + 4.0 * r * q).sqrt()) / 2.0 - r).sqrt();
    println!(
        "RMS per axis: 1 station {:?} (distance {r1_los:.4}, expected {expected_los:.4}), \
         2 stations {:?}, 3 stations {:?} ({:.4}), 5 stations {:?} ({:.4})",
        r1.as_slice(),
        r2.as_slice(),
        r3.as_slice(),
        r3.norm(),
        r5.as_slice(),
        r5.norm()
    );
    assert!(
        (r1_los - expected_los).abs() < 0.3 * expected_los,
        "1 station: RMS error of the distance {r1_los:.4}, steady state {expected_los:.4}"
    );
    assert!(r2.iter().all(|v| v.is_finite()), "2 stations: {r2:?}");
    assert!(r3.norm() < 0.1, "3 stations: RMS {}", r3.norm());
    assert!(
        r5.norm() < r3.norm(),
        "5 stations {} not better than 3 {}",
        r5.norm(),
        r3.norm()
    );
}

/// Trilateration is nonlinear, and `Q_t` (Eq. 6.1) is only its first-order
/// covariance. With 5 cm range noise two second-order effects bias the
/// fix-based filters in height by several mm, about 0.4 of their own
/// standard deviation (so their NEES on trilaterated data is above 3):
/// the fix itself sits low (the horizontal error shortens the vertical leg),
/// and `Q_t` evaluated at the noisy fix is correlated with that fix's error,
/// which reweights the fixes. With `Q_t` at the truth the EKF inherits just
/// the fix's bias. The range EKF, fed the ranges, is unbiased.
#[test]
fn trilaterated_fixes_bias_the_fix_based_filters_in_height_but_not_the_range_ekf() {
    let truth = Motion::Hover.nominal(0.0);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(99);
    let draws = 20_000;
    let (mut sum, mut sum_sq) = (0.0, 0.0);
    for _ in 0..draws {
        let e = fix(&measure(&mut rng, &truth)).unwrap().position.z - truth.z;
        sum += e;
        sum_sq += e * e;
    }
    let fix_bias = sum / draws as f64;
    let fix_se = ((sum_sq / draws as f64 - fix_bias * fix_bias) / draws as f64).sqrt();
    println!(
        "single fix: height bias {:.2} mm (s.e. {:.2} mm)",
        fix_bias * 1e3,
        fix_se * 1e3
    );
    assert!(
        fix_bias < -5.0 * fix_se,
        "fix height bias {fix_bias} not significantly negative"
    );

    let mut scenario = consistent(Motion::Hover);
    for (kind, fixes) in [
        (Kind::Ekf, FixSource::Trilaterated),
        (Kind::Ekf, FixSource::TrilateratedTruthQ),
        (Kind::Pf, FixSource::Trilaterated),
        (Kind::RangeEkf, FixSource::Trilaterated),
    ] {
        scenario.fixes = fixes;
        let outcomes: Vec<_> = (0..SEEDS).map(|s| run(kind, &scenario, s)).collect();
        let n = SEEDS as f64;
        let mean_z = outcomes.iter().map(|o| o.final_error.z).sum::<f64>() / n;
        let var_z = outcomes
            .iter()
            .map(|o| (o.final_error.z - mean_z).powi(2))
            .sum::<f64>()
            / (n - 1.0);
        let se = (var_z / n).sqrt();
        let nees = outcomes.iter().map(|o| o.final_nees).sum::<f64>() / n;
        println!(
            "{kind:?} on {fixes:?}: mean height error {:.2} mm (s.e. {:.2} mm), mean NEES {nees:.3}",
            mean_z * 1e3,
            se * 1e3
        );
        let significant = 3.0 * (se + fix_se);
        match (kind, fixes) {
            (Kind::RangeEkf, _) => assert!(
                mean_z.abs() < 3.0 * se,
                "range EKF: mean height error {mean_z:.5} m (s.e. {se:.5})"
            ),
            (_, FixSource::TrilateratedTruthQ) => assert!(
                (mean_z - fix_bias).abs() < significant,
                "{kind:?} on {fixes:?}: mean height error {mean_z:.5} m, fix bias {fix_bias:.5} m"
            ),
            _ => assert!(
                mean_z.abs() > 3.0 * se,
                "{kind:?} on {fixes:?}: mean height error {mean_z:.5} m not significant (s.e. {se:.5})"
            ),
        }
    }
}
