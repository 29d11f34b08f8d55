//! Triad selection (Ch. 8.2, Sec. 9.1), formation control (Eq. 8.3-8.12) and
//! formation initialisation (Eq. 10.1-10.6) as a user of the crate sees them.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use robots::wrap_angle;
use std::f64::consts::{FRAC_PI_2, PI};

use localization::LocalizationError;
use localization::formation::{
    ControlMode, FormationController, FormationControllerConfig, HeadingRule, formation_center,
    formation_heading, rotation_velocity,
};
use localization::init::{Placement, SideLengths, positions_from_sides, positions_from_sides_at};
use localization::propagation::{StationCovariances, dop, sep_det, trilaterate_with_covariance};
use localization::triad::{
    GeometryScorer, SEC_9_1_DOP_THRESHOLD, Triad, TriadPolicy, TriadScorer, TriadSelector, nearest_triad,
};
use localization::trilateration::TrilaterationConfig;
use nalgebra::{Vector2, Vector3};

/// Eq. (9.1)-(9.5): the five static robots of Sec. 9.1.
fn linear_five() -> [Vector3<f64>; 5] {
    [
        Vector3::new(-4.4947, -3.4600, 0.0),
        Vector3::new(0.0, 3.4600, 0.0),
        Vector3::new(7.4911, -2.5950, 0.0),
        Vector3::new(14.9822, 1.7300, 0.0),
        Vector3::new(22.4734, -5.1900, 0.0),
    ]
}

/// A scorer with DOP from Eq. (6.8) and closures for SEP and solvability.
struct TestScorer<S, V> {
    sep: S,
    solvability: V,
}

impl<S, V> TriadScorer for TestScorer<S, V>
where
    S: Fn(&Triad) -> localization::Result<f64>,
    V: Fn(&Triad) -> localization::Result<f64>,
{
    fn dop(
        &self,
        _triad: &Triad,
        stations: &[Vector3<f64>; 3],
        receiver: &Vector3<f64>,
    ) -> localization::Result<f64> {
        dop(stations, receiver)
    }

    fn sep(
        &self,
        triad: &Triad,
        _stations: &[Vector3<f64>; 3],
        _receiver: &Vector3<f64>,
    ) -> localization::Result<f64> {
        (self.sep)(triad)
    }

    fn solvability(
        &self,
        triad: &Triad,
        _stations: &[Vector3<f64>; 3],
        _receiver: &Vector3<f64>,
    ) -> localization::Result<f64> {
        (self.solvability)(triad)
    }
}

fn dop_only()
-> TestScorer<impl Fn(&Triad) -> localization::Result<f64>, impl Fn(&Triad) -> localization::Result<f64>> {
    let unsupported = |_: &Triad| Err(LocalizationError::Unsupported { what: "test" });
    TestScorer {
        sep: unsupported,
        solvability: unsupported,
    }
}

#[test]
fn linear_five_dop_threshold_passes_f123_f234_f345_in_order() {
    // Sec. 9.1: the UAV flies straight along x at 1 m/s past five static robots;
    // the MRL runs at 100 Hz (Ch. 10), so one sample every 0.01 m. The thesis
    // gives neither the height nor the y of the path: y = 0 (between the
    // robots) and heights of 2, 3 and 4 m, from x = -10 m to x = 30 m. DOP is
    // the crate's Eq. (6.8) through the default GeometryScorer.
    let stations = linear_five();
    let covariances = [nalgebra::Matrix3::identity() * 1e-4; 5];
    let range_var = [0.05_f64 * 0.05; 5];
    let scorer = GeometryScorer::new(&covariances, &range_var).unwrap();
    for height_m in [2.0, 3.0, 4.0] {
        let mut selector = TriadSelector::new(TriadPolicy::sec_9_1(), 5).unwrap();
        let mut sequence: Vec<usize> = Vec::new();
        let mut switches: Vec<(f64, usize)> = Vec::new();
        for step in 0..=4000 {
            let x = -10.0 + 0.01 * f64::from(step);
            let receiver = Vector3::new(x, 0.0, height_m);
            let before = selector.current();
            let triad = selector.select(&stations, &receiver, &scorer).unwrap();
            if sequence.last() != Some(&triad.number) {
                sequence.push(triad.number);
                switches.push((x, triad.number));
                if let Some(old) = before {
                    let old_dop = dop(&old.stations(&stations).unwrap(), &receiver).unwrap();
                    let new_dop = dop(&triad.stations(&stations).unwrap(), &receiver).unwrap();
                    assert!(
                        old_dop >= SEC_9_1_DOP_THRESHOLD && new_dop < SEC_9_1_DOP_THRESHOLD,
                        "switch {old} -> {triad} at x = {x:.2}: DOP {old_dop:.3} -> {new_dop:.3}"
                    );
                }
            }
        }
        println!("z = {height_m} m: switches (x, triad) {switches:?}");
        assert_eq!(
            sequence,
            vec![1, 7, 10],
            "height {height_m} m: measured {switches:?}, expected f123 -> f234 -> f345"
        );
    }
}

