//! Map-based LRF localisation: point-to-line ICP of one planar scan against the known walls, giving
//! the LRF pose `p_i^r` and its covariance `Q_t^r` that the robot EKF fuses (Sec. 4.2, Eq. 4.32-4.34).
//!
//! The thesis uses an off-the-shelf SLAM package for `p_i^r` and only says that `Q_t^r` "is given by
//! the SLAM algorithm" (Eq. 4.34). Here the map is known (the world's walls as 2D segments), so
//! localisation is scan-to-map matching: Gauss-Newton on point-to-segment distances, seeded by the
//! robot's current estimate, with nearest-segment association inside a gate that shrinks over the
//! iterations and Huber weights. `Q_t^r` is the covariance of that estimate (a sandwich of its normal
//! matrix around the beams' range noise projected on their walls), scaled up when the residuals
//! exceed that noise, so a straight corridor (2 constrained DOF) reports a huge
//! variance along the corridor instead of fake precision. A weak Gaussian prior on the seed keeps the
//! 3x3 solve finite in such degenerate geometry; its default (100 m, 10 rad) adds far less information
//! than one wall does, but a consumer fusing every scan should know that it exists
//! (see [`ScanMatchConfig::prior_sigma_xy_m`]).

use crate::RobotsError;
use crate::units::wrap_angle;
use nalgebra::{Matrix3, Vector2, Vector3};
use segment_grid::SegmentGrid;
use std::f64::consts::PI;

mod association;
mod config;
mod outcome;
#[cfg(test)]
mod reference;
mod see_through;
mod segment_grid;
#[cfg(test)]
mod tests;

use association::{Association, NearestRecord, NoiseSums, Normal, REASSOCIATE_GATE_FRACTION};
pub use config::ScanMatchConfig;
pub use outcome::{ScanMatch, ScanRejection};
use see_through::RayConstants;

/// One visible wall face as a 2D line segment in the world frame \[m\].
///
/// Walls are boxes with thickness; the caller hands over the faces a scan can see, one segment each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// First end point in the world frame \[m\].
    pub start: Vector2<f64>,
    /// Second end point in the world frame \[m\].
    pub end: Vector2<f64>,
}

impl Segment {
    /// A segment from `start` to `end` [m, world frame].
    pub fn new(start: Vector2<f64>, end: Vector2<f64>) -> Self {
        Self { start, end }
    }

    /// Distance along the ray `origin + t dir` (`dir` of any non-zero length; `t` in its units)
    /// to where it crosses this segment, `None` if it misses, runs parallel, or the crossing is
    /// behind the origin. With a unit `dir` it is what an ideal LRF beam measures.
    pub fn ray_hit(&self, origin: &Vector2<f64>, dir: &Vector2<f64>) -> Option<f64> {
        let cross = |a: Vector2<f64>, b: Vector2<f64>| a.x * b.y - a.y * b.x;
        let e = self.end - self.start;
        let denom = cross(*dir, e);
        if denom.abs() < 1e-12 {
            return None;
        }
        let ao = self.start - origin;
        let t = cross(ao, e) / denom;
        let u = cross(ao, *dir) / denom;
        (t > 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
    }

    /// The four faces of a box wall seen from above: centre \[m\], half extents along its own x and y
    /// \[m\], yaw \[rad\]. Handing all four faces to [`ScanMatcher::new`] is fine: at the right pose the
    /// beams stop on the outer faces, and the inner ones are never nearer to a return.
    pub fn box_faces(center: Vector2<f64>, half_extents: Vector2<f64>, yaw_rad: f64) -> [Segment; 4] {
        let (s, c) = yaw_rad.sin_cos();
        let corner = |sx: f64, sy: f64| {
            let local = Vector2::new(sx * half_extents.x, sy * half_extents.y);
            center + rotate((s, c), &local)
        };
        let (a, b, cc, d) = (
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
            corner(1.0, 1.0),
            corner(-1.0, 1.0),
        );
        [
            Segment::new(a, b),
            Segment::new(b, cc),
            Segment::new(cc, d),
            Segment::new(d, a),
        ]
    }
}

/// One planar LRF scan, borrowed from the caller's buffer.
///
/// Beam `k` points at `first_angle_rad + k * angle_increment_rad` in the sensor frame; `ranges_m[k]`
/// is its range, or `None` when the beam had no return (out of range, no echo). The sensor sits at
/// `sensor_in_robot = [x_m, y_m, yaw_rad]` in the robot frame.
#[derive(Debug, Clone, Copy)]
pub struct LrfScan<'a> {
    /// Angle of beam 0 in the sensor frame \[rad\] (e.g. `-120 deg` for a 240 deg scanner).
    pub first_angle_rad: f64,
    /// Angle between consecutive beams \[rad\] (e.g. `0.36 deg`).
    pub angle_increment_rad: f64,
    /// Range of each beam \[m\]; `None` for a beam without return.
    pub ranges_m: &'a [Option<f64>],
    /// Pose of the sensor in the robot frame `[x_m, y_m, yaw_rad]`.
    pub sensor_in_robot: Vector3<f64>,
}

