//! Criterion bench of one scan-to-map match: a 667-beam, 240 deg scan (0.36 deg steps) against 20 wall
//! segments, seeded 0.2 m / 10 deg off (the full gate schedule), and seeded as the closed loop does,
//! about 1 cm off with the seed's covariance (`match_scan_near`); and the closed loop's case in
//! rt_square_lrf's room (four box walls, 16 faces), where every beam returns, for one scan
//! matched over and over and for the scans of a moving robot in turn. Needs `[[bench]] name =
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

/// The scan of `ranges` from a sensor at the robot's origin.
fn lrf_scan(ranges: &[Option<f64>]) -> LrfScan<'_> {
    LrfScan {
        first_angle_rad: FIRST_ANGLE,
        angle_increment_rad: INCREMENT,
        ranges_m: ranges,
        sensor_in_robot: Vector3::zeros(),
    }
}

fn bench_scan_match(c: &mut Criterion) {
    let walls = walls();
    let truth = Vector3::new(5.0, 0.0, 0.3);
    let ranges = scan_ranges(&walls, &truth);
    let scan = lrf_scan(&ranges);
    let seed = truth + Vector3::new(0.14, 0.14, 10f64.to_radians());
    let Ok(mut matcher) = ScanMatcher::new(ScanMatchConfig::default(), &walls) else {
        return;
    };
    let check = matcher.match_scan(&scan, &seed);
    assert!(check.is_ok(), "the benched match must succeed: {check:?}");
    c.bench_function("scan_match_667_beams_20_segments", |b| {
        b.iter(|| black_box(matcher.match_scan(black_box(&scan), black_box(&seed))))
    });
    bench_tracked(
        c,
        "scan_match_near_667_beams_20_segments",
        &mut matcher,
        &scan,
        &truth,
    );
}

/// The closed loop's case: the robot EKF's prediction, about 1 cm and 0.3 deg off `truth`, with
/// its covariance (`match_scan_near` starts the gate at 4 sigma instead of 1 m).
fn bench_tracked(
    c: &mut Criterion,
    name: &str,
    matcher: &mut ScanMatcher,
    scan: &LrfScan<'_>,
    truth: &Vector3<f64>,
) {
    let tracked = truth + Vector3::new(0.008, -0.006, 0.3f64.to_radians());
    let cov = Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 0.3f64.to_radians().powi(2)));
    let check = matcher.match_scan_near(scan, &tracked, &cov);
    assert!(check.is_ok(), "the benched match must succeed: {check:?}");
    c.bench_function(name, |b| {
        b.iter(|| black_box(matcher.match_scan_near(black_box(scan), black_box(&tracked), black_box(&cov))))
    });
}

/// rt_square_lrf's room: four 0.1 m walls whose centrelines are those of the world file, each
/// handed over as its four box faces, as `mrl run` builds the matcher.
fn room() -> Vec<Segment> {
    let centrelines = [
        ([-1.6, -1.55], [3.6, -1.55]),
        ([3.55, -1.6], [3.55, 4.1]),
        ([3.6, 4.05], [-1.6, 4.05]),
        ([-1.55, 4.1], [-1.55, -1.6]),
    ];
    centrelines
        .iter()
        .flat_map(|&(a, b)| {
            let (a, b) = (Vector2::from(a), Vector2::from(b));
            let along = b - a;
            let half = Vector2::new(along.norm() * 0.5 + 0.05, 0.05);
            Segment::box_faces((a + b) * 0.5, half, along.y.atan2(along.x))
        })
        .collect()
}

fn bench_scan_match_room(c: &mut Criterion) {
    let walls = room();
    let truth = Vector3::new(1.0, 1.2, 0.3);
    let ranges = scan_ranges(&walls, &truth);
    assert_eq!(
        ranges.iter().flatten().count(),
        BEAMS,
        "every beam returns in the room"
    );
    let scan = lrf_scan(&ranges);
    let Ok(mut matcher) = ScanMatcher::new(ScanMatchConfig::default(), &walls) else {
        return;
    };
    bench_tracked(
        c,
        "scan_match_near_667_beams_room_16_faces",
        &mut matcher,
        &scan,
        &truth,
    );
}

/// The room case along a path, as a moving robot scans at 10 Hz: scans from 20 poses 2 cm and
/// 0.2 deg apart, matched in turn by one matcher, so each match follows the previous scan's
/// instead of repeating one scan (the matcher keeps what its searches found from scan to scan).
fn bench_scan_match_room_moving(c: &mut Criterion) {
    let offset = Vector3::new(0.008, -0.006, 0.3f64.to_radians());
    let cov = Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 0.3f64.to_radians().powi(2)));
    bench_room_path(c, "scan_match_near_667_beams_room_moving", &offset, &cov);
}

/// The moving robot's scans with the robot EKF's prediction as rt_square_lrf's closed loop
/// hands it over (its standard deviations there, read off `mrl run worlds/rt_square_lrf.toml`:
/// about 1.2 mm, 0.8 mm and 0.25 deg; its errors about 0.5 mm and 0.05 deg). The first gate is
/// then the final one, so every pass records its contacts for the covariance, as in the closed
/// loop, where a match is about 2.4 passes.
fn bench_scan_match_room_closed_loop(c: &mut Criterion) {
    let offset = Vector3::new(0.0005, -0.0004, 0.05f64.to_radians());
    let sd = Vector3::new(0.0012, 0.0008, 0.25f64.to_radians());
    let cov = Matrix3::from_diagonal(&sd.component_mul(&sd));
    bench_room_path(c, "scan_match_near_667_beams_room_closed_loop", &offset, &cov);
}

/// Benches `name`: the room's scans from 20 poses 2 cm and 0.2 deg apart, matched in turn by one
/// matcher, each seeded `offset` from its truth with covariance `cov`.
fn bench_room_path(c: &mut Criterion, name: &str, offset: &Vector3<f64>, cov: &Matrix3<f64>) {
    let walls = room();
    let step = Vector3::new(0.02, 0.005, 0.2f64.to_radians());
    let poses: Vec<Vector3<f64>> = (0..20)
        .map(|k| Vector3::new(0.6, 0.9, 0.1) + k as f64 * step)
        .collect();
    let scans: Vec<Vec<Option<f64>>> = poses.iter().map(|p| scan_ranges(&walls, p)).collect();
    let Ok(mut matcher) = ScanMatcher::new(ScanMatchConfig::default(), &walls) else {
        return;
    };
    for (pose, ranges) in poses.iter().zip(&scans) {
        let check = matcher.match_scan_near(&lrf_scan(ranges), &(pose + offset), cov);
        assert!(check.is_ok(), "the benched match must succeed: {check:?}");
    }
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            let scan = lrf_scan(&scans[k]);
            black_box(matcher.match_scan_near(black_box(&scan), &(poses[k] + offset), cov))
        })
    });
}

criterion_group!(
    benches,
    bench_scan_match,
    bench_scan_match_room,
    bench_scan_match_room_moving,
    bench_scan_match_room_closed_loop
);
criterion_main!(benches);
