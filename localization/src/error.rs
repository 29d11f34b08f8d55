//! The one error type of the localization crate.

use thiserror::Error;

/// Everything that can go wrong in the localization math. Degenerate geometry is
/// reported here, never as NaN.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LocalizationError {
    /// An input (position, range, sigma, ...) is NaN or infinite.
    #[error("non-finite input: {what}")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// The three stations are (nearly) collinear: the base triangle has no area
    /// relative to its size (Eq. 3.12).
    #[error("collinear stations: base triangle area {area_m2:.3e} m^2 (relative {relative:.3e})")]
    Collinear {
        /// Area of the base triangle.
        area_m2: f64,
        /// Area divided by the squared longest side.
        relative: f64,
    },
    /// Two range spheres do not intersect (Eq. 3.13-3.14). Stations are numbered
    /// from 0 within the triad.
    #[error("range spheres of stations {} and {} do not intersect", pair.0, pair.1)]
    NoIntersection {
        /// The pair of stations within the triad.
        pair: (usize, usize),
    },
    /// The Cayley-Menger determinant D(p1,p2,p3,pu) is negative: the receiver
    /// has no real height above the base plane: the radicand of Eq. (3.8) is
    /// negative (the spheres meet in pairs but share no point; not one of
    /// Alg. 2's checks, which the thesis does not make).
    #[error("no real height: D(p1,p2,p3,pu) = {cm_det:.3e} < 0")]
    NoRealHeight {
        /// The Cayley-Menger determinant.
        cm_det: f64,
    },
    /// A parameter is outside its valid range (negative sigma, zero particles, ...).
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A matrix that must be positive definite is not.
    #[error("matrix not positive definite: {what}")]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
    },
    /// Fewer stations than an operation needs.
    #[error("need at least {needed} stations, got {got}")]
    TooFewStations {
        /// How many are needed.
        needed: usize,
        /// How many were given.
        got: usize,
    },
    /// More stations than the triad enumeration takes ([`crate::triad::MAX_STATIONS`]).
    #[error("at most {max} stations (C({max},3) triads), got {got}")]
    TooManyStations {
        /// The limit.
        max: usize,
        /// How many were given.
        got: usize,
    },
    /// A Monte Carlo solvability map whose sample bank (samples × triads draws, 48 bytes each)
    /// would exceed [`crate::solvability::MAX_BANK_DRAWS`].
    #[error(
        "a Monte Carlo map of {samples} samples per point for {triads} triads keeps {} draws, more \
         than the {max_draws} (48 bytes each) it may: use fewer samples or fewer stations",
        samples.saturating_mul(*triads)
    )]
    MonteCarloTooLarge {
        /// Samples per point asked for.
        samples: usize,
        /// Triads of the map.
        triads: usize,
        /// The limit on samples × triads.
        max_draws: usize,
    },
    /// A measurement was rejected by the Mahalanobis (NIS) gate.
    #[error("measurement gated out: NIS {nis:.3} > threshold {threshold:.3}")]
    Gated {
        /// The normalised innovation squared.
        nis: f64,
        /// The chi-square threshold.
        threshold: f64,
    },
    /// The base plane of the triad is (nearly) vertical, so "above" and "below"
    /// relative to world +z are undefined (Alg. 1 / Eq. 3.11 cannot pick a side).
    #[error("vertical base plane: unit normal z-component {normal_z:.3e}")]
    VerticalBasePlane {
        /// z-component of the unit base-plane normal.
        normal_z: f64,
    },
    /// The geometry is too ill-conditioned for a derivative-based quantity
    /// (Jacobian, DOP): receiver in the base plane, on a station, ...
    #[error("ill-conditioned geometry: {what} = {value:.3e}")]
    IllConditioned {
        /// Which quantity is (near) singular.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// Three side lengths that no triangle has: the longest exceeds the sum of
    /// the other two (Eq. 10.6 would need |cos| > 1).
    #[error("impossible triangle: sides l12 = {l12_m} m, l13 = {l13_m} m, l23 = {l23_m} m")]
    ImpossibleTriangle {
        /// Distance between robots 1 and 2.
        l12_m: f64,
        /// Distance between robots 1 and 3.
        l13_m: f64,
        /// Distance between robots 2 and 3.
        l23_m: f64,
    },
    /// A triad names robots that do not exist or names one robot twice
    /// (robots are numbered from 1, Table 9.1).
    #[error("invalid triad f{}{}{} for {n_robots} robots", robots[0], robots[1], robots[2])]
    InvalidTriad {
        /// The robot ids as given.
        robots: [usize; 3],
        /// How many robots the formation has.
        n_robots: usize,
    },
    /// A triad number outside 1..=C(n,3) (Table 9.1).
    #[error("triad number {number} outside 1..={count}")]
    TriadNumberOutOfRange {
        /// The number asked for.
        number: usize,
        /// How many triads there are.
        count: usize,
    },
    /// Every candidate triad failed (collinear, unsolvable, ...).
    #[error("no usable triad among {candidates} candidates")]
    NoValidTriad {
        /// How many triads were tried.
        candidates: usize,
    },
    /// A scorer or model does not provide what was asked of it.
    #[error("not supported: {what}")]
    Unsupported {
        /// What is missing.
        what: &'static str,
    },
    /// An update that failed in a recorded run, read back from the recording: the run's
    /// own error, by its message.
    #[error("failed in the recorded run: {message}")]
    Recorded {
        /// The message the recording holds.
        message: String,
    },
}
