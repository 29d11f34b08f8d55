//! A quantity per axis and in 3D.

use nalgebra::Vector3;
use serde::Serialize;

/// A quantity per axis and in 3D, m. Non-finite values (no data) serialise as
/// JSON `null` (serde_json's handling of NaN).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Axes {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// 3D: for a root mean square, `sqrt(x² + y² + z²)` of the per-axis values; for a
    /// maximum, the largest 3D norm.
    pub xyz: f64,
}

impl Axes {
    /// Square roots of mean squares `sum / count` per axis and of their sum;
    /// NaN when `count` is 0.
    pub(super) fn rms(sum_sq: &Vector3<f64>, count: u64) -> Self {
        if count == 0 {
            return Self {
                x: f64::NAN,
                y: f64::NAN,
                z: f64::NAN,
                xyz: f64::NAN,
            };
        }
        let m = sum_sq / count as f64;
        Self {
            x: m.x.sqrt(),
            y: m.y.sqrt(),
            z: m.z.sqrt(),
            xyz: (m.x + m.y + m.z).sqrt(),
        }
    }
}
