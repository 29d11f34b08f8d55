//! Edge cases of the solvability methods: sample counts beyond the cap,
//! receivers far from the triad, zero noise in the base plane, negative noisy
//! ranges, and map thresholds. The reference for "solvable" is the crate's own
//! `trilaterate()` on the same noisy lengths.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use localization::LocalizationError;
use localization::solvability::{
    MAX_BANK_DRAWS, MAX_SAMPLES, MapParams, Method, NoiseParams, SampleBank, SolvabilityMapper, TriadBank,
    TriadUncertainty, solvability, solvability_exact_mc, solvability_pairwise_mc,
};
use localization::triad::MAX_STATIONS;
use localization::trilateration::{TrilaterationConfig, trilaterate};
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, Normal};

/// The 3 m equilateral triangle of Eq. (3.18)-(3.20), flattened to z = 0.
fn equilateral() -> [Vector3<f64>; 3] {
    [
        Vector3::new(-1.4982, -0.8650, 0.0),
        Vector3::new(1.4982, -0.8650, 0.0),
        Vector3::new(0.0, 1.7300, 0.0),
    ]
}

fn invalid_samples<T: std::fmt::Debug>(r: Result<T, LocalizationError>) -> bool {
    matches!(
        r,
        Err(LocalizationError::InvalidParameter { name: "samples", .. })
    )
}

#[test]
fn sample_counts_above_max_samples_are_typed_errors() {
    let st = equilateral();
    let cov = vec![Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.0)); 3];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    // 2^62 panicked with "capacity overflow", 2^40 aborted on allocation.
    for n in [1usize << 62, 1 << 40, MAX_SAMPLES + 1, usize::MAX] {
        assert!(invalid_samples(SampleBank::draw(&st, &cov, n, &mut rng)), "{n}");
    }
    let t = TriadUncertainty::isotropic(st, &NoiseParams::default()).unwrap();
    let u = Vector3::new(0.0, 0.0, 1.25);
    for m in [Method::ExactMc, Method::PairwiseMc] {
        assert!(
            invalid_samples(solvability(&t, &u, m, MAX_SAMPLES + 1, &mut rng)),
            "{m}"
        );
        assert!(invalid_samples(solvability(&t, &u, m, 0, &mut rng)), "{m}");
    }
    assert!(invalid_samples(solvability_exact_mc(&t, &u, 1 << 62, &mut rng)));
    assert!(invalid_samples(solvability_pairwise_mc(&t, &u, 0, &mut rng)));
    // The analytic methods ignore the count, as documented.
    assert!(solvability(&t, &u, Method::Exact, usize::MAX, &mut rng).is_ok());
    let params = MapParams {
        method: Method::ExactMc,
        samples: 1 << 62,
        ..MapParams::default()
    };
    assert!(invalid_samples(SolvabilityMapper::new(&st, &params)));
    // The cap itself is accepted (no allocation for fresh draws: one point).
    assert_eq!(MAX_SAMPLES, 10_000_000);
}

/// 1,000 stations aborted on a 4 GiB triad table, and a Monte Carlo map keeps samples × triads
/// draws: both are typed errors before anything is allocated.
#[test]
fn station_counts_and_bank_sizes_beyond_the_limits_are_typed_errors() {
    let ring = |n: usize| -> Vec<Vector3<f64>> {
        (0..n)
            .map(|k| {
                let a = k as f64 * 0.2;
                Vector3::new(3.0 * a.cos(), 3.0 * a.sin(), 0.0)
            })
            .collect()
    };
    let exact = MapParams::default();
    assert!(SolvabilityMapper::new(&ring(MAX_STATIONS), &exact).is_ok());
    for n in [MAX_STATIONS + 1, 1000] {
        match SolvabilityMapper::new(&ring(n), &exact) {
            Err(LocalizationError::TooManyStations { max, got }) => {
                assert_eq!((max, got), (MAX_STATIONS, n));
            }
            other => panic!("{n} stations: {other:?}"),
        }
    }
    // Ten stations make 120 triads: the largest sample count within the bank limit is accepted.
    let per_triad = MAX_BANK_DRAWS / 120;
    let mc = |samples| MapParams {
        method: Method::ExactMc,
        samples,
        ..MapParams::default()
    };
    match SolvabilityMapper::new(&ring(10), &mc(per_triad + 1)) {
        Err(LocalizationError::MonteCarloTooLarge {
            samples,
            triads,
            max_draws,
        }) => assert_eq!((samples, triads, max_draws), (per_triad + 1, 120, MAX_BANK_DRAWS)),
        other => panic!("{other:?}"),
    }
    assert!(SolvabilityMapper::new(&ring(10), &mc(1000)).is_ok());
}

