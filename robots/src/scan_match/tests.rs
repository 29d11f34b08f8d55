//! The fast passes against the brute-force reference (`reference.rs`): random maps, scans, seeds
//! and gates give bit-identical matches, rejections, associations with their sums and see-through
//! counts, and the grid lists every segment the brute-force search could pick.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use super::{LrfScan, ScanMatchConfig, ScanMatcher, Segment};
use nalgebra::{Matrix3, Vector2, Vector3};
use proptest::prelude::*;
use std::f64::consts::PI;

const FIRST_ANGLE: f64 = -120.0 * PI / 180.0;
const INCREMENT: f64 = 0.36 * PI / 180.0;
const BEAMS: usize = 667;

/// Deterministic generator for the beams' noise and dropouts, seeded by proptest.
struct SplitMix(u64);

impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A room 8 m x 6 m (axis-aligned, or turned) with `boxes` box walls and `strays` free segments
/// inside, all placed from `layout` in [0, 1).
fn map(layout: &[f64], boxes: usize, strays: usize, turn_rad: f64) -> Vec<Segment> {
    let (s, c) = turn_rad.sin_cos();
    let at = |x: f64, y: f64| Vector2::new(c * x - s * y, s * x + c * y);
    let corners = [at(0.0, 0.0), at(8.0, 0.0), at(8.0, 6.0), at(0.0, 6.0)];
    let mut walls: Vec<Segment> = (0..4)
        .map(|i| Segment::new(corners[i], corners[(i + 1) % 4]))
        .collect();
    let mut v = layout.iter().copied().cycle();
    let mut next = || v.next().unwrap_or(0.5);
    for _ in 0..boxes {
        let center = at(1.0 + 6.0 * next(), 1.0 + 4.0 * next());
        let half = Vector2::new(0.05 + 0.6 * next(), 0.05 + 0.6 * next());
        walls.extend(Segment::box_faces(center, half, turn_rad + 3.0 * next()));
    }
    for _ in 0..strays {
        let a = at(8.0 * next(), 6.0 * next());
        let angle = 2.0 * PI * next();
        let length = 0.01 + 3.0 * next();
        walls.push(Segment::new(
            a,
            a + length * Vector2::new(angle.cos(), angle.sin()),
        ));
    }
    walls
}

/// Exact ray cast from `pose` with noise `sigma_m`, dropouts and short clutter returns.
fn ranges(
    walls: &[Segment],
    pose: &Vector3<f64>,
    sensor: &Vector3<f64>,
    sigma_m: f64,
    rng: &mut SplitMix,
) -> Vec<Option<f64>> {
    let (s, c) = pose.z.sin_cos();
    let origin = pose.xy() + Vector2::new(c * sensor.x - s * sensor.y, s * sensor.x + c * sensor.y);
    (0..BEAMS)
        .map(|k| {
            let angle = pose.z + sensor.z + FIRST_ANGLE + k as f64 * INCREMENT;
            let d = Vector2::new(angle.cos(), angle.sin());
            let hit = walls
                .iter()
                .filter_map(|w| w.ray_hit(&origin, &d))
                .fold(f64::INFINITY, f64::min);
            let roll = rng.next_f64();
            if roll < 0.03 {
                return None;
            }
            if roll < 0.06 {
                return Some(0.3 + hit.min(5.0) * rng.next_f64());
            }
            let noise = sigma_m * (rng.next_f64() + rng.next_f64() + rng.next_f64() - 1.5) * 2.0;
            (hit <= 5.6).then_some(hit + noise)
        })
        .collect()
}

/// The scan of `ranges` from the test scanner (beams from `FIRST_ANGLE`, `INCREMENT` apart) at
/// `sensor` in the robot frame.
fn scan(ranges: &[Option<f64>], sensor: Vector3<f64>) -> LrfScan<'_> {
    LrfScan {
        first_angle_rad: FIRST_ANGLE,
        angle_increment_rad: INCREMENT,
        ranges_m: ranges,
        sensor_in_robot: sensor,
    }
}

/// Both matchers on one map and config.
fn pair(config: ScanMatchConfig, walls: &[Segment]) -> (ScanMatcher, ScanMatcher) {
    let fast = ScanMatcher::new(config, walls).unwrap();
    let reference = fast.clone().into_reference();
    (fast, reference)
}

/// `Debug` prints every float in its shortest round-trip form, so equal text is equal bits.
fn same<T: std::fmt::Debug + ?Sized>(a: &T, b: &T) -> Result<(), TestCaseError> {
    let (a, b) = (format!("{a:?}"), format!("{b:?}"));
    prop_assert_eq!(a, b);
    Ok(())
}

#[derive(Debug, Clone)]
struct Case {
    layout: Vec<f64>,
    boxes: usize,
    strays: usize,
    turn_rad: f64,
    truth: Vector3<f64>,
    seed_offset: Vector3<f64>,
    sensor: Vector3<f64>,
    sigma_m: f64,
    noise_seed: u64,
    gates_m: (f64, f64),
    shrink: f64,
}

