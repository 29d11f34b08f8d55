//! `[[wall]]` segments and the `[[corridor]]` shorthand, both expanded to [`WallSegment`]s.

use nalgebra::Vector2;
use serde::Deserialize;

use crate::check::{self, Check};
use crate::field_path::FieldPath;

/// Default wall thickness \[m\] (chosen: a plasterboard partition).
pub const DEFAULT_WALL_THICKNESS_M: f64 = 0.1;
/// Default wall height \[m\] (chosen: above the LRF and the cameras, below a flying quadrotor's
/// usual 1.5 m so that walls do not hide it from the side).
pub const DEFAULT_WALL_HEIGHT_M: f64 = 1.0;
/// Sharpest corridor turn accepted \[deg\]: beyond it the mitred outer wall spikes out.
pub const MAX_CORRIDOR_TURN_DEG: f64 = 135.0;

fn default_thickness() -> f64 {
    DEFAULT_WALL_THICKNESS_M
}

fn default_height() -> f64 {
    DEFAULT_WALL_HEIGHT_M
}

/// A straight wall: a box standing on the floor, centred on the segment `start_m`-`end_m`.
/// This is what `[[wall]]` and the expansion of a `[[corridor]]` produce.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSegment {
    /// One end of the wall's centreline \[m\], world frame.
    pub start_m: [f64; 2],
    /// The other end \[m\].
    pub end_m: [f64; 2],
    /// Thickness across the centreline \[m\]. Default 0.1.
    #[serde(default = "default_thickness")]
    pub thickness_m: f64,
    /// Height above the floor \[m\]. Default 1.0.
    #[serde(default = "default_height")]
    pub height_m: f64,
}

/// `[[wall]]`: one wall segment, as written.
pub type Wall = WallSegment;

impl WallSegment {
    /// Length of the centreline \[m\].
    pub fn length_m(&self) -> f64 {
        (v(self.end_m) - v(self.start_m)).norm()
    }

    /// Distance from the point (x, y) to the centreline segment \[m\].
    pub fn centreline_distance_m(&self, x_m: f64, y_m: f64) -> f64 {
        let a = v(self.start_m);
        let ab = v(self.end_m) - a;
        let ap = Vector2::new(x_m, y_m) - a;
        let len2 = ab.norm_squared();
        let t = if len2 > 0.0 {
            (ap.dot(&ab) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (ap - ab * t).norm()
    }

    /// [`Self::centreline_distance_m`] when it is below `limit_m`, else `None`. A point farther
    /// than `limit_m` from the centreline's bounding box along x or y is rejected without the
    /// distance (the checks that sample a path every 0.05 s over a whole run ask this for most
    /// samples).
    pub fn centreline_distance_below_m(&self, x_m: f64, y_m: f64, limit_m: f64) -> Option<f64> {
        let [(x0, y0), (x1, y1)] = [
            (
                self.start_m[0].min(self.end_m[0]),
                self.start_m[1].min(self.end_m[1]),
            ),
            (
                self.start_m[0].max(self.end_m[0]),
                self.start_m[1].max(self.end_m[1]),
            ),
        ];
        if x_m < x0 - limit_m || x_m > x1 + limit_m || y_m < y0 - limit_m || y_m > y1 + limit_m {
            return None;
        }
        let d = self.centreline_distance_m(x_m, y_m);
        (d < limit_m).then_some(d)
    }

    /// The box's four faces seen from above, as the LRF's scan matcher gets them
    /// ([`robots::scan_match::Segment::box_faces`]): two of length + thickness along the
    /// centreline, two of the thickness across it.
    pub fn faces(&self) -> [robots::scan_match::Segment; 4] {
        let (start, end) = (v(self.start_m), v(self.end_m));
        let along = end - start;
        let half_extents = Vector2::new(
            along.norm() * 0.5 + self.thickness_m * 0.5,
            self.thickness_m * 0.5,
        );
        robots::scan_match::Segment::box_faces((start + end) * 0.5, half_extents, along.y.atan2(along.x))
    }

    pub(crate) fn validate(&self, path: &FieldPath) -> Check {
        check::all_finite(&path.key("start_m"), &self.start_m)?;
        check::all_finite(&path.key("end_m"), &self.end_m)?;
        if self.length_m() <= 0.0 {
            return Err(check::out_of_range(
                path.key("end_m"),
                "the wall must have a positive length, end_m equals start_m",
            ));
        }
        check::positive(&path.key("thickness_m"), self.thickness_m)?;
        check::positive(&path.key("height_m"), self.height_m)
    }
}

fn v(p: [f64; 2]) -> Vector2<f64> {
    Vector2::new(p[0], p[1])
}

/// `[[corridor]]`: two parallel walls along a polyline, `width_m` apart face to face.
///
/// ```toml
/// [[corridor]]
/// centreline_m = [[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]]
/// width_m = 1.0
/// ```
///
/// Expansion ([`Corridor::wall_segments`]): each wall's centreline is the corridor centreline
/// offset by `d = width_m / 2 + wall_thickness_m / 2` to the left and to the right, so the inner
/// faces are exactly `width_m` apart. At an interior vertex with unit left normals `n1`, `n2` of
/// the two segments, the offset centrelines meet at the mitre point `p ± d (n1 + n2) / (1 + n1·n2)`;
/// the segments of one side end there. The output lists the left wall's segments in centreline
/// order, then the right wall's. At a mitre the boxes overlap on the inner half of the wall and
/// leave a thin wedge open on the outer face (depth at most `wall_thickness_m / 2`), which no ray
/// from inside the corridor can reach. The ends are open; close them with `[[wall]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Corridor {
    /// Centreline polyline, at least two points \[m\], world frame.
    pub centreline_m: Vec<[f64; 2]>,
    /// Free width between the inner wall faces \[m\].
    pub width_m: f64,
    /// Thickness of both walls \[m\]. Default 0.1.
    #[serde(default = "default_thickness")]
    pub wall_thickness_m: f64,
    /// Height of both walls \[m\]. Default 1.0.
    #[serde(default = "default_height")]
    pub wall_height_m: f64,
}

impl Corridor {
    /// The corridor's walls: left side in centreline order, then the right side (left and right
    /// seen travelling from the first centreline point). Fails on a polyline with fewer than two
    /// points, a repeated point or a turn sharper than [`MAX_CORRIDOR_TURN_DEG`]; the error names
    /// the field relative to the corridor.
    pub fn wall_segments(&self) -> Result<Vec<WallSegment>, (FieldPath, String)> {
        let pts: Vec<Vector2<f64>> = self.centreline_m.iter().map(|p| v(*p)).collect();
        if pts.len() < 2 {
            return Err((
                FieldPath::root().key("centreline_m"),
                format!("needs at least two points, got {}", pts.len()),
            ));
        }
        let mut normals = Vec::with_capacity(pts.len() - 1);
        for (i, w) in pts.windows(2).enumerate() {
            let dir = w[1] - w[0];
            let len = dir.norm();
            if len.is_nan() || len <= 0.0 {
                return Err((
                    FieldPath::root().key("centreline_m").index(i + 1),
                    format!("repeats the previous point ({}, {})", w[1].x, w[1].y),
                ));
            }
            normals.push(Vector2::new(-dir.y, dir.x) / len);
        }
        let cos_max_turn = MAX_CORRIDOR_TURN_DEG.to_radians().cos();
        for i in 1..normals.len() {
            let cos_turn = normals[i - 1].dot(&normals[i]);
            if cos_turn < cos_max_turn {
                return Err((
                    FieldPath::root().key("centreline_m").index(i),
                    format!(
                        "turns by {:.1} deg, more than the {MAX_CORRIDOR_TURN_DEG} deg a mitred corridor allows",
                        cos_turn.clamp(-1.0, 1.0).acos().to_degrees()
                    ),
                ));
            }
        }
        let d = self.width_m / 2.0 + self.wall_thickness_m / 2.0;
        let mut out = Vec::with_capacity(2 * normals.len());
        for side in [1.0, -1.0] {
            let offset: Vec<Vector2<f64>> = (0..pts.len())
                .map(|i| {
                    let m = if i == 0 {
                        normals[0]
                    } else if i == pts.len() - 1 {
                        normals[i - 1]
                    } else {
                        (normals[i - 1] + normals[i]) / (1.0 + normals[i - 1].dot(&normals[i]))
                    };
                    pts[i] + m * (side * d)
                })
                .collect();
            for (i, w) in offset.windows(2).enumerate() {
                let along = (w[1] - w[0]).dot(&(pts[i + 1] - pts[i]));
                if along.is_nan() || along <= 0.0 {
                    return Err((
                        FieldPath::root().key("centreline_m").index(i + 1),
                        format!(
                            "segment {} is too short for its corners: the {} wall would run backwards",
                            i + 1,
                            if side > 0.0 { "left" } else { "right" }
                        ),
                    ));
                }
                out.push(WallSegment {
                    start_m: [w[0].x, w[0].y],
                    end_m: [w[1].x, w[1].y],
                    thickness_m: self.wall_thickness_m,
                    height_m: self.wall_height_m,
                });
            }
        }
        Ok(out)
    }

