//! Common random numbers for Monte Carlo maps: the noise of every station and
//! range drawn once per sample index and reused at every grid point, so a map
//! costs only the per-point arithmetic and does not depend on thread order.

use nalgebra::{Matrix3, Vector3};
use rand_distr::{Distribution, StandardNormal};

use super::gauss::psd_cholesky;
use super::noise::{TriadUncertainty, finish};
use super::sampler::{check_samples, height_exists, pairs_intersect, range_sq};
use crate::{LocalizationError, Result};

/// `samples` draws of the noisy positions of all stations and of one standard
/// normal per station for its range (scaled by `sigma_l` when evaluated).
///
/// Every grid point sees the same draws, so each point's estimate is an
/// ordinary Monte Carlo estimate (unbiased, standard error
/// `sqrt(p (1 - p) / samples)`) while neighbouring points share their errors:
/// maps come out smooth, and all triads that share a station share its noise,
/// as they share the robot. Draw order: sample by sample, station by station,
/// three position normals then the range normal.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleBank {
    samples: usize,
    /// Noisy station positions, station-major: `positions[k * samples + n]`.
    positions: Vec<Vector3<f64>>,
    /// Range standard normals, station-major.
    range_z: Vec<f64>,
}

impl SampleBank {
    /// Draws the bank. Errors if `samples` is 0 or above
    /// [`super::MAX_SAMPLES`], the bank would not fit in memory (all
    /// [`LocalizationError::InvalidParameter`]), a station is non-finite, the
    /// slices differ in length, or a covariance is not positive semidefinite.
    pub fn draw<R: rand::Rng + ?Sized>(
        stations: &[Vector3<f64>],
        station_cov: &[Matrix3<f64>],
        samples: usize,
        rng: &mut R,
    ) -> Result<Self> {
        check_samples(samples)?;
        if station_cov.len() != stations.len() {
            return Err(LocalizationError::InvalidParameter {
                name: "station_cov",
                value: station_cov.len() as f64,
                reason: "needs one covariance per station",
            });
        }
        if stations.iter().any(|s| s.iter().any(|c| !c.is_finite())) {
            return Err(LocalizationError::NonFinite {
                what: "station position",
            });
        }
        let factors = station_cov
            .iter()
            .map(|c| psd_cholesky(c, "station covariance"))
            .collect::<Result<Vec<_>>>()?;
        let n_st = stations.len();
        let total = n_st
            .checked_mul(samples)
            .ok_or(LocalizationError::InvalidParameter {
                name: "samples",
                value: samples as f64,
                reason: "stations x samples overflows",
            })?;
        let mut positions = zeroed(total, Vector3::zeros())?;
        let mut range_z = zeroed(total, 0.0)?;
        for n in 0..samples {
            for k in 0..n_st {
                let w = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
                positions[k * samples + n] = stations[k] + factors[k] * w;
                range_z[k * samples + n] = StandardNormal.sample(rng);
            }
        }
        Ok(Self {
            samples,
            positions,
            range_z,
        })
    }

    /// Number of samples.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Number of stations.
    pub fn stations(&self) -> usize {
        self.range_z.len() / self.samples.max(1)
    }
}

/// `n` copies of `zero` in a vector whose allocation may fail: a typed error
/// instead of the abort of `vec![..; n]` when the memory is not there.
fn zeroed<T: Clone>(n: usize, zero: T) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n)
        .map_err(|_| LocalizationError::InvalidParameter {
            name: "samples",
            value: n as f64,
            reason: "the sample bank does not fit in memory",
        })?;
    v.resize(n, zero);
    Ok(v)
}

/// `f(0), f(1), ..., f(n - 1)` with a fallible allocation (see [`zeroed`]).
fn fallible_collect(n: usize, f: impl Fn(usize) -> f64) -> Result<Vec<f64>> {
    let mut v = zeroed(n, 0.0)?;
    for (k, x) in v.iter_mut().enumerate() {
        *x = f(k);
    }
    Ok(v)
}

