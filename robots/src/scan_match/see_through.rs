//! The see-through check: how many returns lie beyond a wall that their beam crosses first, at
//! the matched pose (a match through a wall is rejected).

use nalgebra::{Vector2, Vector3};

use super::*;

/// Per-scan constants of one segment for the see-through test from one sensor position.
#[derive(Debug, Clone, Copy)]
pub(super) struct RayConstants {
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
    /// ray parameter `t >= limit` (`0 <= limit <= 1`; with a limit of 0, always `false`). Decided
    /// from the signs and sizes of the numerators and the denominator of `t` and `u`, without
    /// dividing; each test is exact in floating point: the quotient's sign, and `|n| > |d| x`
    /// giving `n / d >= x` after rounding (with a relative pad of 1e-12 over the rounding of
    /// `|d| x`).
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

/// Calls `visit` with the index ranges of the points whose beams (`point_beam`, indices into
/// `beams`, in order of ascending angle) lie in `window` = `(low, high)` \[rad\] modulo `2 pi`;
/// with the whole range when the window repeats more often than a scan can span.
pub(super) fn for_beams_in_window(
    (point_beam, beams): (&[u32], &[BeamGeometry]),
    (low, high): (f64, f64),
    mut visit: impl FnMut(std::ops::Range<usize>),
) {
    let rad = |k: &u32| beams.get(*k as usize).map_or(f64::NAN, |b| b.rad);
    let (Some(first), Some(last)) = (point_beam.first().map(rad), point_beam.last().map(rad)) else {
        return;
    };
    let turn = 2.0 * PI;
    let (lowest, highest) = (((first - high) / turn).ceil(), ((last - low) / turn).floor());
    let few_turns = highest - lowest <= 8.0;
    if !few_turns {
        visit(0..point_beam.len());
        return;
    }
    let mut shift = lowest;
    while shift <= highest {
        let (lo, hi) = (low + shift * turn, high + shift * turn);
        let start = point_beam.partition_point(|k| rad(k) < lo);
        let end = point_beam.partition_point(|k| rad(k) <= hi);
        visit(start..end);
        shift += 1.0;
    }
}

/// A wall crossing the ray of a return at `range` \[m\] (from the sensor, `t = 1` at the return)
/// at a ray parameter below this lies more than `margin` before the return; 0 for a range no
/// longer than `margin`, which the see-through test does not count: a limit of 0 blocks nothing,
/// as a crossing counts only at a ray parameter above 0 (and [`RayConstants::may_hit`] screens
/// every pair out below a limit of 0). With no branch, a scan's limits are computed several to a
/// vector instruction.
#[inline(always)]
pub(super) fn see_through_limit(range: f64, margin: f64) -> f64 {
    let limit = 1.0 - margin / range;
    if range <= margin { 0.0 } else { limit }
}

impl ScanMatcher {
    /// Number of returns whose beam, cast from the sensor at `pose`, crosses a wall more than `margin`
    /// before reaching the return.
    ///
    /// Segments whose line lies farther from the sensor than any ray reaches are dropped for the
    /// whole scan; each other segment is tried only on the rays whose beam angle lies in the angle
    /// it subtends at the sensor ([`RayConstants::beam_window`], a binary search in the
    /// ascending beam angles), screened without division ([`RayConstants::may_hit`]) before
    /// [`Segment::ray_hit`]. Each step only drops pairs that `ray_hit` would not count, so the
    /// count is that of testing them all.
    pub(super) fn count_see_through(&mut self, pose: &Vector3<f64>, margin: f64) -> usize {
        #[cfg(test)]
        if self.reference {
            return self.count_see_through_reference(pose, margin);
        }
        let trig = pose.z.sin_cos();
        let origin = pose.xy() + rotate(trig, &self.sensor_xy_in_robot);
        self.rays.clear();
        self.rays.extend(
            self.points_in_robot
                .iter()
                .map(|p| pose.xy() + rotate(trig, p) - origin),
        );
        self.ray_limits.clear();
        self.ray_limits
            .extend(self.point_range_m.iter().map(|r| see_through_limit(*r, margin)));
        // A ray is `R (p - s)` with `p = s + r dir`: its length is the return's range `r`, to
        // the rounding of the coordinates it was computed from, which the pads cover many times.
        let rounding =
            (pose.x.abs() + pose.y.abs() + self.extent.farthest_m + self.sensor_xy_in_robot.norm()) * 1e-12
                + 1e-12;
        // At least every ray's length, so at least every ray's largest coordinate.
        let reach = self.extent.longest_range_m * (1.0 + 1e-9) + rounding;
        // At most every ray's length.
        let shortest = self.extent.shortest_range_m * (1.0 - 1e-9) - rounding;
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
            ray_limits,
            blocked,
            ray_constants,
            point_beam,
            beams,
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
                let (Some(rays), Some(limits), Some(blocked)) = (
                    rays.get(range.clone()),
                    ray_limits.get(range.clone()),
                    blocked.get_mut(range),
                ) else {
                    return;
                };
                for ((ray, &limit), blocked) in rays.iter().zip(limits).zip(blocked) {
                    if *blocked || (only_short && ray.norm_squared() >= near_sq) {
                        continue;
                    }
                    *blocked =
                        c.may_hit(ray, limit) && segment.ray_hit(&origin, ray).is_some_and(|t| t < limit);
                }
            };
            match c.beam_window(frame_rad).filter(|_| screen_by_angle) {
                Some(window) => {
                    for_beams_in_window((point_beam, beams), window, |range| test(range, false));
                    if shortest < RayConstants::NEAR_M {
                        // Rays too short for their angle to be trusted: tried outside the window.
                        test(0..rays.len(), true);
                    }
                }
                None => test(0..rays.len(), false),
            }
        }
        blocked.iter().filter(|b| **b).count()
    }
}
