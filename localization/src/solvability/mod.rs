//! Solvability of trilateration under measurement noise (thesis Ch. 7): the
//! probability that a triad's noisy stations and ranges still admit a solution,
//! by four methods, and maps of it over grids with the best triad (Eq. 7.20).
//!
//! | method | condition | how |
//! |---|---|---|
//! | [`Method::PairwiseMc`] | every pair of spheres intersects (Eq. 7.2) | Monte Carlo |
//! | [`Method::Pairwise`] | the same, pair by pair, min over pairs (Eq. 7.19) | closed form |
//! | [`Method::ExactMc`] | a real point exists: `D(p1,p2,p3,pu) >= 0` | Monte Carlo |
//! | [`Method::Exact`] | the same | third-cumulant analytic approximation |
//!
//! The thesis' pairwise criterion is necessary but not sufficient: near the
//! base plane it reports about 100 % where half of the noisy draws have no real
//! height. The `exact` methods test the real condition.

mod bank;
mod exact;
mod exact_mc;
mod gauss;
mod map;
mod method;
mod noise;
mod pairwise;
mod pairwise_mc;
mod sampler;

pub use bank::{SampleBank, TriadBank};
pub use exact::solvability_exact;
pub use exact_mc::solvability_exact_mc;
pub use map::{
    GridAxis, MAX_BANK_DRAWS, MapGrid, MapParams, SolvabilityMap, SolvabilityMapper, solvability_map,
};
pub use method::{Method, UnknownMethod, solvability};
pub use noise::{COLLINEAR_TOLERANCE, FAR_RECEIVER_SIDES, MAX_SIGMA_M, NoiseParams, TriadUncertainty};
pub use pairwise::{pair_probability, solvability_pairwise};
pub use pairwise_mc::solvability_pairwise_mc;
pub use sampler::MAX_SAMPLES;
