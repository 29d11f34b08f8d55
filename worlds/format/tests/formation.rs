//! The law-of-cosines placement (Eq. 10.1-10.6, by `localization::init`) reproduces the
//! formation's side lengths.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use worlds::{FormationSpec, World};

fn dist(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0).hypot(a.1 - b.1)
}

#[test]
fn thesis_frame_positions_follow_eq_10_1_to_10_6() {
    // Centred on the centroid of the thesis' frame with yaw 0, the placement IS that frame.
    let cos_t: f64 = (0.98f64.powi(2) + 0.92f64.powi(2) - 0.95f64.powi(2)) / (2.0 * 0.98 * 0.92);
    let (x3, y3) = (0.92 * cos_t, -0.92 * (1.0 - cos_t * cos_t).sqrt());
    let f = FormationSpec {
        centre_m: [(0.98 + x3) / 3.0, y3 / 3.0],
        ..FormationSpec::default()
    };
    let [p1, p2, p3] = f.place().unwrap().map(|p| (p.x_m, p.y_m));
    for (name, got, want) in [
        ("p1", p1, (0.0, 0.0)),
        ("p2", p2, (0.98, 0.0)),
        ("p3", p3, (x3, y3)),
    ] {
        assert!(
            (got.0 - want.0).abs() < 1e-15 && (got.1 - want.1).abs() < 1e-15,
            "{name} = {got:?}, Eq. (10.1)-(10.5) give {want:?}"
        );
    }
    assert!(p3.1 < 0.0, "Eq. (10.5) puts robot 3 at negative y, got {}", p3.1);
    for (got, want) in [(dist(p1, p2), 0.98), (dist(p1, p3), 0.92), (dist(p2, p3), 0.95)] {
        assert!((got - want).abs() < 1e-12, "side {got} vs {want}");
    }
}

#[test]
fn placed_formation_keeps_side_lengths_centroid_and_yaw() {
    for (sides, centre, yaw) in [
        ([0.98, 0.92, 0.95], [0.0, 0.0], 0.0),
        ([0.98, 0.92, 0.95], [2.5, -1.25], 0.7),
        ([3.0, 4.0, 5.0], [-10.0, 7.0], -2.9),
        ([1.0, 1.0, 1.0], [0.0, 0.0], std::f64::consts::PI),
    ] {
        let f = FormationSpec {
            l12_m: sides[0],
            l13_m: sides[1],
            l23_m: sides[2],
            centre_m: centre,
            yaw_rad: yaw,
        };
        let [a, b, c] = f.place().unwrap().map(|p| (p.x_m, p.y_m));
        for (got, want) in [
            (dist(a, b), sides[0]),
            (dist(a, c), sides[1]),
            (dist(b, c), sides[2]),
        ] {
            assert!(
                (got - want).abs() < 1e-12,
                "{sides:?}/{yaw}: side {got} vs {want}"
            );
        }
        let cx = (a.0 + b.0 + c.0) / 3.0;
        let cy = (a.1 + b.1 + c.1) / 3.0;
        assert!(
            (cx - centre[0]).abs() < 1e-12 && (cy - centre[1]).abs() < 1e-12,
            "centroid ({cx}, {cy})"
        );
        let dir = (b.1 - a.1).atan2(b.0 - a.0);
        let err = (dir - yaw).sin().abs() + ((dir - yaw).cos() - 1.0).abs();
        assert!(err < 1e-12, "robot 1 -> 2 direction {dir} vs yaw {yaw}");
        for p in f.place().unwrap() {
            assert_eq!(p.yaw_rad, yaw);
        }
    }
}

#[test]
fn world_robots_get_the_formation_poses() {
    let text = concat!(
        "[world]\nname = \"f\"\n[localization]\nenabled = false\n[formation]\ncentre_m = [1.0, 2.0]\n",
        three_robots!(),
        "[[robot]]\nid = 4\npose = { x_m = 5.0, y_m = 5.0 }\n"
    );
    let w = World::from_str(text, "f.toml").unwrap();
    let placed = FormationSpec {
        centre_m: [1.0, 2.0],
        ..FormationSpec::default()
    }
    .place()
    .unwrap();
    assert_eq!(w.robot(1).unwrap().start_pose, placed[0]);
    assert_eq!(w.robot(2).unwrap().start_pose, placed[1]);
    assert_eq!(w.robot(3).unwrap().start_pose, placed[2]);
    assert_eq!(
        (
            w.robot(4).unwrap().start_pose.x_m,
            w.robot(4).unwrap().start_pose.y_m
        ),
        (5.0, 5.0)
    );
    let l12 = w
        .robot(1)
        .unwrap()
        .start_pose
        .distance_m(&w.robot(2).unwrap().start_pose);
    assert!((l12 - 0.98).abs() < 1e-12, "l12 = {l12}");
}

#[test]
fn degenerate_triangles_are_refused() {
    let place = |l12_m: f64, l13_m: f64, l23_m: f64| {
        FormationSpec {
            l12_m,
            l13_m,
            l23_m,
            ..FormationSpec::default()
        }
        .place()
    };
    assert!(place(1.0, 2.0, 3.0).is_err(), "collinear");
    assert!(place(1.0, 1.0, 2.5).is_err(), "no triangle");
    assert!(place(0.0, 1.0, 1.0).is_err(), "zero side");
    assert!(place(f64::NAN, 1.0, 1.0).is_err(), "NaN side");
    assert!(place(1.0, 1.0, 1.9999999).is_err(), "nearly collinear");
    assert!(
        place(1.0, 1.0, 1.99).is_ok(),
        "flat but above MIN_RELATIVE_HEIGHT"
    );
}
