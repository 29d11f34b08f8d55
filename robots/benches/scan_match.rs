//! Criterion bench of one scan-to-map match: a 667-beam, 240 deg scan (0.36 deg steps) against 20 wall
//! segments, seeded 0.2 m / 10 deg off (the full gate schedule), and seeded as the closed loop does,
//! about 1 cm off with the seed's covariance (`match_scan_near`). Needs `[[bench]] name =
//! "scan_match" harness = false` and criterion in the dev-dependencies of `robots`.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Vector2, Vector3};
use robots::scan_match::{LrfScan, ScanMatchConfig, ScanMatcher, Segment};
use std::f64::consts::PI;
use std::hint::black_box;

const BEAMS: usize = 667;
const FIRST_ANGLE: f64 = -120.0 * PI / 180.0;
const INCREMENT: f64 = 0.36 * PI / 180.0;
const MAX_RANGE: f64 = 5.6;

fn seg(x0: f64, y0: f64, x1: f64, y1: f64) -> Segment {
    Segment::new(Vector2::new(x0, y0), Vector2::new(x1, y1))
}

/// The L-shaped corridor of the tests (6 faces) plus 14 short clutter faces: 20 segments.
fn walls() -> Vec<Segment> {
    let mut walls = vec![
        seg(-1.0, -1.0, 8.0, -1.0),
        seg(8.0, -1.0, 8.0, 8.0),
        seg(6.0, 8.0, 8.0, 8.0),
        seg(-1.0, 1.0, 6.0, 1.0),
        seg(6.0, 1.0, 6.0, 8.0),
        seg(-1.0, -1.0, -1.0, 1.0),
    ];
    for i in 0..14 {
        let x = -3.0 - i as f64;
        walls.push(seg(x, -3.0, x, -2.0));
    }
    walls
}

/// Noise-free exact ray cast, with a deterministic +-1 cm zig-zag as range error.
fn scan_ranges(walls: &[Segment], pose: &Vector3<f64>) -> Vec<Option<f64>> {
    let origin = pose.xy();
    (0..BEAMS)
        .map(|k| {
            let angle = pose.z + FIRST_ANGLE + k as f64 * INCREMENT;
            let d = Vector2::new(angle.cos(), angle.sin());
            let best = walls
                .iter()
                .filter_map(|w| w.ray_hit(&origin, &d))
                .fold(f64::INFINITY, f64::min);
            let zigzag = if k % 2 == 0 { 0.01 } else { -0.01 };
            (best <= MAX_RANGE).then_some(best + zigzag)
        })
        .collect()
}

fn bench_scan_match(c: &mut Criterion) {
    let walls = walls();
    let truth = Vector3::new(5.0, 0.0, 0.3);
    let ranges = scan_ranges(&walls, &truth);
    let scan = LrfScan {
        first_angle_rad: FIRST_ANGLE,
        angle_increment_rad: INCREMENT,
        ranges_m: &ranges,
        sensor_in_robot: Vector3::zeros(),
    };
    let seed = truth + Vector3::new(0.14, 0.14, 10f64.to_radians());
    let Ok(mut matcher) = ScanMatcher::new(ScanMatchConfig::default(), &walls) else {
        return;
    };
    let check = matcher.match_scan(&scan, &seed);
    assert!(check.is_ok(), "the benched match must succeed: {check:?}");
    c.bench_function("scan_match_667_beams_20_segments", |b| {
        b.iter(|| black_box(matcher.match_scan(black_box(&scan), black_box(&seed))))
    });
    // The closed loop's case: the robot EKF's prediction, about 1 cm and 0.3 deg off, with its
    // covariance (`match_scan_near` starts the gate at 4 sigma instead of 1 m).
    let tracked = truth + Vector3::new(0.008, -0.006, 0.3f64.to_radians());
    let cov = Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 0.3f64.to_radians().powi(2)));
    let check = matcher.match_scan_near(&scan, &tracked, &cov);
    assert!(check.is_ok(), "the benched match must succeed: {check:?}");
    c.bench_function("scan_match_near_667_beams_20_segments", |b| {
        b.iter(|| black_box(matcher.match_scan_near(black_box(&scan), black_box(&tracked), black_box(&cov))))
    });
}

criterion_group!(benches, bench_scan_match);
criterion_main!(benches);
