//! The defaults of the format are the thesis' values.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use worlds::{Estimator, FormationSpec, TriadPolicy, World};

mod common;

/// The smallest world that validates with all defaults: three formation robots and a quadrotor.
const MINIMAL: &str = concat!(
    "[world]\nname = \"minimal\"\n[formation]\n",
    three_robots!(),
    hovering_quadrotor!()
);

#[test]
fn world_defaults_are_thesis_rates_and_steps() {
    let w = World::from_str(MINIMAL, "minimal.toml").unwrap();
    assert_eq!(w.settings.physics_step_s, 0.002);
    assert_eq!(w.settings.robot_loop_hz, 100.0, "100 Hz robot loop, Fig. 4.4");
    assert_eq!(w.localization.rate_hz, 100.0, "MRL at 100 Hz, Sec. 10");
    assert_eq!(w.formation_control.rate_hz, 20.0);
    assert_eq!(w.formation_control.controller.dt_s, 0.05, "delta_t = 1 / rate_hz");
    assert!(
        !w.formation_control.enabled,
        "formation control is off unless asked for"
    );
    assert_eq!(worlds::THESIS_ROBOT_SPEED_MPS, 0.1);
    assert_eq!(w.formation_control.controller.max_speed_m_s, Some(0.1));
}

#[test]
fn robot_defaults_are_table_4_1_deviations() {
    let w = World::from_str(MINIMAL, "minimal.toml").unwrap();
    let r = &w.robots[0];
    assert_eq!(r.deviations.diameter_factor, [1.01378, 1.01060, 1.00719]);
    assert_eq!(r.deviations.arm_factor, [1.00056, 0.99883, 0.99605]);
}

#[test]
fn formation_defaults_are_the_sec_10_1_sides() {
    let f = FormationSpec::default();
    assert_eq!((f.l12_m, f.l13_m, f.l23_m), (0.98, 0.92, 0.95));
}

#[test]
fn localisation_defaults_follow_ch_5_and_eq_10_7() {
    let w = World::from_str(MINIMAL, "minimal.toml").unwrap();
    let l = &w.localization;
    assert!(l.enabled);
    assert_eq!(l.sigma_r, 0.05, "Eq. (10.7)");
    assert_eq!(l.particles, 1000);
    assert_eq!(
        l.estimators,
        vec![Estimator::Ekf, Estimator::Pf, Estimator::RangeEkf]
    );
    assert_eq!(l.active, Estimator::Ekf);
    assert_eq!(l.triad, TriadPolicy::Nearest, "Eq. (8.2)");
}

#[test]
fn sensor_defaults_are_thesis_and_data_sheet_values() {
    let w = World::from_str(MINIMAL, "minimal.toml").unwrap();
    let cam = &w.sensors.camera;
    assert_eq!((cam.rate_min_hz, cam.rate_max_hz), (5.0, 7.0), "5-7 Hz cameras");
    assert_eq!(cam.range_sigma_m, 0.05, "Sec. 4.3");
    let lrf = &w.sensors.lrf;
    assert_eq!(
        (
            lrf.fov_deg,
            lrf.resolution_deg,
            lrf.max_range_m,
            lrf.range_sigma_m,
            lrf.rate_hz
        ),
        (240.0, 0.36, 5.6, 0.01, 10.0)
    );
    assert_eq!(lrf.beam_count(), 667);
    let enc = &w.sensors.encoder;
    assert!(enc.noise);
    assert_eq!(enc.sigma.sigma_r, [0.0075, 0.0075, 0.007], "Eq. (4.22)");
    assert_eq!(enc.sigma.sigma_q, [0.095, 0.095, 0.06], "Eq. (4.23)");
}

#[test]
fn triad_policy_parses_every_variant() {
    for (text, want) in [
        ("kind = \"nearest\"", TriadPolicy::Nearest),
        ("kind = \"min-sep\"", TriadPolicy::MinSep),
        ("kind = \"max-solvability\"", TriadPolicy::MaxSolvability),
        (
            "kind = \"dop-threshold\"\nthreshold = 1.5\norder = [1]",
            TriadPolicy::DopThreshold {
                threshold: 1.5,
                order: vec![1],
            },
        ),
        (
            "kind = \"dop-threshold\"\norder = [1]",
            TriadPolicy::DopThreshold {
                threshold: 3.0,
                order: vec![1],
            },
        ),
    ] {
        let world = format!("{MINIMAL}\n[localization.triad]\n{text}\n");
        let w = World::from_str(&world, "triad.toml").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(w.localization.triad, want);
    }
}
