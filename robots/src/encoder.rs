//! Wheel encoders: counts to wheel rotation to rim distance (Eq. 4.3-4.4).

use crate::RobotsError;
use crate::check;

/// Encoder on the motor shaft behind a gear drive (Eq. 4.3).
///
/// The thesis names `C_e` and `n` but gives no numbers; the defaults (512 counts per motor
/// revolution, 19:1 gearbox) are typical of small geared DC motors with a magnetic encoder.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderParams {
    /// Encoder resolution `C_e` [counts per motor revolution].
    pub counts_per_rev: u32,
    /// Gear ratio `n` [motor revolutions per wheel revolution].
    pub gear_ratio: f64,
}

impl Default for EncoderParams {
    fn default() -> Self {
        Self {
            counts_per_rev: 512,
            gear_ratio: 19.0,
        }
    }
}

impl EncoderParams {
    /// Checks `counts_per_rev > 0` and `gear_ratio` finite and positive.
    pub fn validate(&self) -> Result<(), RobotsError> {
        if self.counts_per_rev == 0 {
            return Err(RobotsError::invalid("counts_per_rev", "must be > 0"));
        }
        check::positive("gear_ratio", self.gear_ratio)
    }

    /// Encoder counts per wheel revolution, `n C_e`.
    pub fn counts_per_wheel_rev(&self) -> f64 {
        self.gear_ratio * f64::from(self.counts_per_rev)
    }

    /// Conversion factor `c_m = pi d / (n C_e)` [m per count] (Eq. 4.3).
    pub fn c_m(&self, wheel_diameter_m: f64) -> f64 {
        std::f64::consts::PI * wheel_diameter_m / self.counts_per_wheel_rev()
    }

    /// Wheel rotation \[rad\] per encoder count.
    pub fn wheel_rad_per_count(&self) -> f64 {
        std::f64::consts::TAU / self.counts_per_wheel_rev()
    }

    /// Wheel speed [rad/s] measured from a count increment over `dt_s` (what the 100 Hz loop feeds its PID).
    pub fn wheel_speed_rad_s(&self, delta_counts: i64, dt_s: f64) -> Result<f64, RobotsError> {
        check::time_step(dt_s)?;
        // Count increments are far below 2^53: exact.
        Ok(delta_counts as f64 * self.wheel_rad_per_count() / dt_s)
    }

    /// Rim distance \[m\] of `counts` on a wheel of diameter `d` (Eq. 4.4 integrated over a step).
    pub fn rim_distance_m(&self, counts: f64, wheel_diameter_m: f64) -> f64 {
        self.c_m(wheel_diameter_m) * counts
    }
}

/// A quadrature encoder on one wheel: turns the continuous wheel angle into integer counts.
///
/// The count is `floor(angle / rad_per_count)`, so the quantisation error of an increment is
/// below one count and does not accumulate.
#[derive(Debug, Clone, PartialEq)]
pub struct Encoder {
    rad_per_count: f64,
    last_count: i64,
}

impl Encoder {
    /// An encoder whose wheel is at `wheel_angle_rad` now.
    pub fn new(params: &EncoderParams, wheel_angle_rad: f64) -> Result<Self, RobotsError> {
        params.validate()?;
        let rad_per_count = params.wheel_rad_per_count();
        Ok(Self {
            rad_per_count,
            last_count: count_of(wheel_angle_rad, rad_per_count)?,
        })
    }

    /// Reads the encoder at the new wheel angle: the counts since the last read.
    ///
    /// Errors (the encoder unchanged): [`RobotsError::InvalidParameter`] for a non-finite
    /// angle or one whose count does not fit an `i64` step (beyond about 1e18 counts).
    pub fn read(&mut self, wheel_angle_rad: f64) -> Result<i64, RobotsError> {
        let c = count_of(wheel_angle_rad, self.rad_per_count)?;
        let delta = c - self.last_count;
        self.last_count = c;
        Ok(delta)
    }

    /// Total count since the wheel angle 0.
    pub fn total_count(&self) -> i64 {
        self.last_count
    }
}

/// Largest count an encoder holds: the difference of two counts then fits an `i64`.
const MAX_COUNT: f64 = 4.0e18;

/// The count at `angle_rad`; an error for a non-finite angle or one beyond [`MAX_COUNT`].
fn count_of(angle_rad: f64, rad_per_count: f64) -> Result<i64, RobotsError> {
    let counts = angle_rad / rad_per_count;
    if !counts.is_finite() || counts.abs() >= MAX_COUNT {
        return Err(RobotsError::invalid(
            "wheel_angle_rad",
            format!("must be finite and within {MAX_COUNT:e} counts, got {angle_rad} rad"),
        ));
    }
    Ok(counts.floor() as i64)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn c_m_is_eq_4_3() {
        let p = EncoderParams::default();
        let c_m = p.c_m(0.06);
        let expected = std::f64::consts::PI * 0.06 / (19.0 * 512.0);
        assert!((c_m - expected).abs() < 1e-18, "{c_m} vs {expected}");
    }

    #[test]
    fn counts_do_not_drift_over_many_reads() {
        let p = EncoderParams::default();
        let mut enc = Encoder::new(&p, 0.0).unwrap();
        let mut total = 0;
        let dtheta = 0.0123;
        for k in 1..=10_000 {
            total += enc.read(dtheta * f64::from(k)).unwrap();
        }
        let expected = (dtheta * 10_000.0 / p.wheel_rad_per_count()).floor() as i64;
        assert_eq!(total, expected);
        let backwards = enc.read(0.0).unwrap();
        for bad in [f64::NAN, f64::INFINITY, -f64::INFINITY, 1e30] {
            assert!(enc.read(bad).is_err(), "angle {bad} accepted");
        }
        assert_eq!(enc.read(0.0).unwrap(), 0, "a refused read changed the count");
        assert_eq!(backwards, -expected);
        assert!(
            Encoder::new(
                &EncoderParams {
                    counts_per_rev: 0,
                    gear_ratio: 19.0
                },
                0.0
            )
            .is_err()
        );
    }
}
