//! Brushed DC motor behind a gearbox: voltage and wheel speed to wheel torque.

use crate::RobotsError;
use crate::check;

/// Brushed DC motor constants, on the motor side of the gearbox.
///
/// The thesis does not model its motors; the defaults are a 12 V, ~6 W geared motor of the size
/// used on small omni robots (no-load speed 600 rad/s at the motor, 31.6 rad/s = 0.95 m/s at a
/// 30 mm wheel with the default 19:1 gear; stall torque 0.12 N m at the motor).
///
/// In SI units `k_t` \[N m/A\] and `k_e` \[V s/rad\] of a DC motor are the same constant (the
/// electrical power `k_e omega i` is the mechanical `k_t i omega`); the defaults are equal.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorParams {
    /// Torque constant `k_t` [N m / A].
    pub torque_constant_nm_per_a: f64,
    /// Back-EMF constant `k_e` [V s / rad].
    pub back_emf_v_s_per_rad: f64,
    /// Armature resistance `R` \[ohm\].
    pub resistance_ohm: f64,
    /// Armature inductance `L_a` \[H\]; 0 means the current follows the voltage instantly.
    pub inductance_h: f64,
    /// Rotor inertia [kg m^2] (motor side; reflected to the wheel it is multiplied by `n^2`).
    pub rotor_inertia_kg_m2: f64,
    /// Viscous friction of the motor and gearbox [N m s / rad] (motor side).
    pub viscous_friction_nm_s_per_rad: f64,
    /// Supply voltage; commands are clamped to `[-max_voltage_v, max_voltage_v]`.
    pub max_voltage_v: f64,
}

impl Default for MotorParams {
    fn default() -> Self {
        Self {
            torque_constant_nm_per_a: 0.02,
            back_emf_v_s_per_rad: 0.02,
            resistance_ohm: 2.0,
            inductance_h: 0.5e-3,
            rotor_inertia_kg_m2: 1.0e-6,
            viscous_friction_nm_s_per_rad: 1.0e-6,
            max_voltage_v: 12.0,
        }
    }
}

impl MotorParams {
    /// Checks all constants are finite, the resistance, constants and voltage positive, the rest non-negative.
    pub fn validate(&self) -> Result<(), RobotsError> {
        for (name, v) in [
            ("torque_constant_nm_per_a", self.torque_constant_nm_per_a),
            ("back_emf_v_s_per_rad", self.back_emf_v_s_per_rad),
            ("resistance_ohm", self.resistance_ohm),
            ("max_voltage_v", self.max_voltage_v),
        ] {
            check::positive(name, v)?;
        }
        for (name, v) in [
            ("inductance_h", self.inductance_h),
            ("rotor_inertia_kg_m2", self.rotor_inertia_kg_m2),
            (
                "viscous_friction_nm_s_per_rad",
                self.viscous_friction_nm_s_per_rad,
            ),
        ] {
            check::non_negative(name, v)?;
        }
        Ok(())
    }
}

/// One geared DC motor driving one wheel; speeds and torques are on the *wheel* side.
///
/// Armature: `L di/dt = V - R i - k_e n omega_w`; wheel torque `n (k_t i - b n omega_w)` (lossless
/// gear). The simulator integrates the wheel spin with the inertia of the wheel plus
/// [`DcMotor::reflected_inertia_kg_m2`].
#[derive(Debug, Clone, PartialEq)]
pub struct DcMotor {
    params: MotorParams,
    gear_ratio: f64,
    current_a: f64,
}

impl DcMotor {
    /// A motor at rest behind a `gear_ratio` gearbox (use [`crate::EncoderParams::gear_ratio`]).
    pub fn new(params: MotorParams, gear_ratio: f64) -> Result<Self, RobotsError> {
        params.validate()?;
        check::positive("gear_ratio", gear_ratio)?;
        Ok(Self {
            params,
            gear_ratio,
            current_a: 0.0,
        })
    }

    /// The constants.
    pub fn params(&self) -> &MotorParams {
        &self.params
    }

    /// Armature current \[A\].
    pub fn current_a(&self) -> f64 {
        self.current_a
    }

    /// Rotor inertia seen at the wheel, `n^2 J_rotor` [kg m^2].
    pub fn reflected_inertia_kg_m2(&self) -> f64 {
        self.gear_ratio * self.gear_ratio * self.params.rotor_inertia_kg_m2
    }