    pub(crate) fn validate(&self, path: &FieldPath) -> Check {
        for (i, p) in self.centreline_m.iter().enumerate() {
            check::all_finite(&path.key("centreline_m").index(i), p)?;
        }
        check::positive(&path.key("width_m"), self.width_m)?;
        check::positive(&path.key("wall_thickness_m"), self.wall_thickness_m)?;
        check::positive(&path.key("wall_height_m"), self.wall_height_m)?;
        self.wall_segments()
            .map(|_| ())
            .map_err(|(relative, message)| check::inconsistent(join(path, &relative), message))
    }
}

fn join(base: &FieldPath, relative: &FieldPath) -> FieldPath {
    let mut p = base.clone();
    for s in relative.segments() {
        p.push(s.clone());
    }
    p
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn centreline_distance_is_to_the_segment_not_the_line() {
        let w = WallSegment {
            start_m: [0.0, 0.0],
            end_m: [2.0, 0.0],
            thickness_m: 0.1,
            height_m: 1.0,
        };
        assert!((w.centreline_distance_m(1.0, 0.5) - 0.5).abs() < 1e-15);
        assert!((w.centreline_distance_m(5.0, 4.0) - 5.0).abs() < 1e-15);
    }

    #[test]
    fn the_distance_below_a_limit_agrees_with_the_distance_everywhere_around_a_slanted_wall() {
        let w = WallSegment {
            start_m: [1.5, -0.5],
            end_m: [-0.5, 0.7],
            thickness_m: 0.1,
            height_m: 1.0,
        };
        let limit_m = 0.3;
        let (mut near, mut far) = (0, 0);
        for i in -60..=60 {
            for j in -60..=60 {
                let (x, y) = (0.5 + 0.025 * f64::from(i), 0.1 + 0.025 * f64::from(j));
                let d = w.centreline_distance_m(x, y);
                let expected = (d < limit_m).then_some(d);
                assert_eq!(
                    w.centreline_distance_below_m(x, y, limit_m),
                    expected,
                    "at ({x}, {y})"
                );
                if expected.is_some() {
                    near += 1;
                } else {
                    far += 1;
                }
            }
        }
        assert!(near > 1000 && far > 1000, "{near} points near, {far} far");
    }
}
