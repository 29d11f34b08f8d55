//! Robot triads f_abc (Ch. 8.1, Table 9.1) and the policies that choose which
//! triad trilaterates the receiver (Ch. 8.2, Sec. 9.1).
//!
//! A formation of `n` robots has C(n,3) triads. They are numbered from 1 in
//! lexicographic order of their (1-based, sorted) robot ids, which is the order
//! of Table 9.1: for five robots f123 = 1, f124 = 2, f125 = 3, f134 = 4,
//! f135 = 5, f145 = 6, f234 = 7, f235 = 8, f245 = 9, f345 = 10.
//!
//! The [`TriadSelector`] holds the current triad and applies a [`TriadPolicy`];
//! the scores it needs (DOP, SEP, solvability) come from a [`TriadScorer`], so
//! the selector does not depend on how they are computed.

use std::fmt;

use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;

use crate::propagation::{StationCovariances, dop, sep_at};
use crate::trilateration::TrilaterationConfig;
use crate::{LocalizationError, Result};

/// Number of triads of `n_robots` robots, C(n,3) (Eq. 8.1).
pub fn triad_count(n_robots: usize) -> usize {
    if n_robots < 3 {
        0
    } else {
        n_robots * (n_robots - 1) * (n_robots - 2) / 6
    }
}

/// Binomial coefficient C(n,2) (0 below 2).
fn pairs(n: usize) -> usize {
    if n < 2 { 0 } else { n * (n - 1) / 2 }
}

/// Three robots f_abc that trilaterate together (Eq. 8.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Triad {
    /// 1-based robot ids, sorted ascending (robot 1 is `p_1` of the thesis).
    pub robots: [usize; 3],
    /// The triad's number in Table 9.1 (1-based, lexicographic order).
    pub number: usize,
}

impl Triad {
    /// The triad of the given 1-based robot ids (any order) among `n_robots`
    /// robots, with its Table 9.1 number. Errors if an id is 0, above
    /// `n_robots`, or repeated.
    pub fn from_robots(robots: [usize; 3], n_robots: usize) -> Result<Self> {
        let mut sorted = robots;
        sorted.sort_unstable();
        let [a, b, c] = sorted;
        if a == 0 || c > n_robots || a == b || b == c {
            return Err(LocalizationError::InvalidTriad { robots, n_robots });
        }
        // Lexicographic rank: triads starting with a smaller first id, then
        // those with the same first id and a smaller second id, then the third.
        let before_a: usize = (1..a).map(|i| pairs(n_robots - i)).sum();
        let before_b: usize = (a + 1..b).map(|j| n_robots - j).sum();
        let before_c = c - b - 1;
        Ok(Self {
            robots: sorted,
            number: before_a + before_b + before_c + 1,
        })
    }

    /// The triad with Table 9.1 number `number` (1-based) among `n_robots`
    /// robots.
    pub fn from_number(number: usize, n_robots: usize) -> Result<Self> {
        let count = triad_count(n_robots);
        if number == 0 || number > count {
            return Err(LocalizationError::TriadNumberOutOfRange { number, count });
        }
        TriadIter::new(n_robots)
            .nth(number - 1)
            .ok_or(LocalizationError::TriadNumberOutOfRange { number, count })
    }

    /// 0-based indices of the three robots into a slice of stations.
    pub fn indices(&self) -> [usize; 3] {
        self.robots.map(|r| r - 1)
    }

    /// The three station positions of this triad, taken from the positions of
    /// all robots (`stations[i]` is robot `i + 1`).
    pub fn stations(&self, stations: &[Vector3<f64>]) -> Result<[Vector3<f64>; 3]> {
        let [i, j, k] = self.indices();
        match (stations.get(i), stations.get(j), stations.get(k)) {
            (Some(a), Some(b), Some(c)) => Ok([*a, *b, *c]),
            _ => Err(LocalizationError::InvalidTriad {
                robots: self.robots,
                n_robots: stations.len(),
            }),
        }
    }
}

impl fmt::Display for Triad {
    /// Writes `f123`-style names (DESIGN.md conventions).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [a, b, c] = self.robots;
        write!(f, "f{a}{b}{c}")
    }
}

