//! Initial robot positions of a three-robot formation from its measured side
//! lengths by the law of cosines (Ch. 10.1, Eq. 10.1-10.6).

use nalgebra::{Rotation2, Vector2, Vector3};
use serde::Deserialize;

use crate::formation::formation_heading;
use crate::{LocalizationError, Result};

/// The measured distances between the three robots, m.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SideLengths {
    /// l_12, robots 1 and 2.
    pub l12_m: f64,
    /// l_13, robots 1 and 3.
    pub l13_m: f64,
    /// l_23, robots 2 and 3.
    pub l23_m: f64,
}

impl SideLengths {
    /// The formation of the real-time experiments (Ch. 10): 0.98, 0.92 and
    /// 0.95 m (DESIGN.md lists them as "formation sides 0.98/0.92/0.95 m";
    /// taken here as l12, l13, l23 in that order).
    pub const CH_10: Self = Self {
        l12_m: 0.98,
        l13_m: 0.92,
        l23_m: 0.95,
    };

    /// Checks that the sides are finite, positive and form a triangle with
    /// area. Errors: [`LocalizationError::InvalidParameter`] for a
    /// non-positive or non-finite side, [`LocalizationError::ImpossibleTriangle`]
    /// when the longest side exceeds the sum of the other two, and
    /// [`LocalizationError::Collinear`] when the triangle is flat (relative area
    /// below 1e-9).
    pub fn validate(&self) -> Result<()> {
        let sides = [
            ("l12_m", self.l12_m),
            ("l13_m", self.l13_m),
            ("l23_m", self.l23_m),
        ];
        for (name, value) in sides {
            if !(value.is_finite() && value > 0.0) {
                return Err(LocalizationError::InvalidParameter {
                    name,
                    value,
                    reason: "side length must be finite and positive",
                });
            }
        }
        let [a, b, c] = [self.l12_m, self.l13_m, self.l23_m];
        let longest = a.max(b).max(c);
        if longest > a + b + c - longest {
            return Err(LocalizationError::ImpossibleTriangle {
                l12_m: a,
                l13_m: b,
                l23_m: c,
            });
        }
        // Heron's formula in the stable (sorted) form, on the sides divided by
        // the longest so that no product over- or underflows (sides of 1e-170
        // or 1e160 m would give 0/0 or inf/inf).
        let mut s = [a / longest, b / longest, c / longest];
        s.sort_unstable_by(f64::total_cmp);
        let [z, y, x] = s; // x >= y >= z
        let product = (x + (y + z)) * (z - (x - y)) * (z + (x - y)) * (x + (y - z));
        let relative = 0.25 * product.max(0.0).sqrt();
        let area_m2 = relative * longest * longest;
        if relative < 1e-9 {
            return Err(LocalizationError::Collinear { area_m2, relative });
        }
        Ok(())
    }
}

/// Eq. (10.1)-(10.6): robot 1 at the origin, robot 2 at `(l12, 0, 0)`, robot 3
/// at `(l13 cos th, -l13 sin th, 0)` with
/// `cos th = (l12^2 + l13^2 - l23^2) / (2 l12 l13)` (th = theta_1_23, the angle
/// at robot 1).
///
/// As in the thesis, robot 3 lies at negative y, so 1-2-3 runs clockwise seen
/// from above, and the formation heading of [`formation_heading`] is +y.
/// Errors as [`SideLengths::validate`].
pub fn positions_from_sides(sides: &SideLengths) -> Result<[Vector3<f64>; 3]> {
    sides.validate()?;
    let SideLengths { l12_m, l13_m, l23_m } = *sides;
    // The law of cosines on the sides divided by the longest (no over- or
    // underflow; the angle does not depend on the scale).
    let longest = l12_m.max(l13_m).max(l23_m);
    let (a, b, c) = (l12_m / longest, l13_m / longest, l23_m / longest);
    let cos_theta = ((a * a + b * b - c * c) / (2.0 * a * b)).clamp(-1.0, 1.0);
    let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    Ok([
        Vector3::zeros(),
        Vector3::new(l12_m, 0.0, 0.0),
        Vector3::new(l13_m * cos_theta, -l13_m * sin_theta, 0.0),
    ])
}

/// Where and how a formation is placed: its centre p_C (Eq. 8.3; z is the
/// height given to every robot, e.g. the camera plane) and its heading psi_C
/// (see [`formation_heading`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// p_C (x, y) and the robots' common z, m.
    pub center_m: Vector3<f64>,
    /// psi_C, rad.
    pub heading_rad: f64,
}

/// The triangle of Eq. (10.1)-(10.6) moved so its centroid is at
/// `placement.center_m` and turned so its heading psi_C equals
/// `placement.heading_rad`. The thesis fixes robot 1 at the origin; this is the
/// same shape for a formation placed anywhere in a world. Errors as
/// [`SideLengths::validate`], or on a non-finite placement.
pub fn positions_from_sides_at(sides: &SideLengths, placement: &Placement) -> Result<[Vector3<f64>; 3]> {
    if !(placement.center_m.iter().all(|v| v.is_finite()) && placement.heading_rad.is_finite()) {
        return Err(LocalizationError::NonFinite {
            what: "formation placement",
        });
    }
    let local = positions_from_sides(sides)?;
    let centroid: Vector2<f64> = local.iter().map(|p| p.xy()).sum::<Vector2<f64>>() / 3.0;
    let turn = Rotation2::new(placement.heading_rad - formation_heading(&local)?);
    let c = placement.center_m;
    Ok(local.map(|p| {
        let q = turn * (p.xy() - centroid);
        Vector3::new(c.x + q.x, c.y + q.y, c.z)
    }))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn equilateral_sides_give_the_textbook_triangle() {
        let p = positions_from_sides(&SideLengths {
            l12_m: 2.0,
            l13_m: 2.0,
            l23_m: 2.0,
        })
        .unwrap();
        let want = Vector3::new(1.0, -(3.0_f64).sqrt(), 0.0);
        assert!((p[2] - want).norm() < 1e-12, "p3 = {}, expected {want}", p[2]);
    }

    #[test]
    fn extreme_scales_give_the_scaled_triangle_not_nan() {
        let unit = positions_from_sides(&SideLengths {
            l12_m: 0.98,
            l13_m: 0.92,
            l23_m: 0.95,
        })
        .unwrap();
        for scale in [1e-170, 1e160] {
            let p = positions_from_sides(&SideLengths {
                l12_m: 0.98 * scale,
                l13_m: 0.92 * scale,
                l23_m: 0.95 * scale,
            })
            .unwrap();
            for (q, u) in p.iter().zip(&unit) {
                for (qc, uc) in q.iter().zip(u.iter()) {
                    assert!(qc.is_finite(), "scale {scale}: {q:?}");
                    assert!(
                        (qc / scale - uc).abs() < 1e-12,
                        "scale {scale}: {q:?} against {u:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn rejects_non_positive_and_flat_sides() {
        let bad = SideLengths {
            l12_m: 0.0,
            ..SideLengths::CH_10
        };
        assert!(matches!(
            positions_from_sides(&bad),
            Err(LocalizationError::InvalidParameter { name: "l12_m", .. })
        ));
        let flat = SideLengths {
            l12_m: 1.0,
            l13_m: 2.0,
            l23_m: 1.0,
        };
        assert!(matches!(
            positions_from_sides(&flat),
            Err(LocalizationError::Collinear { .. })
        ));
    }
}
