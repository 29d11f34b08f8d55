//! Solvability maps (Eq. 7.3): `SM` over a set of receiver positions, for one
//! triad or the best of several (Eq. 7.20), on 2D slices and 3D stacks of
//! slices, thresholded into solvable / not solvable planes (Fig. 7.17-7.19).
//! Points are evaluated in parallel (rayon); results do not depend on the
//! thread count.

use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::Deserialize;

use super::bank::{SampleBank, TriadBank};
use super::{MAX_SAMPLES, Method, NoiseParams, TriadUncertainty, solvability_exact, solvability_pairwise};
use crate::triad::{MAX_STATIONS, Triad, all_triads};
use crate::{LocalizationError, Result};

/// Most points one grid may have (about 1 GB of output).
const MAX_GRID_POINTS: usize = 50_000_000;

/// The most Monte Carlo draws a map keeps, samples per point × triads: each triad's bank holds
/// six f64 per sample (48 bytes), so this caps the banks at about 1 GB (the thesis' 1000 samples
/// for 10 triads are 10,000).
pub const MAX_BANK_DRAWS: usize = 20_000_000;

/// How a map is computed.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapParams {
    /// The method.
    pub method: Method,
    /// Station and range noise (the same for every station).
    pub noise: NoiseParams,
    /// Monte Carlo samples per point (`n_iter` of Eq. 7.2; the thesis finds
    /// 1000 enough).
    pub samples: usize,
    /// Seed of the Monte Carlo draws.
    pub seed: u64,
    /// The triads to consider, as 1-based robot ids; `None` for all C(n,3).
    pub triads: Option<Vec<[usize; 3]>>,
}

impl Default for MapParams {
    fn default() -> Self {
        Self {
            method: Method::Exact,
            noise: NoiseParams::default(),
            samples: 1000,
            seed: 0,
            triads: None,
        }
    }
}

/// One grid axis `min, min + step, ...` up to `max` (inclusive, within a
/// millionth of a step).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridAxis {
    /// First value (m).
    pub min_m: f64,
    /// Last value at most (m).
    pub max_m: f64,
    /// Step (m), positive.
    pub step_m: f64,
}

impl GridAxis {
    /// An axis from `min` to `max` by `step`.
    pub fn new(min_m: f64, max_m: f64, step_m: f64) -> Self {
        Self { min_m, max_m, step_m }
    }

    /// Number of values; errors on non-finite bounds, a step that is not
    /// positive, `max < min`, or more than 50 million values.
    pub fn count(&self) -> Result<usize> {
        if !(self.min_m.is_finite() && self.max_m.is_finite() && self.step_m.is_finite()) {
            return Err(LocalizationError::NonFinite { what: "grid axis" });
        }
        if self.step_m <= 0.0 {
            return Err(LocalizationError::InvalidParameter {
                name: "grid step",
                value: self.step_m,
                reason: "must be positive",
            });
        }
        if self.max_m < self.min_m {
            return Err(LocalizationError::InvalidParameter {
                name: "grid max",
                value: self.max_m,
                reason: "below the grid min: empty grid",
            });
        }
        let n = ((self.max_m - self.min_m) / self.step_m + 1e-6).floor() + 1.0;
        if n > MAX_GRID_POINTS as f64 {
            return Err(LocalizationError::InvalidParameter {
                name: "grid points",
                value: n,
                reason: "more than 50 million",
            });
        }
        Ok(n as usize)
    }

    /// The values.
    pub fn values(&self) -> Result<Vec<f64>> {
        let n = self.count()?;
        Ok((0..n).map(|i| self.min_m + i as f64 * self.step_m).collect())
    }
}

/// A stack of horizontal slices: the same x-y grid at each height `z_m`
/// (Fig. 7.7, 7.19). Point order: `z` slowest, then `y`, then `x` fastest,
/// so slice `k` is `points[k * nx * ny..(k + 1) * nx * ny]`, row-major in y.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapGrid {
    /// The x axis.
    pub x: GridAxis,
    /// The y axis.
    pub y: GridAxis,
    /// The slice heights (m).
    pub z_m: Vec<f64>,
}

impl MapGrid {
    /// `(nx, ny, nz)`; errors as [`GridAxis::count`], or if there is no height
    /// or a height is non-finite.
    pub fn shape(&self) -> Result<(usize, usize, usize)> {
        let (nx, ny) = (self.x.count()?, self.y.count()?);
        if self.z_m.is_empty() {
            return Err(LocalizationError::InvalidParameter {
                name: "grid heights",
                value: 0.0,
                reason: "need at least one height",
            });
        }
        if self.z_m.iter().any(|z| !z.is_finite()) {
            return Err(LocalizationError::NonFinite { what: "grid height" });
        }
        if (nx * ny).saturating_mul(self.z_m.len()) > MAX_GRID_POINTS {
            return Err(LocalizationError::InvalidParameter {
                name: "grid points",
                value: (nx * ny) as f64 * self.z_m.len() as f64,
                reason: "more than 50 million",
            });
        }
        Ok((nx, ny, self.z_m.len()))
    }

