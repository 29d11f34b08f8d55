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
}

/// The noise sums of one association pass, for the match covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct NoiseSums {
    /// `sum w^2 c^2 J^T J`, `c` the cosine of the beam's incidence on its wall: with the range
    /// noise `sigma0` along the beam, `sigma0^2 c^2` is the variance of the point-to-wall
    /// residual, so `sigma0^2` times this is the noise in the Gauss-Newton gradient.
    pub(super) noise: Matrix3<f64>,
    /// `sum w c^2`: the residuals' expected `sum w r^2`, over `sigma0^2`.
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
    #[inline(always)]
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

/// An inlier of a pass that records its contacts: what the noise sums need of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct InlierContact {
    /// Index of the point in [`ScanMatcher::points_in_robot`].
    point: usize,
    /// Huber weight.
    w: f64,
    /// Unit gradient of the residual with respect to the world point.
    gradient: Vector2<f64>,
}

/// What a recording pass keeps of its inliers for [`ScanMatcher::noise_sums`], in the order it
/// adds them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Recorded {
    /// An inlier added on its own.
    One(InlierContact),
    /// The points `first..end` of a run ([`Pass::add_run`]) on segment `segment`, between its
    /// ends: the inliers among them have their weights in [`Association::run_w`], the others 0.
    Run { segment: u32, first: u32, end: u32 },
}

/// The association of one pass with its Huber weights, held fixed while Gauss-Newton iterates on
/// it: per segment the [`Moments`] of its points between the ends, and the points beyond an end;
/// with `record`, what [`ScanMatcher::noise_sums`] needs of every inlier ([`Recorded`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct Association {
    moments: Vec<Moments>,
    ends: Vec<EndContact>,
    contacts: Vec<Recorded>,
    /// Per point, the Huber weight of a run's inlier (0 for a run's outlier); other entries are
    /// stale.
    run_w: Vec<f64>,
}

impl Association {
    /// Tests only: the inliers' contacts in the order the pass added them, a run's expanded with
    /// the gradient every point of it has, its segment's normal.
    #[cfg(test)]
    pub(super) fn contacts(&self, segments: &[PreparedSegment]) -> Vec<InlierContact> {
        let mut out = Vec::new();
        for recorded in &self.contacts {
            match *recorded {
                Recorded::One(c) => out.push(c),
                Recorded::Run { segment, first, end } => {
                    let normal = segments[segment as usize].normal;
                    for point in first as usize..end as usize {
                        let w = self.run_w[point];
                        if w != 0.0 {
                            out.push(InlierContact {
                                point,
                                w,
                                gradient: normal,
                            });
                        }
                    }
                }
            }
        }
        out
    }

    /// Tests only: the moments and the points beyond an end.
    #[cfg(test)]
    pub(super) fn sums(&self) -> (&[Moments], &[EndContact]) {
        (&self.moments, &self.ends)
    }
}

/// [`ScanMatcher::match_from_gate`] associates the points afresh once the pose has moved, at the
/// farthest point, by more than this fraction of the gate since the last association.
pub(super) const REASSOCIATE_GATE_FRACTION: f64 = 0.25;

/// What one nearest-segment search found at a world point, and how far from it that answer
/// still holds: a property of the map alone, so it stays valid from one scan to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct NearestRecord {
    /// Where the search was made \[m, world frame\].
    at: Vector2<f64>,
    /// The segment found, [`NO_SEGMENT`] for none within the gate.
    segment: u32,
    /// With a segment: the nearest segment of every point closer than `sqrt(reach_sq)` to `at`
    /// is this one, and nothing else is as near (negative: no such point) \[m^2\]. The margin
    /// `m` of the search (the second nearest distance, or a lower bound of it, capped at the
    /// gate, less the nearest) gives `reach = (m / 2 - PAD_M) (1 - 2 PAD)`, below
    /// `(m / 2 - PAD_M) / (1 + PAD)` (a product rather than a division on every search's path):
    /// the nearest distance grows and every other one shrinks by at most the
    /// displacement.
    reach_sq: f64,
    /// The gate of the search \[m\]: without a segment, no segment is nearer than this to `at`.
    gate: f64,
}

impl NearestRecord {
    /// A record that settles nothing.
    pub(super) const NONE: Self = Self {
        at: Vector2::new(0.0, 0.0),
        segment: NO_SEGMENT,
        reach_sq: -1.0,
        gate: f64::NEG_INFINITY,
    };