/// Allocation-free iterator over all triads of `n` robots in Table 9.1 order.
#[derive(Debug, Clone)]
pub struct TriadIter {
    n_robots: usize,
    next: Option<[usize; 3]>,
    number: usize,
}

impl TriadIter {
    /// Iterator over the C(n,3) triads of `n_robots` robots (empty below 3).
    pub fn new(n_robots: usize) -> Self {
        Self {
            n_robots,
            next: (n_robots >= 3).then_some([1, 2, 3]),
            number: 1,
        }
    }
}

impl Iterator for TriadIter {
    type Item = Triad;

    fn next(&mut self) -> Option<Triad> {
        let robots = self.next?;
        let n = self.n_robots;
        let [a, b, c] = robots;
        self.next = if c < n {
            Some([a, b, c + 1])
        } else if b + 1 < n {
            Some([a, b + 1, b + 2])
        } else if a + 2 < n {
            Some([a + 1, a + 2, a + 3])
        } else {
            None
        };
        let triad = Triad {
            robots,
            number: self.number,
        };
        self.number += 1;
        Some(triad)
    }
}

/// The most robots (stations) whose triads this crate enumerates: C(32,3) = 4,960 triads, each
/// a map layer or a candidate that triad selection scores every MRL step, so memory and time
/// stay bounded (a 64-robot formation would score 41,664 triads per step).
pub const MAX_STATIONS: usize = 32;

/// All C(n,3) triads of `n_robots` robots in Table 9.1 order (Eq. 8.1).
pub fn all_triads(n_robots: usize) -> Vec<Triad> {
    TriadIter::new(n_robots).collect()
}

/// Eq. (8.2): the three robots with the shortest measured ranges `l_iu`
/// (`ranges_m[i]` is robot `i + 1`). Non-finite and negative ranges are
/// missing readings (a range is a distance; a negative one is a sensor's
/// "no reading" code or garbage, and would otherwise always win) and are
/// never chosen; ties go to the lower robot id. Errors if fewer than three
/// ranges are finite and non-negative.
pub fn nearest_triad(ranges_m: &[f64]) -> Result<Triad> {
    let mut best: [(f64, usize); 3] = [(f64::INFINITY, usize::MAX); 3];
    for (i, &l) in ranges_m.iter().enumerate() {
        if !(l.is_finite() && l >= 0.0) {
            continue;
        }
        // Insert into the sorted top-three.
        let mut item = (l, i + 1);
        for slot in best.iter_mut() {
            if item.0 < slot.0 {
                std::mem::swap(slot, &mut item);
            }
        }
    }
    let finite = best.iter().filter(|(_, id)| *id != usize::MAX).count();
    if finite < 3 {
        return Err(LocalizationError::TooFewStations {
            needed: 3,
            got: finite,
        });
    }
    Triad::from_robots(best.map(|(_, id)| id), ranges_m.len())
}

/// The scores a [`TriadPolicy`] needs, for one triad at one receiver position.
///
/// Each method receives the triad (so an implementation can look up per-robot
/// covariances), its three station positions and the (estimated) receiver
/// position. An `Err` means the triad cannot trilaterate there (collinear,
/// unsolvable, ...): the selector skips it. The default methods return
/// [`LocalizationError::Unsupported`], which the selector does not skip but
/// passes on, so a missing score is never mistaken for a bad triad.
pub trait TriadScorer {
    /// DOP of the triad at the receiver, Eq. (6.8): `log(1/|det U|)`, smaller
    /// is better.
    fn dop(&self, _triad: &Triad, _stations: &[Vector3<f64>; 3], _receiver: &Vector3<f64>) -> Result<f64> {
        Err(LocalizationError::Unsupported { what: "dop score" })
    }

    /// SEP of the propagated covariance `Q_t`, Eq. (6.10), smaller is better.
    fn sep(&self, _triad: &Triad, _stations: &[Vector3<f64>; 3], _receiver: &Vector3<f64>) -> Result<f64> {
        Err(LocalizationError::Unsupported { what: "sep score" })
    }

