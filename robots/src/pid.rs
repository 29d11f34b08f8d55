//! Discrete PID controller with output saturation and anti-windup, used as the 100 Hz wheel-speed loop (Fig. 4.4).

use crate::RobotsError;
use crate::check;

/// Gains and limits of a [`Pid`].
///
/// Defaults: the wheel-speed loop of the default robot, input wheel speed error [rad/s], output
/// motor voltage \[V\]. The thesis shows the loop (Fig. 4.4, 4.5) but not its gains; these were
/// tuned on the [`crate::MotorParams`] default motor driving the default wheel and robot mass.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidGains {
    /// Proportional gain [output / error].
    pub kp: f64,
    /// Integral gain [output / (error s)].
    pub ki: f64,
    /// Derivative gain [output s / error], applied to the measurement (no derivative kick).
    pub kd: f64,
    /// Symmetric output saturation `|u| <= output_limit`.
    pub output_limit: f64,
    /// Symmetric bound on the integral term's contribution to the output, `|ki * integral| <= integral_limit`.
    pub integral_limit: f64,
}

impl Default for PidGains {
    fn default() -> Self {
        Self {
            kp: 0.8,
            ki: 12.0,
            kd: 0.0,
            output_limit: 12.0,
            integral_limit: 12.0,
        }
    }
}

impl PidGains {
    /// Checks gains are finite and non-negative and limits positive.
    pub fn validate(&self) -> Result<(), RobotsError> {
        for (name, v) in [("kp", self.kp), ("ki", self.ki), ("kd", self.kd)] {
            check::non_negative(name, v)?;
        }
        for (name, v) in [
            ("output_limit", self.output_limit),
            ("integral_limit", self.integral_limit),
        ] {
            check::positive(name, v)?;
        }
        Ok(())
    }
}

/// A discrete PID: `u = kp e + I + D`, clamped to `output_limit`.
///
/// The integral term `I` (stored in output units) is bounded by `integral_limit` and is frozen
/// while the output is saturated and the error would push it further (conditional integration),
/// so it does not wind up. The derivative acts on the measurement, so setpoint steps do not kick.
#[derive(Debug, Clone, PartialEq)]
pub struct Pid {
    gains: PidGains,
    integral: f64,
    prev_measurement: Option<f64>,
}

impl Pid {
    /// A controller at rest.
    pub fn new(gains: PidGains) -> Result<Self, RobotsError> {
        gains.validate()?;
        Ok(Self {
            gains,
            integral: 0.0,
            prev_measurement: None,
        })
    }

    /// The gains.
    pub fn gains(&self) -> &PidGains {
        &self.gains
    }

    /// The integral term's current contribution to the output.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Forgets the integral and the previous measurement.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.prev_measurement = None;
    }

    /// One control period of `dt_s`: the saturated output for this setpoint and measurement.
    pub fn update(&mut self, setpoint: f64, measurement: f64, dt_s: f64) -> Result<f64, RobotsError> {
        check::time_step(dt_s)?;
        if !(setpoint.is_finite() && measurement.is_finite()) {
            return Err(RobotsError::invalid(
                "measurement",
                format!("setpoint {setpoint} and measurement {measurement} must be finite"),
            ));
        }
        let g = &self.gains;
        let error = setpoint - measurement;
        let derivative = match self.prev_measurement {
            Some(prev) => -g.kd * (measurement - prev) / dt_s,
            None => 0.0,
        };
        self.prev_measurement = Some(measurement);
        let proportional = g.kp * error;
        let candidate = (self.integral + g.ki * error * dt_s).clamp(-g.integral_limit, g.integral_limit);
        let unsaturated = proportional + candidate + derivative;
        let winding_up = unsaturated.abs() > g.output_limit && unsaturated * error > 0.0;
        if !winding_up {
            self.integral = candidate;
        }
        Ok((proportional + self.integral + derivative).clamp(-g.output_limit, g.output_limit))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn gains() -> PidGains {
        PidGains {
            kp: 2.0,
            ki: 10.0,
            kd: 0.5,
            output_limit: 5.0,
            integral_limit: 3.0,
        }
    }

    #[test]
    fn output_is_p_plus_i_plus_d_on_measurement() {
        let mut pid = Pid::new(gains()).unwrap();
        let u1 = pid.update(1.0, 0.5, 0.01).unwrap();
        // kp e + ki e dt = 1.0 + 0.05; no derivative on the first call.
        assert!((u1 - 1.05).abs() < 1e-12, "u1 {u1}");
        let u2 = pid.update(1.0, 0.6, 0.01).unwrap();
        // P 0.8, I 0.05 + 0.04, D -0.5 * 0.1 / 0.01 = -5.
        let expected = 0.8 + 0.09 - 5.0;
        assert!((u2 - expected).abs() < 1e-12, "u2 {u2} vs {expected}");
    }

    #[test]
    fn integral_stops_growing_while_saturated() {
        let mut pid = Pid::new(gains()).unwrap();
        for _ in 0..1000 {
            let u = pid.update(10.0, 0.0, 0.01).unwrap();
            assert!(u <= 5.0 + 1e-12, "output {u} above limit");
        }
        // kp e = 20 saturates from the start, so the integral never accumulates.
        assert_eq!(pid.integral(), 0.0);
        // Small errors integrate up to the integral limit only.
        let mut pid = Pid::new(gains()).unwrap();
        for _ in 0..10_000 {
            pid.update(0.1, 0.0, 0.01).unwrap();
        }
        assert!(
            (pid.integral() - 3.0).abs() < 1e-12,
            "integral {}",
            pid.integral()
        );
    }

    #[test]
    fn rejects_bad_time_step_and_gains() {
        let mut pid = Pid::new(gains()).unwrap();
        assert!(matches!(
            pid.update(1.0, 0.0, 0.0),
            Err(RobotsError::InvalidTimeStep { .. })
        ));
        let bad = PidGains {
            output_limit: -1.0,
            ..gains()
        };
        assert!(Pid::new(bad).is_err());
    }
}