    /// All points, in the order of [`MapGrid`].
    pub fn points(&self) -> Result<Vec<Vector3<f64>>> {
        self.shape()?;
        let (xs, ys) = (self.x.values()?, self.y.values()?);
        let mut pts = Vec::with_capacity(xs.len() * ys.len() * self.z_m.len());
        for &z in &self.z_m {
            for &y in &ys {
                for &x in &xs {
                    pts.push(Vector3::new(x, y, z));
                }
            }
        }
        Ok(pts)
    }
}

/// A computed map: `sm[i]` is the solvability at `points[i]` and `triad[i]`
/// the triad that attains it (Eq. 7.20; the lowest Table 9.1 number on ties).
#[derive(Debug, Clone, PartialEq)]
pub struct SolvabilityMap {
    /// Receiver positions.
    pub points: Vec<Vector3<f64>>,
    /// `SM(p_u)` in `[0, 1]`.
    pub sm: Vec<f64>,
    /// The best triad at each point.
    pub triad: Vec<Triad>,
}

impl SolvabilityMap {
    /// The SM plane of Fig. 7.17(b): `true` (solvable) where `SM >= sm_thres`.
    ///
    /// The threshold is not validated (the signature has no error, and
    /// callers outside this module rely on it): a NaN or a threshold above 1
    /// marks every point unsolvable, one at or below 0 every point solvable.
    /// Callers must check that `sm_thres` is in `[0, 1]`.
    pub fn thresholded(&self, sm_thres: f64) -> Vec<bool> {
        self.sm.iter().map(|&s| s >= sm_thres).collect()
    }

    /// Fraction of points with `SM >= sm_thres` (0 for an empty map).
    ///
    /// The threshold is not validated (the signature has no error, and callers
    /// outside this crate use it): a NaN or a threshold above 1 gives 0, one at
    /// or below 0 gives 1. Callers must check that it is in `[0, 1]`.
    pub fn solvable_fraction(&self, sm_thres: f64) -> f64 {
        if self.sm.is_empty() {
            return 0.0;
        }
        self.sm.iter().filter(|&&s| s >= sm_thres).count() as f64 / self.sm.len() as f64
    }
}

/// One usable triad of a mapper.
#[derive(Debug, Clone)]
struct MapTriad {
    triad: Triad,
    uncertainty: TriadUncertainty,
    bank: Option<TriadBank>,
}

/// Computes solvabilities of a formation's triads at any receiver; the triads,
/// their precomputed uncertainty and (for Monte Carlo) the common random
/// numbers are built once.
#[derive(Debug, Clone)]
pub struct SolvabilityMapper {
    method: Method,
    triads: Vec<MapTriad>,
    skipped: Vec<(Triad, LocalizationError)>,
}

impl SolvabilityMapper {
    /// A mapper with `params.noise` on every station.
    pub fn new(stations: &[Vector3<f64>], params: &MapParams) -> Result<Self> {
        let cov = params.noise.station_cov()?;
        Self::with_covariances(stations, &vec![cov; stations.len()], params)
    }