    /// Solvability `SM_abc(p_u)` in [0, 1], Eq. (7.2), larger is better.
    fn solvability(
        &self,
        _triad: &Triad,
        _stations: &[Vector3<f64>; 3],
        _receiver: &Vector3<f64>,
    ) -> Result<f64> {
        Err(LocalizationError::Unsupported {
            what: "solvability score",
        })
    }

    /// Whether the triad can trilaterate at the receiver at all, used by the
    /// `nearest` policy. The default asks [`TriadScorer::dop`] and treats an
    /// unsupported DOP as "usable".
    fn check(&self, triad: &Triad, stations: &[Vector3<f64>; 3], receiver: &Vector3<f64>) -> Result<()> {
        match self.dop(triad, stations, receiver) {
            Ok(_) | Err(LocalizationError::Unsupported { .. }) => Ok(()),
            Err(e) => Err(e),
        }
    }
}

/// A solvability oracle for [`GeometryScorer`]: `SM_abc(p_u)` of a triad.
pub type TriadSolvabilityFn<'a> = &'a dyn Fn(&Triad, &[Vector3<f64>; 3], &Vector3<f64>) -> Result<f64>;

/// The default [`TriadScorer`]: DOP by [`crate::propagation::dop`] (Eq. 6.8),
/// SEP by [`crate::propagation::sep_det`] (Eq. 6.10) of the `Q_t` that
/// [`crate::propagation::trilaterate_with_covariance`] propagates (Eq. 6.1),
/// and solvability from a pluggable function (Ch. 7 lives elsewhere).
///
/// SEP is evaluated at the receiver estimate: the ranges fed to the
/// propagation are the distances from the stations to that estimate.
#[derive(Clone, Copy)]
pub struct GeometryScorer<'a> {
    station_covariances: &'a [Matrix3<f64>],
    range_var_m2: &'a [f64],
    trilateration: TrilaterationConfig,
    solvability: Option<TriadSolvabilityFn<'a>>,
}

impl fmt::Debug for GeometryScorer<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("GeometryScorer")
            .field("station_covariances", &self.station_covariances)
            .field("range_var_m2", &self.range_var_m2)
            .field("trilateration", &self.trilateration)
            .field("solvability", &self.solvability.is_some())
            .finish()
    }
}

impl<'a> GeometryScorer<'a> {
    /// A scorer with the position covariance `Sigma_pi` (Eq. 6.3) and range
    /// variance `sigma_li^2` (Eq. 6.4) of every robot (`[i]` is robot `i + 1`).
    /// Errors if the two slices differ in length.
    pub fn new(station_covariances: &'a [Matrix3<f64>], range_var_m2: &'a [f64]) -> Result<Self> {
        if station_covariances.len() != range_var_m2.len() {
            return Err(LocalizationError::InvalidParameter {
                name: "range_var_m2",
                value: range_var_m2.len() as f64,
                reason: "needs one range variance per station covariance",
            });
        }
        Ok(Self {
            station_covariances,
            range_var_m2,
            trilateration: TrilaterationConfig::default(),
            solvability: None,
        })
    }

    /// Uses `config` for the trilateration behind SEP (side, collinearity).
    pub fn with_trilateration(mut self, config: TrilaterationConfig) -> Self {
        self.trilateration = config;
        self
    }

    /// Uses `solvability` for [`TriadScorer::solvability`].
    pub fn with_solvability(mut self, solvability: TriadSolvabilityFn<'a>) -> Self {
        self.solvability = Some(solvability);
        self
    }

    /// `Q_Sigma` blocks (Eq. 6.2) of one triad.
    fn covariances(&self, triad: &Triad) -> Result<StationCovariances> {
        let [i, j, k] = triad.indices();
        let cov = |i: usize| self.station_covariances.get(i).copied();
        let var = |i: usize| self.range_var_m2.get(i).copied();
        match (cov(i), cov(j), cov(k), var(i), var(j), var(k)) {
            (Some(a), Some(b), Some(c), Some(x), Some(y), Some(z)) => Ok(StationCovariances {
                stations: [a, b, c],
                range_var_m2: [x, y, z],
            }),
            _ => Err(LocalizationError::InvalidTriad {
                robots: triad.robots,
                n_robots: self.station_covariances.len(),
            }),
        }
    }
}

