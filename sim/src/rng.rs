//! Random streams, all derived from the world's seed.
//!
//! Every consumer of randomness (each robot's encoders, each LRF, each camera,
//! the particle filter) gets its own stream `stream(seed, id)`, so adding a
//! sensor or reordering calls in one subsystem does not change the draws of
//! another, and the same world and seed give the same run bit for bit.

use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;

/// The generator of every simulated noise source (portable, fast, reproducible).
pub type SimRng = Xoshiro256PlusPlus;

/// Stream ids; a robot's streams add its index.
pub mod ids {
    /// Encoder noise of robot `i`: `ENCODER + i`.
    pub const ENCODER: u64 = 0x0100;
    /// LRF noise of robot `i`: `LRF + i`.
    pub const LRF: u64 = 0x0200;
    /// Camera noise, jitter and dropouts of robot `i`: `CAMERA + i`.
    pub const CAMERA: u64 = 0x0300;
    /// The particle filter.
    pub const PARTICLE_FILTER: u64 = 0x0400;
    /// Wheel-floor contact (effective rolling radius wander, `[robot.wheel_contact]`) of
    /// robot `i`: `WHEEL_CONTACT + i`.
    pub const WHEEL_CONTACT: u64 = 0x0500;
    /// Constant camera errors of robot `i` (`[sensors.camera]` bias terms): `CAMERA_BIAS + i`.
    pub const CAMERA_BIAS: u64 = 0x0600;
}

/// The generator of stream `id` of the world seeded with `seed`.
pub fn stream(seed: u64, id: u64) -> SimRng {
    SimRng::seed_from_u64(stream_seed(seed, id))
}

/// The seed of stream `id` as a plain number (for components that seed themselves).
pub fn stream_seed(seed: u64, id: u64) -> u64 {
    // SplitMix64 of (seed, id): decorrelates neighbouring seeds and ids.
    let mut z = seed ^ id.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