#[test]
fn dop_threshold_keeps_the_lowest_dop_when_none_is_below_threshold() {
    let stations = linear_five();
    let scorer = dop_only();
    // Far away along x every triad has a DOP above 3: the selector must not
    // fail, and must end on the order's lowest-DOP triad.
    let receiver = Vector3::new(200.0, 0.0, 2.0);
    let mut selector = TriadSelector::new(TriadPolicy::sec_9_1(), 5).unwrap();
    let chosen = selector.select(&stations, &receiver, &scorer).unwrap();
    let dops: Vec<(usize, f64)> = localization::triad::all_triads(5)
        .iter()
        .map(|t| {
            let d = dop(&t.stations(&stations).unwrap(), &receiver).unwrap();
            (t.number, d)
        })
        .collect();
    assert!(
        dops.iter().all(|(_, d)| *d >= SEC_9_1_DOP_THRESHOLD),
        "setup: all DOPs should exceed 3, got {dops:?}"
    );
    let lowest = dops
        .iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(n, _)| *n)
        .unwrap();
    assert_eq!(chosen.number, lowest, "chose {chosen}, DOPs {dops:?}");
}

#[test]
fn failing_triads_are_skipped() {
    // Robots 1, 2, 3 on one line: f123 (the first of the order) cannot
    // trilaterate a receiver in their vertical plane; the selector moves on.
    let mut stations = linear_five();
    stations[0] = Vector3::new(0.0, 0.0, 0.0);
    stations[1] = Vector3::new(1.0, 0.0, 0.0);
    stations[2] = Vector3::new(2.0, 0.0, 0.0);
    let receiver = Vector3::new(1.0, 0.0, 2.0);
    let scorer = dop_only();
    assert!(dop(&[stations[0], stations[1], stations[2]], &receiver).is_err());
    let mut selector = TriadSelector::new(TriadPolicy::sec_9_1(), 5).unwrap();
    let chosen = selector.select(&stations, &receiver, &scorer).unwrap();
    assert_ne!(chosen.number, 1, "kept the collinear f123");
    let d = dop(&chosen.stations(&stations).unwrap(), &receiver).unwrap();
    assert!(d.is_finite(), "{chosen} has DOP {d}");

    let mut nearest = TriadSelector::new(TriadPolicy::Nearest, 5).unwrap();
    let chosen = nearest.select(&stations, &receiver, &scorer).unwrap();
    assert_ne!(chosen.robots, [1, 2, 3], "nearest kept the collinear f123");
}

#[test]
fn nearest_policy_matches_eq_8_2_on_true_ranges() {
    let stations = linear_five();
    let scorer = dop_only();
    let mut selector = TriadSelector::new(TriadPolicy::Nearest, 5).unwrap();
    for x in [-6.0, 0.0, 4.0, 11.0, 18.0, 25.0] {
        let receiver = Vector3::new(x, 0.5, 2.0);
        let ranges: Vec<f64> = stations.iter().map(|p| (p - receiver).norm()).collect();
        let by_ranges = nearest_triad(&ranges).unwrap();
        let chosen = selector.select(&stations, &receiver, &scorer).unwrap();
        assert_eq!(
            chosen, by_ranges,
            "x = {x}: selector {chosen}, Eq. 8.2 {by_ranges}"
        );
    }
}

#[test]
fn min_sep_and_max_solvability_pick_the_extreme_and_skip_failures() {
    let stations = linear_five();
    let receiver = Vector3::new(5.0, 0.0, 2.0);
    // SEP: triad 4 would be best but fails; 8 is the best usable one.
    let scorer = TestScorer {
        sep: |t: &Triad| match t.number {
            4 => Err(LocalizationError::NoRealHeight { cm_det: -1.0 }),
            6 => Ok(f64::NAN),
            n => Ok(1.0 + (n as f64 - 8.0).abs()),
        },
        solvability: |t: &Triad| match t.number {
            2 => Ok(0.99),
            3 => Ok(f64::INFINITY), // not a usable score
            n => Ok(0.5 + 0.01 * n as f64),
        },
    };
    let mut sep = TriadSelector::new(TriadPolicy::MinSep, 5).unwrap();
    let t = sep.select(&stations, &receiver, &scorer).unwrap();
    assert_eq!(t.number, 8, "min-sep chose {t}");
    let mut solv = TriadSelector::new(TriadPolicy::MaxSolvability, 5).unwrap();
    let t = solv.select(&stations, &receiver, &scorer).unwrap();
    assert_eq!(t.number, 2, "max-solvability chose {t}");
}

