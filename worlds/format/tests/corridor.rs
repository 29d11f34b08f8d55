//! The `[[corridor]]` shorthand expands to the expected mitred wall segments.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use worlds::{WallSegment, World};

fn assert_segment(got: &WallSegment, start: [f64; 2], end: [f64; 2]) {
    for (g, e) in got.start_m.iter().chain(&got.end_m).zip(start.iter().chain(&end)) {
        assert!(
            (g - e).abs() < 1e-12,
            "got {got:?}, expected {start:?} -> {end:?}"
        );
    }
}

#[test]
fn l_shaped_corridor_expands_to_mitred_left_and_right_walls() {
    let text = r#"
[world]
name = "corridor"
[localization]
enabled = false
[[wall]]
start_m = [-1.0, -2.0]
end_m = [-1.0, 2.0]
[[corridor]]
centreline_m = [[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]]
width_m = 1.0
wall_thickness_m = 0.1
wall_height_m = 0.8
"#;
    let world = World::from_str(text, "corridor.toml").unwrap();
    let walls = world.wall_segments();
    assert_eq!(walls.len(), 5, "1 wall + 2 sides x 2 segments: {walls:#?}");
    assert_segment(&walls[0], [-1.0, -2.0], [-1.0, 2.0]);
    // Offset of the wall centrelines: 1.0 / 2 + 0.1 / 2 = 0.55. Left turn at (4, 0): the left
    // wall is on the inside, its mitre point is (4 - 0.55, 0.55); the right one (4.55, -0.55).
    assert_segment(&walls[1], [0.0, 0.55], [3.45, 0.55]);
    assert_segment(&walls[2], [3.45, 0.55], [3.45, 3.0]);
    assert_segment(&walls[3], [0.0, -0.55], [4.55, -0.55]);
    assert_segment(&walls[4], [4.55, -0.55], [4.55, 3.0]);
    for w in &walls[1..] {
        assert_eq!((w.thickness_m, w.height_m), (0.1, 0.8));
    }
    assert_eq!(walls[0].thickness_m, worlds::DEFAULT_WALL_THICKNESS_M);
}

#[test]
fn inner_faces_of_a_corridor_are_width_apart_at_a_45_degree_bend() {
    let text = r#"
[world]
name = "corridor45"
[localization]
enabled = false
[[corridor]]
centreline_m = [[0.0, 0.0], [2.0, 0.0], [4.0, 2.0]]
width_m = 0.8
wall_thickness_m = 0.2
"#;
    let world = World::from_str(text, "corridor45.toml").unwrap();
    let walls = world.wall_segments();
    assert_eq!(walls.len(), 4);
    let d = 0.8 / 2.0 + 0.2 / 2.0;
    // Both segments of each side are parallel to their centreline segment at distance d.
    let centre = [([0.0, 0.0], [2.0, 0.0]), ([2.0, 0.0], [4.0, 2.0])];
    for (k, w) in walls.iter().enumerate() {
        let (a, b) = centre[k % 2];
        let c = WallSegment {
            start_m: a,
            end_m: b,
            thickness_m: 0.0,
            height_m: 0.0,
        };
        let (n_x, n_y) = {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l = dx.hypot(dy);
            (-dy / l, dx / l)
        };
        for p in [w.start_m, w.end_m] {
            let signed = (p[0] - a[0]) * n_x + (p[1] - a[1]) * n_y;
            let expected = if k < 2 { d } else { -d };
            assert!(
                (signed - expected).abs() < 1e-12,
                "wall {k}: offset {signed} vs {expected}"
            );
        }
        assert!(c.length_m() > 0.0);
    }
    // Mitre point of the left side: p + d (n1 + n2) / (1 + n1.n2).
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let m = [(0.0 - s) / (1.0 + s) * d + 2.0, (1.0 + s) / (1.0 + s) * d];
    assert!(
        (walls[0].end_m[0] - m[0]).abs() < 1e-12 && (walls[0].end_m[1] - m[1]).abs() < 1e-12,
        "mitre {:?} vs {m:?}",
        walls[0].end_m
    );
    assert_eq!(walls[0].end_m, walls[1].start_m);
}
