//! The triad scores of one MRL step (DOP, SEP, solvability), restricted to the
//! robots that have a valid camera range at that step.

use crate::propagation::{StationCovariances, dop, sep_at};
use crate::solvability::{TriadUncertainty, solvability_exact};
use crate::triad::{Triad, TriadScorer};
use crate::trilateration::TrilaterationConfig;
use crate::{LocalizationError, Result};
use nalgebra::{Matrix3, Vector3};

/// [`TriadScorer`] over the stations of one step: a triad with a robot that
/// has no valid range is rejected (so the selector skips it); otherwise DOP is
/// Eq. (6.8), SEP is Eq. (6.10) of the `Q_t` propagated at the receiver
/// estimate (Eq. 6.1) and the solvability is the `exact` method (Ch. 7) with
/// the stations' covariances and the largest of the triad's range sigmas.
/// Slices are indexed by robot index (robot id - 1).
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepScorer<'a> {
    pub valid: &'a [bool],
    pub station_cov: &'a [Matrix3<f64>],
    pub sigma_m: &'a [f64],
    pub trilateration: TrilaterationConfig,
}

impl StepScorer<'_> {
    fn usable(&self, triad: &Triad) -> Result<[usize; 3]> {
        let idx = triad.indices();
        let got = idx
            .iter()
            .filter(|&&i| self.valid.get(i).copied().unwrap_or(false))
            .count();
        if got == 3 {
            Ok(idx)
        } else {
            Err(LocalizationError::TooFewStations { needed: 3, got })
        }
    }
}

impl TriadScorer for StepScorer<'_> {
    fn dop(&self, triad: &Triad, stations: &[Vector3<f64>; 3], receiver: &Vector3<f64>) -> Result<f64> {
        self.usable(triad)?;
        dop(stations, receiver)
    }

    fn sep(&self, triad: &Triad, stations: &[Vector3<f64>; 3], receiver: &Vector3<f64>) -> Result<f64> {
        let [a, b, c] = self.usable(triad)?;
        let q = StationCovariances {
            stations: [self.station_cov[a], self.station_cov[b], self.station_cov[c]],
            range_var_m2: [a, b, c].map(|i| self.sigma_m[i] * self.sigma_m[i]),
        };
        sep_at(stations, receiver, &q, &self.trilateration)
    }

    fn solvability(
        &self,
        triad: &Triad,
        stations: &[Vector3<f64>; 3],
        receiver: &Vector3<f64>,
    ) -> Result<f64> {
        let [a, b, c] = self.usable(triad)?;
        let sigma_l = self.sigma_m[a].max(self.sigma_m[b]).max(self.sigma_m[c]);
        let t = TriadUncertainty::new(
            *stations,
            [self.station_cov[a], self.station_cov[b], self.station_cov[c]],
            sigma_l,
        )?;
        solvability_exact(&t, receiver)
    }
}
