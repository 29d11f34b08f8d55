//! The parameter checks the crate's `validate` methods and steps share: each passes a value or
//! returns [`RobotsError::InvalidParameter`] naming its field and what it must be (a time step,
//! [`RobotsError::InvalidTimeStep`]).

use crate::RobotsError;

/// `value` is finite and `> 0`.
pub(crate) fn positive(field: &str, value: f64) -> Result<(), RobotsError> {
    require(
        field,
        value,
        value.is_finite() && value > 0.0,
        "must be finite and > 0",
    )
}

/// `value` is finite and `>= 0`.
pub(crate) fn non_negative(field: &str, value: f64) -> Result<(), RobotsError> {
    require(
        field,
        value,
        value.is_finite() && value >= 0.0,
        "must be finite and >= 0",
    )
}

/// `value` is finite.
pub(crate) fn finite(field: &str, value: f64) -> Result<(), RobotsError> {
    require(field, value, value.is_finite(), "must be finite")
}

/// `value` is a finite factor in `(0.5, 2)`: a multiplicative wheel correction or deviation.
pub(crate) fn factor(field: &str, value: f64) -> Result<(), RobotsError> {
    require(
        field,
        value,
        value.is_finite() && value > 0.5 && value < 2.0,
        "must be a finite factor in (0.5, 2)",
    )
}

/// `dt_s` is a time step: finite and `> 0` (else [`RobotsError::InvalidTimeStep`]).
pub(crate) fn time_step(dt_s: f64) -> Result<(), RobotsError> {
    if dt_s.is_finite() && dt_s > 0.0 {
        Ok(())
    } else {
        Err(RobotsError::InvalidTimeStep { dt_s })
    }
}

/// Every element `i` of each array `name` passes `check` as field `name[i]`.
pub(crate) fn each(
    arrays: &[(&str, &[f64; 3])],
    check: fn(&str, f64) -> Result<(), RobotsError>,
) -> Result<(), RobotsError> {
    for (name, values) in arrays {
        for (i, v) in values.iter().enumerate() {
            check(&format!("{name}[{i}]"), *v)?;
        }
    }
    Ok(())
}

fn require(field: &str, value: f64, ok: bool, requirement: &str) -> Result<(), RobotsError> {
    if ok {
        Ok(())
    } else {
        Err(RobotsError::invalid(field, format!("{requirement}, got {value}")))
    }
}
