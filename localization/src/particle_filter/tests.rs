//! Unit tests of the particle filter: the kernels against their portable
//! bodies, the weights against `exp`, the updates against the Kalman
//! posterior, and results independent of the thread count.

use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};

use super::filter::standard_normal3;
use super::kernels;
use super::resample::Proposal;
use super::weights::{ChunkPartial, QuadForm, weight_of_quad};
use super::{
    CHUNK, MAX_PARTICLES, PARALLEL_CHUNKS, ParticleFilter, ParticleFilterConfig, Refill, on_awake_pool,
};
use crate::LocalizationError;
use crate::estimator::test_support::start;
use crate::estimator::{Estimate, GateConfig, InitialState, PositionEstimator, RangeMeasurement};

#[test]
fn weight_of_quad_matches_exp_within_1e_15() {
    assert_eq!(weight_of_quad(0.0), 1.0);
    assert!(weight_of_quad(f64::NAN).is_nan());
    let floor = weight_of_quad(f64::INFINITY);
    assert!(((floor - (-700.0f64).exp()) / floor).abs() < 1e-15);
    let mut worst = 0.0f64;
    for i in 0..200_000 {
        let quad = i as f64 * 0.007; // 0 to 1400
        let (got, want) = (weight_of_quad(quad), (-0.5 * quad).exp());
        worst = worst.max(((got - want) / want).abs());
    }
    assert!(worst < 1e-15, "largest relative error {worst:e}");
}

/// `n` particles spread so that their weights under `form` run from 1 to the clamp of
/// `weight_of_quad`, and `3 n` standard normals.
fn kernel_inputs(n: usize, seed: u64) -> (Vec<Vector3<f64>>, Vec<f64>) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let xs = (0..n)
        .map(|i| standard_normal3(&mut rng) * (0.05 + 2.0 * i as f64 / n as f64))
        .collect();
    let normals = (0..3 * n).map(|_| StandardNormal.sample(&mut rng)).collect();
    (xs, normals)
}

#[test]
fn the_dispatched_kernels_give_the_portable_results_bit_for_bit() {
    // `kernels::*` take the AVX2 copies on a processor that has AVX2 (as every
    // x86-64 the project runs on does); the `_body` functions called here are compiled
    // for the build's baseline target.
    let w = Matrix3::new(40.0, 3.0, -1.0, 3.0, 25.0, 2.0, -1.0, 2.0, 90.0);
    let form = QuadForm::new(&Vector3::new(0.02, -0.01, 0.03), &w);
    let a = Matrix3::new(0.7, 0.01, 0.0, 0.02, 0.65, -0.01, 0.0, 0.03, 0.8);
    let l = Matrix3::new(0.01, 0.0, 0.0, 0.002, 0.012, 0.0, -0.001, 0.003, 0.02);
    let proposal = Proposal {
        a,
        c: Vector3::new(0.001, -0.002, 0.01),
        l,
        z: form.z,
    };
    let bits = |p: &ChunkPartial| {
        let mut b = vec![p.sum.to_bits(), p.sum_sq.to_bits(), p.min_quad.to_bits()];
        b.extend(p.s1.iter().chain(p.s2.iter()).map(|v| v.to_bits()));
        b
    };
    let mut saw_clamp = false;
    for (n, seed) in [(CHUNK, 1), (CHUNK - 3, 2), (7, 3), (1, 4)] {
        let (xs, normals) = kernel_inputs(n, seed);
        let (mut cum_d, mut cum_p) = (vec![0.0; n], vec![0.0; n]);
        let (mut part_d, mut part_p) = (ChunkPartial::default(), ChunkPartial::default());
        kernels::weigh_chunk(&form, &mut cum_d, &xs, &mut part_d);
        kernels::weigh_chunk_body(&form, &mut cum_p, &xs, &mut part_p);
        assert!(
            cum_d.iter().zip(&cum_p).all(|(d, p)| d.to_bits() == p.to_bits()),
            "weights differ ({n} particles)"
        );
        assert_eq!(bits(&part_d), bits(&part_p), "chunk sums differ ({n} particles)");
        saw_clamp |= xs.iter().any(|x| {
            let d = form.z - x;
            (d.transpose() * w * d)[(0, 0)] > 1400.0
        });

        let (mut out_d, mut out_p) = (xs.clone(), xs);
        kernels::draw_chunk(&proposal, &mut out_d, &normals, &mut part_d);
        kernels::draw_chunk_body(&proposal, &mut out_p, &normals, &mut part_p);
        assert!(
            out_d
                .iter()
                .flatten()
                .zip(out_p.iter().flatten())
                .all(|(d, p)| d.to_bits() == p.to_bits()),
            "proposal draws differ ({n} particles)"
        );
        assert_eq!(bits(&part_d), bits(&part_p), "statistics differ ({n} particles)");
    }
    assert!(saw_clamp, "the inputs do not reach the clamp of weight_of_quad");
}

