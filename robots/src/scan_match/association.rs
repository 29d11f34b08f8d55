//! The association passes of the Gauss-Newton match: each point to its nearest segment within
//! the gate, Huber-weighted, summed per segment as moments from which the normal equations follow
//! at any pose (Eq. 4.32-4.33's point-to-line residuals).

use nalgebra::{Matrix3, Vector2, Vector3};

use super::*;

/// Sums of one association pass.
#[derive(Debug, Clone, Copy)]
pub(super) struct Normal {
    /// `sum w J^T J`.
    pub(super) h: Matrix3<f64>,
    /// `sum w J^T r`.
    pub(super) g: Vector3<f64>,
    pub(super) inliers: usize,
    /// `sum w r^2`.
    pub(super) sum_w_r2: f64,
    /// `sum r^2`.
    pub(super) sum_r2: f64,
    /// `sum w^2 c^2 J^T J`, `c` the cosine of the beam's incidence on its wall: with the range
    /// noise `sigma0` along the beam, `sigma0^2 c^2` is the variance of the point-to-wall
    /// residual, so `sigma0^2` times this is the noise in the Gauss-Newton gradient.
    /// Only filled by [`ScanMatcher::associate`] with `noise`.
    pub(super) noise: Matrix3<f64>,
    /// `sum w c^2` (with `noise`): the residuals' expected `sum w r^2`, over `sigma0^2`.
    pub(super) sum_w_c2: f64,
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
pub(super) struct Moments {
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
pub(super) struct EndContact {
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
pub(super) struct Association {
    moments: Vec<Moments>,
    ends: Vec<EndContact>,
}

/// [`ScanMatcher::match_from_gate`] associates the points afresh once the pose has moved, at the
/// farthest point, by more than this fraction of the gate since the last association.
pub(super) const REASSOCIATE_GATE_FRACTION: f64 = 0.25;

/// [`ScanMatcher::segment_of_point`] of an outlier.
pub(super) const NO_SEGMENT: u32 = u32::MAX;

impl ScanMatcher {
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
    pub(super) fn associate(&mut self, pose: &Vector3<f64>, gate: f64, noise: bool) -> Normal {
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
    pub(super) fn displacement_bound_m(&self, from: &Vector3<f64>, to: &Vector3<f64>) -> f64 {
        let moved = (to.xy() - from.xy()).norm() + self.farthest_m * wrap_angle(to.z - from.z).abs();
        moved * (1.0 + 1e-9) + 1e-9
    }

    /// The association pass of [`Self::associate`] into `association`, with the nearest-segment
    /// search given: `nearest(i, q, gate_sq)` is the index of the segment point `i`
    /// (at `q` in the world) goes to within `sqrt(gate_sq)` and where `q` meets it, `None` for an
    /// outlier. The returned sums leave `h` and `g` empty.
    pub(super) fn associate_with(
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
    pub(super) fn normal_at(&self, pose: &Vector3<f64>) -> (Matrix3<f64>, Vector3<f64>) {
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