impl TriadScorer for GeometryScorer<'_> {
    fn dop(&self, _triad: &Triad, stations: &[Vector3<f64>; 3], receiver: &Vector3<f64>) -> Result<f64> {
        dop(stations, receiver)
    }

    fn sep(&self, triad: &Triad, stations: &[Vector3<f64>; 3], receiver: &Vector3<f64>) -> Result<f64> {
        let q = self.covariances(triad)?;
        sep_at(stations, receiver, &q, &self.trilateration)
    }

    fn solvability(
        &self,
        triad: &Triad,
        stations: &[Vector3<f64>; 3],
        receiver: &Vector3<f64>,
    ) -> Result<f64> {
        match self.solvability {
            Some(f) => f(triad, stations, receiver),
            None => Err(LocalizationError::Unsupported {
                what: "solvability (no solvability function given to GeometryScorer)",
            }),
        }
    }
}

/// How the triad is chosen (Ch. 8.2). Deserialises from an internally tagged
/// table, e.g. `{ kind = "dop-threshold", threshold = 3.0, order = [1, 7, 10] }`
/// or `{ kind = "nearest" }`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TriadPolicy {
    /// Eq. (8.2): the three robots nearest to the (estimated) receiver. The
    /// thesis takes the three shortest measured ranges (see [`nearest_triad`]);
    /// the selector uses distances to the receiver estimate, skipping triads
    /// the scorer rejects, i.e. it returns the usable triad with the smallest
    /// sum of distances (the three nearest when they are usable).
    Nearest,
    /// Sec. 8.2 and 9.1: keep the current triad while its DOP is below
    /// `threshold`; once it reaches the threshold (or the triad fails), switch
    /// to the first triad of `order` whose DOP is below the threshold.
    ///
    /// The thesis says only "change to the next formation suited for
    /// trilateration with a smaller DOP value". When no triad of `order` is
    /// below the threshold, the selector takes the one with the lowest DOP if
    /// that is lower than the current triad's, else it keeps the current triad.
    /// Triads not in `order` are never chosen (Sec. 9.2 lists only four); the
    /// first triad is `order[0]` (Sec. 9.1 starts with f123).
    DopThreshold {
        /// `DOP_thres`; Sec. 9.1 uses 3.
        #[serde(default = "default_dop_threshold")]
        threshold: f64,
        /// Table 9.1 numbers in order of preference; Sec. 9.1 uses
        /// {1, 7, 10, 2, 4, 3, 8, 9, 6, 5}.
        order: Vec<usize>,
    },
    /// The triad minimising SEP of the propagated covariance `Q_t` (Eq. 6.10).
    MinSep,
    /// The triad maximising the solvability at the receiver (Eq. 7.2).
    MaxSolvability,
}

/// When no triad of the order is below the DOP threshold, the selector moves
/// to the lowest-DOP triad only if it beats the current one by this much (DOP
/// is `-ln |det U|`, Eq. 6.8, so 0.05 lower is a `|det U|` about 5 % larger,
/// an error volume `|det U^-1|` about 5 % smaller). The
/// thesis says nothing about this case; without a margin two triads of nearly
/// equal DOP (f123 and f124 both at 2.20 at x = -10 m in linear_five, were the
/// threshold lower) would swap at the 100 Hz step rate on noise alone.
pub const DOP_SWITCH_MARGIN: f64 = 0.05;

fn default_dop_threshold() -> f64 {
    SEC_9_1_DOP_THRESHOLD
}

/// The DOP threshold of Sec. 9.1.
pub const SEC_9_1_DOP_THRESHOLD: f64 = 3.0;

/// The triad order of Sec. 9.1 (Table 9.1 numbers).
pub const SEC_9_1_ORDER: [usize; 10] = [1, 7, 10, 2, 4, 3, 8, 9, 6, 5];

