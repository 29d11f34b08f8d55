//! X-quadrotor rotor model (thrust `k_f w^2`, yaw torque `k_m w^2`, first-order motor lag) and mixer.
//!
//! Not in the thesis (its UAV is a commercial drone); this is the standard X-quad. Body frame:
//! x forward, y left, z up (REP-103). Rotor `k` sits at `45 + 90 k` degrees from +x at distance
//! `arm_length_m`: 0 front-left, 1 rear-left, 2 rear-right, 3 front-right. Rotors 0 and 2 spin
//! clockwise seen from above (their drag pushes the body counter-clockwise, +z), 1 and 3
//! counter-clockwise.

use crate::RobotsError;
use crate::check;
use crate::units::GRAVITY_MPS2;
use nalgebra::{Matrix4, Vector3, Vector4};

/// Physical constants of a small (~1 kg) X-quadrotor.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuadrotorParams {
    /// Total mass \[kg\].
    pub mass_kg: f64,
    /// Diagonal of the body inertia `[J_xx, J_yy, J_zz]` [kg m^2].
    pub inertia_kg_m2: [f64; 3],
    /// Centre to rotor axis distance \[m\].
    pub arm_length_m: f64,
    /// Rotor thrust coefficient `k_f`: thrust = `k_f w^2` [N / (rad/s)^2].
    pub thrust_coefficient: f64,
    /// Rotor drag-torque coefficient `k_m`: reaction torque = `k_m w^2` [N m / (rad/s)^2].
    pub drag_torque_coefficient: f64,
    /// First-order lag of rotor speed behind its command \[s\].
    pub motor_time_constant_s: f64,
    /// Maximum rotor speed [rad/s] (minimum is 0: rotors only push).
    pub max_rotor_speed_rad_s: f64,
}

impl Default for QuadrotorParams {
    fn default() -> Self {
        Self {
            mass_kg: 1.0,
            inertia_kg_m2: [0.010, 0.010, 0.018],
            arm_length_m: 0.2,
            thrust_coefficient: 1.0e-5,
            drag_torque_coefficient: 1.6e-7,
            motor_time_constant_s: 0.02,
            max_rotor_speed_rad_s: 1000.0,
        }
    }
}

impl QuadrotorParams {
    /// Checks every constant is finite and positive.
    pub fn validate(&self) -> Result<(), RobotsError> {
        let checks = [
            ("mass_kg", self.mass_kg),
            ("inertia_kg_m2[0]", self.inertia_kg_m2[0]),
            ("inertia_kg_m2[1]", self.inertia_kg_m2[1]),
            ("inertia_kg_m2[2]", self.inertia_kg_m2[2]),
            ("arm_length_m", self.arm_length_m),
            ("thrust_coefficient", self.thrust_coefficient),
            ("drag_torque_coefficient", self.drag_torque_coefficient),
            ("motor_time_constant_s", self.motor_time_constant_s),
            ("max_rotor_speed_rad_s", self.max_rotor_speed_rad_s),
        ];
        for (name, v) in checks {
            check::positive(name, v)?;
        }
        if self.max_thrust_n() <= self.mass_kg * GRAVITY_MPS2 {
            return Err(RobotsError::invalid(
                "max_rotor_speed_rad_s",
                format!(
                    "maximum thrust {:.2} N cannot lift {:.2} N",
                    self.max_thrust_n(),
                    self.mass_kg * GRAVITY_MPS2
                ),
            ));
        }
        Ok(())
    }

    /// Total thrust with all rotors at full speed \[N\].
    pub fn max_thrust_n(&self) -> f64 {
        4.0 * self.thrust_coefficient * self.max_rotor_speed_rad_s.powi(2)
    }

    /// Rotor speed that holds the weight with four equal rotors [rad/s].
    pub fn hover_rotor_speed_rad_s(&self) -> f64 {
        (self.mass_kg * GRAVITY_MPS2 / (4.0 * self.thrust_coefficient)).sqrt()
    }

