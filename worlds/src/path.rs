//! Validation of the reference paths ([`robots::PathSpec`]) that robots and the quadrotor follow.

use robots::PathSpec;

use crate::check::{self, Check};
use crate::field_path::FieldPath;

/// Checks a path's values and that a finite path ends within the world's `duration_s`.
pub(crate) fn validate_path(path: &FieldPath, spec: &PathSpec, duration_s: f64) -> Check {
    spec.validate().map_err(|e| check::from_robots(path, e))?;
    if let Some(end_s) = spec.duration_s()
        && end_s > duration_s * (1.0 + 1e-12)
    {
        return Err(check::inconsistent(
            path.clone(),
            format!(
                "the path ends at {end_s} s (start time plus travel at its speed, plus its \
                 speed ramps with `accel_mps2`), after the world's duration_s = {duration_s} s"
            ),
        ));
    }
    Ok(())
}