    /// The record of a search at `q` that found `found` within `gate`, the other segments no
    /// nearer than `sqrt(second_sq)`.
    #[inline(always)]
    fn new(q: &Vector2<f64>, found: &Option<(usize, Contact)>, second_sq: f64, gate: f64) -> Self {
        match found {
            Some((id, contact)) => {
                let margin = second_sq.sqrt() - contact.residual.abs();
                let reach = (0.5 * margin - PAD_M) * SHRINK;
                Self {
                    at: *q,
                    segment: u32::try_from(*id).unwrap_or(NO_SEGMENT),
                    reach_sq: if reach > 0.0 { reach * reach } else { -1.0 },
                    gate,
                }
            }
            None => Self {
                at: *q,
                segment: NO_SEGMENT,
                reach_sq: -1.0,
                gate,
            },
        }
    }
}

/// Relative and absolute pads \[m\] of a displacement against rounding: far above the few ulps
/// of the coordinates that distances are computed to, far below any gate.
const PAD: f64 = 1e-9;
const PAD_M: f64 = 1e-9;

/// Below `1 / (1 + PAD)`, rounding included: a reach scaled by it stays within the padded one.
const SHRINK: f64 = 1.0 - 2.0 * PAD;

/// [`NearestRecord::segment`] of an outlier.
pub(super) const NO_SEGMENT: u32 = u32::MAX;

/// One association pass being summed: every pass, fast or reference, adds its inliers through
/// [`Pass::add`] (or [`Pass::add_run`]) into its [`Running`] sums, so all sum in the same order
/// with the same arithmetic.
pub(super) struct Pass {
    association: Association,
    huber_k: f64,
    record: bool,
}

/// The running sums of a [`Pass`], kept apart from it (a plain local of the caller's loop, so
/// they can stay in registers).
#[derive(Debug, Clone, Copy)]
pub(super) struct Running {
    out: Normal,
    /// Consecutive beams mostly meet the same segment: their moments are summed in `run` and
    /// merged into the segment's when the segment changes.
    run_segment: usize,
    run: Moments,
}

impl Pass {
    /// An empty pass over `segments` segments and `points` points, reusing `association`'s
    /// buffers, and its sums.
    pub(super) fn start(
        mut association: Association,
        (segments, points): (usize, usize),
        huber_k: f64,
        record: bool,
    ) -> (Self, Running) {
        association.moments.clear();
        association.moments.resize(segments, Moments::default());
        association.ends.clear();
        association.contacts.clear();
        if record && association.run_w.len() < points {
            association.run_w.resize(points, 0.0);
        }
        let running = Running {
            out: Normal::zeros(),
            run_segment: usize::MAX,
            run: Moments::default(),
        };
        (
            Self {
                association,
                huber_k,
                record,
            },
            running,
        )
    }

    /// Adds point `i` (at `p` in the robot frame), associated with segment `index` where
    /// `contact` says, with its Huber weight.
    #[inline(always)]
    pub(super) fn add(
        &mut self,
        running: &mut Running,
        i: usize,
        p: &Vector2<f64>,
        index: usize,
        contact: &Contact,
        segments: &[PreparedSegment],
    ) {
        let w = weigh(&mut running.out, self.huber_k, contact.residual);
        match (contact.end, segments.get(index)) {
            (None, _) => add_between(&mut self.association, running, index, w, p),
            (Some(end), Some(segment)) => self.association.ends.push(EndContact {
                point: *p,
                end,
                normal: segment.normal,
                w,
            }),
            (Some(_), None) => {}
        }
        if self.record {
            self.association.contacts.push(Recorded::One(InlierContact {
                point: i,
                w,
                gradient: contact.gradient,
            }));
        }
    }

