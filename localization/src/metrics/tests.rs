use nalgebra::{Matrix3, Vector2, Vector3};

use super::*;
use crate::estimator::VelocityModel;
use crate::mrl::RangeUsed;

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
