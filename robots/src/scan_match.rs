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
use crate::check;
use crate::units::wrap_angle;
use nalgebra::{Matrix3, Vector2, Vector3};
use segment_grid::SegmentGrid;
use std::f64::consts::PI;
use std::fmt;

#[cfg(test)]
mod reference;
mod segment_grid;
#[cfg(test)]
mod tests;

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

/// Tuning of [`ScanMatcher`]. Every field has a default; a world file may give any subset.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScanMatchConfig {
    /// Range noise of the LRF (1 sigma) \[m\], along each beam; with each beam's incidence on its wall,
    /// the noise model of the match covariance (see `sandwich_covariance`).
    /// Default 0.01 m (Hokuyo URG-04LX class scanner, +-10 mm below 1 m).
    pub range_sigma_m: f64,
    /// Returns shorter than this are ignored \[m\] (the scanner's own housing, dust).
    pub min_range_m: f64,
    /// Returns longer than this are ignored \[m\]. Default 5.6 m (URG-04LX).
    pub max_range_m: f64,
    /// Association gate of the first iteration \[m\]: a point farther than this from every segment is an
    /// outlier. Must cover the seed error (translation plus yaw error times range).
    pub initial_gate_m: f64,
    /// Gate the iterations shrink towards, and that the final statistics use \[m\].
    pub final_gate_m: f64,
    /// Factor applied to the gate after each iteration, in (0, 1].
    pub gate_shrink: f64,
    /// Huber threshold on the point-to-segment residual \[m\]: beyond it a point's weight is `k / |r|`.
    pub huber_k_m: f64,
    /// Iteration limit; a match that has not converged by then is rejected.
    pub max_iterations: usize,
    /// Convergence: translation step below this \[m\] (once the gate is at its final value).
    pub tolerance_m: f64,
    /// Convergence: rotation step below this \[rad\] (once the gate is at its final value).
    pub tolerance_rad: f64,
    /// Largest translation step of one iteration \[m\] (trust region).
    pub max_step_m: f64,
    /// Largest rotation step of one iteration \[rad\] (trust region).
    pub max_step_rad: f64,
    /// Sigma of the Gaussian prior on the seed's x and y \[m\]. It only regularises the solve: along a
    /// featureless corridor the reported variance is about this squared. A filter fusing every scan
    /// gains `1 / prior_sigma_xy_m^2` of spurious information per scan along such a corridor.
    pub prior_sigma_xy_m: f64,
    /// Sigma of the Gaussian prior on the seed's yaw \[rad\] (regularisation only, see above).
    pub prior_sigma_yaw_rad: f64,
    /// Fewest valid returns and fewest inliers a match may have.
    pub min_inliers: usize,
    /// Fewest inliers as a fraction of the valid returns, in [0, 1].
    pub min_inlier_fraction: f64,
    /// Largest accepted RMS point-to-segment residual of the inliers \[m\].
    pub max_rms_residual_m: f64,
    /// Largest accepted fraction of valid returns whose beam passes through a wall (the map says the
    /// beam should have stopped more than [`Self::final_gate_m`] before its return), in [0, 1]. Such
    /// returns are impossible at the right pose, whereas unmapped obstacles (other robots) give short
    /// returns, so this separates a wrong pose from clutter.
    pub max_see_through_fraction: f64,
    /// Largest accepted distance between the matched pose and the seed \[m\].
    pub max_jump_m: f64,
    /// Largest accepted yaw difference between the matched pose and the seed \[rad\].
    pub max_jump_rad: f64,
    /// [`ScanMatcher::match_scan_near`]: the first gate covers this many sigmas of the seed's
    /// uncertainty (its position plus its yaw times the farthest return).
    pub seed_gate_sigmas: f64,
}

impl Default for ScanMatchConfig {
    fn default() -> Self {
        Self {
            range_sigma_m: 0.01,
            min_range_m: 0.02,
            max_range_m: 5.6,
            initial_gate_m: 1.0,
            final_gate_m: 0.1,
            gate_shrink: 0.7,
            huber_k_m: 0.03,
            max_iterations: 60,
            tolerance_m: 1e-5,
            tolerance_rad: 1e-6,
            max_step_m: 0.3,
            max_step_rad: 0.15,
            prior_sigma_xy_m: 100.0,
            prior_sigma_yaw_rad: 10.0,
            min_inliers: 30,
            min_inlier_fraction: 0.5,
            max_rms_residual_m: 0.05,
            max_see_through_fraction: 0.05,
            max_jump_m: 0.5,
            max_jump_rad: 0.35,
            seed_gate_sigmas: 4.0,
        }
    }
}

