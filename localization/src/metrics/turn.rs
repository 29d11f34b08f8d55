//! How far the formation turned.

use serde::Serialize;

/// positions, at every MRL step), whose perpendicular is the formation heading psi_C
/// (Sec. 8.3), followed continuously (unwrapped; successive steps must differ by less than
/// half a turn, which they do at 100 Hz).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FormationTurn {
    /// Signed turn from the first step to the last, deg (counter-clockwise positive).
    pub turned_deg: f64,
    /// Largest |turn| from the first step at any step, deg.
    pub max_abs_turned_deg: f64,
}

/// The accumulator of [`FormationTurn`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct TurnTracker {
    last_rad: Option<f64>,
    turned_rad: f64,
    max_abs_turned_rad: f64,
}

impl TurnTracker {
    pub(super) fn observe(&mut self, angle_rad: f64) {
        if let Some(last) = self.last_rad {
            let step = robots::wrap_angle(angle_rad - last);
            self.turned_rad += step;
            self.max_abs_turned_rad = self.max_abs_turned_rad.max(self.turned_rad.abs());
        }
        self.last_rad = Some(angle_rad);
    }

    pub(super) fn turn(&self) -> Option<FormationTurn> {
        self.last_rad.map(|_| FormationTurn {
            turned_deg: self.turned_rad.to_degrees(),
            max_abs_turned_deg: self.max_abs_turned_rad.to_degrees(),
        })
    }
}