fn case() -> impl Strategy<Value = Case> {
    (
        prop::collection::vec(0.0..1.0f64, 24),
        0usize..4,
        0usize..6,
        prop_oneof![Just(0.0), -PI..PI],
        (0.8..7.2f64, 0.8..5.2f64, -PI..PI),
        (-0.3..0.3f64, -0.3..0.3f64, -0.25..0.25f64),
        (-0.2..0.2f64, -0.2..0.2f64, -0.5..0.5f64),
        prop_oneof![Just(0.0), 0.001..0.05f64],
        any::<u64>(),
        (0.02..0.3f64, 0.3..2.0f64),
        0.4..1.0f64,
    )
        .prop_map(
            |(
                layout,
                boxes,
                strays,
                turn_rad,
                (x, y, yaw),
                offset,
                sensor,
                sigma_m,
                noise_seed,
                gates_m,
                shrink,
            )| {
                let (s, c) = turn_rad.sin_cos();
                Case {
                    layout,
                    boxes,
                    strays,
                    turn_rad,
                    truth: Vector3::new(c * x - s * y, s * x + c * y, yaw),
                    seed_offset: Vector3::new(offset.0, offset.1, offset.2),
                    sensor: Vector3::new(sensor.0, sensor.1, sensor.2),
                    sigma_m,
                    noise_seed,
                    gates_m,
                    shrink,
                }
            },
        )
}

impl Case {
    fn walls(&self) -> Vec<Segment> {
        map(&self.layout, self.boxes, self.strays, self.turn_rad)
    }

    fn config(&self) -> ScanMatchConfig {
        ScanMatchConfig {
            final_gate_m: self.gates_m.0,
            initial_gate_m: self.gates_m.1,
            gate_shrink: self.shrink,
            ..ScanMatchConfig::default()
        }
    }

    fn ranges(&self, walls: &[Segment]) -> Vec<Option<f64>> {
        ranges(
            walls,
            &self.truth,
            &self.sensor,
            self.sigma_m,
            &mut SplitMix(self.noise_seed),
        )
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Whole matches (full gate schedule and seeded), accepted or rejected, are bit-identical.
    #[test]
    fn grid_matches_are_bit_identical_to_brute_force(case in case()) {
        let walls = case.walls();
        let (mut fast, mut reference) = pair(case.config(), &walls);
        let ranges = case.ranges(&walls);
        let scan = scan(&ranges, case.sensor);
        let seed = case.truth + case.seed_offset;
        same(&fast.match_scan(&scan, &seed), &reference.match_scan(&scan, &seed))?;
        let near_seed = case.truth + 0.05 * case.seed_offset;
        let cov = Matrix3::from_diagonal(&Vector3::new(1e-4, 4e-4, 1e-4));
        same(
            &fast.match_scan_near(&scan, &near_seed, &cov),
            &reference.match_scan_near(&scan, &near_seed, &cov),
        )?;
    }

    /// A robot moving through the map: scans from poses `step` apart, each matched by the same
    /// matchers, so the fast one settles most points from the records of earlier scans, agree
    /// bit for bit with the reference; halfway the scanner is turned on its mount, which the
    /// fast matcher's cached beam directions must follow.
    #[test]
    fn scan_sequences_are_bit_identical_to_brute_force(
        case in case(),
        step in (-0.06..0.06f64, -0.06..0.06f64, -0.05..0.05f64),
    ) {
        let walls = case.walls();
        let (mut fast, mut reference) = pair(case.config(), &walls);
        let step = Vector3::new(step.0, step.1, step.2);
        let cov = Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 3e-5));
        for k in 0..6 {
            let truth = case.truth + k as f64 * step;
            let sensor = case.sensor + Vector3::new(0.0, 0.0, if k < 3 { 0.0 } else { 0.3 });
            let ranges = ranges(&walls, &truth, &sensor, case.sigma_m, &mut SplitMix(case.noise_seed + k));
            let scan = scan(&ranges, sensor);
            let seed = truth + 0.05 * case.seed_offset;
            same(
                &fast.match_scan_near(&scan, &seed, &cov),
                &reference.match_scan_near(&scan, &seed, &cov),
            )?;
        }
    }

    /// One association pass (the association, its sums and normal equations), a second one
    /// nearby that reuses its picks, and the see-through count at any pose and gate agree bit for
    /// bit, including gates above the grid's largest level.
    #[test]
    fn grid_passes_are_bit_identical_to_brute_force(
        case in case(),
        pose_offset in (-1.0..1.0f64, -1.0..1.0f64, -PI..PI),
        gate_m in 0.001..3.0f64,
        record in any::<bool>(),
        nudge in (-0.05..0.05f64, -0.05..0.05f64, -0.02..0.02f64),
        shrink in 0.5..1.0f64,
    ) {
        let walls = case.walls();
        let (mut fast, mut reference) = pair(case.config(), &walls);
        let ranges = case.ranges(&walls);
        let scan = scan(&ranges, case.sensor);
        fast.collect_points(&scan);
        reference.collect_points(&scan);
        same(&fast.points_in_robot, &reference.points_in_robot)?;
        same(&fast.point_range_m, &reference.point_range_m)?;
        same(&fast.point_beam, &reference.point_beam)?;
        same(&fast.beams[..scan.ranges_m.len()], &reference.beams[..])?;
        let pose = case.truth + Vector3::new(pose_offset.0, pose_offset.1, pose_offset.2);
        same(&fast.associate(&pose, gate_m, record), &reference.associate(&pose, gate_m, record))?;
        same(&fast.association.sums(), &reference.association.sums())?;
        same(
            &fast.association.contacts(&fast.segments),
            &reference.association.contacts(&reference.segments),
        )?;
        same(&fast.noise_sums(&pose), &reference.noise_sums(&pose))?;
        // A pass that reuses the first one's picks where they must hold.
        let nearby = pose + Vector3::new(nudge.0, nudge.1, nudge.2);
        let gate_m = gate_m * shrink;
        same(&fast.associate(&nearby, gate_m, record), &reference.associate(&nearby, gate_m, record))?;
        same(&fast.association.sums(), &reference.association.sums())?;
        same(
            &fast.association.contacts(&fast.segments),
            &reference.association.contacts(&reference.segments),
        )?;
        prop_assert_eq!(
            fast.count_see_through(&pose, gate_m),
            reference.count_see_through(&pose, gate_m)
        );
    }

    /// Every segment within the gate of a point, as the matcher computes distances, is in the
    /// grid's list for that point, and the list ascends.
    #[test]
    fn grid_lists_every_segment_within_the_gate(
        case in case(),
        points in prop::collection::vec((-2.0..10.0f64, -2.0..8.0f64), 200),
        gate_m in 0.001..2.5f64,
    ) {
        let walls = case.walls();
        let matcher = ScanMatcher::new(case.config(), &walls).unwrap();
        let lookup = matcher.grid.lookup(gate_m);
        for (x, y) in points {
            let q = Vector2::new(x, y);
            let near = lookup.near(&q);
            prop_assert!(near.windows(2).all(|w| w[0] < w[1]), "list not ascending: {:?}", near);
            for (i, s) in matcher.segments.iter().enumerate() {
                if s.closer_than(&q, gate_m * gate_m).is_some() {
                    prop_assert!(
                        near.contains(&(i as u32)),
                        "segment {} within {} m of {:?} missing from {:?}", i, gate_m, q, near
                    );
                }
            }
        }
    }
}