impl ScanMatchConfig {
    /// Checks every field; names the first bad one.
    pub fn validate(&self) -> Result<(), RobotsError> {
        let positive = [
            ("range_sigma_m", self.range_sigma_m),
            ("max_range_m", self.max_range_m),
            ("initial_gate_m", self.initial_gate_m),
            ("final_gate_m", self.final_gate_m),
            ("huber_k_m", self.huber_k_m),
            ("tolerance_m", self.tolerance_m),
            ("tolerance_rad", self.tolerance_rad),
            ("max_step_m", self.max_step_m),
            ("max_step_rad", self.max_step_rad),
            ("prior_sigma_xy_m", self.prior_sigma_xy_m),
            ("prior_sigma_yaw_rad", self.prior_sigma_yaw_rad),
            ("max_rms_residual_m", self.max_rms_residual_m),
            ("max_jump_m", self.max_jump_m),
            ("max_jump_rad", self.max_jump_rad),
            ("seed_gate_sigmas", self.seed_gate_sigmas),
        ];
        for (field, value) in positive {
            check::positive(field, value)?;
        }
        if !(self.min_range_m.is_finite() && self.min_range_m >= 0.0 && self.min_range_m < self.max_range_m) {
            return Err(RobotsError::invalid(
                "min_range_m",
                format!("must be in [0, max_range_m), got {}", self.min_range_m),
            ));
        }
        if self.final_gate_m > self.initial_gate_m {
            return Err(RobotsError::invalid(
                "final_gate_m",
                format!(
                    "must not exceed initial_gate_m = {}, got {}",
                    self.initial_gate_m, self.final_gate_m
                ),
            ));
        }
        if !(self.gate_shrink > 0.0 && self.gate_shrink <= 1.0) {
            return Err(RobotsError::invalid(
                "gate_shrink",
                format!("must be in (0, 1], got {}", self.gate_shrink),
            ));
        }
        for (field, value) in [
            ("min_inlier_fraction", self.min_inlier_fraction),
            ("max_see_through_fraction", self.max_see_through_fraction),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(RobotsError::invalid(
                    field,
                    format!("must be in [0, 1], got {value}"),
                ));
            }
        }
        if self.max_iterations == 0 {
            return Err(RobotsError::invalid("max_iterations", "must be at least 1"));
        }
        if self.min_inliers < 3 {
            return Err(RobotsError::invalid(
                "min_inliers",
                format!("must be at least 3 (three unknowns), got {}", self.min_inliers),
            ));
        }
        Ok(())
    }

    /// `range` if it is a return the matcher uses: finite and within `[min_range_m, max_range_m]`.
    fn usable_range(&self, range: Option<f64>) -> Option<f64> {
        range.filter(|r| r.is_finite() && *r >= self.min_range_m && *r <= self.max_range_m)
    }
}

/// Result of a successful scan match: the LRF pose `p_i^r` and its covariance `Q_t^r` (Eq. 4.32-4.34).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanMatch {
    /// Robot pose in the world `[x_m, y_m, yaw_rad]`, yaw in (-pi, pi].
    pub pose: Vector3<f64>,
    /// Covariance of `pose` over (x, y, yaw): the sandwich covariance of the Gauss-Newton estimate
    /// (Eq. 4.34; see `match_covariance`), `N^-1 (s^2 M / sigma0^2 + P) N^-1` with the normal
    /// matrix `N`, the beams' noise `M` and `s^2 >= 1` when the residuals exceed the range noise.
    pub covariance: Matrix3<f64>,
    /// Points associated with a wall inside the final gate.
    pub inliers: usize,
    /// RMS point-to-segment distance of the inliers \[m\].
    pub rms_residual_m: f64,
    /// Gauss-Newton iterations used.
    pub iterations: usize,
}

/// Why a scan match was rejected (carried by [`RobotsError::ScanRejected`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ScanRejection {
    /// The scan has fewer valid returns than the matcher needs (includes an empty scan).
    TooFewPoints {
        /// Valid returns in the scan.
        valid: usize,
        /// Required number ([`ScanMatchConfig::min_inliers`]).
        required: usize,
    },
    /// Too few points lie near a wall at the matched pose.
    TooFewInliers {
        /// Points inside the final gate.
        inliers: usize,
        /// Required number (absolute and fractional bounds combined).
        required: usize,
    },
    /// The inliers fit the walls too loosely.
    ResidualTooLarge {
        /// RMS residual of the inliers \[m\].
        rms_m: f64,
        /// Bound ([`ScanMatchConfig::max_rms_residual_m`]).
        max_m: f64,
    },
    /// Too many beams pass through a wall at the matched pose (the scan was taken elsewhere).
    SeeThroughWalls {
        /// Returns lying behind a wall.
        points: usize,
        /// Largest accepted number ([`ScanMatchConfig::max_see_through_fraction`] of the valid returns).
        allowed: usize,
    },
    /// The matched pose lies too far from the seed to be trusted.
    JumpTooLarge {
        /// Distance from the seed \[m\].
        translation_m: f64,
        /// Absolute yaw difference from the seed \[rad\].
        rotation_rad: f64,
    },
    /// Gauss-Newton did not settle within [`ScanMatchConfig::max_iterations`].
    NotConverged {
        /// Iterations run.
        iterations: usize,
    },
    /// The seed pose or a range is not finite.
    NonFiniteInput,
}