impl TriadPolicy {
    /// The DOP-threshold policy of Sec. 9.1: threshold 3, order
    /// {1, 7, 10, 2, 4, 3, 8, 9, 6, 5}.
    pub fn sec_9_1() -> Self {
        Self::DopThreshold {
            threshold: SEC_9_1_DOP_THRESHOLD,
            order: SEC_9_1_ORDER.to_vec(),
        }
    }
}

/// Chooses the triad that trilaterates, keeping the current choice as state
/// (needed by the DOP-threshold policy of Sec. 8.2).
#[derive(Debug, Clone)]
pub struct TriadSelector {
    policy: TriadPolicy,
    /// The `order` of a DOP-threshold policy as triads (empty otherwise).
    order: Vec<Triad>,
    n_robots: usize,
    current: Option<Triad>,
}

/// A score that is `Ok` but not finite counts as a failed triad.
fn finite_score(score: Result<f64>) -> Result<Option<f64>> {
    match score {
        Ok(s) if s.is_finite() => Ok(Some(s)),
        Ok(_) => Ok(None),
        Err(e @ LocalizationError::Unsupported { .. }) => Err(e),
        Err(_) => Ok(None),
    }
}

impl TriadSelector {
    /// A selector for a formation of `n_robots` robots. Errors if there are
    /// fewer than three robots, or a DOP-threshold policy has a threshold that
    /// is not finite and positive (the DOP of Eq. 6.8, `log(1/|det U|)` of
    /// unit vectors, is never negative, so no triad could ever be below a
    /// threshold <= 0; Sec. 9.1 uses 3), an empty order or a number outside
    /// Table 9.1.
    pub fn new(policy: TriadPolicy, n_robots: usize) -> Result<Self> {
        if n_robots < 3 {
            return Err(LocalizationError::TooFewStations {
                needed: 3,
                got: n_robots,
            });
        }
        let mut order = Vec::new();
        if let TriadPolicy::DopThreshold {
            threshold,
            order: numbers,
        } = &policy
        {
            if !(threshold.is_finite() && *threshold > 0.0) {
                return Err(LocalizationError::InvalidParameter {
                    name: "threshold",
                    value: *threshold,
                    reason: "DOP threshold must be finite and positive",
                });
            }
            if numbers.is_empty() {
                return Err(LocalizationError::InvalidParameter {
                    name: "order",
                    value: 0.0,
                    reason: "triad order must not be empty",
                });
            }
            for &number in numbers {
                order.push(Triad::from_number(number, n_robots)?);
            }
        }
        Ok(Self {
            policy,
            order,
            n_robots,
            current: None,
        })
    }

    /// The policy this selector applies.
    pub fn policy(&self) -> &TriadPolicy {
        &self.policy
    }

    /// The triad chosen by the last successful [`TriadSelector::select`].
    pub fn current(&self) -> Option<Triad> {
        self.current
    }

    /// Forgets the current triad; the next selection starts afresh.
    pub fn reset(&mut self) {
        self.current = None;
    }

    /// Chooses the triad for the receiver at `receiver_estimate`, given the
    /// positions of all robots (`stations[i]` is robot `i + 1`). Triads whose
    /// score fails or is not finite are skipped; if none is usable the
    /// current triad is kept and [`LocalizationError::NoValidTriad`] returned.
    pub fn select(
        &mut self,
        stations: &[Vector3<f64>],
        receiver_estimate: &Vector3<f64>,
        scorer: &impl TriadScorer,
    ) -> Result<Triad> {
        if stations.len() != self.n_robots {
            return Err(LocalizationError::InvalidParameter {
                name: "stations",
                value: stations.len() as f64,
                reason: "number of stations differs from the selector's robot count",
            });
        }
        if !receiver_estimate.iter().all(|v| v.is_finite()) {
            return Err(LocalizationError::NonFinite {
                what: "receiver estimate",
            });
        }
        let chosen = match &self.policy {
            TriadPolicy::Nearest => self.nearest(stations, receiver_estimate, scorer)?,
            TriadPolicy::DopThreshold { threshold, .. } => {
                self.dop_threshold(*threshold, stations, receiver_estimate, scorer)?
            }
            TriadPolicy::MinSep => self.best_by(stations, receiver_estimate, |t, s, r| {
                scorer.sep(t, s, r).map(|sep| -sep)
            })?,
            TriadPolicy::MaxSolvability => {
                self.best_by(stations, receiver_estimate, |t, s, r| scorer.solvability(t, s, r))?
            }
        };
        self.current = Some(chosen);
        Ok(chosen)
    }