    /// Diagonal inertia as a vector.
    pub fn inertia(&self) -> Vector3<f64> {
        Vector3::from(self.inertia_kg_m2)
    }
}

/// The X-configuration mixer: rotor speeds squared <-> collective thrust and body torques.
///
/// `[T, tau_x, tau_y, tau_z] = A w^2` with
/// `A = [[k_f; 4], k_f h [1, 1, -1, -1], k_f h [-1, 1, 1, -1], k_m [1, -1, 1, -1]]`, `h = arm / sqrt 2`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mixer {
    a: Matrix4<f64>,
    a_inv: Matrix4<f64>,
    max_speed_sq: f64,
    half_diagonal_m: f64,
}

impl Mixer {
    /// The mixer of a validated quadrotor.
    pub fn new(params: &QuadrotorParams) -> Result<Self, RobotsError> {
        params.validate()?;
        let kf = params.thrust_coefficient;
        let km = params.drag_torque_coefficient;
        let h = params.arm_length_m / std::f64::consts::SQRT_2;
        #[rustfmt::skip]
        let a = Matrix4::new(
            kf, kf, kf, kf,
            kf * h, kf * h, -kf * h, -kf * h,
            -kf * h, kf * h, kf * h, -kf * h,
            km, -km, km, -km,
        );
        let a_inv = a
            .try_inverse()
            .ok_or(RobotsError::SingularGeometry { det: a.determinant() })?;
        Ok(Self {
            a,
            a_inv,
            max_speed_sq: params.max_rotor_speed_rad_s.powi(2),
            half_diagonal_m: h,
        })
    }

    /// Position of rotor `k` (0-based) in the body frame \[m\]; `None` for `k > 3`.
    pub fn rotor_position_m(&self, k: usize) -> Option<Vector3<f64>> {
        let h = self.half_diagonal_m;
        [[h, h], [-h, h], [-h, -h], [h, -h]]
            .get(k)
            .map(|p| Vector3::new(p[0], p[1], 0.0))
    }

    /// Sign of rotor `k`'s reaction torque about body +z (+1 for the clockwise rotors 0 and 2).
    pub fn rotor_yaw_sign(&self, k: usize) -> f64 {
        if k.is_multiple_of(2) { 1.0 } else { -1.0 }
    }

    /// `[T, tau_x, tau_y, tau_z]` from squared rotor speeds.
    pub fn wrench_from_speeds_sq(&self, speeds_sq: &Vector4<f64>) -> Vector4<f64> {
        self.a * speeds_sq
    }

    /// Collective thrust \[N\] and body torque [N m] from rotor speeds [rad/s].
    pub fn wrench_from_speeds(&self, speeds_rad_s: &Vector4<f64>) -> (f64, Vector3<f64>) {
        let w = self.wrench_from_speeds_sq(&speeds_rad_s.map(|s| s * s));
        (w[0], Vector3::new(w[1], w[2], w[3]))
    }

    /// Exact inverse: squared rotor speeds for a thrust and torque, or [`RobotsError::RotorSaturated`]
    /// if a rotor would need a negative or above-maximum speed.
    pub fn speeds_sq_from_wrench(
        &self,
        thrust_n: f64,
        torque_nm: &Vector3<f64>,
    ) -> Result<Vector4<f64>, RobotsError> {
        let sq = self.a_inv * Vector4::new(thrust_n, torque_nm.x, torque_nm.y, torque_nm.z);
        for (rotor, &omega_sq) in sq.iter().enumerate() {
            if !(omega_sq.is_finite() && (0.0..=self.max_speed_sq).contains(&omega_sq)) {
                return Err(RobotsError::RotorSaturated { rotor, omega_sq });
            }
        }
        Ok(sq)
    }

