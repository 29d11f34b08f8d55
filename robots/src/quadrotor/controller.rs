//! Cascaded quadrotor controller: position -> velocity -> attitude -> body rates -> rotor speeds.

use super::model::{Mixer, QuadrotorParams};
use crate::check;
use crate::units::GRAVITY_MPS2;
use crate::{PathSample, RobotsError};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3, Vector4};

/// Gains and limits of the [`QuadrotorController`] cascade. Triples are `[x, y, z]` for the
/// translational loops and `[roll, pitch, yaw]` for the rotational ones.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuadrotorGains {
    /// Position error to velocity command [1/s].
    pub position_kp_per_s: [f64; 3],
    /// Velocity error to acceleration command [1/s].
    pub velocity_kp_per_s: [f64; 3],
    /// Integral of velocity error to acceleration command [1/s^2].
    pub velocity_ki_per_s2: [f64; 3],
    /// Bound on the integral acceleration term, per axis [m/s^2].
    pub velocity_integral_limit_mps2: f64,
    /// Attitude error to body-rate command [1/s].
    pub attitude_kp_per_s: [f64; 3],
    /// Body-rate error to angular acceleration command [1/s].
    pub rate_kp_per_s: [f64; 3],
    /// Horizontal speed limit of the velocity command [m/s].
    pub max_horizontal_speed_mps: f64,
    /// Vertical speed limit of the velocity command [m/s].
    pub max_vertical_speed_mps: f64,
    /// Maximum tilt of the thrust axis from vertical \[rad\].
    pub max_tilt_rad: f64,
    /// Bound on each body-rate command [rad/s].
    pub max_body_rate_rad_s: f64,
}

impl Default for QuadrotorGains {
    fn default() -> Self {
        Self {
            position_kp_per_s: [1.2, 1.2, 1.5],
            velocity_kp_per_s: [3.0, 3.0, 4.0],
            velocity_ki_per_s2: [0.5, 0.5, 1.0],
            velocity_integral_limit_mps2: 2.0,
            attitude_kp_per_s: [6.0, 6.0, 3.0],
            rate_kp_per_s: [20.0, 20.0, 8.0],
            max_horizontal_speed_mps: 2.0,
            max_vertical_speed_mps: 1.0,
            max_tilt_rad: 0.5,
            max_body_rate_rad_s: 4.0,
        }
    }
}

impl QuadrotorGains {
    /// Checks gains are finite and non-negative (proportional gains and limits positive).
    pub fn validate(&self) -> Result<(), RobotsError> {
        let triples = [
            ("position_kp_per_s", self.position_kp_per_s, true),
            ("velocity_kp_per_s", self.velocity_kp_per_s, true),
            ("velocity_ki_per_s2", self.velocity_ki_per_s2, false),
            ("attitude_kp_per_s", self.attitude_kp_per_s, true),
            ("rate_kp_per_s", self.rate_kp_per_s, true),
        ];
        for (name, t, strictly) in triples {
            check::each(
                &[(name, &t)],
                if strictly {
                    check::positive
                } else {
                    check::non_negative
                },
            )?;
        }
        let limits = [
            ("velocity_integral_limit_mps2", self.velocity_integral_limit_mps2),
            ("max_horizontal_speed_mps", self.max_horizontal_speed_mps),
            ("max_vertical_speed_mps", self.max_vertical_speed_mps),
            ("max_body_rate_rad_s", self.max_body_rate_rad_s),
        ];
        for (name, v) in limits {
            check::positive(name, v)?;
        }
        if !(self.max_tilt_rad.is_finite() && self.max_tilt_rad > 0.0 && self.max_tilt_rad < 1.4) {
            return Err(RobotsError::invalid(
                "max_tilt_rad",
                format!("must be in (0, 1.4) rad, got {}", self.max_tilt_rad),
            ));
        }
        Ok(())
    }
}

/// What the controller knows of the vehicle. Position and velocity may be the MRL estimate or
/// the truth; attitude and body rates are what an on-board IMU/attitude filter gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrotorState {
    /// Position in the world frame \[m\].
    pub position_m: Vector3<f64>,
    /// Velocity in the world frame [m/s].
    pub velocity_mps: Vector3<f64>,
    /// Attitude, `world_from_body`.
    pub attitude: UnitQuaternion<f64>,
    /// Body angular rates [rad/s].
    pub body_rate_rad_s: Vector3<f64>,
}

impl QuadrotorState {
    /// At rest, level, at `position_m`.
    pub fn at_rest(position_m: Vector3<f64>) -> Self {
        Self {
            position_m,
            velocity_mps: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            body_rate_rad_s: Vector3::zeros(),
        }
    }
}

