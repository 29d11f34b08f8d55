//! The one error type of the simulator library.

use thiserror::Error;

/// What can go wrong building or stepping a simulation.
#[derive(Debug, Error)]
pub enum SimError {
    /// A robot model rejected its parameters or an input.
    #[error("robot {id}: {error}")]
    Robot {
        /// Robot number.
        id: u32,
        /// The model's error.
        error: robots::RobotsError,
    },
    /// The quadrotor model rejected its parameters or an input.
    #[error("quadrotor: {0}")]
    Quadrotor(robots::RobotsError),
    /// The world file is inconsistent with what the simulator can build.
    #[error("world: {0}")]
    World(String),
    /// The localisation math failed in a way that is not a per-step event.
    #[error("localization: {0}")]
    Localization(#[from] localization::LocalizationError),
}
