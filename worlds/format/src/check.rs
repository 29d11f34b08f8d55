//! Validation helpers: an [`Issue`] names a field path and what is wrong with its value.

use crate::field_path::FieldPath;

/// What kind of problem an [`Issue`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum IssueKind {
    /// One value outside its valid range.
    OutOfRange,
    /// Values valid alone but contradicting each other.
    Inconsistent,
}

/// A validation failure before it is located in the file.
#[derive(Debug, Clone)]
pub(crate) struct Issue {
    pub(crate) kind: IssueKind,
    pub(crate) path: FieldPath,
    pub(crate) message: String,
}

/// Result of a validation step.
pub(crate) type Check = Result<(), Issue>;

/// An out-of-range issue.
pub(crate) fn out_of_range(path: FieldPath, message: impl Into<String>) -> Issue {
    Issue {
        kind: IssueKind::OutOfRange,
        path,
        message: message.into(),
    }
}

/// An inconsistency issue.
pub(crate) fn inconsistent(path: FieldPath, message: impl Into<String>) -> Issue {
    Issue {
        kind: IssueKind::Inconsistent,
        path,
        message: message.into(),
    }
}

/// Converts a parameter error of the `robots` crate into an issue under `base`.
pub(crate) fn from_robots(base: &FieldPath, error: robots::RobotsError) -> Issue {
    match error {
        robots::RobotsError::InvalidParameter { field, message } => {
            out_of_range(base.join_zero_based(&field), message)
        }
        other => inconsistent(base.clone(), other.to_string()),
    }
}

/// A value as a message shows it: Rust's shortest round-trip form, in scientific notation when
/// that would run to more than 16 digits (`1e308`, `5e-324`, not 309 or 324 of them).
pub(crate) struct Shown(pub f64);

impl std::fmt::Display for Shown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        if x.is_finite() && x != 0.0 && !(1e-6..1e16).contains(&x.abs()) {
            write!(f, "{x:e}")
        } else {
            write!(f, "{x}")
        }
    }
}

/// `value` must be finite.
pub(crate) fn finite(path: &FieldPath, value: f64) -> Check {
    if value.is_finite() {
        Ok(())
    } else {
        Err(out_of_range(
            path.clone(),
            format!("must be finite, got {}", Shown(value)),
        ))
    }
}

/// `value` must be finite and > 0.
pub(crate) fn positive(path: &FieldPath, value: f64) -> Check {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(out_of_range(
            path.clone(),
            format!("must be positive, got {}", Shown(value)),
        ))
    }
}

/// `value` must be finite and >= 0.
pub(crate) fn non_negative(path: &FieldPath, value: f64) -> Check {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(out_of_range(
            path.clone(),
            format!("must be zero or positive, got {}", Shown(value)),
        ))
    }
}

/// `value` must be finite and in `[lo, hi]`.
pub(crate) fn in_closed(path: &FieldPath, value: f64, lo: f64, hi: f64) -> Check {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(out_of_range(
            path.clone(),
            format!("must be in [{lo}, {hi}], got {}", Shown(value)),
        ))
    }
}

/// `value` must be finite and in `(lo, hi]`.
pub(crate) fn in_left_open(path: &FieldPath, value: f64, lo: f64, hi: f64) -> Check {
    if value.is_finite() && value > lo && value <= hi {
        Ok(())
    } else {
        Err(out_of_range(
            path.clone(),
            format!("must be in ({lo}, {hi}], got {}", Shown(value)),
        ))
    }
}

/// `value` must be finite and in `(lo, hi)`.
pub(crate) fn in_open(path: &FieldPath, value: f64, lo: f64, hi: f64) -> Check {
    if value.is_finite() && value > lo && value < hi {
        Ok(())
    } else {
        Err(out_of_range(
            path.clone(),
            format!("must be in ({lo}, {hi}), got {}", Shown(value)),
        ))
    }
}

/// Every element of `values` must be finite (paths `path[1]`, `path[2]`, ...).
pub(crate) fn all_finite(path: &FieldPath, values: &[f64]) -> Check {
    values
        .iter()
        .enumerate()
        .try_for_each(|(i, v)| finite(&path.index(i), *v))
}

/// A rate in Hz that the fixed physics step can keep exactly: positive, at most the physics
/// rate, and a whole number of physics steps per period (so schedules never drift).
pub(crate) fn step_rate(path: &FieldPath, rate_hz: f64, physics_step_s: f64) -> Check {
    positive(path, rate_hz)?;
    let steps = 1.0 / (rate_hz * physics_step_s);
    if steps < 1.0 - 1e-9 || (steps - steps.round()).abs() > 1e-6 {
        return Err(out_of_range(
            path.clone(),
            format!(
                "must make a whole number of {} ms physics steps per period (at most {} Hz), \
                 got {rate_hz} Hz ({steps:.4} steps)",
                physics_step_s * 1e3,
                1.0 / physics_step_s
            ),
        ));
    }
    Ok(())
}