/// The grid lists the segments right at a cell's edge and at the gate's edge: points on a lattice
/// of the cell size around every segment end, at exactly the gate from it.
#[test]
fn grid_lists_segments_at_the_gate_edge() {
    let walls = map(&[0.13, 0.71, 0.42, 0.05, 0.93, 0.37, 0.58, 0.21], 3, 4, 0.0);
    let config = ScanMatchConfig::default();
    let matcher = ScanMatcher::new(config.clone(), &walls).unwrap();
    for gate_m in [config.final_gate_m, 0.15, 0.2, 0.3, 0.5, config.initial_gate_m] {
        let lookup = matcher.grid.lookup(gate_m);
        for s in &matcher.segments {
            for end in [s.start, s.end] {
                for k in 0..64 {
                    let angle = k as f64 * PI / 32.0;
                    // A hair inside the gate, so the brute-force search would accept it.
                    let q = end + (gate_m * (1.0 - 1e-12)) * Vector2::new(angle.cos(), angle.sin());
                    let near = lookup.near(&q);
                    for (i, t) in matcher.segments.iter().enumerate() {
                        if t.closer_than(&q, gate_m * gate_m).is_some() {
                            assert!(
                                near.contains(&(i as u32)),
                                "segment {i} missing at {q:?}, gate {gate_m}"
                            );
                        }
                    }
                }
            }
        }
    }
}

/// A map whose extent is not finite falls back to searching every segment, and still matches the
/// reference.
#[test]
fn huge_map_falls_back_to_every_segment() {
    let walls = vec![
        Segment::new(Vector2::new(-1e308, -1.0), Vector2::new(-1e308, 1.0)),
        Segment::new(Vector2::new(1e308, -1.0), Vector2::new(1e308, 1.0)),
        Segment::new(Vector2::new(-5.0, -1.0), Vector2::new(5.0, -1.0)),
        Segment::new(Vector2::new(-5.0, 1.0), Vector2::new(5.0, 1.0)),
        Segment::new(Vector2::new(3.0, -1.0), Vector2::new(3.0, 1.0)),
    ];
    let (mut fast, mut reference) = pair(ScanMatchConfig::default(), &walls);
    assert_eq!(fast.grid.lookup(0.1).near(&Vector2::new(0.0, 0.0)).len(), 5);
    let truth = Vector3::new(0.5, 0.1, 0.2);
    let sensor = Vector3::zeros();
    let ranges = ranges(&walls, &truth, &sensor, 0.005, &mut SplitMix(3));
    let scan = scan(&ranges, sensor);
    let seed = truth + Vector3::new(0.05, -0.05, 0.02);
    let (a, b) = (fast.match_scan(&scan, &seed), reference.match_scan(&scan, &seed));
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
}