/// All four methods by fresh draws and by the common-random-number bank.
fn all_methods(t: &TriadUncertainty, u: &Vector3<f64>, n: usize) -> Vec<Result<f64, LocalizationError>> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let mut out: Vec<_> = Method::ALL
        .iter()
        .map(|&m| solvability(t, u, m, n, &mut rng))
        .collect();
    let cov = t.station_cov().to_vec();
    let bank = SampleBank::draw(t.stations(), &cov, n, &mut rng).unwrap();
    let tb = TriadBank::new(&bank, [0, 1, 2], t).unwrap();
    out.push(tb.solvability_exact_mc(u));
    out.push(tb.solvability_pairwise_mc(u));
    out
}

#[test]
fn far_receivers_are_ill_conditioned_for_every_method() {
    let t = TriadUncertainty::isotropic(equilateral(), &NoiseParams::default()).unwrap();
    let dir = Vector3::new(1.0, 0.3, 0.1);
    // s = 1e5: 3.5e4 longest sides away, inside FAR_RECEIVER_SIDES = 1e5:
    // still answered, and the methods agree with their Monte Carlo
    // counterparts. Measured (20,000 samples, seed 7; output order of
    // `all_methods`): pairwise-mc 0.7639, pairwise 0.7572, exact-mc 0.5166,
    // exact 0.5142, bank exact-mc 0.5163, bank pairwise-mc 0.7669 (standard
    // errors 0.003-0.0035).
    let near = all_methods(&t, &(dir * 1e5), 20_000);
    let v: Vec<f64> = near.iter().map(|r| *r.as_ref().unwrap()).collect();
    eprintln!("s = 1e5: {v:?}");
    for k in [0, 5] {
        assert!((v[k] - v[1]).abs() < 0.015, "pairwise {k}: {} vs {}", v[k], v[1]);
    }
    for k in [2, 4] {
        assert!((v[k] - v[3]).abs() < 0.012, "exact {k}: {} vs {}", v[k], v[3]);
    }
    assert!((v[3] - 0.51).abs() < 0.01, "exact {}", v[3]);
    // Before: exact 0.99 at s = 1e8, pairwise 0 / pairwise-mc 1 / exact-mc
    // ~0.62 at 1e20-1e70, the Monte Carlo methods 0 at 1e80.
    for s in [3e5, 1e6, 1e8, 1e20, 1e70, 1e80] {
        for (k, r) in all_methods(&t, &(dir * s), 200).into_iter().enumerate() {
            assert!(
                matches!(r, Err(LocalizationError::IllConditioned { value, .. }) if value > 1e5),
                "s = {s:e}, method {k}: {r:?}"
            );
        }
    }
}