    /// From point `start` on, adds the points whose beams' records settle them on segment `id`
    /// (`s`) between its ends, each as [`Self::add`] adds it with the contact
    /// [`PreparedSegment::closer_than`] gives, and drops those the records settle on `id` beyond
    /// the gate (outliers). Returns the index of the first point it does not settle: a record
    /// naming another segment or out of reach, or a point beyond an end of `s`. Points at `trig`
    /// (`(sin, cos)` of the yaw) and `t`, as [`ScanMatcher::associate`] places them.
    ///
    /// Kept out of line, and called only where the record settles the run's first point, so that
    /// its loop has the registers to itself: inlined into `associate`, the running sums spilled
    /// to the stack on every point.
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    pub(super) fn add_run(
        &mut self,
        running: &mut Running,
        start: usize,
        (id, s): (usize, &PreparedSegment),
        (points, beams): (&[Vector2<f64>], &[u32]),
        records: &[NearestRecord],
        trig: (f64, f64),
        t: &Vector2<f64>,
        gate_sq: f64,
    ) -> usize {
        let settled = u32::try_from(id).unwrap_or(NO_SEGMENT);
        let mut j = start;
        while let (Some(p), Some(&beam)) = (points.get(j), beams.get(j)) {
            let Some(last) = records.get(beam as usize) else {
                break;
            };
            if last.segment != settled {
                break;
            }
            let q = rotate(trig, p) + t;
            let within_reach = (q - last.at).norm_squared() < last.reach_sq;
            if !within_reach {
                break;
            }
            let aq = q - s.start;
            let line = s.normal.dot(&aq);
            if line * line < gate_sq {
                let along = s.dir.dot(&aq);
                if along < 0.0 || along > s.length {
                    break;
                }
                let w = weigh(&mut running.out, self.huber_k, line);
                add_between(&mut self.association, running, id, w, p);
                if self.record
                    && let Some(run_w) = self.association.run_w.get_mut(j)
                {
                    *run_w = w;
                }
            } else if self.record
                && let Some(run_w) = self.association.run_w.get_mut(j)
            {
                *run_w = 0.0;
            }
            j += 1;
        }
        if self.record && j > start {
            let index = |k: usize| u32::try_from(k).unwrap_or(u32::MAX);
            self.association.contacts.push(Recorded::Run {
                segment: settled,
                first: index(start),
                end: index(j),
            });
        }
        j
    }

    /// The association and the pass's sums (`h` and `g` left empty).
    pub(super) fn finish(mut self, running: Running) -> (Association, Normal) {
        self.association.merge(running.run_segment, &running.run);
        (self.association, running.out)
    }
}

/// The Huber weight of an inlier with residual `r` for threshold `huber_k`, its residual
/// counted into `out`.
#[inline(always)]
fn weigh(out: &mut Normal, huber_k: f64, r: f64) -> f64 {
    let w = if r.abs() <= huber_k {
        1.0
    } else {
        huber_k / r.abs()
    };
    out.inliers += 1;
    out.sum_w_r2 += w * r * r;
    out.sum_r2 += r * r;
    w
}

/// Adds point `p` with weight `w` between the ends of segment `index` to the running moments
/// `run` of segment `run_segment`, merging them into `association` first when the segment
/// changes.
#[inline(always)]
fn add_between(association: &mut Association, running: &mut Running, index: usize, w: f64, p: &Vector2<f64>) {
    if index != running.run_segment {
        association.merge(running.run_segment, &running.run);
        (running.run_segment, running.run) = (index, Moments::default());
    }
    running.run.add(w, p);
}

impl ScanMatcher {
    /// One association pass at `pose`: each point goes to its nearest segment if within `gate`,
    /// with its Huber weight. Fills [`Self::association`], with every inlier's contact if
    /// `record`, and returns the pass's sums, with the normal equations at `pose`.
    ///
    /// A point near where the last search for its beam was made (in this scan or an earlier
    /// one) takes that search's answer when it must still hold ([`NearestRecord`]): the segment
    /// found, if no other can have come as near, or none, if no segment can have come within the
    /// gate. The others are searched among the segments the grid lists near the point, in index
    /// order; the unlisted ones are farther than the gate. Either way the pick and every sum are
    /// those of a search over all segments. Runs of consecutive points that their records settle
    /// on one segment, between its ends, are added by [`Pass::add_run`] in one tight loop.
    pub(super) fn associate(&mut self, pose: &Vector3<f64>, gate: f64, record: bool) -> Normal {
        #[cfg(test)]
        if self.reference {
            return self.associate_reference(pose, gate, record);
        }
        let mut records = std::mem::take(&mut self.records);
        let (mut pass, mut running) = Pass::start(
            std::mem::take(&mut self.association),
            (self.segments.len(), self.points_in_robot.len()),
            self.config.huber_k_m,
            record,
        );
        let lookup = self.grid.lookup(gate);
        let gate_sq = gate * gate;
        let trig = pose.z.sin_cos();
        let t = pose.xy();
        let segments = &self.segments;
        let (points, beams) = (&self.points_in_robot[..], &self.point_beam[..]);
        let mut next = 0;
        while let (Some(p), Some(&beam)) = (points.get(next), beams.get(next)) {
            let i = next;
            next += 1;
            let q = rotate(trig, p) + t;
            let Some(last) = records.get(beam as usize) else {
                continue;
            };
            let moved_sq = (q - last.at).norm_squared();
            if last.segment != NO_SEGMENT && moved_sq < last.reach_sq {
                let id = last.segment as usize;
                let Some(s) = segments.get(id) else {
                    continue;
                };
                // Most beams in a row meet one segment and keep their records' answers: a run.
                let end = pass.add_run(
                    &mut running,
                    i,
                    (id, s),
                    (points, beams),
                    &records,
                    trig,
                    &t,
                    gate_sq,
                );
                if end > i {
                    next = end;
                } else if let Some((_, contact)) = s.closer_than(&q, gate_sq) {
                    pass.add(&mut running, i, p, id, &contact, segments);
                }
                continue;
            }
            let Some(last) = records.get_mut(beam as usize) else {
                continue;
            };
            if last.segment == NO_SEGMENT {
                let room = (last.gate - gate - PAD_M) * SHRINK;
                if room > 0.0 && moved_sq < room * room {
                    continue;
                }
            }
            let mut best_sq = gate_sq;
            let mut second_sq = gate_sq;
            let mut best = None;
            for &id in lookup.near(&q) {
                let Some(s) = segments.get(id as usize) else {
                    continue;
                };
                match s.closer_than(&q, best_sq) {
                    Some((d_sq, contact)) => {
                        second_sq = second_sq.min(best_sq);
                        best_sq = d_sq;
                        best = Some((id as usize, contact));
                    }
                    None => second_sq = second_sq.min(s.line_distance_sq(&q)),
                }
            }
            *last = NearestRecord::new(&q, &best, second_sq, gate);
            if let Some((id, contact)) = &best {
                pass.add(&mut running, i, p, *id, contact, segments);
            }
        }
        let (association, mut sums) = pass.finish(running);
        self.association = association;
        self.records = records;
        (sums.h, sums.g) = self.normal_at(pose);
        sums
    }