/// A wall segment with the data the inner loop needs.
#[derive(Debug, Clone, Copy)]
struct PreparedSegment {
    start: Vector2<f64>,
    end: Vector2<f64>,
    /// Unit direction from start to end.
    dir: Vector2<f64>,
    /// Unit normal (dir rotated by +90 deg).
    normal: Vector2<f64>,
    length: f64,
}

impl PreparedSegment {
    /// Squared distance, residual, residual gradient and, beyond the ends, the nearer end point of
    /// `q` \[m, world frame\] if it is nearer than `sqrt(best_sq)`: the residual is signed along
    /// `normal` between the ends, and the distance to the nearer end beyond them.
    #[inline(always)]
    fn closer_than(&self, q: &Vector2<f64>, best_sq: f64) -> Option<(f64, Contact)> {
        let aq = q - self.start;
        let line = self.normal.dot(&aq);
        if line * line >= best_sq {
            return None;
        }
        let along = self.dir.dot(&aq);
        let (d_sq, residual, u, end) = if along < 0.0 {
            let d_sq = aq.norm_squared();
            (d_sq, d_sq.sqrt(), aq, Some(self.start))
        } else if along > self.length {
            let e = q - self.end;
            let d_sq = e.norm_squared();
            (d_sq, d_sq.sqrt(), e, Some(self.end))
        } else {
            (line * line, line, self.normal, None)
        };
        if d_sq < best_sq {
            // For an end point the gradient of the distance is the unit vector from it.
            let gradient = match end {
                Some(_) => end_gradient(&u, residual, &self.normal),
                None => u,
            };
            Some((
                d_sq,
                Contact {
                    residual,
                    gradient,
                    end,
                },
            ))
        } else {
            None
        }
    }
}

impl PreparedSegment {
    /// The squared distance of `q` \[m, world frame\] from this segment's line: a lower bound of
    /// its squared distance from the segment.
    #[inline(always)]
    fn line_distance_sq(&self, q: &Vector2<f64>) -> f64 {
        let line = self.normal.dot(&(q - self.start));
        line * line
    }
}

/// The unit gradient of the distance `distance = |offset|` from a segment's end point; the
/// segment's `normal` where the point sits on the end.
#[inline(always)]
fn end_gradient(offset: &Vector2<f64>, distance: f64, normal: &Vector2<f64>) -> Vector2<f64> {
    if distance > 1e-12 {
        offset / distance
    } else {
        *normal
    }
}

/// Where a point meets the segment it is associated with.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Contact {
    /// Point-to-segment residual \[m\]: signed along the normal between the ends, the distance to
    /// the nearer end beyond them.
    residual: f64,
    /// Unit gradient of the residual with respect to the world point.
    gradient: Vector2<f64>,
    /// The nearer end point \[m, world frame\] when the point lies beyond the ends, `None` between
    /// them.
    end: Option<Vector2<f64>>,
}

