//! Validation of the reference paths ([`robots::PathSpec`]) that robots and the quadrotor follow.

use robots::PathSpec;

use crate::check::{self, Check};
use crate::field_path::FieldPath;

/// Largest |coordinate| of any position in a world \[m\]. Rapier computes in `f32`, whose
/// spacing at 1 km is 0.06 mm; far beyond it the contacts and the sensors lose their precision
/// (and at 1e308 the run's arithmetic overflows).
pub const MAX_EXTENT_M: f64 = 1000.0;
/// Fastest speed a path may ask for \[m/s\] (the robots' motors reach about 1 m/s, a small
/// quadrotor tens).
pub const MAX_PATH_SPEED_MPS: f64 = 100.0;
/// Largest |heading| or |yaw| a world may give \[rad\] (angles are wrapped; this only keeps the
/// wrapping exact).
pub const MAX_ANGLE_RAD: f64 = 1000.0;
/// Largest |heading rate| of a path \[rad/s\].
pub const MAX_YAW_RATE_RAD_S: f64 = 100.0;
/// Smallest circle radius or swipe side \[m\]: below it a path turns faster than any body can
/// follow, and at the subnormal end its angular rate overflows.
pub const MIN_PATH_SIZE_M: f64 = 1e-3;

/// `value` must lie in `[-MAX_EXTENT_M, MAX_EXTENT_M]`.
pub(crate) fn within_extent(path: &FieldPath, value: f64) -> Check {
    check::in_closed(path, value, -MAX_EXTENT_M, MAX_EXTENT_M)
}

/// An angle must lie in `[-MAX_ANGLE_RAD, MAX_ANGLE_RAD]`.
pub(crate) fn angle(path: &FieldPath, value: f64) -> Check {
    check::in_closed(path, value, -MAX_ANGLE_RAD, MAX_ANGLE_RAD)
}

fn point(path: &FieldPath, p: &[f64; 3]) -> Check {
    p.iter()
        .enumerate()
        .try_for_each(|(i, &c)| within_extent(&path.index(i), c))
}

/// The sizes the `robots` crate accepts but a run cannot: positions beyond [`MAX_EXTENT_M`],
/// speeds beyond [`MAX_PATH_SPEED_MPS`], angles and rates beyond their limits, circles and
/// squares smaller than [`MIN_PATH_SIZE_M`].
fn validate_sizes(path: &FieldPath, spec: &PathSpec) -> Check {
    let speed = |v: f64| check::in_closed(&path.key("speed_mps"), v, 0.0, MAX_PATH_SPEED_MPS);
    let turning = |heading_rad: f64, yaw_rate_rad_s: f64| -> Check {
        angle(&path.key("heading_rad"), heading_rad)?;
        check::in_closed(
            &path.key("yaw_rate_rad_s"),
            yaw_rate_rad_s,
            -MAX_YAW_RATE_RAD_S,
            MAX_YAW_RATE_RAD_S,
        )
    };
    match spec {
        PathSpec::Hold {
            position,
            heading_rad,
        } => {
            point(&path.key("position"), position)?;
            angle(&path.key("heading_rad"), *heading_rad)
        }
        PathSpec::Line {
            start,
            end,
            speed_mps,
            heading_rad,
            yaw_rate_rad_s,
            ..
        } => {
            point(&path.key("start"), start)?;
            if let Some(end) = end {
                point(&path.key("end"), end)?;
            }
            speed(*speed_mps)?;
            turning(*heading_rad, *yaw_rate_rad_s)
        }
        PathSpec::Circle {
            center,
            radius_m,
            speed_mps,
            start_angle_rad,
            heading_rad,
            yaw_rate_rad_s,
            ..
        } => {
            point(&path.key("center"), center)?;
            check::in_closed(&path.key("radius_m"), *radius_m, MIN_PATH_SIZE_M, MAX_EXTENT_M)?;
            speed(*speed_mps)?;
            angle(&path.key("start_angle_rad"), *start_angle_rad)?;
            turning(*heading_rad, *yaw_rate_rad_s)
        }
        PathSpec::SquareSwipe {
            corner,
            side_m,
            speed_mps,
            heading_rad,
            yaw_rate_rad_s,
            ..
        } => {
            point(&path.key("corner"), corner)?;
            check::in_closed(&path.key("side_m"), *side_m, MIN_PATH_SIZE_M, MAX_EXTENT_M)?;
            speed(*speed_mps)?;
            turning(*heading_rad, *yaw_rate_rad_s)
        }
        PathSpec::Waypoints {
            points,
            speed_mps,
            heading_rad,
            yaw_rate_rad_s,
            ..
        } => {
            let at = path.key("points");
            points
                .iter()
                .enumerate()
                .try_for_each(|(i, p)| point(&at.index(i), p))?;
            speed(*speed_mps)?;
            turning(*heading_rad, *yaw_rate_rad_s)
        }
    }
}

/// Checks a path's values and that a finite path ends within the world's `duration_s`.
pub(crate) fn validate_path(path: &FieldPath, spec: &PathSpec, duration_s: f64) -> Check {
    spec.validate().map_err(|e| check::from_robots(path, e))?;
    validate_sizes(path, spec)?;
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