    /// An upper bound \[m\] of how far any point of the scan moves between the poses `from` and
    /// `to`: the translation plus the rotation times the farthest point, padded over rounding.
    pub(super) fn displacement_bound_m(&self, from: &Vector3<f64>, to: &Vector3<f64>) -> f64 {
        let moved = (to.xy() - from.xy()).norm() + self.extent.farthest_m * wrap_angle(to.z - from.z).abs();
        moved * (1.0 + 1e-9) + 1e-9
    }

    /// The noise sums of the covariance of [`Self::association`], recorded by a pass at `pose`
    /// (empty for a pass that did not record its contacts).
    pub(super) fn noise_sums(&self, pose: &Vector3<f64>) -> NoiseSums {
        let (sin, cos) = pose.z.sin_cos();
        // The upper triangle of `sum w^2 c^2 J J^T`, row by row.
        let mut upper = [0.0; 6];
        let mut sum_w_c2 = 0.0;
        let mut add = |point: usize, w: f64, u: &Vector2<f64>, u_r: &Vector2<f64>| {
            let beam = self
                .point_beam
                .get(point)
                .and_then(|&k| self.beams.get(k as usize));
            let (Some(p), Some(beam)) = (self.points_in_robot.get(point), beam) else {
                return;
            };
            // In the robot frame: the gradient `R^T u`, the beam's unit direction; the residual
            // moves by cos(incidence) per metre of range error along the beam. `J = [u, u x R p]`
            // with `u x R p = R^T u x p`.
            let c2 = u_r.dot(&beam.dir).powi(2);
            let j3 = u_r.y * p.x - u_r.x * p.y;
            let a = w * w * c2;
            let (ax, ay, a3) = (a * u.x, a * u.y, a * j3);
            upper[0] += ax * u.x;
            upper[1] += ax * u.y;
            upper[2] += ax * j3;
            upper[3] += ay * u.y;
            upper[4] += ay * j3;
            upper[5] += a3 * j3;
            sum_w_c2 += w * c2;
        };
        let to_robot = |u: &Vector2<f64>| Vector2::new(cos * u.x + sin * u.y, -sin * u.x + cos * u.y);
        let run_w = &self.association.run_w;
        for recorded in &self.association.contacts {
            match *recorded {
                Recorded::One(c) => add(c.point, c.w, &c.gradient, &to_robot(&c.gradient)),
                Recorded::Run { segment, first, end } => {
                    let Some(s) = self.segments.get(segment as usize) else {
                        continue;
                    };
                    // Every inlier of a run has the gradient `s.normal`.
                    let u_r = to_robot(&s.normal);
                    let (first, end) = (first as usize, end as usize);
                    for (point, &w) in run_w.iter().enumerate().take(end).skip(first) {
                        if w != 0.0 {
                            add(point, w, &s.normal, &u_r);
                        }
                    }
                }
            }
        }
        let [xx, xy, x3, yy, y3, z3] = upper;
        NoiseSums {
            noise: Matrix3::new(xx, xy, x3, xy, yy, y3, x3, y3, z3),
            sum_w_c2,
        }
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