    /// Rotor speeds [rad/s] for a thrust and torque, saturating by priority: the thrust is clamped
    /// to what four rotors give, then the yaw torque is reduced, then roll and pitch torques are
    /// scaled down together, so attitude (and with it position) control is kept longest.
    pub fn speeds_from_wrench_saturated(&self, thrust_n: f64, torque_nm: &Vector3<f64>) -> Vector4<f64> {
        let max_thrust = 4.0 * self.a[(0, 0)] * self.max_speed_sq;
        let thrust = if thrust_n.is_finite() {
            thrust_n.clamp(0.0, max_thrust)
        } else {
            0.0
        };
        let torque = torque_nm.map(|t| if t.is_finite() { t } else { 0.0 });
        let base = self.a_inv * Vector4::new(thrust, 0.0, 0.0, 0.0);
        let roll_pitch = self.a_inv * Vector4::new(0.0, torque.x, torque.y, 0.0);
        let yaw = self.a_inv * Vector4::new(0.0, 0.0, 0.0, torque.z);
        let r = self.largest_feasible_scale(&base, &roll_pitch);
        let with_rp = base + roll_pitch * r;
        let s = if r >= 1.0 {
            self.largest_feasible_scale(&with_rp, &yaw)
        } else {
            0.0
        };
        (with_rp + yaw * s).map(|v| v.clamp(0.0, self.max_speed_sq).sqrt())
    }

    /// Largest `s` in `[0, 1]` with `0 <= base + s dir <= max` for every rotor (`base` feasible).
    fn largest_feasible_scale(&self, base: &Vector4<f64>, dir: &Vector4<f64>) -> f64 {
        let mut s: f64 = 1.0;
        for (b, d) in base.iter().zip(dir.iter()) {
            if *d > 0.0 {
                s = s.min((self.max_speed_sq - b) / d);
            } else if *d < 0.0 {
                s = s.min(-b / d);
            }
        }
        s.max(0.0)
    }
}

/// First-order lag of the four rotor speeds behind their commands, `tau dw/dt = w_cmd - w`.
#[derive(Debug, Clone, PartialEq)]
pub struct RotorLag {
    speeds_rad_s: Vector4<f64>,
    time_constant_s: f64,
    max_speed_rad_s: f64,
}

impl RotorLag {
    /// Rotors spinning at `speeds_rad_s` now.
    pub fn new(params: &QuadrotorParams, speeds_rad_s: Vector4<f64>) -> Result<Self, RobotsError> {
        params.validate()?;
        Ok(Self {
            speeds_rad_s,
            time_constant_s: params.motor_time_constant_s,
            max_speed_rad_s: params.max_rotor_speed_rad_s,
        })
    }

    /// Current rotor speeds [rad/s].
    pub fn speeds_rad_s(&self) -> &Vector4<f64> {
        &self.speeds_rad_s
    }

