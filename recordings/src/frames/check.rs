//! The frames' value checks: finiteness and the fields' names in the errors.

use super::{Mat3, Pose3, RunHeader};
use crate::RecordingError;
use localization::estimator::Estimate;
use nalgebra::Matrix3;

/// Whether every value is finite (the fast path of the checks: field names are only formatted
/// for a frame that fails).
pub(super) fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

pub(super) fn finite_m3(m: &Mat3) -> bool {
    m.iter().all(|row| finite(row))
}

pub(super) fn finite_belief(b: &Estimate) -> bool {
    finite(b.position.as_slice())
        && finite(b.velocity.as_slice())
        && finite(b.position_cov.as_slice())
        && finite(b.velocity_cov.as_slice())
}

/// Checks the values of one frame and names the first bad field.
pub(crate) struct Checker {
    frame: &'static str,
    t_ns: i64,
}

impl Checker {
    /// A checker for `frame` at `t_ns`; fails on a negative time.
    pub(crate) fn new(frame: &'static str, t_ns: i64) -> Result<Self, RecordingError> {
        if t_ns < 0 {
            return Err(RecordingError::NegativeTime { frame, t_ns });
        }
        Ok(Self { frame, t_ns })
    }

    pub(crate) fn f(&self, field: &str, value: f64) -> Result<(), RecordingError> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(RecordingError::NonFinite {
                frame: self.frame,
                t_ns: self.t_ns,
                field: field.to_string(),
                value,
            })
        }
    }

    pub(crate) fn opt(&self, field: &str, value: Option<f64>) -> Result<(), RecordingError> {
        value.map_or(Ok(()), |v| self.f(field, v))
    }

    pub(crate) fn all(&self, field: &str, values: &[f64]) -> Result<(), RecordingError> {
        for (i, v) in values.iter().enumerate() {
            if !v.is_finite() {
                return self.f(&format!("{field}[{i}]"), *v);
            }
        }
        Ok(())
    }

    pub(crate) fn m3(&self, field: &str, m: &Mat3) -> Result<(), RecordingError> {
        self.matrix(field, |r, c| m[r][c])
    }

    /// [`Checker::m3`] of a nalgebra matrix: the entries are named row-major all the same.
    pub(crate) fn na_m3(&self, field: &str, m: &Matrix3<f64>) -> Result<(), RecordingError> {
        self.matrix(field, |r, c| m[(r, c)])
    }

    /// The first non-finite entry `at(row, col)` of a 3x3 matrix, named `field[row][col]`.
    fn matrix(&self, field: &str, at: impl Fn(usize, usize) -> f64) -> Result<(), RecordingError> {
        for r in 0..3 {
            for c in 0..3 {
                let v = at(r, c);
                if !v.is_finite() {
                    return self.f(&format!("{field}[{r}][{c}]"), v);
                }
            }
        }
        Ok(())
    }

    pub(crate) fn pose3(&self, field: &str, p: &Pose3) -> Result<(), RecordingError> {
        if finite(&p.position_m) && finite(&p.orientation_xyzw) {
            return Ok(());
        }
        self.all(&format!("{field}.position_m"), &p.position_m)?;
        self.all(&format!("{field}.orientation_xyzw"), &p.orientation_xyzw)
    }

    /// Checks a belief, its parts named as in the record (`mrl.Belief`).
    pub(crate) fn belief(&self, field: &str, b: &Estimate) -> Result<(), RecordingError> {
        if finite_belief(b) {
            return Ok(());
        }
        self.all(&format!("{field}.position_m"), b.position.as_slice())?;
        self.all(&format!("{field}.velocity_mps"), b.velocity.as_slice())?;
        self.na_m3(&format!("{field}.position_cov_m2"), &b.position_cov)?;
        self.na_m3(&format!("{field}.velocity_cov_m2ps2"), &b.velocity_cov)
    }

    pub(crate) fn invalid(&self, reason: impl Into<String>) -> RecordingError {
        RecordingError::InvalidFrame {
            frame: self.frame,
            t_ns: self.t_ns,
            reason: reason.into(),
        }
    }

    pub(crate) fn robot(&self, header: &RunHeader, robot_id: u32) -> Result<usize, RecordingError> {
        header
            .robots
            .iter()
            .position(|r| r.id == robot_id)
            .ok_or_else(|| self.invalid(format!("robot_id {robot_id} is not in the run header")))
    }
}
