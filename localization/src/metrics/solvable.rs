//! The solvability of a step's triad at the truth (Ch. 7), and its recorded verdict.

use nalgebra::{Matrix3, Vector3};

use super::Fnv1a;
use crate::LocalizationError;
use crate::mrl::MrlStepOutput;
use crate::solvability::{TriadUncertainty, solvability_exact};

/// One step's solvability check
/// ([`RunMetrics::observe_step_deferred`](super::RunMetrics::observe_step_deferred)): the
/// chosen triad's stations and covariances as the step's ranges carried them, the largest of
/// their range sigmas, and the true receiver position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolvabilityCheck {
    stations: [Vector3<f64>; 3],
    station_covs: [Matrix3<f64>; 3],
    sigma_m: f64,
    receiver: Vector3<f64>,
}

impl SolvabilityCheck {
    /// Whether the `exact` solvability (Ch. 7) is at least `threshold` (a triad the
    /// method rejects is not solvable).
    pub fn is_solvable(&self, threshold: f64) -> bool {
        self.solvability().is_ok_and(|s| s >= threshold)
    }

    /// The `exact` solvability `SM_abc(p_u)` of the step's triad at the true receiver
    /// (Ch. 7); errors where the method rejects the triad (collinear, ...).
    pub fn solvability(&self) -> Result<f64, LocalizationError> {
        TriadUncertainty::new(self.stations, self.station_covs, self.sigma_m)
            .and_then(|t| solvability_exact(&t, &self.receiver))
    }

    /// The check of `out`'s triad at `truth`: the stations and covariances of the step's
    /// ranges of its three robots and the largest of their range sigmas; `None` without a
    /// triad or a range of each of its robots.
    pub fn at_step(out: &MrlStepOutput, truth: &Vector3<f64>) -> Option<Self> {
        let triad = out.triad.as_ref()?;
        let [Some(a), Some(b), Some(c)] = triad.robots.map(|id| out.range_of(id)) else {
            return None;
        };
        Some(Self {
            stations: [a.station, b.station, c.station],
            station_covs: [a.station_cov, b.station_cov, c.station_cov],
            sigma_m: a.sigma_m.max(b.sigma_m).max(c.sigma_m),
            receiver: *truth,
        })
    }

    /// A fingerprint of the check with `threshold`, so that a recorded result can stand in
    /// for [`SolvabilityCheck::is_solvable`] where the inputs are the same bit for bit:
    /// [`Fnv1a`] over the bits of the stations, their covariances (row-major), the range
    /// sigma, the receiver and the threshold.
    pub fn fingerprint(&self, threshold: f64) -> u64 {
        let mut h = Fnv1a::new();
        for (p, c) in self.stations.iter().zip(&self.station_covs) {
            h.values(p.iter().copied());
            h.values(c.transpose().iter().copied());
        }
        h.values([self.sigma_m]);
        h.values(self.receiver.iter().copied());
        h.values([threshold]);
        h.finish()
    }
}

/// A step's solvability check as the metrics evaluated it: the fingerprint of its inputs
/// ([`SolvabilityCheck::fingerprint`], so that a replay with the same inputs can take the
/// result instead of recomputing it) and whether the step counted as solvable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SolvabilityVerdict {
    /// FNV-1a of the check's inputs and threshold.
    pub fingerprint: u64,
    /// Whether the step counted as solvable.
    pub solvable: bool,
}
