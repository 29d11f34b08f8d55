//! `[formation]`: robots 1, 2 and 3 placed in a triangle from their side lengths by the law of
//! cosines (thesis Sec. 10.1, Eq. 10.1-10.6), computed by the `localization` crate's
//! [`positions_from_sides_at`].

use std::f64::consts::FRAC_PI_2;

use ::localization::LocalizationError;
use ::localization::init::{Placement, SideLengths, positions_from_sides_at};
use nalgebra::Vector3;
use serde::Deserialize;

use crate::check::{self, Check};
use crate::field_path::FieldPath;
use crate::robot::Pose2;

/// Thesis side lengths of the real-time experiments (Sec. 10.1): `l12`, `l13`, `l23` \[m\].
pub const THESIS_SIDES_M: [f64; 3] = [0.98, 0.92, 0.95];

/// Smallest accepted triangle height relative to its longest side: below it the triangle is
/// (nearly) collinear and trilateration from it is ill-conditioned (Eq. 3.12-3.15).
pub const MIN_RELATIVE_HEIGHT: f64 = 1e-3;

/// `[formation]`: where robots 1, 2 and 3 start.
///
/// The triangle is first built in the thesis' own frame (Eq. 10.1-10.6): robot 1 at the origin,
/// robot 2 at `(l12, 0)`, robot 3 at `(l13 cos t, -l13 sin t)` with
/// `cos t = (l12^2 + l13^2 - l23^2) / (2 l12 l13)`. Eq. (10.5) puts robot 3 at negative y, so
/// 1 -> 2 -> 3 runs clockwise seen from above; this is kept. The triangle is then moved so
/// that its centroid (the formation centre p_C of Eq. 8.3) is at `centre_m` and rotated by
/// `yaw_rad` about it, so `yaw_rad` is the world direction of robot 1 -> robot 2. Every robot
/// starts with yaw `yaw_rad` (the thesis' robots keep their heading, Sec. 10).
///
/// ```toml
/// [formation]
/// l12_m = 0.98
/// l13_m = 0.92
/// l23_m = 0.95
/// centre_m = [0.0, 0.0]
/// yaw_rad = 0.0
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FormationSpec {
    /// Distance robot 1 - robot 2 \[m\]. Default 0.98 (Sec. 10.1).
    pub l12_m: f64,
    /// Distance robot 1 - robot 3 \[m\]. Default 0.92 (Sec. 10.1).
    pub l13_m: f64,
    /// Distance robot 2 - robot 3 \[m\]. Default 0.95 (Sec. 10.1).
    pub l23_m: f64,
    /// Where the centroid of the three robots goes \[m\], world frame. Default the origin.
    pub centre_m: [f64; 2],
    /// World direction of robot 1 -> robot 2 and the robots' start yaw \[rad\]. Default 0.
    pub yaw_rad: f64,
}

impl Default for FormationSpec {
    fn default() -> Self {
        Self {
            l12_m: THESIS_SIDES_M[0],
            l13_m: THESIS_SIDES_M[1],
            l23_m: THESIS_SIDES_M[2],
            centre_m: [0.0, 0.0],
            yaw_rad: 0.0,
        }
    }
}

impl FormationSpec {
    /// The three side lengths as the `localization` crate takes them.
    pub fn sides(&self) -> SideLengths {
        SideLengths {
            l12_m: self.l12_m,
            l13_m: self.l13_m,
            l23_m: self.l23_m,
        }
    }

    /// Start poses of robots 1, 2, 3 (see the type's doc), by
    /// [`::localization::init::positions_from_sides_at`] (Eq. 10.1-10.6): its heading psi_C is
    /// the perpendicular of robot 1 -> robot 2 turned +90 deg, so it is given `yaw_rad + pi/2`.
    ///
    /// Errors: those of [`SideLengths::validate`] (a side not positive, no triangle, a flat one)
    /// and [`LocalizationError::Collinear`] for a triangle whose smallest height is below
    /// [`MIN_RELATIVE_HEIGHT`] of its longest side (stricter than the crate's own 1e-9 area test;
    /// `relative` is the area over the squared longest side, as there).
    pub fn place(&self) -> Result<[Pose2; 3], LocalizationError> {
        let placement = Placement {
            center_m: Vector3::new(self.centre_m[0], self.centre_m[1], 0.0),
            heading_rad: self.yaw_rad + FRAC_PI_2,
        };
        let p = positions_from_sides_at(&self.sides(), &placement)?;
        let longest = self.l12_m.max(self.l13_m).max(self.l23_m);
        let area_m2 = 0.5 * (p[1] - p[0]).xy().perp(&(p[2] - p[0]).xy()).abs();
        // The smallest height of a triangle is 2 * area / longest side.
        if 2.0 * area_m2 / longest < MIN_RELATIVE_HEIGHT * longest {
            return Err(LocalizationError::Collinear {
                area_m2,
                relative: area_m2 / (longest * longest),
            });
        }
        Ok(p.map(|q| Pose2 {
            x_m: q.x,
            y_m: q.y,
            yaw_rad: self.yaw_rad,
        }))
    }

    pub(crate) fn validate(&self, path: &FieldPath) -> Check {
        let names = ["l12_m", "l13_m", "l23_m"];
        let sides = [self.l12_m, self.l13_m, self.l23_m];
        for (name, l) in names.iter().zip(sides) {
            check::positive(&path.key(name), l)?;
        }
        let centre = path.key("centre_m");
        self.centre_m
            .iter()
            .enumerate()
            .try_for_each(|(i, &c)| crate::path::within_extent(&centre.index(i), c))?;
        crate::path::angle(&path.key("yaw_rad"), self.yaw_rad)?;
        // Triangle inequality: report the longest side against the sum of the other two.
        let (longest, _) =
            sides.iter().enumerate().fold(
                (0, f64::MIN),
                |acc, (i, l)| if *l > acc.1 { (i, *l) } else { acc },
            );
        let others: f64 = sides.iter().sum::<f64>() - sides[longest];
        let other_names: Vec<&str> = (0..3).filter(|i| *i != longest).map(|i| names[i]).collect();
        if sides[longest] >= others {
            return Err(check::inconsistent(
                path.key(names[longest]),
                format!(
                    "{} = {} is not shorter than {} + {} = {}: the three sides form no triangle",
                    names[longest],
                    sides[longest],
                    other_names[0],
                    other_names[1],
                    (others * 1e9).round() / 1e9
                ),
            ));
        }
        match self.place() {
            Ok(_) => Ok(()),
            Err(LocalizationError::Collinear { .. }) => Err(check::inconsistent(
                path.key(names[longest]),
                format!(
                    "the triangle is nearly collinear (height below {MIN_RELATIVE_HEIGHT} of its \
                     longest side); trilateration from it is ill-conditioned"
                ),
            )),
            Err(other) => Err(check::inconsistent(path.key(names[longest]), other.to_string())),
        }
    }
}
