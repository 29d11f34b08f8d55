//! What a match gives: the pose with its covariance ([`ScanMatch`]) or why it was rejected
//! ([`ScanRejection`]).

use nalgebra::Matrix3;
use nalgebra::Vector3;
use std::fmt;

/// Result of a successful scan match: the LRF pose `p_i^r` and its covariance `Q_t^r` (Eq. 4.32-4.34).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanMatch {
    /// Robot pose in the world `[x_m, y_m, yaw_rad]`, yaw in (-pi, pi].
    pub pose: Vector3<f64>,
    /// Covariance of `pose` over (x, y, yaw): the sandwich covariance of the Gauss-Newton estimate
    /// (Eq. 4.34; see `match_covariance`), `N^-1 (s^2 M / sigma0^2 + P) N^-1` with the normal
    /// matrix `N`, the beams' noise `M` and `s^2 >= 1` when the residuals exceed the range noise.
    pub covariance: Matrix3<f64>,
    /// Points associated with a wall inside the final gate.
    pub inliers: usize,
    /// RMS point-to-segment distance of the inliers \[m\].
    pub rms_residual_m: f64,
    /// Gauss-Newton iterations used.
    pub iterations: usize,
}

/// Why a scan match was rejected (carried by [`RobotsError::ScanRejected`](crate::RobotsError::ScanRejected)).
#[derive(Debug, Clone, PartialEq)]
pub enum ScanRejection {
    /// The scan has fewer valid returns than the matcher needs (includes an empty scan).
    TooFewPoints {
        /// Valid returns in the scan.
        valid: usize,
        /// Required number ([`ScanMatchConfig::min_inliers`](super::ScanMatchConfig::min_inliers)).
        required: usize,
    },
    /// Too few points lie near a wall at the matched pose.
    TooFewInliers {
        /// Points inside the final gate.
        inliers: usize,
        /// Required number (absolute and fractional bounds combined).
        required: usize,
    },
    /// The inliers fit the walls too loosely.
    ResidualTooLarge {
        /// RMS residual of the inliers \[m\].
        rms_m: f64,
        /// Bound ([`ScanMatchConfig::max_rms_residual_m`](super::ScanMatchConfig::max_rms_residual_m)).
        max_m: f64,
    },
    /// Too many beams pass through a wall at the matched pose (the scan was taken elsewhere).
    SeeThroughWalls {
        /// Returns lying behind a wall.
        points: usize,
        /// Largest accepted number ([`ScanMatchConfig::max_see_through_fraction`](super::ScanMatchConfig::max_see_through_fraction) of the valid returns).
        allowed: usize,
    },
    /// The matched pose lies too far from the seed to be trusted.
    JumpTooLarge {
        /// Distance from the seed \[m\].
        translation_m: f64,
        /// Absolute yaw difference from the seed \[rad\].
        rotation_rad: f64,
    },
    /// Gauss-Newton did not settle within [`ScanMatchConfig::max_iterations`](super::ScanMatchConfig::max_iterations).
    NotConverged {
        /// Iterations run.
        iterations: usize,
    },
    /// The seed pose or a range is not finite.
    NonFiniteInput,
}

impl fmt::Display for ScanRejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooFewPoints { valid, required } => {
                write!(f, "{valid} valid returns, need {required}")
            }
            Self::TooFewInliers { inliers, required } => {
                write!(f, "{inliers} inliers, need {required}")
            }
            Self::ResidualTooLarge { rms_m, max_m } => {
                write!(f, "rms residual {rms_m:.4} m above {max_m:.4} m")
            }
            Self::SeeThroughWalls { points, allowed } => {
                write!(f, "{points} returns lie behind walls, at most {allowed} allowed")
            }
            Self::JumpTooLarge {
                translation_m,
                rotation_rad,
            } => write!(
                f,
                "pose jumped {translation_m:.3} m / {rotation_rad:.3} rad from the seed"
            ),
            Self::NotConverged { iterations } => write!(f, "not converged after {iterations} iterations"),
            Self::NonFiniteInput => write!(f, "non-finite seed or range"),
        }
    }
}
