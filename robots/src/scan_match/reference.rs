//! The scan matcher's passes as first written, searching every segment for every beam: the
//! reference that `tests.rs` holds the grid-based passes to, bit for bit.

use super::{LrfScan, Normal, ScanMatcher, Segment};
use nalgebra::{Matrix3, Vector2, Vector3};

impl ScanMatcher {
    /// Tests only: this matcher with the brute-force passes of this file.
    pub(super) fn into_reference(mut self) -> Self {
        self.reference = true;
        self
    }

    /// Fills the scratch buffer with the valid beam end points in the robot frame.
    pub(super) fn collect_points_reference(&mut self, scan: &LrfScan<'_>) {
        let (min_r, max_r) = (self.config.min_range_m, self.config.max_range_m);
        let (s_sin, s_cos) = scan.sensor_in_robot.z.sin_cos();
        let sensor_xy = scan.sensor_in_robot.xy();
        self.sensor_xy_in_robot = sensor_xy;
        self.points_in_robot.clear();
        for (k, range) in scan.ranges_m.iter().enumerate() {
            let Some(r) = *range else { continue };
            if !(r.is_finite() && r >= min_r && r <= max_r) {
                continue;
            }
            let (b_sin, b_cos) = (scan.first_angle_rad + k as f64 * scan.angle_increment_rad).sin_cos();
            let p_sensor = Vector2::new(r * b_cos, r * b_sin);
            self.points_in_robot.push(
                sensor_xy
                    + Vector2::new(
                        s_cos * p_sensor.x - s_sin * p_sensor.y,
                        s_sin * p_sensor.x + s_cos * p_sensor.y,
                    ),
            );
        }
    }

    /// Number of returns whose beam, cast from the sensor at `pose`, crosses a wall more than `margin`
    /// before reaching the return.
    pub(super) fn count_see_through_reference(&self, pose: &Vector3<f64>, margin: f64) -> usize {
        let (sin, cos) = pose.z.sin_cos();
        let rotate = |p: &Vector2<f64>| Vector2::new(cos * p.x - sin * p.y, sin * p.x + cos * p.y);
        let origin = pose.xy() + rotate(&self.sensor_xy_in_robot);
        let mut count = 0;
        for p in &self.points_in_robot {
            let ray = pose.xy() + rotate(p) - origin;
            let length = ray.norm();
            if length <= margin {
                continue;
            }
            let limit = 1.0 - margin / length;
            // Along `ray`, t = 1 is the return.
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
        let (sin, cos) = pose.z.sin_cos();
        let t = pose.xy();
        let huber_k = self.config.huber_k_m;
        let gate_sq = gate * gate;
        let sensor = self.sensor_xy_in_robot;
        let mut out = Normal {
            h: Matrix3::zeros(),
            g: Vector3::zeros(),
            inliers: 0,
            sum_w_r2: 0.0,
            sum_r2: 0.0,
            noise: Matrix3::zeros(),
            sum_w_c2: 0.0,
        };
        for p in &self.points_in_robot {
            // Rotated point (world frame, relative to the robot origin) and world point.
            let rp = Vector2::new(cos * p.x - sin * p.y, sin * p.x + cos * p.y);
            let q = rp + t;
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
            let Some((r, u)) = best else { continue };
            let j = Vector3::new(u.x, u.y, u.x * -rp.y + u.y * rp.x);
            let w = if r.abs() <= huber_k {
                1.0
            } else {
                huber_k / r.abs()
            };
            out.h += (w * j) * j.transpose();
            out.g += (w * r) * j;
            out.inliers += 1;
            out.sum_w_r2 += w * r * r;
            out.sum_r2 += r * r;
            if noise {
                // The beam in the world frame; the residual moves by cos(incidence) per metre
                // of range error along it.
                let b = p - sensor;
                let beam = Vector2::new(cos * b.x - sin * b.y, sin * b.x + cos * b.y);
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
        out
    }
}