impl fmt::Display for ScanRejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooFewPoints { valid, required } => {
                write!(f, "{valid} valid returns, need {required}")
            }
            Self::TooFewInliers { inliers, required } => {
                write!(f, "{inliers} inliers, need {required}")
            }
            Self::ResidualTooLarge { rms_m, max_m } => {
                write!(f, "rms residual {rms_m:.4} m above {max_m:.4} m")
            }
            Self::SeeThroughWalls { points, allowed } => {
                write!(f, "{points} returns lie behind walls, at most {allowed} allowed")
            }
            Self::JumpTooLarge {
                translation_m,
                rotation_rad,
            } => write!(
                f,
                "pose jumped {translation_m:.3} m / {rotation_rad:.3} rad from the seed"
            ),
            Self::NotConverged { iterations } => write!(f, "not converged after {iterations} iterations"),
            Self::NonFiniteInput => write!(f, "non-finite seed or range"),
        }
    }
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

/// Per-scan constants of one segment for the see-through test from one sensor position.
#[derive(Debug, Clone, Copy)]
struct RayConstants {
    /// Index of the segment in [`ScanMatcher::segments`].
    index: usize,
    /// `end - start`.
    e: Vector2<f64>,
    /// `start - origin`.
    ao: Vector2<f64>,
    /// `cross(ao, e)`: the ray parameter of the crossing times `cross(dir, e)`.
    tn: f64,
}

impl RayConstants {
    /// `false` only if [`Segment::ray_hit`] from the same origin along `dir` misses, or hits at a
    /// ray parameter `t >= limit` (`0 < limit <= 1`). Decided from the signs and sizes of the
    /// numerators and the denominator of `t` and `u`, without dividing; each test is exact in
    /// floating point: the quotient's sign, and `|n| > |d| x` giving `n / d >= x` after rounding
    /// (with a relative pad of 1e-12 over the rounding of `|d| x`).
    #[inline(always)]
    fn may_hit(&self, dir: &Vector2<f64>, limit: f64) -> bool {
        let denom = dir.x * self.e.y - dir.y * self.e.x;
        let un = self.ao.x * dir.y - self.ao.y * dir.x;
        let parallel = denom.abs() < 1e-12 || denom.is_nan();
        let behind = self.tn * denom < 0.0;
        let beyond_limit = self.tn.abs() >= denom.abs() * limit * (1.0 + 1e-12);
        // The size bound keeps `u` from underflowing to -0, which `ray_hit` would accept.
        let before_start = un * denom < 0.0 && un.abs() >= denom.abs() * 1e-280;
        let past_end = un.abs() >= 2.0 * denom.abs();
        !(parallel | behind | beyond_limit | before_start | past_end)
    }

    /// The beam angles \[rad, sensor frame\] whose rays can cross this segment, as `(low, high)`
    /// (`low <= high`, to be taken modulo `2 pi`), for a sensor turned by `frame_rad` in the world;
    /// `None` when every beam can (the segment passes near the sensor, or the map is too large
    /// for the angles' rounding to stay below the pad).
    ///
    /// A ray crosses the segment only if its direction lies in the angle the segment subtends at
    /// the sensor. Directions and angles are rounded by far less than [`Self::ANGLE_PAD_RAD`]
    /// while the ends lie at least [`Self::NEAR_M`] from the sensor, coordinates stay below
    /// [`Self::FAR_M`] and the ray is at least [`Self::NEAR_M`] long.
    fn beam_window(&self, frame_rad: f64) -> Option<(f64, f64)> {
        let a = self.ao;
        let b = self.ao + self.e;
        let scale = a.abs().max().max(b.abs().max());
        let within_reach = scale < Self::FAR_M;
        if a.norm() < Self::NEAR_M || b.norm() < Self::NEAR_M || !within_reach {
            return None;
        }
        let width = (a.x * b.y - a.y * b.x).atan2(a.dot(&b));
        if width.abs() > PI - 1e-3 {
            return None;
        }
        let first = a.y.atan2(a.x) - frame_rad;
        let (low, high) = if width >= 0.0 {
            (first, first + width)
        } else {
            (first + width, first)
        };
        Some((low - Self::ANGLE_PAD_RAD, high + Self::ANGLE_PAD_RAD))
    }

    /// Padding of [`Self::beam_window`] \[rad\]: far above the angles' rounding, far below a beam step.
    const ANGLE_PAD_RAD: f64 = 1e-6;
    /// Shortest distance from the sensor of a segment end and length of a ray that
    /// [`Self::beam_window`] screens by angle \[m\].
    const NEAR_M: f64 = 1e-3;
    /// Largest coordinate (relative to the sensor) that [`Self::beam_window`] screens by angle \[m\].
    const FAR_M: f64 = 1e4;
}

/// Sums of one association pass.
#[derive(Debug, Clone, Copy)]
struct Normal {
    /// `sum w J^T J`.
    h: Matrix3<f64>,
    /// `sum w J^T r`.
    g: Vector3<f64>,
    inliers: usize,
    /// `sum w r^2`.
    sum_w_r2: f64,
    /// `sum r^2`.
    sum_r2: f64,
    /// `sum w^2 c^2 J^T J`, `c` the cosine of the beam's incidence on its wall: with the range
    /// noise `sigma0` along the beam, `sigma0^2 c^2` is the variance of the point-to-wall
    /// residual, so `sigma0^2` times this is the noise in the Gauss-Newton gradient.
    /// Only filled by [`ScanMatcher::associate`] with `noise`.
    noise: Matrix3<f64>,
    /// `sum w c^2` (with `noise`): the residuals' expected `sum w r^2`, over `sigma0^2`.
    sum_w_c2: f64,
}

