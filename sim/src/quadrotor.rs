//! The simulated quadrotor: a free Rapier body lifted only by its four rotor
//! thrusts `k_f w^2` and turned by their torques (arm moments and the rotors'
//! drag torques `k_m w^2`), with first-order rotor lag, flown by the cascaded
//! controller of the `robots` crate on the true or the estimated position.

use nalgebra::{Vector3, Vector4};
use rapier3d::prelude::RigidBodyHandle;
use robots::{Mixer, QuadrotorController, QuadrotorSetpoint, QuadrotorState, ReferencePath, RotorLag};
use worlds::QuadrotorSpec;

use crate::SimError;
use crate::physics::{BodyState, Physics};

/// What the quadrotor's controller is fed as its position and velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavigationInput {
    /// Position (m).
    pub position_m: Vector3<f64>,
    /// Velocity (m/s).
    pub velocity_mps: Vector3<f64>,
}

/// The quadrotor of a simulation.
pub struct QuadrotorRig {
    /// Its body.
    pub body: RigidBodyHandle,
    controller: QuadrotorController,
    mixer: Mixer,
    rotors: RotorLag,
    path: ReferencePath,
    /// The last setpoint (for the estimator's input `u_t`, Eq. 5.2).
    pub setpoint: QuadrotorSetpoint,
    /// The last velocity command of the position loop (m/s).
    pub commanded_velocity_mps: Vector3<f64>,
}

impl QuadrotorRig {
    /// Builds the quadrotor of `spec` in `physics`, resting (rotors stopped) at its start pose.
    pub fn new(spec: &QuadrotorSpec, physics: &mut Physics) -> Result<Self, SimError> {
        let p = &spec.params;
        let start = Vector3::new(spec.start.x_m, spec.start.y_m, spec.start.z_m);
        let body = physics.add_quadrotor(&start, p.mass_kg, p.inertia_kg_m2, p.arm_length_m);
        let controller =
            QuadrotorController::new(p.clone(), spec.gains.clone()).map_err(SimError::Quadrotor)?;
        let mixer = Mixer::new(p).map_err(SimError::Quadrotor)?;
        // Start hovering when in the air, stopped on the ground.
        let hover = if spec.start.z_m > 0.05 {
            p.hover_rotor_speed_rad_s()
        } else {
            0.0
        };
        let rotors = RotorLag::new(p, Vector4::repeat(hover)).map_err(SimError::Quadrotor)?;
        Ok(Self {
            body,
            controller,
            mixer,
            rotors,
            path: spec.path.clone().into(),
            setpoint: QuadrotorSetpoint::hold(start, spec.start.yaw_rad),
            commanded_velocity_mps: Vector3::zeros(),
        })
    }

    /// One physics step: the controller on `navigation` (`None` = truth), the
    /// rotor lag, and the rotor wrench on the body for the coming step.
    pub fn physics_step(
        &mut self,
        physics: &mut Physics,
        t_s: f64,
        dt_s: f64,
        navigation: Option<NavigationInput>,
    ) -> Result<(), SimError> {
        let Some(truth) = physics.body_state(self.body) else {
            return Ok(());
        };
        let state = controller_state(&truth, navigation);
        self.setpoint = QuadrotorSetpoint::from(&self.path.sample(t_s));
        let command = self
            .controller
            .update(&state, &self.setpoint, dt_s)
            .map_err(SimError::Quadrotor)?;
        self.commanded_velocity_mps = command.velocity_setpoint_mps;
        let speeds = *self
            .rotors
            .step(&command.rotor_speeds_rad_s, dt_s)
            .map_err(SimError::Quadrotor)?;
        let (thrust_n, torque_body_nm) = self.mixer.wrench_from_speeds(&speeds);
        let force_world = truth.world_from_body * Vector3::new(0.0, 0.0, thrust_n);
        let torque_world = truth.world_from_body * torque_body_nm;
        physics.set_wrench(self.body, &force_world, &torque_world);
        Ok(())
    }

    /// Rotor speeds now (rad/s).
    pub fn rotor_speeds_rad_s(&self) -> Vector4<f64> {
        *self.rotors.speeds_rad_s()
    }

    /// Feeds the state hash.
    pub fn hash_into(&self, hasher: &mut impl std::hash::Hasher) {
        for w in self.rotors.speeds_rad_s().iter() {
            hasher.write_u64(w.to_bits());
        }
    }
}

/// The controller's view: position and velocity from navigation (or truth),
/// attitude and body rates from the (ideal) on-board IMU.
fn controller_state(truth: &BodyState, navigation: Option<NavigationInput>) -> QuadrotorState {
    let nav = navigation.unwrap_or(NavigationInput {
        position_m: truth.position_m,
        velocity_mps: truth.velocity_mps,
    });
    QuadrotorState {
        position_m: nav.position_m,
        velocity_mps: nav.velocity_mps,
        attitude: truth.world_from_body,
        body_rate_rad_s: truth.world_from_body.inverse() * truth.angular_velocity_rad_s,
    }
}
