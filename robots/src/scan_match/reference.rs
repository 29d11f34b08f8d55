//! The scan matcher's passes with the plainest searches, every segment for every beam: the
//! reference that `tests.rs` holds the fast passes to, bit for bit. Both share what does not
//! depend on the search (the beam geometry, the sums of a pass, [`Pass`], the
//! Gauss-Newton iterations on the association); what the fast passes change (the cached beam
//! angles, the grid, the ray screening) is written here in full.

use super::association::{Association, Pass};
use super::{BeamGeometry, Contact, ExtentSums, LrfScan, Normal, ScanMatcher, Segment, end_gradient, rotate};
use nalgebra::{Vector2, Vector3};

impl ScanMatcher {
    /// Tests only: this matcher with the brute-force passes of this file.
    pub(super) fn into_reference(mut self) -> Self {
        self.reference = true;
        self
    }

    /// Fills the scratch buffers with the valid beam end points in the robot frame, their ranges
    /// and beams, and the scan's extent, as [`ScanMatcher::collect_points`] does but with every
    /// beam built afresh for this scan instead of kept in the per-scanner cache, which is what the
    /// comparison checks. The loop repeats the fast one's pushes rather than sharing a helper
    /// with it: the shared helper measured 2-3 % slower on the seeded bench match.
    pub(super) fn collect_points_reference(&mut self, scan: &LrfScan<'_>) {
        let sensor_trig = scan.sensor_in_robot.z.sin_cos();
        let sensor_xy = scan.sensor_in_robot.xy();
        self.sensor_xy_in_robot = sensor_xy;
        self.sensor_yaw_in_robot = scan.sensor_in_robot.z;
        self.beams_ascending = scan.angle_increment_rad > 0.0;
        self.beams.clear();
        self.beams_key = None;
        self.points_in_robot.clear();
        self.point_range_m.clear();
        self.point_beam.clear();
        let mut extent = ExtentSums::EMPTY;
        for (k, range) in scan.ranges_m.iter().enumerate() {
            let beam_rad = scan.first_angle_rad + k as f64 * scan.angle_increment_rad;
            let beam = BeamGeometry::new(sensor_trig, beam_rad);
            self.beams.push(beam);
            let Some(r) = self.config.usable_range(*range) else {
                continue;
            };
            let p = sensor_xy + beam.dir * r;
            extent.add(&p, r);
            self.points_in_robot.push(p);
            self.point_range_m.push(r);
            self.point_beam.push(k as u32);
        }
        self.extent = extent.finish();
    }

    /// Number of returns whose beam, cast from the sensor at `pose`, crosses a wall more than `margin`
    /// before reaching the return.
    pub(super) fn count_see_through_reference(&self, pose: &Vector3<f64>, margin: f64) -> usize {
        let trig = pose.z.sin_cos();
        let origin = pose.xy() + rotate(trig, &self.sensor_xy_in_robot);
        let mut count = 0;
        for (p, range) in self.points_in_robot.iter().zip(&self.point_range_m) {
            let ray = pose.xy() + rotate(trig, p) - origin;
            if *range <= margin {
                continue;
            }
            let limit = 1.0 - margin / range;
            let blocked = self.segments.iter().any(|s| {
                Segment::new(s.start, s.end)
                    .ray_hit(&origin, &ray)
                    .is_some_and(|t| t < limit)
            });
            count += usize::from(blocked);
        }
        count
    }

    /// One association pass at `pose`: each point goes to its nearest segment if within `gate`,
    /// with its Huber weight, searching every segment for every point; fills the association and
    /// returns the pass's sums.
    pub(super) fn associate_reference(&mut self, pose: &Vector3<f64>, gate: f64, record: bool) -> Normal {
        let mut association = std::mem::take(&mut self.association);
        let mut sums = self.associate_with(&mut association, pose, gate, record, |_, q, gate_sq| {
            let mut best_sq = gate_sq;
            let mut best = None;
            for (index, s) in self.segments.iter().enumerate() {
                let aq = q - s.start;
                let line = s.normal.dot(&aq);
                if line * line >= best_sq {
                    continue;
                }
                let along = s.dir.dot(&aq);
                let (d_sq, residual, u, end) = if along < 0.0 {
                    let d_sq = aq.norm_squared();
                    (d_sq, d_sq.sqrt(), aq, Some(s.start))
                } else if along > s.length {
                    let e = q - s.end;
                    let d_sq = e.norm_squared();
                    (d_sq, d_sq.sqrt(), e, Some(s.end))
                } else {
                    (line * line, line, s.normal, None)
                };
                if d_sq < best_sq {
                    best_sq = d_sq;
                    // For an end point the gradient of the distance is the unit vector from it.
                    let gradient = if end.is_some() {
                        end_gradient(&u, residual, &s.normal)
                    } else {
                        u
                    };
                    best = Some((
                        index,
                        Contact {
                            residual,
                            gradient,
                            end,
                        },
                    ));
                }
            }
            best
        });
        self.association = association;
        (sums.h, sums.g) = self.normal_at(pose);
        sums
    }

    /// The association pass of [`Self::associate_reference`] into `association`, with the
    /// nearest-segment search given: `nearest(i, q, gate_sq)` is the index of the segment point `i`
    /// (at `q` in the world) goes to within `sqrt(gate_sq)` and where `q` meets it, `None` for an
    /// outlier. The returned sums leave `h` and `g` empty.
    fn associate_with(
        &self,
        association: &mut Association,
        pose: &Vector3<f64>,
        gate: f64,
        record: bool,
        mut nearest: impl FnMut(usize, &Vector2<f64>, f64) -> Option<(usize, Contact)>,
    ) -> Normal {
        let trig = pose.z.sin_cos();
        let t = pose.xy();
        let gate_sq = gate * gate;
        let (mut pass, mut running) = Pass::start(
            std::mem::take(association),
            (self.segments.len(), self.points_in_robot.len()),
            self.config.huber_k_m,
            record,
        );
        for (i, p) in self.points_in_robot.iter().enumerate() {
            let q = rotate(trig, p) + t;
            if let Some((index, contact)) = nearest(i, &q, gate_sq) {
                pass.add(&mut running, i, p, index, &contact, &self.segments);
            }
        }
        let (done, out) = pass.finish(running);
        *association = done;
        out
    }
}
