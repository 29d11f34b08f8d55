//! Estimation math of the multi-robot UAV localisation (MRL) of the thesis
//! "UAV Indoor Localization in Real Time with a Multi Mobile Robot Formation"
//! (Ruiz Brito, 2017): Cayley-Menger trilateration (Ch. 3), error propagation
//! (Ch. 6), the EKF, particle filter and a range-level EKF (Ch. 5), solvability
//! maps (Ch. 7), triad selection and formation control (Ch. 8) and the
//! initialisation of a formation from its side lengths (Ch. 10.1); the MRL node
//! that runs the estimators side by side on robot poses and camera ranges
//! ([`mrl`]) and the run metrics against the truth ([`metrics`]).
//!
//! Plain code: no physics engine, no world files, no I/O. Every random draw comes
//! from an RNG or a seed passed in.

pub mod cayley_menger;
pub mod ekf;
pub mod error;
pub mod estimator;
pub mod formation;
mod gaussian_filter;
pub mod init;
pub mod jacobian;
pub mod metrics;
pub mod mrl;
pub mod particle_filter;
pub mod propagation;
pub mod range_ekf;
pub mod solvability;
pub mod triad;
pub mod trilateration;

pub use error::LocalizationError;

/// Short alias for results of this crate.
pub type Result<T> = std::result::Result<T, LocalizationError>;

/// The names most users need: trilateration with its covariance, the three estimators, the
/// solvability maps, triad selection, and the MRL node with its configuration and metrics.
pub mod prelude {
    pub use crate::ekf::{Ekf, EkfConfig};
    pub use crate::error::LocalizationError;
    pub use crate::estimator::{Estimate, InitialState, PositionEstimator, VelocityModel};
    pub use crate::metrics::{MetricsConfig, RunMetrics, Summary};
    pub use crate::mrl::{EstimatorKind, MrlConfig, MrlInput, MrlNode, MrlStepOutput};
    pub use crate::particle_filter::{ParticleFilter, ParticleFilterConfig};
    pub use crate::propagation::{Fix, StationCovariances, trilaterate_with_covariance};
    pub use crate::range_ekf::{RangeEkf, RangeEkfConfig};
    pub use crate::solvability::{SolvabilityMapper, TriadUncertainty};
    pub use crate::triad::{Triad, TriadPolicy, TriadSelector};
    pub use crate::trilateration::trilaterate;
}