    fn no_valid(&self) -> LocalizationError {
        LocalizationError::NoValidTriad {
            candidates: triad_count(self.n_robots),
        }
    }

    /// Smallest sum of distances among usable triads; ties to the lower number.
    fn nearest(
        &self,
        stations: &[Vector3<f64>],
        receiver: &Vector3<f64>,
        scorer: &impl TriadScorer,
    ) -> Result<Triad> {
        let mut best: Option<(f64, Triad)> = None;
        for triad in TriadIter::new(self.n_robots) {
            let s = triad.stations(stations)?;
            let sum: f64 = s.iter().map(|p| (p - receiver).norm()).sum();
            if !sum.is_finite() || best.is_some_and(|(b, _)| sum >= b) {
                continue;
            }
            match scorer.check(&triad, &s, receiver) {
                Ok(()) => best = Some((sum, triad)),
                Err(e @ LocalizationError::Unsupported { .. }) => return Err(e),
                Err(_) => {}
            }
        }
        best.map(|(_, t)| t).ok_or_else(|| self.no_valid())
    }

    /// Largest score among all triads; ties to the lower number.
    fn best_by(
        &self,
        stations: &[Vector3<f64>],
        receiver: &Vector3<f64>,
        score: impl Fn(&Triad, &[Vector3<f64>; 3], &Vector3<f64>) -> Result<f64>,
    ) -> Result<Triad> {
        let mut best: Option<(f64, Triad)> = None;
        for triad in TriadIter::new(self.n_robots) {
            let s = triad.stations(stations)?;
            if let Some(v) = finite_score(score(&triad, &s, receiver))?
                && best.is_none_or(|(b, _)| v > b)
            {
                best = Some((v, triad));
            }
        }
        best.map(|(_, t)| t).ok_or_else(|| self.no_valid())
    }

