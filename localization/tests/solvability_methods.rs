//! The four solvability methods at single receivers: the thesis' case A, the
//! base-plane blind spot of the pairwise criterion, and how the Monte Carlo
//! and closed-form pairwise methods agree.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use localization::solvability::{
    Method, NoiseParams, SampleBank, TriadBank, TriadUncertainty, pair_probability, solvability,
    solvability_exact_mc, solvability_pairwise, solvability_pairwise_mc,
};
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;

/// The 3 m equilateral triangle of Eq. (3.18)-(3.20), flattened to z = 0.
fn equilateral() -> [Vector3<f64>; 3] {
    [
        Vector3::new(-1.4982, -0.8650, 0.0),
        Vector3::new(1.4982, -0.8650, 0.0),
        Vector3::new(0.0, 1.7300, 0.0),
    ]
}

fn case_a_triad() -> TriadUncertainty {
    TriadUncertainty::isotropic(equilateral(), &NoiseParams::default()).unwrap()
}

#[test]
fn case_a_is_fully_solvable_by_every_method() {
    // Fig. 7.5: formation at the origin, UAV 1.25 m above, 0.1 m / 0.1 m.
    let t = case_a_triad();
    let u = Vector3::new(0.0, 0.0, 1.25);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    for m in Method::ALL {
        let sm = solvability(&t, &u, m, 20_000, &mut rng).unwrap();
        eprintln!("case A {m}: {sm:.5}");
        assert!(
            sm >= 0.995,
            "case A, {m}: SM = {sm:.4}, expected 1.00 to two decimals"
        );
    }
}

#[test]
fn pairwise_criterion_misses_the_height_condition_near_the_base_plane() {
    // Receiver just above the base plane, inside the triangle: every pair of
    // spheres still meets, but about half the draws have no real height.
    let t = case_a_triad();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    for u in [
        Vector3::new(0.0, 0.0, 0.05),
        Vector3::new(3.0, 2.0, 0.1),
        Vector3::new(-5.0, 4.0, 0.0),
    ] {
        let pairwise_mc = solvability_pairwise_mc(&t, &u, 20_000, &mut rng).unwrap();
        let exact_mc = solvability_exact_mc(&t, &u, 20_000, &mut rng).unwrap();
        eprintln!("near plane {u:?}: pairwise-mc {pairwise_mc:.4} exact-mc {exact_mc:.4}");
        assert!(pairwise_mc > 0.95, "pairwise-mc at {u:?}: {pairwise_mc}");
        assert!(exact_mc < 0.6, "exact-mc at {u:?}: {exact_mc}");
        assert!(
            exact_mc < pairwise_mc - 0.35,
            "exact-mc {exact_mc} vs pairwise-mc {pairwise_mc}"
        );
    }
}

#[test]
fn pairwise_closed_form_agrees_with_pairwise_monte_carlo() {
    // Over the acceptance grid at three heights. The closed form (Eq. 7.19)
    // is the minimum of the three pair probabilities; the Monte Carlo counts
    // the three pairs jointly, so it is lower where two pairs are tight at
    // once (next to a station in the base plane). It can also be higher:
    // within about a sigma of a station `pair_probability` counts two
    // overlapping failures twice (see its doc; 0.000 vs 0.333 at mean range 0),
    // and the grid points here (0.27 m from station 3 at best) see up to 0.015.
    let t = case_a_triad();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    // Measured (seed 3, 20,000 samples): worst 0.186 / 0.113 / 0.048 and mean
    // 0.0096 / 0.0079 / 0.0051 at z = 0 / 0.5 / 1.25 m; the Monte Carlo exceeds
    // the closed form by at most 0.015 (its noise, 0.0035, plus the second-order
    // lengthening of the noisy station distance, which the thesis' Gaussian
    // d of Eq. 7.12 leaves out).
    for (z, want_worst, want_mean) in [(0.0, 0.21, 0.012), (0.5, 0.13, 0.010), (1.25, 0.06, 0.007)] {
        let (mut worst, mut sum, mut n, mut above) = (0.0f64, 0.0, 0.0, 0.0f64);
        for iy in -8..=8 {
            for ix in -8..=8 {
                let u = Vector3::new(ix as f64, iy as f64, z);
                let closed = solvability_pairwise(&t, &u).unwrap();
                let mc = solvability_pairwise_mc(&t, &u, 20_000, &mut rng).unwrap();
                let e = (closed - mc).abs();
                worst = worst.max(e);
                above = above.max(mc - closed);
                sum += e;
                n += 1.0;
            }
        }
        eprintln!(
            "z = {z}: worst {worst:.4}, mean {:.5}, max(mc - closed) {above:.4}",
            sum / n
        );
        assert!(
            worst < want_worst,
            "z = {z}: worst |pairwise - pairwise-mc| = {worst:.4} >= {want_worst}"
        );
        assert!(
            sum / n < want_mean,
            "z = {z}: mean |pairwise - pairwise-mc| = {:.5} >= {want_mean}",
            sum / n
        );
        assert!(
            above < 0.02,
            "z = {z}: pairwise-mc above the min of the pairs by {above:.4}"
        );
    }
}

