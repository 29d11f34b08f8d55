//! Simulated sensors: the laser range finder ([`lrf`]) and the upward range camera ([`camera`]).

pub mod camera;
pub mod lrf;

pub use camera::{Camera, CameraEvent, CameraOutcome, SystematicErrors};
pub use lrf::{LaserScan, Lrf, wall_faces};
