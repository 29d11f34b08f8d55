//! `[floor]`: the floor's Coulomb friction and its low-friction `[[floor.patch]]` rectangles.

use serde::Deserialize;

use crate::check::{self, Check};
use crate::field_path::FieldPath;

/// Largest friction coefficient accepted anywhere (rubber on a clean floor is about 1).
pub const MU_MAX: f64 = 2.0;

/// `[floor]`: an infinite horizontal plane at z = 0.
///
/// ```toml
/// [floor]
/// mu = 1.0
/// [[floor.patch]]
/// min_m = [0.5, -1.0]
/// max_m = [1.0, 1.0]
/// mu = 0.05
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Floor {
    /// Wheel-floor friction coefficient, in `[0, 2]`. Default 1.0 (a high-friction floor; the
    /// thesis gives no value, rubber omni-wheel rollers on a lab floor are about 0.8-1).
    pub mu: f64,
    /// Rectangles with their own friction, TOML `[[floor.patch]]`. Where patches overlap, the
    /// one listed last wins.
    #[serde(rename = "patch")]
    pub patches: Vec<FrictionPatch>,
}

impl Default for Floor {
    fn default() -> Self {
        Self {
            mu: 1.0,
            patches: Vec::new(),
        }
    }
}

/// `[[floor.patch]]`: an axis-aligned rectangle of the floor with its own friction.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionPatch {
    /// Corner with the smallest x and y \[m\], world frame.
    pub min_m: [f64; 2],
    /// Corner with the largest x and y \[m\]; both sides must be positive.
    pub max_m: [f64; 2],
    /// Friction coefficient inside the rectangle, in `[0, 2]`.
    pub mu: f64,
}

impl FrictionPatch {
    /// Whether the point (x, y) \[m\] is inside the rectangle (edges included).
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        (self.min_m[0]..=self.max_m[0]).contains(&x_m) && (self.min_m[1]..=self.max_m[1]).contains(&y_m)
    }
}

impl Floor {
    /// Friction coefficient at the point (x, y) \[m\]: the last patch containing it, else `mu`.
    pub fn mu_at(&self, x_m: f64, y_m: f64) -> f64 {
        self.patches
            .iter()
            .rev()
            .find(|p| p.contains(x_m, y_m))
            .map_or(self.mu, |p| p.mu)
    }

    pub(crate) fn validate(&self, path: &FieldPath) -> Check {
        check::in_closed(&path.key("mu"), self.mu, 0.0, MU_MAX)?;
        for (i, patch) in self.patches.iter().enumerate() {
            let p = path.key("patch").index(i);
            check::all_finite(&p.key("min_m"), &patch.min_m)?;
            check::all_finite(&p.key("max_m"), &patch.max_m)?;
            for (axis, name) in ["x", "y"].iter().enumerate() {
                let size = patch.max_m[axis] - patch.min_m[axis];
                if size <= 0.0 {
                    return Err(check::out_of_range(
                        p.key("max_m").index(axis),
                        format!(
                            "the patch must have a positive size along {name}: max {} <= min {}",
                            patch.max_m[axis], patch.min_m[axis]
                        ),
                    ));
                }
            }
            check::in_closed(&p.key("mu"), patch.mu, 0.0, MU_MAX)?;
        }
        Ok(())
    }
}
