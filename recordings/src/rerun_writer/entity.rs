//! Entity paths of the Rerun recording.

/// Root of the 3D scene (`ViewCoordinates::RIGHT_HAND_Z_UP`, static).
pub const WORLD: &str = "world";
/// Walls (static `Boxes3D`).
pub const WALLS: &str = "world/walls";
/// Floor patches (static `Boxes3D`).
pub const FLOOR_PATCHES: &str = "world/floor_patches";
/// The quadrotor's true pose (`Transform3D`); its body is `world/uav/truth/body`.
pub const UAV_TRUTH: &str = "world/uav/truth";
/// Camera range lines (`LineStrips3D`), one child per robot.
pub const CAMERA_RAYS: &str = "world/camera_rays";
/// The chosen triad (`LineStrips3D`, closed).
pub const TRIAD: &str = "world/triad";
/// The formation centre (`Points3D`) and `world/formation/heading` (`Arrows3D`).
pub const FORMATION_CENTER: &str = "world/formation/center";
/// Heading of the formation.
pub const FORMATION_HEADING: &str = "world/formation/heading";
/// Solvability slice at the quadrotor's height (`GridMap`).
pub const SOLVABILITY: &str = "world/solvability";
/// Root of the time series.
pub const METRICS: &str = "metrics";
/// Events (`TextLog`).
pub const EVENTS: &str = "events";

/// Robot `id`'s true pose (`Transform3D`); body at `.../body`.
pub fn robot_truth(id: u32) -> String {
    format!("world/robots/robot_{id}/truth")
}
/// Robot `id`'s own estimate (`Transform3D`); body at `.../body`.
pub fn robot_estimate(id: u32) -> String {
    format!("world/robots/robot_{id}/estimate")
}
/// Robot `id`'s 2-sigma x-y covariance ellipse (`Ellipsoids3D`, world coordinates).
pub fn robot_covariance(id: u32) -> String {
    format!("world/robots/robot_{id}/covariance")
}
/// Robot `id`'s LRF points (`Points3D`, world coordinates).
pub fn lrf(id: u32) -> String {
    format!("world/lrf/robot_{id}")
}
/// Robot `id`'s camera range line.
pub fn camera_ray(id: u32) -> String {
    format!("world/camera_rays/robot_{id}")
}
/// An estimator's quadrotor position (`Points3D`).
pub fn uav_estimate(name: &str) -> String {
    format!("world/uav/estimate/{name}")
}
/// An estimator's 2-sigma position ellipsoid (`Ellipsoids3D`).
pub fn uav_covariance(name: &str) -> String {
    format!("world/uav/estimate/{name}/covariance")
}
/// An estimator's error along `axis` ("x", "y", "z"), m.
pub fn error(name: &str, axis: &str) -> String {
    format!("metrics/error_m/{name}/{axis}")
}
/// `side` ("upper" or "lower") of an estimator's ±3σ band on its `axis` error, m:
/// `±3 sqrt(P_aa)` of its position covariance.
pub fn three_sigma(name: &str, axis: &str, side: &str) -> String {
    format!("metrics/three_sigma_m/{name}/{axis}/{side}")
}
/// `side` ("upper" or "lower") of the χ² band that a consistent estimator's NEES stays in
/// 95 % of the time.
pub fn nees_band(side: &str) -> String {
    format!("metrics/nees/chi2_95/{side}")
}
/// An estimator's NEES.
pub fn nees(name: &str) -> String {
    format!("metrics/nees/{name}")
}
/// An estimator's NIS.
pub fn nis(name: &str) -> String {
    format!("metrics/nis/{name}")
}
/// A robot's x-y position error norm, m.
pub fn robot_error(id: u32) -> String {
    format!("metrics/robot_error_m/robot_{id}")
}
/// DOP.
pub const DOP: &str = "metrics/dop";
/// SEP, m.
pub const SEP: &str = "metrics/sep_m";
/// Solvability.
pub const SOLVABILITY_VALUE: &str = "metrics/solvability";
/// Table 9.1 number of the chosen triad.
pub const TRIAD_NUMBER: &str = "metrics/triad";
