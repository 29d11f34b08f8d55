//! The scan matcher's passes as first written, searching every segment for every beam: the
//! reference that `tests.rs` holds the grid-based passes to, bit for bit. Both share what does
//! not depend on the search (the beam geometry, the sums of [`ScanMatcher::accumulate_with`]);
//! what the fast passes change (the cached beam angles, the grid, the ray screening) is
//! written here in full.

use super::{LrfScan, Normal, ScanMatcher, Segment, return_in_robot, rotate, see_through_limit};
use nalgebra::{Vector2, Vector3};

impl ScanMatcher {
    /// Tests only: this matcher with the brute-force passes of this file.
    pub(super) fn into_reference(mut self) -> Self {
        self.reference = true;
        self
    }

    /// Fills the scratch buffer with the valid beam end points in the robot frame.
    pub(super) fn collect_points_reference(&mut self, scan: &LrfScan<'_>) {
        let sensor_trig = scan.sensor_in_robot.z.sin_cos();
        let sensor_xy = scan.sensor_in_robot.xy();
        self.sensor_xy_in_robot = sensor_xy;
        self.points_in_robot.clear();
        for (k, range) in scan.ranges_m.iter().enumerate() {
            let Some(r) = self.config.usable_range(*range) else {
                continue;
            };
            let beam_trig = (scan.first_angle_rad + k as f64 * scan.angle_increment_rad).sin_cos();
            self.points_in_robot
                .push(return_in_robot(sensor_xy, sensor_trig, r, beam_trig));
        }
    }

    /// Number of returns whose beam, cast from the sensor at `pose`, crosses a wall more than `margin`
    /// before reaching the return.
    pub(super) fn count_see_through_reference(&self, pose: &Vector3<f64>, margin: f64) -> usize {
        let trig = pose.z.sin_cos();
        let origin = pose.xy() + rotate(trig, &self.sensor_xy_in_robot);
        let mut count = 0;
        for p in &self.points_in_robot {
            let ray = pose.xy() + rotate(trig, p) - origin;
            let Some(limit) = see_through_limit(&ray, margin) else {
                continue;
            };
            let blocked = self.segments.iter().any(|s| {
                Segment::new(s.start, s.end)
                    .ray_hit(&origin, &ray)
                    .is_some_and(|t| t < limit)
            });
            count += usize::from(blocked);
        }
        count
    }

    /// One association pass at `pose`: each point goes to its nearest segment if within `gate`;
    /// returns the Huber-weighted normal equations of the point-to-segment residuals.
    pub(super) fn accumulate_reference(&self, pose: &Vector3<f64>, gate: f64, noise: bool) -> Normal {
        self.accumulate_with(pose, gate, noise, |q, gate_sq| {
            let mut best_sq = gate_sq;
            let mut best: Option<(f64, Vector2<f64>)> = None;
            for s in &self.segments {
                let aq = q - s.start;
                let line = s.normal.dot(&aq);
                if line * line >= best_sq {
                    continue;
                }
                let along = s.dir.dot(&aq);
                let (d_sq, residual, u) = if along < 0.0 {
                    let d_sq = aq.norm_squared();
                    (d_sq, d_sq.sqrt(), aq)
                } else if along > s.length {
                    let e = q - s.end;
                    let d_sq = e.norm_squared();
                    (d_sq, d_sq.sqrt(), e)
                } else {
                    (line * line, line, s.normal)
                };
                if d_sq < best_sq {
                    best_sq = d_sq;
                    // For an end point the gradient of the distance is the unit vector from it.
                    let u = if along < 0.0 || along > s.length {
                        if residual > 1e-12 { u / residual } else { s.normal }
                    } else {
                        u
                    };
                    best = Some((residual, u));
                }
            }
            best
        })
    }
}