    /// Advances `dt_s` towards the command (clamped to `[0, max]`), exactly for a held command.
    pub fn step(&mut self, command_rad_s: &Vector4<f64>, dt_s: f64) -> Result<&Vector4<f64>, RobotsError> {
        check::time_step(dt_s)?;
        let blend = 1.0 - (-dt_s / self.time_constant_s).exp();
        for (w, c) in self.speeds_rad_s.iter_mut().zip(command_rad_s.iter()) {
            let target = if c.is_finite() {
                c.clamp(0.0, self.max_speed_rad_s)
            } else {
                *w
            };
            *w += (target - *w) * blend;
        }
        Ok(&self.speeds_rad_s)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn mixer_round_trips_thrust_and_torque() {
        let p = QuadrotorParams::default();
        let mixer = Mixer::new(&p).unwrap();
        let torque = Vector3::new(0.05, -0.03, 0.01);
        let sq = mixer.speeds_sq_from_wrench(12.0, &torque).unwrap();
        let w = mixer.wrench_from_speeds_sq(&sq);
        let expected = Vector4::new(12.0, torque.x, torque.y, torque.z);
        assert!((w - expected).norm() < 1e-12, "{w} vs {expected}");
        let hover = Vector4::repeat(p.hover_rotor_speed_rad_s());
        let (t, tau) = mixer.wrench_from_speeds(&hover);
        assert!((t - p.mass_kg * GRAVITY_MPS2).abs() < 1e-9, "hover thrust {t}");
        assert!(tau.norm() < 1e-12);
    }

    #[test]
    fn mixer_signs_follow_the_x_layout() {
        let mixer = Mixer::new(&QuadrotorParams::default()).unwrap();
        let base = Vector4::repeat(400.0);
        let torque_with = |k: &[usize]| {
            let mut s = base;
            for &i in k {
                s[i] += 50.0;
            }
            mixer.wrench_from_speeds(&s).1
        };
        // Left rotors (0, 1) faster: roll right side down, +x torque.
        assert!(torque_with(&[0, 1]).x > 0.0);
        // Front rotors (0, 3) faster: nose up, -y torque.
        assert!(torque_with(&[0, 3]).y < 0.0);
        // Clockwise rotors (0, 2) faster: body yaws counter-clockwise, +z torque.
        let t = torque_with(&[0, 2]);
        assert!(t.z > 0.0 && t.x.abs() < 1e-12 && t.y.abs() < 1e-12, "{t}");
        // Rotor positions agree with the roll/pitch rows: tau = p x (0, 0, f).
        let f = 1.0;
        let p0 = mixer.rotor_position_m(0).unwrap();
        let tau0 = p0.cross(&Vector3::new(0.0, 0.0, f));
        let sq = Vector4::new(f / QuadrotorParams::default().thrust_coefficient, 0.0, 0.0, 0.0);
        let w = mixer.wrench_from_speeds_sq(&sq);
        assert!((w[1] - tau0.x).abs() < 1e-12 && (w[2] - tau0.y).abs() < 1e-12);
        assert_eq!(mixer.rotor_yaw_sign(0), 1.0);
        assert_eq!(mixer.rotor_yaw_sign(1), -1.0);
    }

    #[test]
    fn saturated_mixer_keeps_thrust_and_roll_and_gives_up_yaw_first() {
        let p = QuadrotorParams::default();
        let mixer = Mixer::new(&p).unwrap();
        let torque = Vector3::new(0.2, 0.0, 0.5);
        assert!(matches!(
            mixer.speeds_sq_from_wrench(10.0, &torque),
            Err(RobotsError::RotorSaturated { .. })
        ));
        let speeds = mixer.speeds_from_wrench_saturated(10.0, &torque);
        let (t, tau) = mixer.wrench_from_speeds(&speeds);
        assert!((t - 10.0).abs() < 1e-9, "thrust {t}");
        assert!((tau.x - 0.2).abs() < 1e-9, "roll torque {}", tau.x);
        assert!(tau.z > 0.0 && tau.z < 0.5, "yaw torque {}", tau.z);
        assert!(
            speeds
                .iter()
                .all(|s| *s >= 0.0 && *s <= p.max_rotor_speed_rad_s + 1e-9)
        );
    }

    #[test]
    fn rotor_lag_reaches_63_percent_after_one_time_constant() {
        let p = QuadrotorParams::default();
        let mut lag = RotorLag::new(&p, Vector4::zeros()).unwrap();
        let tau = p.motor_time_constant_s;
        for _ in 0..10 {
            lag.step(&Vector4::repeat(500.0), tau / 10.0).unwrap();
        }
        let expected = 500.0 * (1.0 - (-1.0f64).exp());
        let got = lag.speeds_rad_s()[0];
        assert!((got - expected).abs() < 1e-9, "{got} vs {expected}");
        assert!(lag.step(&Vector4::zeros(), 0.0).is_err());
    }

    #[test]
    fn rejects_a_quadrotor_that_cannot_lift_itself() {
        let p = QuadrotorParams {
            max_rotor_speed_rad_s: 400.0,
            ..QuadrotorParams::default()
        };
        assert!(matches!(p.validate(), Err(RobotsError::InvalidParameter { .. })));
    }
}
