//! The matcher's tuning, [`ScanMatchConfig`].

use crate::RobotsError;
use crate::check;

/// Tuning of [`ScanMatcher`](super::ScanMatcher). Every field has a default; a world file may give any subset.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScanMatchConfig {
    /// Range noise of the LRF (1 sigma) \[m\], along each beam; with each beam's incidence on its wall,
    /// the noise model of the match covariance (see `sandwich_covariance`).
    /// Default 0.01 m (Hokuyo URG-04LX class scanner, +-10 mm below 1 m).
    pub range_sigma_m: f64,
    /// Returns shorter than this are ignored \[m\] (the scanner's own housing, dust).
    pub min_range_m: f64,
    /// Returns longer than this are ignored \[m\]. Default 5.6 m (URG-04LX).
    pub max_range_m: f64,
    /// Association gate of the first iteration \[m\]: a point farther than this from every segment is an
    /// outlier. Must cover the seed error (translation plus yaw error times range).
    pub initial_gate_m: f64,
    /// Gate the iterations shrink towards, and that the final statistics use \[m\].
    pub final_gate_m: f64,
    /// Factor applied to the gate after each iteration, in (0, 1].
    pub gate_shrink: f64,
    /// Huber threshold on the point-to-segment residual \[m\]: beyond it a point's weight is `k / |r|`.
    pub huber_k_m: f64,
    /// Iteration limit; a match that has not converged by then is rejected.
    pub max_iterations: usize,
    /// Convergence: translation step below this \[m\] (once the gate is at its final value).
    pub tolerance_m: f64,
    /// Convergence: rotation step below this \[rad\] (once the gate is at its final value).
    pub tolerance_rad: f64,
    /// Largest translation step of one iteration \[m\] (trust region).
    pub max_step_m: f64,
    /// Largest rotation step of one iteration \[rad\] (trust region).
    pub max_step_rad: f64,
    /// Sigma of the Gaussian prior on the seed's x and y \[m\]. It only regularises the solve: along a
    /// featureless corridor the reported variance is about this squared. A filter fusing every scan
    /// gains `1 / prior_sigma_xy_m^2` of spurious information per scan along such a corridor.
    pub prior_sigma_xy_m: f64,
    /// Sigma of the Gaussian prior on the seed's yaw \[rad\] (regularisation only, see above).
    pub prior_sigma_yaw_rad: f64,
    /// Fewest valid returns and fewest inliers a match may have.
    pub min_inliers: usize,
    /// Fewest inliers as a fraction of the valid returns, in [0, 1].
    pub min_inlier_fraction: f64,
    /// Largest accepted RMS point-to-segment residual of the inliers \[m\].
    pub max_rms_residual_m: f64,
    /// Largest accepted fraction of valid returns whose beam passes through a wall (the map says the
    /// beam should have stopped more than [`Self::final_gate_m`] before its return), in [0, 1]. Such
    /// returns are impossible at the right pose, whereas unmapped obstacles (other robots) give short
    /// returns, so this separates a wrong pose from clutter.
    pub max_see_through_fraction: f64,
    /// Largest accepted distance between the matched pose and the seed \[m\].
    pub max_jump_m: f64,
    /// Largest accepted yaw difference between the matched pose and the seed \[rad\].
    pub max_jump_rad: f64,
    /// [`ScanMatcher::match_scan_near`](super::ScanMatcher::match_scan_near): the first gate covers this many sigmas of the seed's
    /// uncertainty (its position plus its yaw times the farthest return).
    pub seed_gate_sigmas: f64,
}

impl Default for ScanMatchConfig {
    fn default() -> Self {
        Self {
            range_sigma_m: 0.01,
            min_range_m: 0.02,
            max_range_m: 5.6,
            initial_gate_m: 1.0,
            final_gate_m: 0.1,
            gate_shrink: 0.7,
            huber_k_m: 0.03,
            max_iterations: 60,
            tolerance_m: 1e-5,
            tolerance_rad: 1e-6,
            max_step_m: 0.3,
            max_step_rad: 0.15,
            prior_sigma_xy_m: 100.0,
            prior_sigma_yaw_rad: 10.0,
            min_inliers: 30,
            min_inlier_fraction: 0.5,
            max_rms_residual_m: 0.05,
            max_see_through_fraction: 0.05,
            max_jump_m: 0.5,
            max_jump_rad: 0.35,
            seed_gate_sigmas: 4.0,
        }
    }
}

impl ScanMatchConfig {
    /// Checks every field; names the first bad one.
    pub fn validate(&self) -> Result<(), RobotsError> {
        let positive = [
            ("range_sigma_m", self.range_sigma_m),
            ("max_range_m", self.max_range_m),
            ("initial_gate_m", self.initial_gate_m),
            ("final_gate_m", self.final_gate_m),
            ("huber_k_m", self.huber_k_m),
            ("tolerance_m", self.tolerance_m),
            ("tolerance_rad", self.tolerance_rad),
            ("max_step_m", self.max_step_m),
            ("max_step_rad", self.max_step_rad),
            ("prior_sigma_xy_m", self.prior_sigma_xy_m),
            ("prior_sigma_yaw_rad", self.prior_sigma_yaw_rad),
            ("max_rms_residual_m", self.max_rms_residual_m),
            ("max_jump_m", self.max_jump_m),
            ("max_jump_rad", self.max_jump_rad),
            ("seed_gate_sigmas", self.seed_gate_sigmas),
        ];
        for (field, value) in positive {
            check::positive(field, value)?;
        }
        if !(self.min_range_m.is_finite() && self.min_range_m >= 0.0 && self.min_range_m < self.max_range_m) {
            return Err(RobotsError::invalid(
                "min_range_m",
                format!("must be in [0, max_range_m), got {}", self.min_range_m),
            ));
        }
        if self.final_gate_m > self.initial_gate_m {
            return Err(RobotsError::invalid(
                "final_gate_m",
                format!(
                    "must not exceed initial_gate_m = {}, got {}",
                    self.initial_gate_m, self.final_gate_m
                ),
            ));
        }
        if !(self.gate_shrink > 0.0 && self.gate_shrink <= 1.0) {
            return Err(RobotsError::invalid(
                "gate_shrink",
                format!("must be in (0, 1], got {}", self.gate_shrink),
            ));
        }
        for (field, value) in [
            ("min_inlier_fraction", self.min_inlier_fraction),
            ("max_see_through_fraction", self.max_see_through_fraction),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(RobotsError::invalid(
                    field,
                    format!("must be in [0, 1], got {value}"),
                ));
            }
        }
        if self.max_iterations == 0 {
            return Err(RobotsError::invalid("max_iterations", "must be at least 1"));
        }
        if self.min_inliers < 3 {
            return Err(RobotsError::invalid(
                "min_inliers",
                format!("must be at least 3 (three unknowns), got {}", self.min_inliers),
            ));
        }
        Ok(())
    }

    /// `range` if it is a return the matcher uses: finite and within `[min_range_m, max_range_m]`.
    pub(super) fn usable_range(&self, range: Option<f64>) -> Option<f64> {
        range.filter(|r| r.is_finite() && *r >= self.min_range_m && *r <= self.max_range_m)
    }
}
