//! A path laid out for sampling: [`ReferencePath`], and the polyline of the square swipe and
//! the waypoints.

use nalgebra::Vector3;

use super::{Motion, PathSample, PathSpec, Timing};

/// A path laid out once to be sampled many times (a robot follows its path at 100 Hz, the world
/// check samples it every 0.05 s): its timing and its polyline's segments are computed when it
/// is made. Its samples are those of [`PathSpec::sample`], bit for bit.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferencePath {
    spec: PathSpec,
    timing: Timing,
    polyline: Polyline,
}

impl From<PathSpec> for ReferencePath {
    fn from(spec: PathSpec) -> Self {
        Self {
            timing: spec.timing(),
            polyline: Polyline::new(&spec),
            spec,
        }
    }
}

impl ReferencePath {
    /// The reference at time `t_s`, as [`PathSpec::sample`].
    pub fn sample(&self, t_s: f64) -> PathSample {
        self.spec.sample_with(&self.timing, &self.polyline, t_s)
    }

    /// The path as written.
    pub fn spec(&self) -> &PathSpec {
        &self.spec
    }
}

/// One non-degenerate segment of a polyline.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    start: Vector3<f64>,
    /// Unit vector from the segment's start to its end.
    direction: Vector3<f64>,
    length_m: f64,
}

/// A square swipe's or waypoints' polyline: its segments of non-zero length in order, its
/// length and its last vertex (empty for the other kinds).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Polyline {
    segments: Vec<Segment>,
    length_m: f64,
    end: Vector3<f64>,
}

impl Polyline {
    pub(super) fn new(spec: &PathSpec) -> Self {
        let n = spec.vertex_count();
        let segments = (1..n)
            .filter_map(|k| {
                let start = spec.vertex(k - 1);
                let seg = spec.vertex(k) - start;
                let length_m = seg.norm();
                (length_m > 0.0).then(|| Segment {
                    start,
                    direction: seg / length_m,
                    length_m,
                })
            })
            .collect();
        Self {
            segments,
            length_m: spec.polyline_length_m(),
            end: spec.vertex(n.saturating_sub(1)),
        }
    }

    /// Position and velocity `distance_m` along the polyline at `speed_mps`; with `repeat` the
    /// distance wraps around the closed polyline, without it the motion stops at the last vertex.
    pub(super) fn motion(&self, distance_m: f64, speed_mps: f64, repeat: bool) -> Motion {
        let mut s = distance_m;
        if repeat && self.length_m > 0.0 {
            s = s.rem_euclid(self.length_m);
        }
        for seg in &self.segments {
            if s < seg.length_m {
                return (
                    seg.start + seg.direction * s,
                    seg.direction * speed_mps,
                    Vector3::zeros(),
                );
            }
            s -= seg.length_m;
        }
        // At (or numerically just past) the last vertex.
        let last_direction = self
            .segments
            .last()
            .map_or_else(Vector3::zeros, |seg| seg.direction);
        (self.end, last_direction * speed_mps, Vector3::zeros())
    }
}