#[test]
fn height_condition_implies_pairwise_condition() {
    // exact-mc counts only D(p1,p2,p3,pu) >= 0; on the same draws every such
    // draw must also pass the pairwise test, so exact-mc <= pairwise-mc.
    let t = case_a_triad();
    for (i, u) in [
        Vector3::new(0.3, 0.2, 0.02),
        Vector3::new(6.0, -1.0, 0.5),
        Vector3::new(-2.0, 7.0, 1.25),
    ]
    .iter()
    .enumerate()
    {
        let mut a = Xoshiro256PlusPlus::seed_from_u64(10 + i as u64);
        let mut b = a.clone();
        let exact = solvability_exact_mc(&t, u, 50_000, &mut a).unwrap();
        let pairwise = solvability_pairwise_mc(&t, u, 50_000, &mut b).unwrap();
        eprintln!("{u:?}: exact-mc {exact:.4} pairwise-mc {pairwise:.4}");
        assert!(
            exact <= pairwise,
            "same draws at {u:?}: exact-mc {exact} > pairwise-mc {pairwise}"
        );
    }
}

#[test]
fn monte_carlo_is_deterministic_from_the_seed() {
    let t = case_a_triad();
    let u = Vector3::new(4.0, 1.0, 0.5);
    let run =
        |seed| solvability_exact_mc(&t, &u, 5_000, &mut Xoshiro256PlusPlus::seed_from_u64(seed)).unwrap();
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8), "different seeds gave the same estimate");
}

#[test]
fn sample_bank_estimates_match_fresh_draws() {
    // Common random numbers change which draws are used, not what is estimated.
    let t = case_a_triad();
    let cov = Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.0));
    let bank = SampleBank::draw(
        &equilateral(),
        &[cov; 3],
        100_000,
        &mut Xoshiro256PlusPlus::seed_from_u64(5),
    )
    .unwrap();
    let tb = TriadBank::new(&bank, [0, 1, 2], &t).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(6);
    for u in [
        Vector3::new(1.0, 1.0, 0.5),
        Vector3::new(-6.0, 3.0, 1.25),
        Vector3::new(0.0, -4.0, 0.2),
    ] {
        let fresh_exact = solvability_exact_mc(&t, &u, 100_000, &mut rng).unwrap();
        let fresh_pair = solvability_pairwise_mc(&t, &u, 100_000, &mut rng).unwrap();
        let (be, bp) = (
            tb.solvability_exact_mc(&u).unwrap(),
            tb.solvability_pairwise_mc(&u).unwrap(),
        );
        eprintln!(
            "{u:?}: exact fresh {fresh_exact:.4} bank {be:.4}; pairwise fresh {fresh_pair:.4} bank {bp:.4}"
        );
        // Two independent estimates with standard error <= 0.0016 each.
        assert!(
            (fresh_exact - be).abs() < 0.01,
            "exact-mc fresh {fresh_exact} vs bank {be}"
        );
        assert!(
            (fresh_pair - bp).abs() < 0.01,
            "pairwise-mc fresh {fresh_pair} vs bank {bp}"
        );
    }
}

#[test]
fn zero_noise_gives_the_deterministic_answer() {
    let zero = NoiseParams {
        sigma_p_m: 0.0,
        sigma_pz_m: 0.0,
        sigma_l_m: 0.0,
    };
    let t = TriadUncertainty::isotropic(equilateral(), &zero).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
    for m in Method::ALL {
        let sm = solvability(&t, &Vector3::new(2.0, 5.0, 0.8), m, 100, &mut rng).unwrap();
        assert_eq!(sm, 1.0, "{m} without noise above the plane: {sm}");
    }
    // pair_probability is the deterministic sphere test without noise.
    assert_eq!(pair_probability(1.0, 1.0, 3.0, 0.0, 0.0).unwrap(), 0.0);
}