/// Desired motion: position with velocity and acceleration feed-forward, yaw and yaw rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrotorSetpoint {
    /// Desired position \[m\].
    pub position_m: Vector3<f64>,
    /// Velocity feed-forward [m/s].
    pub velocity_mps: Vector3<f64>,
    /// Acceleration feed-forward [m/s^2].
    pub acceleration_mps2: Vector3<f64>,
    /// Desired yaw \[rad\].
    pub yaw_rad: f64,
    /// Yaw-rate feed-forward [rad/s].
    pub yaw_rate_rad_s: f64,
}

impl QuadrotorSetpoint {
    /// Hold a position with a yaw.
    pub fn hold(position_m: Vector3<f64>, yaw_rad: f64) -> Self {
        Self {
            position_m,
            velocity_mps: Vector3::zeros(),
            acceleration_mps2: Vector3::zeros(),
            yaw_rad,
            yaw_rate_rad_s: 0.0,
        }
    }
}

impl From<&PathSample> for QuadrotorSetpoint {
    fn from(s: &PathSample) -> Self {
        Self {
            position_m: s.position,
            velocity_mps: s.velocity,
            acceleration_mps2: s.acceleration,
            yaw_rad: s.heading_rad,
            yaw_rate_rad_s: s.yaw_rate_rad_s,
        }
    }
}

/// Everything one controller step computed, outermost to innermost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrotorCommand {
    /// Velocity command of the position loop [m/s].
    pub velocity_setpoint_mps: Vector3<f64>,
    /// Acceleration command of the velocity loop [m/s^2] (after the tilt limit).
    pub acceleration_setpoint_mps2: Vector3<f64>,
    /// Desired attitude, `world_from_body`.
    pub attitude_setpoint: UnitQuaternion<f64>,
    /// Body-rate command [rad/s].
    pub body_rate_setpoint_rad_s: Vector3<f64>,
    /// Collective thrust \[N\].
    pub thrust_n: f64,
    /// Body torque [N m].
    pub torque_nm: Vector3<f64>,
    /// Rotor speed commands [rad/s] (after mixer saturation).
    pub rotor_speeds_rad_s: Vector4<f64>,
}

/// The cascade: position P (+ velocity feed-forward) -> velocity PI (+ acceleration feed-forward)
/// -> thrust vector and attitude (tilt limited, yaw from the setpoint) -> attitude P on the
/// quaternion error -> body-rate P with gyroscopic compensation -> [`Mixer`] with priority saturation.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadrotorController {
    params: QuadrotorParams,
    gains: QuadrotorGains,
    mixer: Mixer,
    velocity_integral_mps2: Vector3<f64>,
}

impl QuadrotorController {
    /// A controller with an empty integrator.
    pub fn new(params: QuadrotorParams, gains: QuadrotorGains) -> Result<Self, RobotsError> {
        gains.validate()?;
        let mixer = Mixer::new(&params)?;
        Ok(Self {
            params,
            gains,
            mixer,
            velocity_integral_mps2: Vector3::zeros(),
        })
    }

    /// The mixer (shared with the simulator's rotor model).
    pub fn mixer(&self) -> &Mixer {
        &self.mixer
    }

    /// The gains.
    pub fn gains(&self) -> &QuadrotorGains {
        &self.gains
    }

    /// Empties the velocity integrator.
    pub fn reset(&mut self) {
        self.velocity_integral_mps2 = Vector3::zeros();
    }

    /// Position loop: velocity command, feed-forward included, limited horizontally and vertically.
    pub fn velocity_setpoint(&self, state: &QuadrotorState, setpoint: &QuadrotorSetpoint) -> Vector3<f64> {
        let kp = Vector3::from(self.gains.position_kp_per_s);
        let mut v = setpoint.velocity_mps + kp.component_mul(&(setpoint.position_m - state.position_m));
        let h = v.xy().norm();
        if h > self.gains.max_horizontal_speed_mps {
            let k = self.gains.max_horizontal_speed_mps / h;
            v.x *= k;
            v.y *= k;
        }
        v.z = v.z.clamp(
            -self.gains.max_vertical_speed_mps,
            self.gains.max_vertical_speed_mps,
        );
        v
    }

    /// Velocity loop: acceleration command (PI plus feed-forward); advances the integrator.
    pub fn acceleration_setpoint(
        &mut self,
        state: &QuadrotorState,
        velocity_setpoint_mps: &Vector3<f64>,
        acceleration_ff_mps2: &Vector3<f64>,
        dt_s: f64,
    ) -> Vector3<f64> {
        let error = velocity_setpoint_mps - state.velocity_mps;
        let ki = Vector3::from(self.gains.velocity_ki_per_s2);
        let lim = self.gains.velocity_integral_limit_mps2;
        self.velocity_integral_mps2 =
            (self.velocity_integral_mps2 + ki.component_mul(&error) * dt_s).map(|v| v.clamp(-lim, lim));
        let kv = Vector3::from(self.gains.velocity_kp_per_s);
        acceleration_ff_mps2 + kv.component_mul(&error) + self.velocity_integral_mps2
    }