impl Normal {
    /// The sums of no point.
    fn zeros() -> Self {
        Self {
            h: Matrix3::zeros(),
            g: Vector3::zeros(),
            inliers: 0,
            sum_w_r2: 0.0,
            sum_r2: 0.0,
            noise: Matrix3::zeros(),
            sum_w_c2: 0.0,
        }
    }
}

/// Huber-weighted moments, in the robot frame, of the points associated with one segment between
/// its ends: `sum w`, `sum w p`, `sum w p p^T`. They do not depend on the pose, so the normal
/// equations of these points follow from them at any pose (see [`ScanMatcher::normal_at`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Moments {
    w: f64,
    wx: f64,
    wy: f64,
    wxx: f64,
    wxy: f64,
    wyy: f64,
}

impl Moments {
    /// Adds the point `p` \[m, robot frame\] with weight `w`.
    #[inline(always)]
    fn add(&mut self, w: f64, p: &Vector2<f64>) {
        let (wx, wy) = (w * p.x, w * p.y);
        self.w += w;
        self.wx += wx;
        self.wy += wy;
        self.wxx += wx * p.x;
        self.wxy += wx * p.y;
        self.wyy += wy * p.y;
    }

    /// `sum w (a . p) (b . p)`.
    #[inline(always)]
    fn quadratic(&self, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
        a.x * b.x * self.wxx + (a.x * b.y + a.y * b.x) * self.wxy + a.y * b.y * self.wyy
    }

    /// `sum w (a . p)`.
    #[inline(always)]
    fn linear(&self, a: &Vector2<f64>) -> f64 {
        a.x * self.wx + a.y * self.wy
    }
}

impl Association {
    /// Adds `run` to the moments of segment `index` (none for an index out of range).
    fn merge(&mut self, index: usize, run: &Moments) {
        if let Some(m) = self.moments.get_mut(index) {
            m.w += run.w;
            m.wx += run.wx;
            m.wy += run.wy;
            m.wxx += run.wxx;
            m.wxy += run.wxy;
            m.wyy += run.wyy;
        }
    }
}

/// A point associated with a segment's end, whose residual (the distance to the end) stays a
/// per-point term of the normal equations.
#[derive(Debug, Clone, Copy, PartialEq)]
struct EndContact {
    /// The point \[m, robot frame\].
    point: Vector2<f64>,
    /// The end point \[m, world frame\].
    end: Vector2<f64>,
    /// The segment's normal, the gradient where the point sits on the end.
    normal: Vector2<f64>,
    /// Huber weight.
    w: f64,
}