    /// A mapper with one covariance per station (`params.noise.sigma_l_m` is
    /// the range sigma; its position sigmas are not used). Triads that fail
    /// (collinear, ...) are skipped and listed by [`Self::skipped`]; errors if
    /// fewer than three stations are given, a triad id is invalid, or no triad
    /// is usable (then with the first triad's error).
    pub fn with_covariances(
        stations: &[Vector3<f64>],
        station_cov: &[Matrix3<f64>],
        params: &MapParams,
    ) -> Result<Self> {
        let n = stations.len();
        if n < 3 {
            return Err(LocalizationError::TooFewStations { needed: 3, got: n });
        }
        if n > MAX_STATIONS {
            return Err(LocalizationError::TooManyStations {
                max: MAX_STATIONS,
                got: n,
            });
        }
        if station_cov.len() != n {
            return Err(LocalizationError::InvalidParameter {
                name: "station_cov",
                value: station_cov.len() as f64,
                reason: "needs one covariance per station",
            });
        }
        let chosen = match &params.triads {
            None => all_triads(n),
            Some(list) => {
                if list.is_empty() {
                    return Err(LocalizationError::InvalidParameter {
                        name: "triads",
                        value: 0.0,
                        reason: "empty triad list",
                    });
                }
                let mut v = list
                    .iter()
                    .map(|r| Triad::from_robots(*r, n))
                    .collect::<Result<Vec<_>>>()?;
                v.sort();
                v.dedup();
                v
            }
        };
        // A count beyond `MAX_SAMPLES` is refused by the bank's own check, below.
        let bank_draws = params.samples.saturating_mul(chosen.len());
        if params.method.is_monte_carlo() && params.samples <= MAX_SAMPLES && bank_draws > MAX_BANK_DRAWS {
            return Err(LocalizationError::MonteCarloTooLarge {
                samples: params.samples,
                triads: chosen.len(),
                max_draws: MAX_BANK_DRAWS,
            });
        }
        let bank = if params.method.is_monte_carlo() {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(params.seed);
            Some(SampleBank::draw(stations, station_cov, params.samples, &mut rng)?)
        } else {
            None
        };
        let mut triads = Vec::new();
        let mut skipped = Vec::new();
        for triad in chosen {
            let idx = triad.indices();
            let made = TriadUncertainty::new(
                idx.map(|i| stations[i]),
                idx.map(|i| station_cov[i]),
                params.noise.sigma_l_m,
            )
            .and_then(|u| {
                let b = bank.as_ref().map(|b| TriadBank::new(b, idx, &u)).transpose()?;
                Ok((u, b))
            });
            match made {
                Ok((uncertainty, bank)) => triads.push(MapTriad {
                    triad,
                    uncertainty,
                    bank,
                }),
                Err(e) => skipped.push((triad, e)),
            }
        }
        if triads.is_empty() {
            return Err(skipped.swap_remove(0).1);
        }
        Ok(Self {
            method: params.method,
            triads,
            skipped,
        })
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The usable triads, in Table 9.1 order.
    pub fn triads(&self) -> Vec<Triad> {
        self.triads.iter().map(|t| t.triad).collect()
    }

    /// The triads that could not be used, with why.
    pub fn skipped(&self) -> &[(Triad, LocalizationError)] {
        &self.skipped
    }

    fn eval(&self, t: &MapTriad, receiver: &Vector3<f64>) -> Result<f64> {
        match (self.method, &t.bank) {
            (Method::Exact, _) => solvability_exact(&t.uncertainty, receiver),
            (Method::Pairwise, _) => solvability_pairwise(&t.uncertainty, receiver),
            (Method::ExactMc, Some(b)) => b.solvability_exact_mc(receiver),
            (Method::PairwiseMc, Some(b)) => b.solvability_pairwise_mc(receiver),
            (_, None) => Err(LocalizationError::InvalidParameter {
                name: "samples",
                value: 0.0,
                reason: "Monte Carlo mapper without samples",
            }),
        }
    }

    /// `SM_abc(p_u)` of one of the usable triads; errors if `triad` is not
    /// one of them.
    pub fn triad_solvability(&self, triad: Triad, receiver: &Vector3<f64>) -> Result<f64> {
        let t = self
            .triads
            .iter()
            .find(|t| t.triad == triad)
            .ok_or(LocalizationError::InvalidTriad {
                robots: triad.robots,
                n_robots: 0,
            })?;
        self.eval(t, receiver)
    }

    /// Eq. (7.20): the best solvability over the usable triads at `receiver`,
    /// and the triad that attains it (lowest number on ties).
    ///
    /// This is the thesis' maximum over triads, as Eq. (7.20) writes it. The
    /// thesis' reason for it, that only one formation needs to compute, asks
    /// for `P(at least one triad solves)`, which is at least this maximum:
    /// the map is a lower bound of "some triad works". In a Monte
    /// Carlo check (not a test here) for the five robots of Eq. (9.1)-(9.5)
    /// with sigma 0.1 m, the union exceeded the maximum by 0.23 on average
    /// and 0.47 at worst. The
    /// union is not computed here (it needs the joint draws of all triads).
    pub fn best(&self, receiver: &Vector3<f64>) -> Result<(f64, Triad)> {
        let mut best: Option<(f64, Triad)> = None;
        for t in &self.triads {
            let sm = self.eval(t, receiver)?;
            if best.is_none_or(|(b, _)| sm > b) {
                best = Some((sm, t.triad));
                if sm >= 1.0 {
                    // Nothing later can be strictly better.
                    break;
                }
            }
        }
        best.ok_or(LocalizationError::TooFewStations { needed: 3, got: 0 })
    }

    /// The map of [`Self::best`] over `points`, in parallel. Errors on the
    /// first non-finite point.
    pub fn map(&self, points: &[Vector3<f64>]) -> Result<SolvabilityMap> {
        check_points(points)?;
        let out = points
            .par_iter()
            .map(|p| self.best(p))
            .collect::<Result<Vec<_>>>()?;
        let (sm, triad) = out.into_iter().unzip();
        Ok(SolvabilityMap {
            points: points.to_vec(),
            sm,
            triad,
        })
    }

    /// The map of one triad over `points`, in parallel (`SM_abc(forall p_u)`,
    /// Eq. 7.3).
    pub fn triad_map(&self, triad: Triad, points: &[Vector3<f64>]) -> Result<Vec<f64>> {
        check_points(points)?;
        points
            .par_iter()
            .map(|p| self.triad_solvability(triad, p))
            .collect()
    }
}

fn check_points(points: &[Vector3<f64>]) -> Result<()> {
    if points.iter().any(|p| p.iter().any(|c| !c.is_finite())) {
        return Err(LocalizationError::NonFinite {
            what: "receiver position",
        });
    }
    Ok(())
}

/// Eq. (7.20) over `points`: the best-triad map of a formation with
/// `params.noise` on every station (see [`SolvabilityMapper`]).
pub fn solvability_map(
    stations: &[Vector3<f64>],
    points: &[Vector3<f64>],
    params: &MapParams,
) -> Result<SolvabilityMap> {
    SolvabilityMapper::new(stations, params)?.map(points)
}