    fn steady_current_a(&self, voltage_v: f64, wheel_speed_rad_s: f64) -> f64 {
        let v = voltage_v.clamp(-self.params.max_voltage_v, self.params.max_voltage_v);
        let emf = self.params.back_emf_v_s_per_rad * self.gear_ratio * wheel_speed_rad_s;
        (v - emf) / self.params.resistance_ohm
    }

    fn wheel_torque_from_current(&self, current_a: f64, wheel_speed_rad_s: f64) -> f64 {
        let n = self.gear_ratio;
        n * (self.params.torque_constant_nm_per_a * current_a
            - self.params.viscous_friction_nm_s_per_rad * n * wheel_speed_rad_s)
    }

    /// Quasi-static wheel torque [N m] at this voltage (clamped to the supply) and wheel speed:
    /// the current settled to `(V - k_e n omega_w) / R`, inductance ignored.
    pub fn torque_nm(&self, voltage_v: f64, wheel_speed_rad_s: f64) -> f64 {
        self.wheel_torque_from_current(
            self.steady_current_a(voltage_v, wheel_speed_rad_s),
            wheel_speed_rad_s,
        )
    }

    /// Advances the armature current over `dt_s` with voltage and wheel speed held (exact
    /// exponential, stable for any step) and returns the mean wheel torque over the step [N m].
    pub fn step(&mut self, voltage_v: f64, wheel_speed_rad_s: f64, dt_s: f64) -> Result<f64, RobotsError> {
        check::time_step(dt_s)?;
        if !(voltage_v.is_finite() && wheel_speed_rad_s.is_finite()) {
            return Err(RobotsError::invalid(
                "voltage_v",
                format!("voltage {voltage_v} and speed {wheel_speed_rad_s} must be finite"),
            ));
        }
        let i_ss = self.steady_current_a(voltage_v, wheel_speed_rad_s);
        let mean_current = if self.params.inductance_h > 0.0 {
            let k = self.params.resistance_ohm * dt_s / self.params.inductance_h;
            let decay = (-k).exp();
            let mean = i_ss + (self.current_a - i_ss) * (1.0 - decay) / k;
            self.current_a = i_ss + (self.current_a - i_ss) * decay;
            mean
        } else {
            self.current_a = i_ss;
            i_ss
        };
        Ok(self.wheel_torque_from_current(mean_current, wheel_speed_rad_s))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn stall_and_no_load_match_the_motor_constants() {
        let p = MotorParams::default();
        let n = 19.0;
        let motor = DcMotor::new(p.clone(), n).unwrap();
        let stall = motor.torque_nm(12.0, 0.0);
        let expected = n * p.torque_constant_nm_per_a * 12.0 / p.resistance_ohm;
        assert!((stall - expected).abs() < 1e-12, "stall {stall} vs {expected}");
        // Voltage is clamped to the supply.
        assert_eq!(motor.torque_nm(30.0, 0.0), stall);
        // No-load wheel speed: torque zero where k_t (V - k_e n w)/R = b n w.
        let b = p.viscous_friction_nm_s_per_rad;
        let kt = p.torque_constant_nm_per_a;
        let w0 = kt * 12.0 / p.resistance_ohm / (n * (kt * p.back_emf_v_s_per_rad / p.resistance_ohm + b));
        assert!(
            motor.torque_nm(12.0, w0).abs() < 1e-12,
            "torque at no-load speed {w0}"
        );
        assert!((w0 - 31.5).abs() < 0.1, "no-load wheel speed {w0}");
    }

    #[test]
    fn current_rises_with_the_electrical_time_constant() {
        let p = MotorParams::default();
        let tau = p.inductance_h / p.resistance_ohm;
        let mut motor = DcMotor::new(p.clone(), 19.0).unwrap();
        motor.step(6.0, 0.0, tau).unwrap();
        let expected = 6.0 / p.resistance_ohm * (1.0 - (-1.0f64).exp());
        assert!(
            (motor.current_a() - expected).abs() < 1e-12,
            "{} vs {expected}",
            motor.current_a()
        );
        // Many small steps give the same current as one big one (exact discretisation).
        let mut fine = DcMotor::new(p, 19.0).unwrap();
        for _ in 0..100 {
            fine.step(6.0, 0.0, tau / 100.0).unwrap();
        }
        assert!((fine.current_a() - expected).abs() < 1e-12);
        assert!(motor.step(1.0, 0.0, -1.0).is_err());
    }
}