/// The association of one pass with its Huber weights, held fixed while Gauss-Newton iterates on
/// it: per segment the [`Moments`] of its points between the ends, and the points beyond an end.
#[derive(Debug, Clone, Default, PartialEq)]
struct Association {
    moments: Vec<Moments>,
    ends: Vec<EndContact>,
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
    /// Scratch: the beam angle \[rad, sensor frame\] of each point in `points_in_robot`.
    point_beam_rad: Vec<f64>,
    /// `point_beam_rad` ascends (the scan's angle increment is positive).
    beams_ascending: bool,
    /// Sensor position in the robot frame of the scan in `points_in_robot`.
    sensor_xy_in_robot: Vector2<f64>,
    /// Sensor yaw in the robot frame of the scan in `points_in_robot` \[rad\].
    sensor_yaw_in_robot: f64,
    /// `(first_angle_rad + k * angle_increment_rad).sin_cos()` for beam `k`, for the scan geometry
    /// `beam_trig_key` (the two angles' bits): scans of one scanner share it.
    beam_trig: Vec<(f64, f64)>,
    beam_trig_key: Option<(u64, u64)>,
    /// Scratch: the association Gauss-Newton iterates on.
    association: Association,
    /// Farthest point of the scan from the robot origin \[m\].
    farthest_m: f64,
    /// The pose [`Self::segment_of_point`] and [`Self::margin_of_point`] refer to; `None` before
    /// the first association of a scan.
    records_pose: Option<Vector3<f64>>,
    /// Scratch: the segment each point went to when last searched, [`NO_SEGMENT`] for an outlier.
    segment_of_point: Vec<u32>,
    /// Scratch: for each point, how much nearer than any other segment its segment was when last
    /// searched, less twice its displacement from `records_pose` then \[m\]; for an outlier, the
    /// gate then, less that displacement.
    margin_of_point: Vec<f64>,
    /// Scratch: [`RayConstants`] of the segments the see-through test can count.
    ray_constants: Vec<RayConstants>,
    /// Scratch: each return's ray from the sensor in the world frame with its
    /// [`see_through_limit`], for the see-through test.
    rays: Vec<(Vector2<f64>, Option<f64>)>,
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
            point_beam_rad: Vec::new(),
            beams_ascending: false,
            sensor_xy_in_robot: Vector2::zeros(),
            sensor_yaw_in_robot: 0.0,
            beam_trig: Vec::new(),
            beam_trig_key: None,
            association: Association::default(),
            farthest_m: 0.0,
            records_pose: None,
            segment_of_point: Vec::new(),
            margin_of_point: Vec::new(),
            ray_constants: Vec::new(),
            rays: Vec::new(),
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
        self.match_from_gate(scan, seed, self.config.initial_gate_m)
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
        let (sigmas, final_gate, initial_gate) = (
            self.config.seed_gate_sigmas,
            self.config.final_gate_m,
            self.config.initial_gate_m,
        );
        let (vx, vy, vyaw) = (seed_cov[(0, 0)], seed_cov[(1, 1)], seed_cov[(2, 2)]);
        if !(vx.is_finite() && vy.is_finite() && vyaw.is_finite()) || vx < 0.0 || vy < 0.0 || vyaw < 0.0 {
            return self.match_scan(scan, seed);
        }
        // The farthest return from the robot origin, bounded by sensor offset + range.
        let r_max = scan
            .ranges_m
            .iter()
            .filter_map(|r| self.config.usable_range(*r))
            .fold(0.0, |a: f64, r| a.max(r))
            + scan.sensor_in_robot.xy().norm();
        let reach = sigmas * ((vx + vy).sqrt() + r_max * vyaw.sqrt());
        let gate = reach.clamp(final_gate, initial_gate);
        let first = self.match_from_gate(scan, seed, gate);
        if first.is_err() && gate < initial_gate {
            return self.match_scan(scan, seed);
        }
        first
    }

    /// The match with the association gate starting at `initial_gate`.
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
        initial_gate: f64,
    ) -> Result<ScanMatch, RobotsError> {
        let reject = |reason| RobotsError::ScanRejected { reason };
        if !seed.iter().all(|v| v.is_finite())
            || !scan.first_angle_rad.is_finite()
            || !scan.angle_increment_rad.is_finite()
            || !scan.sensor_in_robot.iter().all(|v| v.is_finite())
        {
            return Err(reject(ScanRejection::NonFiniteInput));
        }
        self.collect_points(scan);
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
            sums = self.associate(&pose, cfg.final_gate_m, true);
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
        let Some(covariance) = sandwich_covariance(&sums, sigma0_sq, &prior_info) else {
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

    /// Fills the scratch buffers with the valid beam end points in the robot frame and their beam
    /// angles.
    fn collect_points(&mut self, scan: &LrfScan<'_>) {
        #[cfg(test)]
        if self.reference {
            self.collect_points_reference(scan);
            return;
        }
        let key = (scan.first_angle_rad.to_bits(), scan.angle_increment_rad.to_bits());
        if self.beam_trig_key != Some(key) {
            self.beam_trig.clear();
            self.beam_trig_key = Some(key);
        }
        for k in self.beam_trig.len()..scan.ranges_m.len() {
            self.beam_trig
                .push((scan.first_angle_rad + k as f64 * scan.angle_increment_rad).sin_cos());
        }
        let sensor_trig = scan.sensor_in_robot.z.sin_cos();
        let sensor_xy = scan.sensor_in_robot.xy();
        self.sensor_xy_in_robot = sensor_xy;
        self.sensor_yaw_in_robot = scan.sensor_in_robot.z;
        self.beams_ascending = scan.angle_increment_rad > 0.0;
        self.records_pose = None;
        self.points_in_robot.clear();
        self.point_beam_rad.clear();
        for (k, (range, &beam_trig)) in scan.ranges_m.iter().zip(&self.beam_trig).enumerate() {
            let Some(r) = self.config.usable_range(*range) else {
                continue;
            };
            self.points_in_robot
                .push(return_in_robot(sensor_xy, sensor_trig, r, beam_trig));
            self.point_beam_rad
                .push(scan.first_angle_rad + k as f64 * scan.angle_increment_rad);
        }
        self.farthest_m = farthest_m(&self.points_in_robot);
    }

    /// Number of returns whose beam, cast from the sensor at `pose`, crosses a wall more than `margin`
    /// before reaching the return.
    ///
    /// Segments whose line lies farther from the sensor than any ray reaches are dropped for the
    /// whole scan; each other segment is tried only on the rays whose beam angle lies in the angle
    /// it subtends at the sensor ([`RayConstants::beam_window`], a binary search in the
    /// ascending beam angles), screened without division ([`RayConstants::may_hit`]) before
    /// [`Segment::ray_hit`]. Each step only drops pairs that `ray_hit` would not count, so the
    /// count is that of testing them all.
    fn count_see_through(&mut self, pose: &Vector3<f64>, margin: f64) -> usize {
        #[cfg(test)]
        if self.reference {
            return self.count_see_through_reference(pose, margin);
        }
        let trig = pose.z.sin_cos();
        let origin = pose.xy() + rotate(trig, &self.sensor_xy_in_robot);
        self.rays.clear();
        let mut reach: f64 = 0.0;
        let mut shortest_sq = f64::INFINITY;
        for p in &self.points_in_robot {
            let ray = pose.xy() + rotate(trig, p) - origin;
            reach = reach.max(ray.x.abs()).max(ray.y.abs());
            shortest_sq = shortest_sq.min(ray.norm_squared());
            self.rays.push((ray, see_through_limit(&ray, margin)));
        }
        self.ray_constants.clear();
        for (index, s) in self.segments.iter().enumerate() {
            let e = s.end - s.start;
            let ao = s.start - origin;
            let tn = ao.x * e.y - ao.y * e.x;
            // Above `|cross(ray, e)|` for every ray, rounding included; `|tn|` beyond it puts the
            // crossing at `t > 1` for every ray.
            let denom_bound = reach * (e.x.abs() + e.y.abs()) * (1.0 + 1e-12);
            if tn.abs() >= denom_bound {
                continue;
            }
            self.ray_constants.push(RayConstants { index, e, ao, tn });
        }
        let Self {
            segments,
            rays,
            blocked,
            ray_constants,
            point_beam_rad,
            ..
        } = self;
        blocked.clear();
        blocked.resize(rays.len(), false);
        let frame_rad = pose.z + self.sensor_yaw_in_robot;
        let screen_by_angle = self.beams_ascending;
        let near_sq = RayConstants::NEAR_M * RayConstants::NEAR_M;
        for c in ray_constants.iter() {
            let Some(s) = segments.get(c.index) else {
                continue;
            };
            let segment = Segment::new(s.start, s.end);
            let mut test = |range: std::ops::Range<usize>, only_short: bool| {
                let (Some(rays), Some(blocked)) = (rays.get(range.clone()), blocked.get_mut(range)) else {
                    return;
                };
                for ((ray, limit), blocked) in rays.iter().zip(blocked) {
                    let Some(limit) = *limit else {
                        continue;
                    };
                    if *blocked || (only_short && ray.norm_squared() >= near_sq) {
                        continue;
                    }
                    *blocked =
                        c.may_hit(ray, limit) && segment.ray_hit(&origin, ray).is_some_and(|t| t < limit);
                }
            };
            match c.beam_window(frame_rad).filter(|_| screen_by_angle) {
                Some(window) => {
                    for_beams_in_window(point_beam_rad, window, |range| test(range, false));
                    if shortest_sq < near_sq {
                        // Rays too short for their angle to be trusted: tried outside the window.
                        test(0..rays.len(), true);
                    }
                }
                None => test(0..rays.len(), false),
            }
        }
        blocked.iter().filter(|b| **b).count()
    }

    /// One association pass at `pose`: each point goes to its nearest segment if within `gate`,
    /// with its Huber weight. Fills [`Self::association`] and returns the pass's sums, with the
    /// normal equations at `pose` and, with `noise`, the noise sums of the covariance.
    ///
    /// A point keeps the segment it went to in an earlier pass of this scan when no other segment
    /// can have come nearer since: its margin (the distance to the second nearest segment, or a
    /// lower bound of it, less the nearest) exceeds twice the distance any point can have moved
    /// ([`Self::displacement_bound_m`]); an outlier stays one while no segment can have come
    /// within the gate. The others are searched among the segments the grid lists near the
    /// point, in index order; the unlisted ones are farther than the gate. Either way the pick
    /// and every sum are those of a search over all segments.
    fn associate(&mut self, pose: &Vector3<f64>, gate: f64, noise: bool) -> Normal {
        #[cfg(test)]
        if self.reference {
            return self.associate_reference(pose, gate, noise);
        }
        let count = self.points_in_robot.len();
        // How far any point can have moved since the pose the records refer to; `None`: they
        // cannot help, search every point.
        let moved_m = self
            .records_pose
            .map(|from| self.displacement_bound_m(&from, pose))
            .filter(|m| *m < gate);
        if moved_m.is_none() {
            self.records_pose = Some(*pose);
            self.segment_of_point.clear();
            self.segment_of_point.resize(count, NO_SEGMENT);
            self.margin_of_point.clear();
            self.margin_of_point.resize(count, 0.0);
        }
        let moved = moved_m.unwrap_or(0.0);
        let mut association = std::mem::take(&mut self.association);
        let mut segment_of_point = std::mem::take(&mut self.segment_of_point);
        let mut margin_of_point = std::mem::take(&mut self.margin_of_point);
        let lookup = self.grid.lookup(gate);
        let mut sums = self.associate_with(&mut association, pose, gate, noise, |i, q, gate_sq| {
            let (Some(kept), Some(margin)) = (segment_of_point.get_mut(i), margin_of_point.get_mut(i)) else {
                return None;
            };
            if moved_m.is_some() {
                if *kept == NO_SEGMENT {
                    if *margin - moved >= gate {
                        return None;
                    }
                } else if 2.0 * moved < *margin {
                    let id = *kept as usize;
                    let (_, contact) = self.segments.get(id)?.closer_than(q, gate_sq)?;
                    return Some((id, contact));
                }
            }
            let mut best_sq = gate_sq;
            let mut second_sq = gate_sq;
            let mut best = None;
            for &id in lookup.near(q) {
                let Some(s) = self.segments.get(id as usize) else {
                    continue;
                };
                match s.closer_than(q, best_sq) {
                    Some((d_sq, contact)) => {
                        second_sq = second_sq.min(best_sq);
                        best_sq = d_sq;
                        best = Some((id as usize, contact));
                    }
                    None => second_sq = second_sq.min(s.line_distance_sq(q)),
                }
            }
            // The records refer to `records_pose`, which is `moved` from here.
            (*kept, *margin) = match &best {
                Some((id, contact)) => (
                    *id as u32,
                    second_sq.sqrt() - contact.residual.abs() - 2.0 * moved,
                ),
                None => (NO_SEGMENT, gate - moved),
            };
            best
        });
        self.association = association;
        self.segment_of_point = segment_of_point;
        self.margin_of_point = margin_of_point;
        (sums.h, sums.g) = self.normal_at(pose);
        sums
    }

    /// An upper bound \[m\] of how far any point of the scan moves between the poses `from` and
    /// `to`: the translation plus the rotation times the farthest point, padded over rounding.
    fn displacement_bound_m(&self, from: &Vector3<f64>, to: &Vector3<f64>) -> f64 {
        let moved = (to.xy() - from.xy()).norm() + self.farthest_m * wrap_angle(to.z - from.z).abs();
        moved * (1.0 + 1e-9) + 1e-9
    }

    /// The association pass of [`Self::associate`] into `association`, with the nearest-segment
    /// search given: `nearest(i, q, gate_sq)` is the index of the segment point `i`
    /// (at `q` in the world) goes to within `sqrt(gate_sq)` and where `q` meets it, `None` for an
    /// outlier. The returned sums leave `h` and `g` empty.
    fn associate_with(
        &self,
        association: &mut Association,
        pose: &Vector3<f64>,
        gate: f64,
        noise: bool,
        mut nearest: impl FnMut(usize, &Vector2<f64>, f64) -> Option<(usize, Contact)>,
    ) -> Normal {
        let trig = pose.z.sin_cos();
        let t = pose.xy();
        let huber_k = self.config.huber_k_m;
        let gate_sq = gate * gate;
        let sensor = self.sensor_xy_in_robot;
        association.moments.clear();
        association
            .moments
            .resize(self.segments.len(), Moments::default());
        association.ends.clear();
        // Consecutive beams mostly meet the same segment: their moments are summed here and
        // merged into the segment's when the segment changes.
        let (mut run_segment, mut run) = (usize::MAX, Moments::default());
        let mut out = Normal::zeros();
        for (i, p) in self.points_in_robot.iter().enumerate() {
            // Rotated point (world frame, relative to the robot origin) and world point.
            let rp = rotate(trig, p);
            let q = rp + t;
            let Some((index, contact)) = nearest(i, &q, gate_sq) else {
                continue;
            };
            let r = contact.residual;
            let w = if r.abs() <= huber_k {
                1.0
            } else {
                huber_k / r.abs()
            };
            out.inliers += 1;
            out.sum_w_r2 += w * r * r;
            out.sum_r2 += r * r;
            match (contact.end, self.segments.get(index)) {
                (None, _) => {
                    if index != run_segment {
                        association.merge(run_segment, &run);
                        (run_segment, run) = (index, Moments::default());
                    }
                    run.add(w, p);
                }
                (Some(end), Some(segment)) => association.ends.push(EndContact {
                    point: *p,
                    end,
                    normal: segment.normal,
                    w,
                }),
                (Some(_), None) => {}
            }
            if noise {
                // The beam in the world frame; the residual moves by cos(incidence) per metre
                // of range error along it.
                let u = contact.gradient;
                let j = Vector3::new(u.x, u.y, u.x * -rp.y + u.y * rp.x);
                let beam = rotate(trig, &(p - sensor));
                let beam_sq = beam.norm_squared();
                let c2 = if beam_sq > 0.0 {
                    u.dot(&beam).powi(2) / beam_sq
                } else {
                    1.0
                };
                out.noise += (w * w * c2 * j) * j.transpose();
                out.sum_w_c2 += w * c2;
            }
        }
        association.merge(run_segment, &run);
        out
    }

    /// The normal equations `(H, g) = (sum w J^T J, sum w J^T r)` of the point-to-segment residuals
    /// of [`Self::association`] at `pose`, its weights fixed: the Gauss-Newton system whose
    /// solution is the LRF pose `p_i^r` (Eq. 4.32).
    ///
    /// Between a segment's ends the residual is `r = n . (R p + t) - n . a` (normal `n`, start
    /// `a`) and its Jacobian `J = [n_x, n_y, d . R p]` (direction `d`): with `n_r = R^T n` and
    /// `d_r = R^T d`, `sum w r = n_r . sum w p + (n . t - n . a) sum w`, `sum w J_3 = d_r . sum w p`,
    /// `sum w J_3^2 = d_r^T (sum w p p^T) d_r` and `sum w r J_3 = n_r^T (sum w p p^T) d_r +
    /// (n . t - n . a) sum w J_3`, so each segment costs the same whatever its number of points.
    /// The points beyond an end are summed one by one.
    fn normal_at(&self, pose: &Vector3<f64>) -> (Matrix3<f64>, Vector3<f64>) {
        let trig = pose.z.sin_cos();
        let (sin, cos) = trig;
        let t = pose.xy();
        let to_robot = |v: &Vector2<f64>| Vector2::new(cos * v.x + sin * v.y, -sin * v.x + cos * v.y);
        let mut h = Matrix3::zeros();
        let mut g = Vector3::zeros();
        for (s, m) in self.segments.iter().zip(&self.association.moments) {
            if m.w == 0.0 {
                continue;
            }
            let n = s.normal;
            let n_r = to_robot(&n);
            let d_r = to_robot(&s.dir);
            let offset = n.dot(&t) - n.dot(&s.start);
            let sum_w_r = m.linear(&n_r) + offset * m.w;
            let sum_w_j3 = m.linear(&d_r);
            let sum_w_r_j3 = m.quadratic(&n_r, &d_r) + offset * sum_w_j3;
            h[(0, 0)] += m.w * n.x * n.x;
            h[(0, 1)] += m.w * n.x * n.y;
            h[(1, 1)] += m.w * n.y * n.y;
            h[(0, 2)] += n.x * sum_w_j3;
            h[(1, 2)] += n.y * sum_w_j3;
            h[(2, 2)] += m.quadratic(&d_r, &d_r);
            g.x += n.x * sum_w_r;
            g.y += n.y * sum_w_r;
            g.z += sum_w_r_j3;
        }
        h[(1, 0)] = h[(0, 1)];
        h[(2, 0)] = h[(0, 2)];
        h[(2, 1)] = h[(1, 2)];
        for e in &self.association.ends {
            let rp = rotate(trig, &e.point);
            let offset = rp + t - e.end;
            let r = offset.norm();
            let u = end_gradient(&offset, r, &e.normal);
            let j = Vector3::new(u.x, u.y, u.x * -rp.y + u.y * rp.x);
            h += (e.w * j) * j.transpose();
            g += (e.w * r) * j;
        }
        (h, g)
    }
}

/// [`ScanMatcher::match_from_gate`] associates the points afresh once the pose has moved, at the
/// farthest point, by more than this fraction of the gate since the last association.
const REASSOCIATE_GATE_FRACTION: f64 = 0.25;

/// [`ScanMatcher::segment_of_point`] of an outlier.
const NO_SEGMENT: u32 = u32::MAX;

/// Calls `visit` with the index ranges of the ascending `beams_rad` that lie in `window` =
/// `(low, high)` \[rad\] modulo `2 pi`; with the whole range when the window repeats more often
/// than a scan can span.
fn for_beams_in_window(
    beams_rad: &[f64],
    (low, high): (f64, f64),
    mut visit: impl FnMut(std::ops::Range<usize>),
) {
    let (Some(&first), Some(&last)) = (beams_rad.first(), beams_rad.last()) else {
        return;
    };
    let turn = 2.0 * PI;
    let (lowest, highest) = (((first - high) / turn).ceil(), ((last - low) / turn).floor());
    let few_turns = highest - lowest <= 8.0;
    if !few_turns {
        visit(0..beams_rad.len());
        return;
    }
    let mut shift = lowest;
    while shift <= highest {
        let (lo, hi) = (low + shift * turn, high + shift * turn);
        let start = beams_rad.partition_point(|b| *b < lo);
        let end = beams_rad.partition_point(|b| *b <= hi);
        visit(start..end);
        shift += 1.0;
    }
}

/// The largest distance of `points` from the origin \[m\].
fn farthest_m(points: &[Vector2<f64>]) -> f64 {
    points
        .iter()
        .fold(0.0, |a: f64, p| a.max(p.norm_squared()))
        .sqrt()
}

/// `p` turned by the angle whose `(sin, cos)` is `trig`.
#[inline(always)]
fn rotate((sin, cos): (f64, f64), p: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(cos * p.x - sin * p.y, sin * p.x + cos * p.y)
}

/// The end point in the robot frame of a return at range `r` along a beam whose angle in the
/// sensor frame has `(sin, cos)` `beam_trig`, from a sensor at `sensor_xy` turned by the angle
/// whose `(sin, cos)` is `sensor_trig`.
#[inline(always)]
fn return_in_robot(
    sensor_xy: Vector2<f64>,
    sensor_trig: (f64, f64),
    r: f64,
    (b_sin, b_cos): (f64, f64),
) -> Vector2<f64> {
    sensor_xy + rotate(sensor_trig, &Vector2::new(r * b_cos, r * b_sin))
}

/// A wall crossing `ray` (from the sensor, `t = 1` at the return) at a ray parameter below this
/// lies more than `margin` before the return; `None` for a ray no longer than `margin`, which the
/// see-through test does not count.
#[inline(always)]
fn see_through_limit(ray: &Vector2<f64>, margin: f64) -> Option<f64> {
    let length = ray.norm();
    if length <= margin {
        None
    } else {
        Some(1.0 - margin / length)
    }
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
fn sandwich_covariance(sums: &Normal, sigma0_sq: f64, prior_info: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let dof = (sums.inliers - 3).max(1) as f64;
    let expected = sigma0_sq * sums.sum_w_c2 * dof / sums.inliers.max(1) as f64;
    let scale_sq = if expected > 0.0 {
        (sums.sum_w_r2 / expected).max(1.0)
    } else {
        1.0
    };
    let n_inv = (sums.h / sigma0_sq + prior_info).cholesky()?.inverse();
    let middle = sums.noise * (scale_sq / sigma0_sq) + prior_info;
    let covariance = n_inv * middle * n_inv;
    let covariance = 0.5 * (covariance + covariance.transpose());
    covariance.iter().all(|v| v.is_finite()).then_some(covariance)
}