/// Scan-to-map matcher for one robot's LRF: the prepared walls plus reusable buffers, so
/// [`ScanMatcher::match_scan`] does not allocate once the buffers have grown to the scan size.
#[derive(Debug, Clone)]
pub struct ScanMatcher {
    config: ScanMatchConfig,
    segments: Vec<PreparedSegment>,
    /// The segments that can be within a gate of a point, for the nearest-segment search.
    grid: SegmentGrid,
    /// Scratch: valid beam end points in the robot frame.
    points_in_robot: Vec<Vector2<f64>>,
    /// Scratch: the range \[m\] of each point in `points_in_robot`.
    point_range_m: Vec<f64>,
    /// The beam angles of the points in `points_in_robot` ascend (the scan's angle increment is
    /// positive).
    beams_ascending: bool,
    /// Sensor position in the robot frame of the scan in `points_in_robot`.
    sensor_xy_in_robot: Vector2<f64>,
    /// Sensor yaw in the robot frame of the scan in `points_in_robot` \[rad\].
    sensor_yaw_in_robot: f64,
    /// Each beam's direction in the robot frame and angle in the sensor frame, for the scan
    /// geometry `beams_key` (the bits of the first angle, the increment and the sensor's yaw in
    /// the robot): scans of one mounted scanner share it.
    beams: Vec<BeamGeometry>,
    beams_key: Option<(u64, u64, u64)>,
    /// Scratch: the association Gauss-Newton iterates on.
    association: Association,
    /// How far the points of the scan in `points_in_robot` reach.
    extent: Extent,
    /// Scratch: the beam index of each point in `points_in_robot`, into `beams`.
    point_beam: Vec<u32>,
    /// What the last search for each beam's point found, kept across scans: it settles the
    /// nearest segment of any later point near where it was made ([`NearestRecord`]).
    records: Vec<NearestRecord>,
    /// Scratch: [`RayConstants`] of the segments the see-through test can count.
    ray_constants: Vec<RayConstants>,
    /// Scratch: each return's ray from the sensor in the world frame, for the see-through test.
    rays: Vec<Vector2<f64>>,
    /// Scratch: each return's [`see_through::see_through_limit`], for the see-through test.
    ray_limits: Vec<f64>,
    /// Scratch: whether each return's ray is blocked, for the see-through test.
    blocked: Vec<bool>,
    /// Tests only: run the kept brute-force passes (`reference.rs`) instead.
    #[cfg(test)]
    reference: bool,
}

