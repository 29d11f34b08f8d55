//! Quadrotor: X-configuration rotor model and mixer, and the cascaded flight controller.

mod controller;
mod model;

pub use controller::{
    QuadrotorCommand, QuadrotorController, QuadrotorGains, QuadrotorSetpoint, QuadrotorState,
};
pub use model::{Mixer, QuadrotorParams, RotorLag};