#[test]
fn min_sep_with_geometry_scorer_avoids_the_uncertain_robot() {
    // Robot 2 has lost its localisation (sigma 1 m, the others 1 cm): near
    // robots 1-3 the min-SEP triad leaves it out, and its SEP is the smallest
    // of all triads.
    let stations = linear_five();
    let good = nalgebra::Matrix3::identity() * 1e-4;
    let mut covariances = [good; 5];
    covariances[1] = nalgebra::Matrix3::identity();
    let range_var = [0.05_f64 * 0.05; 5];
    let scorer = GeometryScorer::new(&covariances, &range_var).unwrap();
    let receiver = Vector3::new(1.0, 0.0, 2.0);
    let sep_of = |t: &Triad| {
        let s = t.stations(&stations).unwrap();
        let ranges = s.map(|p| (receiver - p).norm());
        let [i, j, k] = t.indices();
        let q = StationCovariances {
            stations: [covariances[i], covariances[j], covariances[k]],
            range_var_m2: [range_var[i], range_var[j], range_var[k]],
        };
        let fix = trilaterate_with_covariance(&s, &ranges, &q, &TrilaterationConfig::default()).unwrap();
        sep_det(&fix.covariance).unwrap()
    };
    let mut selector = TriadSelector::new(TriadPolicy::MinSep, 5).unwrap();
    let chosen = selector.select(&stations, &receiver, &scorer).unwrap();
    let seps: Vec<(usize, f64)> = localization::triad::all_triads(5)
        .iter()
        .map(|t| (t.number, sep_of(t)))
        .collect();
    assert!(
        !chosen.robots.contains(&2),
        "min-sep chose {chosen}, SEPs {seps:?}"
    );
    let chosen_sep = sep_of(&chosen);
    assert!(
        seps.iter().all(|(_, s)| chosen_sep <= *s),
        "{chosen} SEP {chosen_sep} not minimal: {seps:?}"
    );
    // Without a solvability function the max-solvability policy says so.
    let mut solv = TriadSelector::new(TriadPolicy::MaxSolvability, 5).unwrap();
    assert!(matches!(
        solv.select(&stations, &receiver, &scorer),
        Err(LocalizationError::Unsupported { .. })
    ));
    let oracle = |t: &Triad, _: &[Vector3<f64>; 3], _: &Vector3<f64>| Ok(t.number as f64 / 10.0);
    let with_solv = scorer.with_solvability(&oracle);
    assert_eq!(solv.select(&stations, &receiver, &with_solv).unwrap().number, 10);
}

#[test]
fn missing_score_is_reported_not_skipped() {
    let stations = linear_five();
    let receiver = Vector3::new(5.0, 0.0, 2.0);
    let mut sep = TriadSelector::new(TriadPolicy::MinSep, 5).unwrap();
    let err = sep.select(&stations, &receiver, &dop_only()).unwrap_err();
    assert!(
        matches!(err, LocalizationError::Unsupported { .. }),
        "got {err:?}"
    );
    assert_eq!(sep.current(), None);
}

#[test]
fn all_failing_triads_give_no_valid_triad() {
    let stations = linear_five();
    let receiver = Vector3::new(5.0, 0.0, 2.0);
    let scorer = TestScorer {
        sep: |_: &Triad| Err(LocalizationError::NoRealHeight { cm_det: -1.0 }),
        solvability: |_: &Triad| Ok(0.5),
    };
    let mut sep = TriadSelector::new(TriadPolicy::MinSep, 5).unwrap();
    assert_eq!(
        sep.select(&stations, &receiver, &scorer),
        Err(LocalizationError::NoValidTriad { candidates: 10 })
    );
}

#[test]
fn selector_rejects_bad_order_and_station_count() {
    let policy = TriadPolicy::DopThreshold {
        threshold: 3.0,
        order: vec![1, 11],
    };
    assert!(matches!(
        TriadSelector::new(policy, 5),
        Err(LocalizationError::TriadNumberOutOfRange {
            number: 11,
            count: 10
        })
    ));
    let mut s = TriadSelector::new(TriadPolicy::Nearest, 5).unwrap();
    let four = &linear_five()[..4];
    assert!(s.select(four, &Vector3::zeros(), &dop_only()).is_err());
}

// ---------------------------------------------------------------- formation

fn ch10_formation_at(center: Vector2<f64>, heading_rad: f64) -> [Vector3<f64>; 3] {
    positions_from_sides_at(
        &SideLengths::CH_10,
        &Placement {
            center_m: Vector3::new(center.x, center.y, 0.0),
            heading_rad,
        },
    )
    .unwrap()
}

fn linear_only(k_xy: f64, follow_distance_m: f64) -> FormationController {
    FormationController::new(FormationControllerConfig {
        mode: ControlMode::Linear,
        k_xy,
        follow_distance_m,
        ..Default::default()
    })
    .unwrap()
}

#[test]
fn follow_term_is_zero_inside_the_distance_threshold() {
    let robots = ch10_formation_at(Vector2::new(1.0, 2.0), 0.3);
    let mut ctl = linear_only(0.4, 1.0);
    let receiver = Vector3::new(1.6, 2.7, 1.5); // l_Cu = 0.92 m < 1 m
    let cmd = ctl.control(&robots, &receiver, &|_: f64| 1.0).unwrap();
    assert!(
        (cmd.status.l_cu_m - 0.6_f64.hypot(0.7)).abs() < 1e-12,
        "l_Cu {}",
        cmd.status.l_cu_m
    );
    assert!(!cmd.status.linear_active);
    for v in &cmd.velocities_m_s {
        assert_eq!(*v, Vector2::zeros(), "velocity {v} inside the threshold");
    }
}