#[test]
fn particle_counts_outside_2_to_max_are_refused() {
    for particles in [0, 1, MAX_PARTICLES + 1, usize::MAX] {
        let config = ParticleFilterConfig {
            particles,
            ..Default::default()
        };
        assert!(
            matches!(
                ParticleFilter::new(config, &start(), 1),
                Err(LocalizationError::InvalidParameter {
                    name: "particles",
                    ..
                })
            ),
            "{particles} particles accepted"
        );
    }
}

#[test]
fn ess_is_reported_within_zero_and_m() {
    let config = ParticleFilterConfig::default();
    let mut pf = ParticleFilter::new(config, &start(), 7).unwrap();
    pf.predict(&Vector3::zeros(), 0.01).unwrap();
    let q = Matrix3::identity() * 0.01;
    let report = pf.update_fix(&Vector3::new(0.05, 0.0, 1.5), &q).unwrap();
    let ess = report.ess.unwrap();
    assert!(ess > 0.0 && ess <= 1000.0, "ESS {ess}");
    // Gaussian prior N(m, P I) and weights N(z | x, Q' I): per axis
    // E[w]^2 / E[w^2] = Q' sqrt(2P + Q') / ((P + Q') sqrt(Q'))
    //                   * exp(-d^2/(P+Q') + d^2/(2P+Q')), d = z - m.
    let (p, qp): (f64, f64) = (0.01, 0.01 + 0.0025);
    let axis = |d: f64| {
        qp * (2.0 * p + qp).sqrt() / ((p + qp) * qp.sqrt())
            * (-d * d / (p + qp) + d * d / (2.0 * p + qp)).exp()
    };
    let expected = 1000.0 * axis(0.05) * axis(0.0) * axis(0.0);
    assert!(
        (ess - expected).abs() < 0.1 * expected,
        "ESS {ess}, expected about {expected}"
    );
    assert!(!report.recovered);
}

#[test]
fn same_seed_gives_bit_identical_estimates_and_other_seed_differs() {
    let run = |seed| {
        let mut pf = ParticleFilter::new(ParticleFilterConfig::default(), &start(), seed).unwrap();
        let q = Matrix3::identity() * 0.01;
        for k in 0..50 {
            pf.predict(&Vector3::new(0.1, 0.0, 0.0), 0.01).unwrap();
            let z = Vector3::new(0.001 * k as f64, 0.01, 1.5);
            pf.update_fix(&z, &q).unwrap();
        }
        pf.estimate()
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3).position, run(4).position);
}

#[test]
fn degenerate_weights_recover_around_the_fix_without_nan() {
    // Open gate, prior 100 sigma away from the fix: every weight underflows
    // to 0 in the linear domain.
    let config = ParticleFilterConfig {
        gate: GateConfig { probability: 1.0 },
        ..Default::default()
    };
    let mut pf = ParticleFilter::new(config, &start(), 11).unwrap();
    let q = Matrix3::identity() * 1e-4;
    let z = Vector3::new(10.0, 0.0, 1.5);
    let report = pf.update_fix(&z, &q).unwrap();
    assert!(report.recovered, "{report:?}");
    let est = pf.estimate();
    assert!(est.position.iter().all(|v| v.is_finite()));
    let err = (est.position - z).norm();
    assert!(
        err < 0.01,
        "recovered mean {:?} is {err} m from the fix",
        est.position
    );
    let var = est.position_cov[(0, 0)];
    assert!((var - 1e-4).abs() < 2e-5, "recovered variance {var}, Q 1e-4");
}

#[test]
fn thesis_refill_keeps_distinct_survivors_and_particle_count() {
    let config = ParticleFilterConfig {
        refill: Refill::ThesisMean,
        ..Default::default()
    };
    let mut pf = ParticleFilter::new(config, &start(), 5).unwrap();
    pf.predict(&Vector3::zeros(), 0.01).unwrap();
    let before: Vec<_> = pf.particles().collect();
    pf.update_fix(&Vector3::new(0.05, 0.0, 1.5), &(Matrix3::identity() * 0.01))
        .unwrap();
    let after: Vec<_> = pf.particles().collect();
    assert_eq!(after.len(), 1000);
    let survivors = after.iter().filter(|x| before.contains(x)).count();
    assert!(
        survivors > 100 && survivors < 1000,
        "{survivors} distinct survivors of 1000"
    );
    let mut sorted: Vec<_> = after.iter().map(|x| (x.x, x.y, x.z)).collect();
    sorted.sort_by(|a, b| a.partial_cmp(b).unwrap());
    sorted.dedup();
    assert_eq!(sorted.len(), 1000, "duplicates left after the refill");
}