impl ScanMatcher {
    /// Prepares the walls. Fails on an invalid config, an empty map, or a segment that is not finite
    /// or shorter than 1 mm.
    pub fn new(config: ScanMatchConfig, walls: &[Segment]) -> Result<Self, RobotsError> {
        config.validate()?;
        if walls.is_empty() {
            return Err(RobotsError::invalid(
                "walls",
                "the map needs at least one wall segment",
            ));
        }
        let mut segments = Vec::with_capacity(walls.len());
        for (i, wall) in walls.iter().enumerate() {
            let d = wall.end - wall.start;
            let length = d.norm();
            if !(wall.start.iter().chain(wall.end.iter()).all(|v| v.is_finite()) && length >= 1e-3) {
                return Err(RobotsError::invalid(
                    format!("walls[{i}]"),
                    format!("segment must be finite and at least 1 mm long, got length {length}"),
                ));
            }
            let dir = d / length;
            segments.push(PreparedSegment {
                start: wall.start,
                end: wall.end,
                dir,
                normal: Vector2::new(-dir.y, dir.x),
                length,
            });
        }
        let ends: Vec<_> = segments.iter().map(|s| (s.start, s.end)).collect();
        let grid = SegmentGrid::new(&ends, config.final_gate_m, config.initial_gate_m);
        Ok(Self {
            config,
            segments,
            grid,
            points_in_robot: Vec::new(),
            point_range_m: Vec::new(),
            beams_ascending: false,
            sensor_xy_in_robot: Vector2::zeros(),
            sensor_yaw_in_robot: 0.0,
            beams: Vec::new(),
            beams_key: None,
            association: Association::default(),
            extent: Extent::default(),
            point_beam: Vec::new(),
            records: Vec::new(),
            ray_constants: Vec::new(),
            rays: Vec::new(),
            ray_limits: Vec::new(),
            blocked: Vec::new(),
            #[cfg(test)]
            reference: false,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &ScanMatchConfig {
        &self.config
    }

    /// Number of wall segments in the map.
    pub fn segment_count(&self) -> usize {
        self.segments.len()
    }

    /// Matches `scan` to the walls starting from `seed = [x_m, y_m, yaw_rad]` (the robot's current
    /// estimate) and returns `p_i^r` with its covariance, or [`RobotsError::ScanRejected`] when the
    /// scan is empty, fits poorly, or lands too far from the seed.
    pub fn match_scan(&mut self, scan: &LrfScan<'_>, seed: &Vector3<f64>) -> Result<ScanMatch, RobotsError> {
        self.match_from_gate(scan, seed, FirstGate::Initial).0
    }

    /// [`Self::match_scan`] for a seed whose uncertainty is known, `seed_cov` over (x, y, yaw) (a
    /// filter's prediction): the association gate starts at
    /// `seed_gate_sigmas * (sqrt(var_x + var_y) + r_max sqrt(var_yaw))`, within
    /// `[final_gate_m, initial_gate_m]`, where `r_max` is the farthest return from the robot,
    /// instead of at `initial_gate_m`. A well-tracked robot so needs one or two Gauss-Newton
    /// iterations instead of the seven the full gate schedule takes to shrink. If that match is
    /// rejected (the filter was overconfident), the full schedule of [`Self::match_scan`] runs.
    pub fn match_scan_near(
        &mut self,
        scan: &LrfScan<'_>,
        seed: &Vector3<f64>,
        seed_cov: &Matrix3<f64>,
    ) -> Result<ScanMatch, RobotsError> {
        let (vx, vy, vyaw) = (seed_cov[(0, 0)], seed_cov[(1, 1)], seed_cov[(2, 2)]);
        if !(vx.is_finite() && vy.is_finite() && vyaw.is_finite()) || vx < 0.0 || vy < 0.0 || vyaw < 0.0 {
            return self.match_scan(scan, seed);
        }
        let (first, gate) = self.match_from_gate(scan, seed, FirstGate::Seeded { vx, vy, vyaw });
        if first.is_err() && gate < self.config.initial_gate_m {
            return self.match_scan(scan, seed);
        }
        first
    }

    /// The first association gate \[m\] of a match of the scan in the scratch buffers.
    fn first_gate(&self, first: FirstGate) -> f64 {
        match first {
            FirstGate::Initial => self.config.initial_gate_m,
            FirstGate::Seeded { vx, vy, vyaw } => {
                // The farthest return from the robot origin, bounded by sensor offset + range.
                let r_max = self.extent.longest_range_m + self.sensor_xy_in_robot.norm();
                let reach = self.config.seed_gate_sigmas * ((vx + vy).sqrt() + r_max * vyaw.sqrt());
                reach.clamp(self.config.final_gate_m, self.config.initial_gate_m)
            }
        }
    }

    /// The match with the association gate starting where `first` says, and that first gate.
    ///
    /// Gauss-Newton on the Huber-weighted point-to-segment residuals with the seed prior, the gate
    /// shrinking by `gate_shrink` per iteration down to `final_gate_m`. An iteration solves the
    /// normal equations of the current association at the current pose ([`Self::normal_at`],
    /// O(segments)). The points are associated afresh, with their Huber weights
    /// ([`Self::associate`], O(points)), when the gate reaches its final value, after every
    /// iteration at the final gate, and whenever any point may have moved by more than
    /// [`REASSOCIATE_GATE_FRACTION`] of the gate since the last association; in between, the
    /// association and weights stay as they were. The match has converged when the step from a
    /// fresh association at the final gate is below the tolerances; inliers, RMS and covariance
    /// are those of that association, at the pose before that last step.
    fn match_from_gate(
        &mut self,
        scan: &LrfScan<'_>,
        seed: &Vector3<f64>,
        first: FirstGate,
    ) -> (Result<ScanMatch, RobotsError>, f64) {
        let reject = |reason| RobotsError::ScanRejected { reason };
        if !seed.iter().all(|v| v.is_finite())
            || !scan.first_angle_rad.is_finite()
            || !scan.angle_increment_rad.is_finite()
            || !scan.sensor_in_robot.iter().all(|v| v.is_finite())
        {
            return (
                Err(reject(ScanRejection::NonFiniteInput)),
                self.config.initial_gate_m,
            );
        }
        self.collect_points(scan);
        let initial_gate = self.first_gate(first);
        (self.match_at_gate(seed, initial_gate), initial_gate)
    }

    /// [`Self::match_from_gate`] for the scan in the scratch buffers, from `initial_gate`.
    fn match_at_gate(&mut self, seed: &Vector3<f64>, initial_gate: f64) -> Result<ScanMatch, RobotsError> {
        let reject = |reason| RobotsError::ScanRejected { reason };
        // A copy, as the passes below borrow the matcher's scratch mutably.
        let cfg = &self.config.clone();
        let valid = self.points_in_robot.len();
        if valid < cfg.min_inliers {
            return Err(reject(ScanRejection::TooFewPoints {
                valid,
                required: cfg.min_inliers,
            }));
        }

        let sigma0_sq = cfg.range_sigma_m * cfg.range_sigma_m;
        let prior_info = Matrix3::from_diagonal(&Vector3::new(
            1.0 / (cfg.prior_sigma_xy_m * cfg.prior_sigma_xy_m),
            1.0 / (cfg.prior_sigma_xy_m * cfg.prior_sigma_xy_m),
            1.0 / (cfg.prior_sigma_yaw_rad * cfg.prior_sigma_yaw_rad),
        ));
        let seed = Vector3::new(seed.x, seed.y, wrap_angle(seed.z));
        let mut pose = seed;
        let mut gate = initial_gate;
        let mut at_final_gate = gate <= cfg.final_gate_m;
        let mut sums = self.associate(&pose, gate, at_final_gate);
        let mut associated_at = pose;
        // `sums` were taken at `pose`.
        let mut fresh = true;
        let mut converged = false;
        let mut iterations = 0;
        while iterations < cfg.max_iterations {
            iterations += 1;
            if sums.inliers < 3 {
                break;
            }
            let (h, g) = if fresh {
                (sums.h, sums.g)
            } else {
                self.normal_at(&pose)
            };
            let mut diff = pose - seed;
            diff.z = wrap_angle(diff.z);
            let lhs = h / sigma0_sq + prior_info;
            let rhs = -(g / sigma0_sq + prior_info * diff);
            let Some(chol) = lhs.cholesky() else {
                break;
            };
            let mut step = chol.solve(&rhs);
            let step_xy = step.xy().norm();
            if step_xy > cfg.max_step_m {
                let s = cfg.max_step_m / step_xy;
                step.x *= s;
                step.y *= s;
            }
            step.z = step.z.clamp(-cfg.max_step_rad, cfg.max_step_rad);
            pose += step;
            pose.z = wrap_angle(pose.z);
            if fresh
                && at_final_gate
                && step.xy().norm() < cfg.tolerance_m
                && step.z.abs() < cfg.tolerance_rad
            {
                converged = true;
                break;
            }
            gate = (gate * cfg.gate_shrink).max(cfg.final_gate_m);
            fresh = gate <= cfg.final_gate_m
                || self.displacement_bound_m(&associated_at, &pose) > REASSOCIATE_GATE_FRACTION * gate;
            if fresh {
                at_final_gate = gate <= cfg.final_gate_m;
                sums = self.associate(&pose, gate, at_final_gate);
                associated_at = pose;
            }
        }

        if !converged {
            // Only for the rejection's figures: a match that did not converge has no covariance.
            sums = self.associate(&pose, cfg.final_gate_m, false);
        }
        let required = cfg
            .min_inliers
            .max((cfg.min_inlier_fraction * valid as f64).ceil() as usize);
        if sums.inliers < required {
            return Err(reject(ScanRejection::TooFewInliers {
                inliers: sums.inliers,
                required,
            }));
        }
        let rms_residual_m = (sums.sum_r2 / sums.inliers as f64).sqrt();
        if rms_residual_m.is_nan() || rms_residual_m > cfg.max_rms_residual_m {
            return Err(reject(ScanRejection::ResidualTooLarge {
                rms_m: rms_residual_m,
                max_m: cfg.max_rms_residual_m,
            }));
        }
        let allowed = (cfg.max_see_through_fraction * valid as f64).floor() as usize;
        let points = self.count_see_through(&pose, cfg.final_gate_m);
        if points > allowed {
            return Err(reject(ScanRejection::SeeThroughWalls { points, allowed }));
        }
        let translation_m = (pose.xy() - seed.xy()).norm();
        let rotation_rad = wrap_angle(pose.z - seed.z).abs();
        if translation_m > cfg.max_jump_m || rotation_rad > cfg.max_jump_rad {
            return Err(reject(ScanRejection::JumpTooLarge {
                translation_m,
                rotation_rad,
            }));
        }
        if !converged {
            return Err(reject(ScanRejection::NotConverged { iterations }));
        }
        let noise = self.noise_sums(&associated_at);
        let Some(covariance) = sandwich_covariance(&sums, &noise, sigma0_sq, &prior_info) else {
            return Err(reject(ScanRejection::NotConverged { iterations }));
        };
        Ok(ScanMatch {
            pose,
            covariance,
            inliers: sums.inliers,
            rms_residual_m,
            iterations,
        })
    }

    /// Fills the scratch buffers with the valid beam end points in the robot frame, their ranges
    /// and their beams' indices into the per-scanner beam cache.
    fn collect_points(&mut self, scan: &LrfScan<'_>) {
        #[cfg(test)]
        if self.reference {
            self.collect_points_reference(scan);
            return;
        }
        let key = (
            scan.first_angle_rad.to_bits(),
            scan.angle_increment_rad.to_bits(),
            scan.sensor_in_robot.z.to_bits(),
        );
        if self.beams_key != Some(key) {
            self.beams.clear();
            self.beams_key = Some(key);
        }
        let sensor_trig = scan.sensor_in_robot.z.sin_cos();
        for k in self.beams.len()..scan.ranges_m.len() {
            let beam_rad = scan.first_angle_rad + k as f64 * scan.angle_increment_rad;
            self.beams.push(BeamGeometry::new(sensor_trig, beam_rad));
        }
        let sensor_xy = scan.sensor_in_robot.xy();
        self.sensor_xy_in_robot = sensor_xy;
        self.sensor_yaw_in_robot = scan.sensor_in_robot.z;
        self.beams_ascending = scan.angle_increment_rad > 0.0;
        self.points_in_robot.clear();
        self.point_range_m.clear();
        self.point_beam.clear();
        if self.records.len() < scan.ranges_m.len() {
            self.records.resize(scan.ranges_m.len(), NearestRecord::NONE);
        }
        let mut extent = ExtentSums::EMPTY;
        for (k, (range, beam)) in scan.ranges_m.iter().zip(&self.beams).enumerate() {
            let Some(r) = self.config.usable_range(*range) else {
                continue;
            };
            let p = sensor_xy + beam.dir * r;
            extent.add(&p, r);
            self.points_in_robot.push(p);
            self.point_range_m.push(r);
            self.point_beam.push(u32::try_from(k).unwrap_or(u32::MAX));
        }
        self.extent = extent.finish();
    }
}

/// Where a match's association gate starts.
#[derive(Debug, Clone, Copy)]
enum FirstGate {
    /// At `initial_gate_m`.
    Initial,
    /// At `seed_gate_sigmas` sigmas of the seed's variances in x, y and yaw
    /// ([`ScanMatcher::match_scan_near`]).
    Seeded { vx: f64, vy: f64, vyaw: f64 },
}

/// How far the points of a scan reach: from the robot origin, and along their beams.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Extent {
    /// The largest distance of a point from the robot origin \[m\].
    farthest_m: f64,
    /// The shortest and the longest range \[m\] (`+inf` and 0 for no point).
    shortest_range_m: f64,
    longest_range_m: f64,
}

/// An [`Extent`] being taken, point by point.
///
/// The extremes are kept by comparison rather than `f64::max`, whose NaN handling makes each
/// step wait for the previous one; on the finite values of usable returns both give the same.
#[derive(Debug, Clone, Copy)]
struct ExtentSums {
    farthest_sq: f64,
    shortest: f64,
    longest: f64,
}

impl ExtentSums {
    /// No point yet.
    const EMPTY: Self = Self {
        farthest_sq: 0.0,
        shortest: f64::INFINITY,
        longest: 0.0,
    };

    /// Counts the point `p` \[m, robot frame\] of a return at range `r` \[m\].
    #[inline(always)]
    fn add(&mut self, p: &Vector2<f64>, r: f64) {
        let d_sq = p.norm_squared();
        self.farthest_sq = if d_sq > self.farthest_sq {
            d_sq
        } else {
            self.farthest_sq
        };
        self.shortest = if r < self.shortest { r } else { self.shortest };
        self.longest = if r > self.longest { r } else { self.longest };
    }

    /// The extent of the points counted.
    fn finish(self) -> Extent {
        Extent {
            farthest_m: self.farthest_sq.sqrt(),
            shortest_range_m: self.shortest,
            longest_range_m: self.longest,
        }
    }
}

/// One beam of a mounted scanner.
#[derive(Debug, Clone, Copy, PartialEq)]
struct BeamGeometry {
    /// Unit direction of the beam in the robot frame.
    dir: Vector2<f64>,
    /// Angle of the beam in the sensor frame \[rad\].
    rad: f64,
}

impl BeamGeometry {
    /// The beam at `rad` in the sensor frame of a sensor turned by the angle whose `(sin, cos)`
    /// is `sensor_trig` in the robot. A return at range `r` lies at `sensor_xy + r dir`.
    fn new(sensor_trig: (f64, f64), rad: f64) -> Self {
        let (sin, cos) = rad.sin_cos();
        Self {
            dir: rotate(sensor_trig, &Vector2::new(cos, sin)),
            rad,
        }
    }
}

/// `p` turned by the angle whose `(sin, cos)` is `trig`.
#[inline(always)]
fn rotate((sin, cos): (f64, f64), p: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(cos * p.x - sin * p.y, sin * p.x + cos * p.y)
}

/// `Q_t^r` (Eq. 4.34) of the match: the covariance of the Gauss-Newton estimate itself, the
/// sandwich `N^-1 (s^2 M / sigma0^2 + P) N^-1` (each residual's variance is `sigma0^2 c^2`, so
/// the weighted sum `H / sigma0^2`'s noise is `M / sigma0^2`). `N = H / sigma0^2 + P` is the normal matrix the
/// iterations solve (`H = sum w J^T J`, Huber weights `w`, the seed prior `P`), `M = sum w^2
/// c^2 J^T J` the residuals' noise with each beam's range noise projected onto its wall
/// (`c` the cosine of its incidence), and the prior counts as one pseudo-measurement of
/// information `P`. `s^2 >= 1` scales the model up when the residuals are larger than the range
/// noise explains (`sum w r^2` against its expectation `sigma0^2 sum w c^2`, 3 DOF removed):
/// map errors, a tilted scanner. The thesis takes `Q_t^r` from its SLAM package and gives no
/// formula.
///
/// One residual variance for all beams, `(H / s_r^2 + P)^-1` with `s_r^2` floored at
/// `sigma0^2`, would count every beam as if it hit its wall square on: about 2x conservative in yaw
/// (`tests/scan_match.rs`). Along a corridor, where the walls constrain nothing, `H` and `M` are
/// empty in that direction and both forms give the prior's variance, so the degenerate
/// direction still reports its ignorance.
fn sandwich_covariance(
    sums: &Normal,
    noise: &NoiseSums,
    sigma0_sq: f64,
    prior_info: &Matrix3<f64>,
) -> Option<Matrix3<f64>> {
    let dof = (sums.inliers - 3).max(1) as f64;
    let expected = sigma0_sq * noise.sum_w_c2 * dof / sums.inliers.max(1) as f64;
    let scale_sq = if expected > 0.0 {
        (sums.sum_w_r2 / expected).max(1.0)
    } else {
        1.0
    };
    let n_inv = (sums.h / sigma0_sq + prior_info).cholesky()?.inverse();
    let middle = noise.noise * (scale_sq / sigma0_sq) + prior_info;
    let covariance = n_inv * middle * n_inv;
    let covariance = 0.5 * (covariance + covariance.transpose());
    covariance.iter().all(|v| v.is_finite()).then_some(covariance)
}