#[test]
fn follow_term_points_at_the_receiver_with_magnitude_k_xy_l_cu() {
    let robots = ch10_formation_at(Vector2::new(1.0, 2.0), 0.3);
    let mut ctl = linear_only(0.4, 1.0);
    let receiver = Vector3::new(4.0, -2.0, 1.5); // l_Cu = 5 m
    let cmd = ctl.control(&robots, &receiver, &|_: f64| 1.0).unwrap();
    let center = formation_center(&robots).unwrap();
    let n_cu = (receiver.xy() - center).normalize();
    assert!(cmd.status.linear_active);
    for v in &cmd.velocities_m_s {
        let magnitude = v.norm();
        assert!(
            (magnitude - 0.4 * 5.0).abs() < 1e-12,
            "|v| = {magnitude}, expected 2.0"
        );
        assert!(
            (v.normalize() - n_cu).norm() < 1e-12,
            "direction {v}, expected {n_cu}"
        );
    }
    assert!(
        (cmd.status.u_c.xy() - 2.0 * n_cu).norm() < 1e-12,
        "u_C {}",
        cmd.status.u_c
    );
}

#[test]
fn rotation_velocities_are_tangent_and_carry_no_net_translation() {
    let robots = ch10_formation_at(Vector2::new(-0.5, 1.5), 1.1);
    let center = formation_center(&robots).unwrap();
    let (omega, dt) = (0.4, 0.05);
    let half_step = nalgebra::Rotation2::new(0.5 * omega * dt);
    let mut sum = Vector2::zeros();
    for p in &robots {
        let r = p.xy() - center;
        let v = rotation_velocity(&p.xy(), &center, omega, dt);
        sum += v;
        // Tangent at the half-step angle, exact chord length, and on the circle
        // after one step.
        let radial = half_step * r;
        assert!(v.dot(&radial).abs() < 1e-12, "v . r_mid = {}", v.dot(&radial));
        let chord = 2.0 * r.norm() * (0.5 * omega * dt).sin() / dt;
        assert!(
            (v.norm() - chord).abs() < 1e-12,
            "|v| {} vs chord {chord}",
            v.norm()
        );
        let after = p.xy() + v * dt - center;
        assert!((after.norm() - r.norm()).abs() < 1e-12, "radius drifted");
        // Counter-clockwise for positive omega.
        assert!(r.perp(&v) > 0.0, "rotation sense for omega > 0");
        // Close to omega x r for a small step.
        let tangent = omega * Vector2::new(-r.y, r.x);
        assert!(
            (v - tangent).norm() <= omega * omega * dt * r.norm(),
            "v {v} vs {tangent}"
        );
    }
    assert!(sum.norm() < 1e-12, "sum of rotation velocities {sum}");
}

/// Moves the robots one step with the commanded velocities.
fn integrate(robots: &mut [Vector3<f64>; 3], velocities: &[Vector2<f64>], dt_s: f64) {
    for (p, v) in robots.iter_mut().zip(velocities) {
        p.x += v.x * dt_s;
        p.y += v.y * dt_s;
    }
}

#[test]
fn angular_mode_turns_the_formation_to_the_solvability_peak() {
    // Synthetic solvability: a Gaussian in the absolute heading, peaked at
    // psi_star, unknown to the controller.
    let psi_star = 2.2;
    let solvability_at = |heading: f64| (-wrap_angle(heading - psi_star).powi(2) / 0.5).exp();
    for start in [psi_star - 1.5, psi_star + 2.5] {
        let mut robots = ch10_formation_at(Vector2::new(0.3, -0.2), wrap_angle(start));
        let center0 = formation_center(&robots).unwrap();
        let cfg = FormationControllerConfig {
            mode: ControlMode::Angular,
            heading_rule: HeadingRule::MaxSolvability,
            angle_tolerance_rad: 0.01,
            ..Default::default()
        };
        let dt = cfg.dt_s;
        let mut ctl = FormationController::new(cfg).unwrap();
        let receiver = Vector3::new(5.0, 5.0, 2.0);
        let mut steps = 0;
        loop {
            let psi_c = formation_heading(&robots).unwrap();
            let oracle = |rotation: f64| solvability_at(psi_c + rotation);
            let cmd = ctl.control(&robots, &receiver, &oracle).unwrap();
            integrate(&mut robots, &cmd.velocities_m_s, dt);
            steps += 1;
            if !ctl.is_rotating() || steps > 2000 {
                break;
            }
        }
        let psi_c = formation_heading(&robots).unwrap();
        let err = wrap_angle(psi_c - psi_star);
        println!("start {start:.3}: psi_C {psi_c:.4} after {steps} steps, error {err:.2e}");
        assert!(steps < 2000, "did not converge");
        assert!(err.abs() < 0.02, "psi_C {psi_c}, peak {psi_star}, error {err}");
        let center = formation_center(&robots).unwrap();
        assert!(
            (center - center0).norm() < 1e-9,
            "centre moved {}",
            (center - center0).norm()
        );
        let sides = [
            (robots[0] - robots[1]).norm(),
            (robots[0] - robots[2]).norm(),
            (robots[1] - robots[2]).norm(),
        ];
        assert!((sides[0] - 0.98).abs() < 1e-9, "shape changed: {sides:?}");
    }
}