/// The draws of one triad in struct-of-arrays form: the noisy squared base
/// sides per sample and the range normals of its three stations.
#[derive(Debug, Clone, PartialEq)]
pub struct TriadBank {
    triad: TriadUncertainty,
    s12: Vec<f64>,
    s13: Vec<f64>,
    s23: Vec<f64>,
    z: [Vec<f64>; 3],
}

impl TriadBank {
    /// Takes the triad of stations `indices` (0-based into the bank's
    /// stations) out of `bank`. `triad` must describe the same stations; its
    /// covariances are those the bank was drawn with, its `sigma_l` scales the
    /// range normals.
    pub fn new(bank: &SampleBank, indices: [usize; 3], triad: &TriadUncertainty) -> Result<Self> {
        let n_st = bank.stations();
        if let Some(&bad) = indices.iter().find(|&&i| i >= n_st) {
            return Err(LocalizationError::TooFewStations {
                needed: bad + 1,
                got: n_st,
            });
        }
        let ns = bank.samples;
        let pos = |k: usize| &bank.positions[indices[k] * ns..(indices[k] + 1) * ns];
        let side = |i: usize, j: usize| -> Result<Vec<f64>> {
            let (pi, pj) = (pos(i), pos(j));
            fallible_collect(ns, |n| (pj[n] - pi[n]).norm_squared())
        };
        let z = |k: usize| -> Result<Vec<f64>> {
            let zk = &bank.range_z[indices[k] * ns..(indices[k] + 1) * ns];
            fallible_collect(ns, |n| zk[n])
        };
        Ok(Self {
            triad: triad.clone(),
            s12: side(0, 1)?,
            s13: side(0, 2)?,
            s23: side(1, 2)?,
            z: [z(0)?, z(1)?, z(2)?],
        })
    }

    /// The triad.
    pub fn triad(&self) -> &TriadUncertainty {
        &self.triad
    }

    /// [`super::solvability_exact_mc`] on the bank's draws: the fraction with
    /// `D(p~1,p~2,p~3,p_u) >= 0` (within rounding) and no negative noisy
    /// range. Errors if the receiver is non-finite or
    /// beyond [`super::FAR_RECEIVER_SIDES`].
    pub fn solvability_exact_mc(&self, receiver: &Vector3<f64>) -> Result<f64> {
        let l = self.triad.ranges(receiver)?;
        let slack = self.triad.det4_slack(receiver, &l);
        self.fraction(&l, |s, r| height_exists(s, r, slack))
    }

    /// [`super::solvability_pairwise_mc`] on the bank's draws: the fraction in
    /// which every pair of spheres intersects (Eq. 7.2) and no noisy range is
    /// negative. Errors as [`Self::solvability_exact_mc`].
    pub fn solvability_pairwise_mc(&self, receiver: &Vector3<f64>) -> Result<f64> {
        let l = self.triad.ranges(receiver)?;
        self.fraction(&l, pairs_intersect)
    }

    /// The fraction of the bank's draws that pass `test` (squared sides `[s12, s13, s23]`,
    /// squared noisy ranges), the noisy ranges being `l + sigma_l z` about the exact ranges `l`.
    fn fraction(&self, l: &[f64; 3], test: impl Fn(&[f64; 3], &[f64; 3]) -> bool) -> Result<f64> {
        let sl = self.triad.sigma_l;
        let [z1, z2, z3] = &self.z;
        let ok: usize = self
            .s12
            .iter()
            .zip(&self.s13)
            .zip(&self.s23)
            .zip(z1.iter().zip(z2).zip(z3))
            .map(|(((&s12, &s13), &s23), ((&a, &b), &c))| {
                let r = [l[0] + sl * a, l[1] + sl * b, l[2] + sl * c].map(range_sq);
                usize::from(test(&[s12, s13, s23], &r))
            })
            .sum();
        finish(ok as f64 / self.s12.len() as f64)
    }
}
