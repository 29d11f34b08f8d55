//! The constants and conversions every crate of the workspace shares: gravity, nanoseconds per
//! second, and the one angle wrap.

use std::f64::consts::PI;

/// Gravity as the simulation uses it, m/s² (9.81, the thesis' and Rapier's examples' value;
/// standard gravity is 9.80665).
pub const GRAVITY_MPS2: f64 = 9.81;

/// Nanoseconds per second: simulated time is kept in integer nanoseconds (`t_ns: i64`).
pub const NS_PER_S: i64 = 1_000_000_000;

/// Seconds to integer nanoseconds, rounded to the nearest.
#[inline]
pub fn ns_from_s(t_s: f64) -> i64 {
    (t_s * NS_PER_S as f64).round() as i64
}

/// Integer nanoseconds to seconds.
#[inline]
pub fn s_from_ns(t_ns: i64) -> f64 {
    t_ns as f64 / NS_PER_S as f64
}

/// Wraps an angle to (-π, π], rad. Exact for an angle already in range; a non-finite input
/// gives NaN.
pub fn wrap_angle(angle_rad: f64) -> f64 {
    let two_pi = 2.0 * PI;
    let wrapped = angle_rad - two_pi * ((angle_rad - PI) / two_pi).ceil();
    // Guard the open end against rounding (e.g. -pi + tiny turning into exactly -pi).
    if wrapped <= -PI { wrapped + two_pi } else { wrapped }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_maps_into_the_half_open_interval_and_keeps_angles_in_range() {
        for (a, want) in [
            (0.0, 0.0),
            (PI, PI),
            (-PI, PI),
            (3.0 * PI, PI),
            (-0.5, -0.5),
            (7.0, 7.0 - 2.0 * PI),
        ] {
            let got = wrap_angle(a);
            assert!((got - want).abs() < 1e-12, "wrap_angle({a}) = {got}, want {want}");
        }
        for a in [0.1, -3.0, 1.0e-300, PI, -PI + 1e-15] {
            assert_eq!(
                wrap_angle(a).to_bits(),
                a.to_bits(),
                "{a} is in range and must come back exactly"
            );
        }
        assert!(wrap_angle(f64::NAN).is_nan() && wrap_angle(f64::INFINITY).is_nan());
    }
}
