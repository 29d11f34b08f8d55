//! Colours and sizes shared by the MCAP scene and the Rerun entities, so both viewers draw a
//! run alike.

/// An sRGB colour with alpha, each in 0..=255.
pub(crate) type Rgba = [u8; 4];

/// Walls.
pub(crate) const WALL: Rgba = [150, 150, 160, 255];
/// Low-friction floor patches.
pub(crate) const FLOOR_PATCH: Rgba = [90, 140, 220, 90];
/// True bodies.
pub(crate) const TRUTH: Rgba = [40, 40, 40, 255];
/// A robot's own estimate.
pub(crate) const ROBOT_ESTIMATE: Rgba = [60, 170, 230, 150];
/// Camera ranges of robots in the chosen triad.
pub(crate) const RAY_IN_TRIAD: Rgba = [40, 200, 60, 255];
/// Camera ranges of the other robots.
pub(crate) const RAY_OTHER: Rgba = [170, 170, 170, 200];
/// The chosen triad.
pub(crate) const TRIAD: Rgba = [40, 200, 60, 255];
/// LRF points.
pub(crate) const LRF: Rgba = [230, 60, 60, 255];
/// The formation centre.
pub(crate) const FORMATION: Rgba = [240, 200, 30, 255];
/// ±3σ bands and the NEES χ² band in the time series.
pub(crate) const BAND: Rgba = [150, 150, 150, 255];

/// One colour per estimator, by its index in the run header (cycled).
const ESTIMATOR_PALETTE: [Rgba; 6] = [
    [255, 127, 14, 255],
    [148, 103, 189, 255],
    [23, 190, 207, 255],
    [214, 39, 40, 255],
    [188, 189, 34, 255],
    [227, 119, 194, 255],
];

/// The colour of the estimator at `index` in [`crate::RunHeader::estimators`].
pub(crate) fn estimator_colour(index: usize) -> Rgba {
    ESTIMATOR_PALETTE[index % ESTIMATOR_PALETTE.len()]
}

/// Covariance ellipsoids are drawn at this many standard deviations.
pub(crate) const COVARIANCE_SIGMAS: f64 = 2.0;

/// Height at which robots' covariance ellipses are drawn, m.
pub(crate) const ROBOT_ELLIPSE_THICKNESS_M: f64 = 0.01;

/// A colour as Foxglove's 0..1 floats.
pub(crate) fn fg_colour(c: Rgba) -> foxglove::schemas::Color {
    foxglove::schemas::Color {
        r: f64::from(c[0]) / 255.0,
        g: f64::from(c[1]) / 255.0,
        b: f64::from(c[2]) / 255.0,
        a: f64::from(c[3]) / 255.0,
    }
}