#[test]
fn face_receiver_rule_turns_the_front_towards_the_uav_when_solvability_drops() {
    let mut robots = ch10_formation_at(Vector2::new(0.0, 0.0), FRAC_PI_2);
    let receiver = Vector3::new(-3.0, -1.0, 2.0);
    let psi_u = (-1.0_f64).atan2(-3.0);
    let cfg = FormationControllerConfig {
        mode: ControlMode::Angular,
        ..Default::default()
    };
    let dt = cfg.dt_s;
    let mut ctl = FormationController::new(cfg).unwrap();
    // Solvable as is: nothing moves.
    let cmd = ctl.control(&robots, &receiver, &|_: f64| 0.99).unwrap();
    assert!(!cmd.status.angular_active && cmd.status.psi_e_rad == 0.0);
    // Solvability drops: the correction starts and runs to the end even though
    // the oracle keeps reporting the low value.
    let mut steps = 0;
    loop {
        let cmd = ctl.control(&robots, &receiver, &|_: f64| 0.5).unwrap();
        if steps == 0 {
            let expected = wrap_angle(psi_u - FRAC_PI_2);
            assert!(
                (cmd.status.psi_e_rad - expected).abs() < 1e-9,
                "psi_e {}",
                cmd.status.psi_e_rad
            );
            assert!(
                (cmd.status.u_c.z - 0.5).abs() < 1e-12,
                "omega clipped to +0.5 (psi_e = +1.89 rad, the short way), got {}",
                cmd.status.u_c.z
            );
        }
        integrate(&mut robots, &cmd.velocities_m_s, dt);
        steps += 1;
        if !ctl.is_rotating() || steps > 2000 {
            break;
        }
    }
    let err = wrap_angle(formation_heading(&robots).unwrap() - psi_u);
    assert!(
        err.abs() < 0.02,
        "front {err} rad off the UAV after {steps} steps"
    );
}

#[test]
fn combined_mode_adds_follow_and_rotation_and_none_mode_stays_still() {
    // Front at +y, UAV on +x: psi_e = -pi/2.
    let robots = ch10_formation_at(Vector2::new(0.0, 0.0), FRAC_PI_2);
    let receiver = Vector3::new(3.0, 0.0, 2.0);
    let low = |_: f64| 0.1;
    let mut combined = FormationController::new(FormationControllerConfig::default()).unwrap();
    let cmd = combined.control(&robots, &receiver, &low).unwrap();
    assert!(cmd.status.linear_active && cmd.status.angular_active);
    assert!(
        (cmd.status.psi_e_rad + FRAC_PI_2).abs() < 1e-12,
        "psi_e {}",
        cmd.status.psi_e_rad
    );
    let center = formation_center(&robots).unwrap();
    for (p, v) in robots.iter().zip(&cmd.velocities_m_s) {
        let expected =
            0.2 * (receiver.xy() - center) + rotation_velocity(&p.xy(), &center, cmd.status.u_c.z, 0.05);
        assert!((v - expected).norm() < 1e-12, "v {v}, expected {expected}");
    }
    let mut none = FormationController::new(FormationControllerConfig {
        mode: ControlMode::None,
        ..Default::default()
    })
    .unwrap();
    let cmd = none.control(&robots, &receiver, &low).unwrap();
    assert!(cmd.velocities_m_s.iter().all(|v| *v == Vector2::zeros()));
}

#[test]
fn speed_limit_scales_the_follow_velocity_and_omega_by_the_same_factor() {
    // One factor s on v_xy and on omega_C (Eq. 8.11), not on the summed velocities: the
    // rotation part stays the exact chord about the centre, so the shape is kept.
    let robots = ch10_formation_at(Vector2::new(0.0, 0.0), 0.0);
    let receiver = Vector3::new(3.0, 4.0, 2.0);
    let mut free = FormationController::new(FormationControllerConfig::default()).unwrap();
    let mut limited = FormationController::new(FormationControllerConfig {
        max_speed_m_s: Some(0.1),
        ..Default::default()
    })
    .unwrap();
    let low = |_: f64| 0.1;
    let a = free.control(&robots, &receiver, &low).unwrap();
    let b = limited.control(&robots, &receiver, &low).unwrap();
    let fastest = b.velocities_m_s.iter().map(|v| v.norm()).fold(0.0, f64::max);
    assert!((fastest - 0.1).abs() < 1e-12, "fastest robot {fastest} m/s");
    let s = b.status.u_c.z / a.status.u_c.z;
    assert!(s > 0.0 && s < 1.0, "scale {s}");
    assert!((b.status.u_c.xy() - s * a.status.u_c.xy()).norm() < 1e-15);
    let center = formation_center(&robots).unwrap();
    for (p, vb) in robots.iter().zip(&b.velocities_m_s) {
        let expected = s * a.status.u_c.xy() + rotation_velocity(&p.xy(), &center, b.status.u_c.z, 0.05);
        assert!((vb - expected).norm() < 1e-12, "{vb} is not {expected}");
    }
}

// --------------------------------------------------------------------- init