    /// The DOP-threshold rule of Sec. 8.2 / 9.1 (see [`TriadPolicy::DopThreshold`]).
    fn dop_threshold(
        &self,
        threshold: f64,
        stations: &[Vector3<f64>],
        receiver: &Vector3<f64>,
        scorer: &impl TriadScorer,
    ) -> Result<Triad> {
        let dop_of = |t: &Triad| -> Result<Option<f64>> {
            let s = t.stations(stations)?;
            finite_score(scorer.dop(t, &s, receiver))
        };
        let current = match self.current {
            Some(t) => t,
            None => *self.order.first().ok_or_else(|| self.no_valid())?,
        };
        let current_dop = dop_of(&current)?;
        if current_dop.is_some_and(|d| d < threshold) {
            return Ok(current);
        }
        let mut lowest: Option<(f64, Triad)> = None;
        for triad in &self.order {
            let Some(d) = dop_of(triad)? else { continue };
            if d < threshold {
                return Ok(*triad);
            }
            if lowest.is_none_or(|(b, _)| d < b) {
                lowest = Some((d, *triad));
            }
        }
        match (lowest, current_dop) {
            (Some((d, t)), Some(c)) if d < c - DOP_SWITCH_MARGIN => Ok(t),
            (Some((_, t)), None) => Ok(t),
            (_, Some(_)) => Ok(current),
            (None, None) => Err(self.no_valid()),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn numbers_follow_table_9_1_for_five_robots() {
        let names: Vec<String> = all_triads(5).iter().map(|t| t.to_string()).collect();
        let table = [
            "f123", "f124", "f125", "f134", "f135", "f145", "f234", "f235", "f245", "f345",
        ];
        assert_eq!(names, table, "measured {names:?}, Table 9.1 {table:?}");
        for (i, t) in all_triads(5).iter().enumerate() {
            assert_eq!(t.number, i + 1, "{t} numbered {}", t.number);
        }
    }

    #[test]
    fn rank_and_unrank_agree_for_many_robot_counts() {
        for n in 3..=12 {
            let triads = all_triads(n);
            assert_eq!(triads.len(), triad_count(n), "n = {n}");
            for t in &triads {
                let [a, b, c] = t.robots;
                let by_robots = Triad::from_robots([c, a, b], n).unwrap();
                assert_eq!(by_robots, *t, "from_robots of {t} (n = {n})");
                assert_eq!(Triad::from_number(t.number, n).unwrap(), *t, "n = {n}");
            }
        }
    }

    #[test]
    fn rejects_invalid_triads_and_numbers() {
        assert!(matches!(
            Triad::from_robots([1, 1, 2], 5),
            Err(LocalizationError::InvalidTriad { .. })
        ));
        assert!(matches!(
            Triad::from_robots([0, 1, 2], 5),
            Err(LocalizationError::InvalidTriad { .. })
        ));
        assert!(matches!(
            Triad::from_robots([1, 2, 6], 5),
            Err(LocalizationError::InvalidTriad { .. })
        ));
        assert_eq!(
            Triad::from_number(11, 5),
            Err(LocalizationError::TriadNumberOutOfRange {
                number: 11,
                count: 10
            })
        );
        assert!(Triad::from_number(0, 5).is_err());
    }

    #[test]
    fn nearest_triad_takes_the_three_shortest_finite_ranges() {
        let ranges = [5.0, 1.0, f64::NAN, 3.0, 2.0];
        let t = nearest_triad(&ranges).unwrap();
        assert_eq!(t.robots, [2, 4, 5], "measured {t}");
        assert_eq!(t.number, 9);
        assert!(matches!(
            nearest_triad(&[1.0, f64::INFINITY, 2.0]),
            Err(LocalizationError::TooFewStations { needed: 3, got: 2 })
        ));
    }

    #[test]
    fn nearest_triad_treats_negative_ranges_as_missing() {
        // Before: robot 1's -1 m was the "shortest" range and f124 was chosen.
        let t = nearest_triad(&[-1.0, 2.0, 3.0, 0.5]).unwrap();
        assert_eq!(t.robots, [2, 3, 4], "measured {t}");
        assert_eq!(
            nearest_triad(&[-1.0, 2.0, -0.0, 0.5]).unwrap().robots,
            [2, 3, 4],
            "-0.0 is a valid zero range"
        );
        assert!(matches!(
            nearest_triad(&[-1.0, 2.0, -3.0, 0.5]),
            Err(LocalizationError::TooFewStations { needed: 3, got: 2 })
        ));
    }

    #[test]
    fn rejects_a_non_positive_dop_threshold() {
        for threshold in [0.0, -3.0, -0.0, f64::NAN, f64::INFINITY] {
            let policy = TriadPolicy::DopThreshold {
                threshold,
                order: SEC_9_1_ORDER.to_vec(),
            };
            let err = TriadSelector::new(policy, 5).unwrap_err();
            assert!(
                matches!(
                    err,
                    LocalizationError::InvalidParameter {
                        name: "threshold",
                        ..
                    }
                ),
                "threshold {threshold}: {err:?}"
            );
        }
        assert!(TriadSelector::new(TriadPolicy::sec_9_1(), 5).is_ok());
    }

    #[test]
    fn policy_names_deserialise_in_kebab_case() {
        use serde::de::value::{Error, MapDeserializer};
        let parse = |kind: &'static str| {
            let map = MapDeserializer::<_, Error>::new([("kind", kind)].into_iter());
            TriadPolicy::deserialize(map)
        };
        assert_eq!(parse("nearest").unwrap(), TriadPolicy::Nearest);
        assert_eq!(parse("min-sep").unwrap(), TriadPolicy::MinSep);
        assert_eq!(parse("max-solvability").unwrap(), TriadPolicy::MaxSolvability);
        assert!(parse("dop-threshold").is_err(), "order is required");
        assert!(parse("min_sep").is_err());
    }
}