#[test]
fn range_update_converges_and_reuses_its_buffers() {
    let mut pf = ParticleFilter::new(ParticleFilterConfig::default(), &start(), 9).unwrap();
    let truth = Vector3::new(0.02, -0.03, 1.52);
    let stations = [
        Vector3::new(0.5, 0.0, 0.0),
        Vector3::new(-0.25, 0.43, 0.0),
        Vector3::new(-0.25, -0.43, 0.0),
    ];
    let ranges: Vec<_> = stations
        .iter()
        .map(|s| RangeMeasurement {
            station: *s,
            station_cov: Matrix3::zeros(),
            range_m: (truth - s).norm(),
            range_var_m2: 1e-4,
        })
        .collect();
    let cap = pf.accepted_ranges.capacity();
    for _ in 0..20 {
        pf.predict(&Vector3::zeros(), 0.01).unwrap();
        let report = pf.update_ranges(&ranges).unwrap();
        assert_eq!(report.accepted, 3);
    }
    assert_eq!(pf.accepted_ranges.capacity(), cap);
    let err = (pf.estimate().position - truth).norm();
    assert!(err < 0.03, "error {err} m after 20 range updates");
}

/// 30 predict + fix steps on the calling thread; the estimate.
fn run_inner(particles: usize) -> Estimate {
    let config = ParticleFilterConfig {
        particles,
        ..Default::default()
    };
    let mut pf = ParticleFilter::new(config, &start(), 21).unwrap();
    let q = Matrix3::new(0.01, 0.002, 0.0, 0.002, 0.012, 0.0, 0.0, 0.0, 0.003);
    for k in 0..30 {
        pf.predict(&Vector3::new(0.1, -0.05, 0.0), 0.01).unwrap();
        let z = Vector3::new(0.001 * k as f64, -0.0005 * k as f64, 1.5 + 0.01 * (k % 3) as f64);
        pf.update_fix(&z, &q).unwrap();
    }
    pf.estimate()
}

/// [`run_inner`] on a pool of `threads` (within [`on_awake_pool`] if `awake`).
fn run_chunked(threads: usize, particles: usize, awake: bool) -> Estimate {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        if awake {
            on_awake_pool(|| run_inner(particles))
        } else {
            run_inner(particles)
        }
    })
}

#[test]
fn chunked_update_does_not_depend_on_the_thread_count() {
    // Run on the pool's threads, parallel from two chunks on; each set has a partial last
    // chunk.
    for m in [2 * CHUNK + CHUNK / 2, PARALLEL_CHUNKS * CHUNK + CHUNK / 2] {
        let one = run_chunked(1, m, false);
        for (threads, awake) in [(2, false), (3, false), (1, true), (2, true), (3, true)] {
            let other = run_chunked(threads, m, awake);
            assert_eq!(one, other, "{m} particles, {threads} threads, awake {awake}");
        }
    }
}

#[test]
fn a_clone_draws_its_own_refill_normals() {
    // On a pool of two threads the refill normals are drawn ahead by a task: a clone
    // that takes its stream elsewhere (a range update draws from it, and the next
    // refill's seeds follow) must not reseed or use the original's draws.
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    pool.install(|| {
        let config = ParticleFilterConfig {
            particles: 3 * CHUNK,
            ..Default::default()
        };
        let q = Matrix3::identity() * 0.01;
        let z = Vector3::new(0.01, -0.02, 1.5);
        let mut original = ParticleFilter::new(config, &start(), 5).unwrap();
        let mut reference = original.clone();
        let mut other = original.clone();
        let ranges = [RangeMeasurement {
            station: Vector3::new(0.5, 0.0, 0.0),
            station_cov: Matrix3::zeros(),
            range_m: (z - Vector3::new(0.5, 0.0, 0.0)).norm(),
            range_var_m2: 1e-4,
        }];
        for _ in 0..5 {
            for pf in [&mut original, &mut other, &mut reference] {
                pf.predict(&Vector3::new(0.1, 0.0, 0.0), 0.01).unwrap();
            }
            other.update_ranges(&ranges).unwrap();
            other.update_fix(&z, &q).unwrap();
            original.update_fix(&z, &q).unwrap();
            reference.update_fix(&z, &q).unwrap();
        }
        assert_eq!(original.estimate(), reference.estimate());
        assert_ne!(original.estimate(), other.estimate());
    });
}

#[test]
fn awake_pool_returns_and_stops_its_spinners_on_a_panic() {
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        assert_eq!(pool.install(|| on_awake_pool(|| 7)), 7);
        let panicked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.install(|| on_awake_pool(|| panic!("inside")))
        }));
        assert!(panicked.is_err(), "{threads} threads");
        // Two at once from outside the pool: neither waits on the other's spinners.
        let (a, b) = std::thread::scope(|s| {
            let a = s.spawn(|| pool.install(|| on_awake_pool(|| run_inner(2 * CHUNK + 1))));
            let b = s.spawn(|| pool.install(|| on_awake_pool(|| run_inner(3 * CHUNK + 1))));
            (a.join().unwrap(), b.join().unwrap())
        });
        assert_eq!(a, run_inner(2 * CHUNK + 1), "{threads} threads");
        assert_eq!(b, run_inner(3 * CHUNK + 1), "{threads} threads");
    }
}