#[test]
fn ch10_sides_are_reproduced_by_the_law_of_cosines() {
    let sides = SideLengths::CH_10;
    let p = positions_from_sides(&sides).unwrap();
    let measured = [(p[0] - p[1]).norm(), (p[0] - p[2]).norm(), (p[1] - p[2]).norm()];
    let expected = [0.98, 0.92, 0.95];
    for (m, e) in measured.iter().zip(expected) {
        assert!((m - e).abs() < 1e-12, "side {m}, expected {e}");
    }
    assert_eq!(p[0], Vector3::zeros(), "Eq. 10.1");
    assert_eq!(p[1], Vector3::new(0.98, 0.0, 0.0), "Eq. 10.2");
    assert!(p[2].y < 0.0, "Eq. 10.5 puts robot 3 at negative y, got {}", p[2]);

    let placement = Placement {
        center_m: Vector3::new(2.0, -1.0, 0.3),
        heading_rad: -2.5,
    };
    let q = positions_from_sides_at(&sides, &placement).unwrap();
    let measured = [(q[0] - q[1]).norm(), (q[0] - q[2]).norm(), (q[1] - q[2]).norm()];
    for (m, e) in measured.iter().zip(expected) {
        assert!((m - e).abs() < 1e-12, "placed side {m}, expected {e}");
    }
    let center = formation_center(&q).unwrap();
    assert!(
        (center - Vector2::new(2.0, -1.0)).norm() < 1e-12,
        "centre {center}"
    );
    let heading = formation_heading(&q).unwrap();
    assert!(wrap_angle(heading + 2.5).abs() < 1e-12, "heading {heading}");
    assert!(q.iter().all(|p| p.z == 0.3), "robot heights {q:?}");
    // Same handedness as Eq. 10.1-10.5: 1-2-3 clockwise seen from above.
    let cross = (q[1] - q[0]).xy().perp(&(q[2] - q[0]).xy());
    assert!(cross < 0.0, "orientation flipped: cross {cross}");
}

#[test]
fn impossible_triangle_is_a_typed_error() {
    let sides = SideLengths {
        l12_m: 0.98,
        l13_m: 0.3,
        l23_m: 0.5,
    };
    assert_eq!(
        positions_from_sides(&sides),
        Err(LocalizationError::ImpossibleTriangle {
            l12_m: 0.98,
            l13_m: 0.3,
            l23_m: 0.5
        })
    );
    let negative = SideLengths {
        l23_m: -0.95,
        ..SideLengths::CH_10
    };
    assert!(matches!(
        positions_from_sides(&negative),
        Err(LocalizationError::InvalidParameter { name: "l23_m", .. })
    ));
    assert!(
        positions_from_sides_at(
            &SideLengths::CH_10,
            &Placement {
                center_m: Vector3::new(f64::NAN, 0.0, 0.0),
                heading_rad: PI
            }
        )
        .is_err()
    );
}

// ------------------------------------------------------- max-solvability lock

/// One run of the two-lobe experiment: returns (psi_C true per step, omega_C
/// per step, psi_e per step).
fn two_lobe_run(steps: usize, jitter_m: f64, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};
    let sides = SideLengths {
        l12_m: 1.2,
        l13_m: 0.8,
        l23_m: 0.8,
    };
    let mut robots = positions_from_sides_at(
        &sides,
        &Placement {
            center_m: Vector3::new(0.0, 0.0, 0.2),
            heading_rad: 0.0,
        },
    )
    .unwrap();
    // UAV straight ahead: psi_u = 0 = psi_C.
    let receiver = Vector3::new(1.4, 0.0, 1.0);
    let cfg = FormationControllerConfig {
        mode: ControlMode::Angular,
        heading_rule: HeadingRule::MaxSolvability,
        ..Default::default()
    };
    let dt = cfg.dt_s;
    let mut ctl = FormationController::new(cfg).unwrap();
    let mut rng = StdRng::seed_from_u64(seed);
    let (mut psi_c, mut omega, mut psi_e) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..steps {
        let estimated: Vec<Vector3<f64>> = robots
            .iter()
            .map(|p| {
                p + Vector3::new(
                    rng.random_range(-jitter_m..=jitter_m),
                    rng.random_range(-jitter_m..=jitter_m),
                    0.0,
                )
            })
            .collect();
        let psi_c_est = formation_heading(&estimated).unwrap();
        let oracle = |rotation: f64| two_lobe_solvability(psi_c_est + rotation);
        let cmd = ctl.control(&estimated, &receiver, &oracle).unwrap();
        integrate(&mut robots, &cmd.velocities_m_s, dt);
        psi_c.push(formation_heading(&robots).unwrap());
        omega.push(cmd.status.u_c.z);
        psi_e.push(cmd.status.psi_e_rad);
    }
    (psi_c, omega, psi_e)
}

/// A synthetic solvability over the absolute heading with two exactly equal
/// lobes at +-1.4 rad (about +-80 deg, where `solvability_exact` puts them for
/// the isosceles 1.2/0.8/0.8 m triad with the UAV ahead), 0.99 at the peaks,
/// 0.817 straight ahead.
fn two_lobe_solvability(heading_rad: f64) -> f64 {
    let g = |x: f64| (-wrap_angle(x).powi(2) / (2.0 * 0.5 * 0.5)).exp();
    0.81 + 0.18 * (g(heading_rad - 1.4) + g(heading_rad + 1.4))
}