#[test]
fn zero_noise_in_the_base_plane_solves_wherever_trilaterate_does() {
    let zero = NoiseParams {
        sigma_p_m: 0.0,
        sigma_pz_m: 0.0,
        sigma_l_m: 0.0,
    };
    let st = equilateral();
    let t = TriadUncertainty::isotropic(st, &zero).unwrap();
    let mapper = SolvabilityMapper::new(
        &st,
        &MapParams {
            method: Method::ExactMc,
            noise: zero,
            samples: 4,
            ..MapParams::default()
        },
    )
    .unwrap();
    let cfg = TrilaterationConfig::default();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let (mut n, mut tri, mut exact, mut exact_mc, mut bank) = (0, 0, 0, 0, 0);
    // 81 x 81 grid over [-8, 8]^2 at z = 0; before: exact, exact-mc and the
    // bank 1 at only 2641 of the 6561 points (h^2 ~ -1e-16 tested with >= 0).
    for i in 0..81 {
        for j in 0..81 {
            let u = Vector3::new(-8.0 + 0.2 * i as f64, -8.0 + 0.2 * j as f64, 0.0);
            let l = st.map(|p| (u - p).norm());
            n += 1;
            tri += usize::from(trilaterate(&st, &l, &cfg).is_ok());
            exact += usize::from(solvability(&t, &u, Method::Exact, 1, &mut rng).unwrap() == 1.0);
            exact_mc += usize::from(solvability(&t, &u, Method::ExactMc, 4, &mut rng).unwrap() == 1.0);
            bank += usize::from(mapper.best(&u).unwrap().0 == 1.0);
        }
    }
    eprintln!("{n} points: trilaterate {tri}, exact {exact}, exact-mc {exact_mc}, bank {bank}");
    assert_eq!((tri, exact, exact_mc, bank), (6561, 6561, 6561, 6561));
}

#[test]
fn negative_noisy_ranges_fail_as_in_trilaterate() {
    // Receiver on station 1 at z = 0, sigma_p = sigma_l = 0.1 m: the true
    // range is 0, so half the noisy ranges are negative, which trilaterate
    // rejects. Before, exact-mc squared them: 0.119 against 0.060.
    let st = equilateral();
    let noise = NoiseParams::default();
    let t = TriadUncertainty::isotropic(st, &noise).unwrap();
    let u = st[0];
    let n = 200_000;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let (np, nl) = (
        Normal::new(0.0, noise.sigma_p_m).unwrap(),
        Normal::new(0.0, noise.sigma_l_m).unwrap(),
    );
    let cfg = TrilaterationConfig::default();
    let mut ok = 0usize;
    for _ in 0..n {
        let noisy = st.map(|p| p + Vector3::new(np.sample(&mut rng), np.sample(&mut rng), 0.0));
        let l = st.map(|p| (u - p).norm() + nl.sample(&mut rng));
        ok += usize::from(trilaterate(&noisy, &l, &cfg).is_ok());
    }
    let reference = ok as f64 / n as f64;
    let fresh = solvability_exact_mc(&t, &u, n, &mut rng).unwrap();
    let cov = t.station_cov().to_vec();
    let b = SampleBank::draw(&st, &cov, n, &mut rng).unwrap();
    let banked = TriadBank::new(&b, [0, 1, 2], &t)
        .unwrap()
        .solvability_exact_mc(&u)
        .unwrap();
    eprintln!("on station 1: trilaterate {reference:.4}, exact-mc {fresh:.4}, bank {banked:.4}");
    // Standard errors about 5e-4 each.
    assert!((reference - 0.060).abs() < 0.005, "reference {reference}");
    assert!(
        (fresh - reference).abs() < 0.004,
        "exact-mc {fresh} vs {reference}"
    );
    assert!((banked - reference).abs() < 0.004, "bank {banked} vs {reference}");
}

#[test]
fn map_thresholds_outside_zero_one_behave_as_documented() {
    // Not validated (the signatures have no error); the documented outcomes.
    let st = equilateral();
    let map = SolvabilityMapper::new(&st, &MapParams::default())
        .unwrap()
        .map(&[Vector3::new(0.0, 0.0, 1.25), Vector3::new(0.0, 0.0, 0.0)])
        .unwrap();
    // At the centre: 1.00 at 1.25 m, about 0.5 in the plane (exact).
    assert_eq!(map.thresholded(0.9), vec![true, false]);
    for none in [f64::NAN, 1.5, f64::INFINITY] {
        assert_eq!(map.thresholded(none), vec![false, false], "{none}");
        assert_eq!(map.solvable_fraction(none), 0.0, "{none}");
    }
    assert_eq!(map.thresholded(-0.1), vec![true, true]);
    assert_eq!(map.solvable_fraction(0.0), 1.0);
}