#[test]
fn far_but_compatible_fix_resamples_on_tiny_unnormalised_weights() {
    // The weights are exp(-quad/2) without max subtraction (`weigh_fix`). A fix
    // 6 sigma of Q' away from a tight cloud (sd 0.05 m): the best particle has
    // quad ~ 34 (< the ~45 degeneracy threshold), every weight is ~4e-8 or
    // smaller, and the update must still resample by them: not recovered, the
    // ESS of the Gaussian formula, the Kalman posterior mean (shifted 30 mm
    // towards the fix, 9 times the Monte Carlo tolerance).
    let config = ParticleFilterConfig {
        gate: GateConfig { probability: 1.0 },
        particles: 8000,
        ..Default::default()
    };
    let initial = InitialState {
        position_cov: Matrix3::identity() * 0.0025,
        ..start()
    };
    let mut pf = ParticleFilter::new(config, &initial, 41).unwrap();
    pf.predict(&Vector3::zeros(), 0.01).unwrap();
    let prior = pf.estimate();
    let q = Matrix3::identity();
    let z = prior.position + Vector3::new(6.0, 0.0, 0.0);
    let report = pf.update_fix(&z, &q).unwrap();
    assert!(!report.recovered, "{report:?}");
    // ESS as in `ess_is_reported_within_zero_and_m`: cloud P I, weights N(z | x, Q' I).
    let p = 0.0025;
    let qp = 1.0 + (prior.position_cov[(0, 0)] - p);
    let axis = |d: f64| {
        qp * (2.0 * p + qp).sqrt() / ((p + qp) * qp.sqrt())
            * (-d * d / (p + qp) + d * d / (2.0 * p + qp)).exp()
    };
    let expected_ess = 8000.0 * axis(6.0) * axis(0.0) * axis(0.0);
    let ess = report.ess.unwrap();
    assert!(
        (ess - expected_ess).abs() < 0.1 * expected_ess,
        "ESS {ess}, expected about {expected_ess}"
    );
    let post = pf.estimate();
    let pc = prior.position_cov;
    let k = pc * (pc + q).try_inverse().unwrap();
    let mean = prior.position + k * (z - prior.position);
    let cov = (Matrix3::identity() - k) * pc;
    for a in 0..3 {
        let tol = 4.0 * cov[(a, a)].sqrt() / 8000f64.sqrt();
        assert!(
            (post.position[a] - mean[a]).abs() < tol,
            "axis {a}: mean {} vs Kalman {} (tolerance {tol})",
            post.position[a],
            mean[a]
        );
    }
}

#[test]
fn many_particles_carry_the_exact_linear_gaussian_posterior() {
    // One fix on the Gaussian prior N(m, P): the optimal proposal makes the
    // cloud a sample of the Kalman posterior, so its mean and covariance
    // match within the Monte Carlo error of 8000 particles.
    let config = ParticleFilterConfig {
        particles: 8000,
        ..Default::default()
    };
    let mut pf = ParticleFilter::new(config, &start(), 33).unwrap();
    let u = Vector3::new(0.2, 0.0, -0.1);
    pf.predict(&u, 0.01).unwrap();
    let prior = pf.estimate();
    let q = Matrix3::new(0.02, 0.004, 0.0, 0.004, 0.015, 0.0, 0.0, 0.0, 0.005);
    let z = Vector3::new(0.08, -0.05, 1.45);
    pf.update_fix(&z, &q).unwrap();
    let post = pf.estimate();
    let p = prior.position_cov;
    let k = p * (p + q).try_inverse().unwrap();
    let mean = prior.position + k * (z - prior.position);
    let cov = (Matrix3::identity() - k) * p;
    for a in 0..3 {
        let sd = cov[(a, a)].sqrt();
        let tol = 4.0 * sd / (8000f64).sqrt();
        assert!(
            (post.position[a] - mean[a]).abs() < tol,
            "axis {a}: mean {} vs Kalman {} (tolerance {tol})",
            post.position[a],
            mean[a]
        );
        let rel = (post.position_cov[(a, a)] - cov[(a, a)]).abs() / cov[(a, a)];
        assert!(
            rel < 0.08,
            "axis {a}: variance {} vs Kalman {}",
            post.position_cov[(a, a)],
            cov[(a, a)]
        );
    }
    assert_eq!(pf.particles().len(), 8000);
}