/// Symptom: with [`HeadingRule::MaxSolvability`] an isosceles formation facing
/// the UAV dithered in place instead of turning to either of its two equal
/// solvability lobes. Cause: the global search was re-run every step and its
/// ties only broke on exact equality, so 3 mm of noise in the estimated robot
/// positions (and the 5 deg grid's phase) picked the lobe anew each step.
///
/// Measured before the fix (this test, seed 7, 3 mm uniform jitter per robot
/// and axis, 200 steps at 20 Hz): omega_C changed sign on 198 of 199 steps,
/// psi_e jumped between -1.454 and +1.399 rad, psi_C was 0.0501 rad after 80
/// steps and 0.0515 rad after 200, the solvability stayed at 0.8174 (threshold
/// 0.97). Seeds 1-3 gave the same (198 flips, psi_C -0.051..0.050 rad after 200
/// steps), and so did zero jitter (198 flips, psi_C 0.0500 rad): the 5 deg grid's
/// phase alone is enough to flip the choice once the formation has turned a
/// little.
#[test]
fn max_solvability_turns_monotonically_to_one_of_two_equal_lobes() {
    let (psi_c, omega, psi_e) = two_lobe_run(200, 0.003, 7);
    let flips = omega.windows(2).filter(|w| w[0] * w[1] < 0.0).count();
    let psi_e_min = psi_e.iter().copied().fold(f64::INFINITY, f64::min);
    let psi_e_max = psi_e.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let end = *psi_c.last().unwrap();
    println!(
        "omega sign flips {flips}, psi_e in [{psi_e_min:.3}, {psi_e_max:.3}], psi_C after 80 steps {:.4}, after 200 {end:.4}, SM {:.4} / {:.4}",
        psi_c[79],
        two_lobe_solvability(psi_c[79]),
        two_lobe_solvability(end)
    );
    assert_eq!(flips, 0, "omega_C changed sign {flips} times");
    // The true heading moves one way only (to the lobe of the first search).
    let sense = psi_c[0].signum();
    assert!(
        psi_c.windows(2).all(|w| (w[1] - w[0]) * sense >= -1e-12),
        "psi_C not monotonic"
    );
    assert!(
        (end.abs() - 1.4).abs() < 0.03,
        "psi_C {end:.4}, lobes at +-1.4 rad"
    );
    let sm_end = two_lobe_solvability(end);
    assert!(sm_end > 0.98, "solvability {sm_end:.4} after 200 steps");
    // Above the threshold (0.97) well before the end, and the rotation is over.
    let first_solvable = psi_c
        .iter()
        .position(|&p| two_lobe_solvability(p) > 0.97)
        .unwrap();
    println!("solvability above 0.97 from step {first_solvable}");
    assert!(first_solvable < 100, "solvable only from step {first_solvable}");
    assert!(
        omega[150..].iter().all(|&w| w == 0.0),
        "still rotating: {:?}",
        &omega[150..]
    );
    for seed in 1..=5 {
        let (psi_c, omega, _) = two_lobe_run(200, 0.003, seed);
        let flips = omega.windows(2).filter(|w| w[0] * w[1] < 0.0).count();
        let end = *psi_c.last().unwrap();
        println!(
            "seed {seed}: {flips} sign flips, psi_C {end:.4}, SM {:.4}",
            two_lobe_solvability(end)
        );
        assert_eq!(flips, 0, "seed {seed}");
        assert!(two_lobe_solvability(end) > 0.98, "seed {seed}: psi_C {end}");
    }
}

// ------------------------------------------------- face-receiver vs the map

/// `solvability_exact` of the triad of `sides` (cameras at z = 0.2 m, centre
/// at the origin) turned so that psi_C - psi_u = `relative_rad`, with the UAV
/// `distance_m` out along +x at `height_m`; sigma_p = 0.03 m (x, y),
/// sigma_l = 0.05 m (DESIGN.md's range error).
fn sm_relative_to_uav(sides: &SideLengths, relative_rad: f64, height_m: f64, distance_m: f64) -> f64 {
    use localization::solvability::{NoiseParams, TriadUncertainty, solvability_exact};
    let stations = positions_from_sides_at(
        sides,
        &Placement {
            center_m: Vector3::new(0.0, 0.0, 0.2),
            heading_rad: relative_rad,
        },
    )
    .unwrap();
    let noise = NoiseParams {
        sigma_p_m: 0.03,
        sigma_pz_m: 0.0,
        sigma_l_m: 0.05,
    };
    let triad = TriadUncertainty::isotropic(stations, &noise).unwrap();
    solvability_exact(&triad, &Vector3::new(distance_m, 0.0, height_m)).unwrap()
}