    /// Thrust vector to attitude: returns the tilt-limited acceleration command, the desired
    /// attitude (body z along the thrust, heading `yaw_rad`) and the collective thrust, which is
    /// the desired force projected on the *current* body z axis.
    pub fn attitude_and_thrust(
        &self,
        acceleration_mps2: &Vector3<f64>,
        yaw_rad: f64,
        attitude: &UnitQuaternion<f64>,
    ) -> (Vector3<f64>, UnitQuaternion<f64>, f64) {
        let g = GRAVITY_MPS2;
        let mut f = acceleration_mps2 + Vector3::new(0.0, 0.0, g);
        f.z = f.z.max(0.2 * g);
        let max_h = f.z * self.gains.max_tilt_rad.tan();
        let h = f.xy().norm();
        if h > max_h {
            let k = max_h / h;
            f.x *= k;
            f.y *= k;
        }
        let limited_acc = f - Vector3::new(0.0, 0.0, g);
        let b3 = f.normalize();
        let heading = Vector3::new(yaw_rad.cos(), yaw_rad.sin(), 0.0);
        // The tilt is below 80 degrees, so b3 x heading never vanishes.
        let b2 = b3.cross(&heading).normalize();
        let b1 = b2.cross(&b3);
        let r_d = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[b1, b2, b3]));
        let desired = UnitQuaternion::from_rotation_matrix(&r_d);
        let body_z = attitude * Vector3::z();
        let thrust = (self.params.mass_kg * f.dot(&body_z)).max(0.0);
        (limited_acc, desired, thrust)
    }

    /// Attitude loop: body-rate command from the quaternion error (shortest way round), plus the
    /// yaw-rate feed-forward about world z, each component limited.
    pub fn body_rate_setpoint(
        &self,
        attitude: &UnitQuaternion<f64>,
        desired: &UnitQuaternion<f64>,
        yaw_rate_rad_s: f64,
    ) -> Vector3<f64> {
        let q_e = attitude.inverse() * desired;
        let sign = if q_e.w < 0.0 { -1.0 } else { 1.0 };
        let error = q_e.imag() * (2.0 * sign);
        let kp = Vector3::from(self.gains.attitude_kp_per_s);
        let ff = attitude.inverse() * Vector3::new(0.0, 0.0, yaw_rate_rad_s);
        let lim = self.gains.max_body_rate_rad_s;
        (kp.component_mul(&error) + ff).map(|v| v.clamp(-lim, lim))
    }

    /// Rate loop: torque `J K (w_d - w) + w x J w`.
    pub fn torque(&self, body_rate_rad_s: &Vector3<f64>, setpoint_rad_s: &Vector3<f64>) -> Vector3<f64> {
        let j = self.params.inertia();
        let kp = Vector3::from(self.gains.rate_kp_per_s);
        let alpha = kp.component_mul(&(setpoint_rad_s - body_rate_rad_s));
        j.component_mul(&alpha) + body_rate_rad_s.cross(&j.component_mul(body_rate_rad_s))
    }

    /// One full cascade step of `dt_s`.
    pub fn update(
        &mut self,
        state: &QuadrotorState,
        setpoint: &QuadrotorSetpoint,
        dt_s: f64,
    ) -> Result<QuadrotorCommand, RobotsError> {
        check::time_step(dt_s)?;
        let finite = state
            .position_m
            .iter()
            .chain(state.velocity_mps.iter())
            .chain(state.body_rate_rad_s.iter())
            .chain(setpoint.position_m.iter())
            .chain(setpoint.velocity_mps.iter())
            .chain(setpoint.acceleration_mps2.iter())
            .all(|v| v.is_finite())
            && state.attitude.coords.iter().all(|v| v.is_finite())
            && setpoint.yaw_rad.is_finite()
            && setpoint.yaw_rate_rad_s.is_finite();
        if !finite {
            return Err(RobotsError::invalid("state", "state and setpoint must be finite"));
        }
        let velocity_setpoint_mps = self.velocity_setpoint(state, setpoint);
        let acc =
            self.acceleration_setpoint(state, &velocity_setpoint_mps, &setpoint.acceleration_mps2, dt_s);
        let (acceleration_setpoint_mps2, attitude_setpoint, thrust_n) =
            self.attitude_and_thrust(&acc, setpoint.yaw_rad, &state.attitude);
        let body_rate_setpoint_rad_s =
            self.body_rate_setpoint(&state.attitude, &attitude_setpoint, setpoint.yaw_rate_rad_s);
        let torque_nm = self.torque(&state.body_rate_rad_s, &body_rate_setpoint_rad_s);
        let rotor_speeds_rad_s = self.mixer.speeds_from_wrench_saturated(thrust_n, &torque_nm);
        Ok(QuadrotorCommand {
            velocity_setpoint_mps,
            acceleration_setpoint_mps2,
            attitude_setpoint,
            body_rate_setpoint_rad_s,
            thrust_n,
            torque_nm,
            rotor_speeds_rad_s,
        })
    }
}