/// The face-receiver rule (Eq. 8.12) turns psi_C towards the UAV, but for the
/// 1.2/0.8/0.8 m triad the crate's solvability is lowest there: the finding
/// documented on [`HeadingRule::FaceReceiver`].
#[test]
fn face_receiver_points_at_the_lowest_solvability_of_an_isosceles_triad() {
    let sides = SideLengths {
        l12_m: 1.2,
        l13_m: 0.8,
        l23_m: 0.8,
    };
    let sm = |deg: f64, h: f64, d: f64| sm_relative_to_uav(&sides, deg.to_radians(), h, d);
    let (ahead, left, right, behind) = (
        sm(0.0, 1.0, 1.4),
        sm(90.0, 1.0, 1.4),
        sm(-90.0, 1.0, 1.4),
        sm(180.0, 1.0, 1.4),
    );
    println!(
        "1.2/0.8/0.8, UAV 1.0 m high, 1.4 m out: SM ahead {ahead:.4}, +90 {left:.4}, -90 {right:.4}, behind {behind:.4}"
    );
    let sweep = |sides: &SideLengths| {
        (-180_i32..180)
            .map(|deg| {
                (
                    deg,
                    sm_relative_to_uav(sides, f64::from(deg).to_radians(), 1.0, 1.4),
                )
            })
            .fold((0_i32, f64::NEG_INFINITY), |b, x| if x.1 > b.1 { x } else { b })
    };
    let (arg, max) = sweep(&sides);
    let (arg10, max10) = sweep(&SideLengths::CH_10);
    println!(
        "max over psi_C - psi_u: 1.2/0.8/0.8 {max:.4} at {arg} deg; 0.98/0.92/0.95 {max10:.4} at {arg10} deg (ahead {:.4})",
        sm_relative_to_uav(&SideLengths::CH_10, 0.0, 1.0, 1.4)
    );
    // The numbers quoted on `HeadingRule::FaceReceiver`.
    assert!(
        ahead < 0.82 && left > 0.95 && behind < 0.87,
        "ahead {ahead}, +90 {left}, behind {behind}"
    );
    assert!(
        ahead < left && ahead < right && ahead < behind,
        "ahead is not the lowest"
    );
    assert!((left - right).abs() < 1e-9, "mirror symmetry: {left} vs {right}");
    assert!(
        (arg.abs() - 78).abs() <= 2 && max > 0.97,
        "1.2/0.8/0.8 max {max} at {arg} deg"
    );
    assert!(
        (arg10 - 63).abs() <= 2 && max10 > 0.96,
        "0.98/0.92/0.95 max {max10} at {arg10} deg"
    );
    for h in [1.0, 1.5, 2.0] {
        for d in [1.0, 2.0, 3.0] {
            let (a, l, r, b) = (sm(0.0, h, d), sm(90.0, h, d), sm(-90.0, h, d), sm(180.0, h, d));
            println!("UAV {h} m high, {d} m out: SM ahead {a:.4}, +90 {l:.4}, -90 {r:.4}, behind {b:.4}");
            assert!(
                a <= l && a <= r && a <= b,
                "h {h} d {d}: ahead {a} not the lowest"
            );
            if l < 0.999 {
                assert!(a < l - 0.01, "h {h} d {d}: ahead {a} vs +90 {l}");
            }
        }
    }
}

/// A scorer whose DOP is a fixed value per Table 9.1 number (9.0 for the others).
struct FixedDops(Vec<(usize, f64)>);

impl TriadScorer for FixedDops {
    fn dop(&self, triad: &Triad, _: &[Vector3<f64>; 3], _: &Vector3<f64>) -> localization::Result<f64> {
        Ok(self
            .0
            .iter()
            .find(|(n, _)| *n == triad.number)
            .map_or(9.0, |(_, d)| *d))
    }
    fn sep(&self, _: &Triad, _: &[Vector3<f64>; 3], _: &Vector3<f64>) -> localization::Result<f64> {
        Err(LocalizationError::Unsupported { what: "test" })
    }
    fn solvability(&self, _: &Triad, _: &[Vector3<f64>; 3], _: &Vector3<f64>) -> localization::Result<f64> {
        Err(LocalizationError::Unsupported { what: "test" })
    }
}

/// With every triad above the threshold, a triad only slightly lower in DOP than the current one
/// does not take over (it would swap back and forth on noise); one lower by more than
/// `DOP_SWITCH_MARGIN` does, and a triad below the threshold always does.
#[test]
fn dop_threshold_fallback_switches_only_by_more_than_the_margin() {
    use localization::triad::DOP_SWITCH_MARGIN;
    let stations = linear_five();
    let receiver = Vector3::new(0.0, 0.0, 2.0);
    let mut selector = TriadSelector::new(TriadPolicy::sec_9_1(), 5).unwrap();
    let near = 3.5 - 0.5 * DOP_SWITCH_MARGIN;
    let chosen = selector
        .select(&stations, &receiver, &FixedDops(vec![(1, 3.5), (7, near)]))
        .unwrap();
    assert_eq!(
        chosen.number, 1,
        "f234 at DOP {near} against f123 at 3.5 took over"
    );
    let lower = 3.5 - 2.0 * DOP_SWITCH_MARGIN;
    let chosen = selector
        .select(&stations, &receiver, &FixedDops(vec![(1, 3.5), (7, lower)]))
        .unwrap();
    assert_eq!(
        chosen.number, 7,
        "f234 at DOP {lower} against f123 at 3.5 did not take over"
    );
    let chosen = selector
        .select(&stations, &receiver, &FixedDops(vec![(1, 2.0), (7, lower)]))
        .unwrap();
    assert_eq!(chosen.number, 1, "f123 below the threshold is first in the order");
}
