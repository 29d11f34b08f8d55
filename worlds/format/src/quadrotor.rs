//! `[quadrotor]`: the UAV to be localised: its physical constants, controller gains, start pose,
//! reference path and whether its position loop is closed on the estimate or on ground truth.

use robots::{PathSpec, QuadrotorController, QuadrotorGains, QuadrotorParams};
use serde::Deserialize;

use crate::check::{self, Check};
use crate::field_path::FieldPath;

/// A pose in 3D with yaw only (the quadrotor starts level), TOML
/// `{ x_m = 0.0, y_m = 0.0, z_m = 0.0, yaw_rad = 0.0 }`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose3 {
    /// x \[m\].
    pub x_m: f64,
    /// y \[m\].
    pub y_m: f64,
    /// Height above the floor \[m\], at least 0.
    #[serde(default)]
    pub z_m: f64,
    /// Heading about z \[rad\].
    #[serde(default)]
    pub yaw_rad: f64,
}

/// What the quadrotor's position controller is fed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Feedback {
    /// `"truth"` (default): the simulator's ground truth, so the flight does not depend on the
    /// localisation being tested.
    #[default]
    Truth,
    /// `"estimate"`: the multi-robot localisation estimate (the closed loop of the thesis'
    /// title); needs `[localization] enabled = true`.
    Estimate,
}

/// `[quadrotor]`.
///
/// ```toml
/// [quadrotor]
/// start = { x_m = 0.0, y_m = 0.0, z_m = 0.0 }
/// path = { kind = "hold", position = [0.0, 0.0, 1.5] }
/// feedback = "truth"
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadrotorSpec {
    /// Mass, inertia, rotor constants (defaults of the `robots` crate, a ~1 kg X-quad).
    #[serde(default)]
    pub params: QuadrotorParams,
    /// Cascaded controller gains.
    #[serde(default)]
    pub gains: QuadrotorGains,
    /// Start pose; the quadrotor starts at rest. Default: on the floor at the origin.
    #[serde(default)]
    pub start: Pose3,
    /// Reference path, world frame, absolute heights (`z`).
    pub path: PathSpec,
    /// Position feedback. Default `"truth"`.
    #[serde(default)]
    pub feedback: Feedback,
}

impl QuadrotorSpec {
    pub(crate) fn validate(&self, path: &FieldPath, duration_s: f64) -> Check {
        let start = path.key("start");
        crate::path::within_extent(&start.key("x_m"), self.start.x_m)?;
        crate::path::within_extent(&start.key("y_m"), self.start.y_m)?;
        check::in_closed(&start.key("z_m"), self.start.z_m, 0.0, crate::path::MAX_EXTENT_M)?;
        crate::path::angle(&start.key("yaw_rad"), self.start.yaw_rad)?;
        validate_vehicle(path, &self.params, &self.gains)?;
        crate::path::validate_path(&path.key("path"), &self.path, duration_s)?;
        let first = self.path.start_position();
        if first[2] < 0.0 {
            return Err(check::out_of_range(
                path.key("path"),
                format!("the path starts below the floor, at z = {} m", first[2]),
            ));
        }
        Ok(())
    }
}

/// The `robots` crate's own checks of what the simulator builds from `params` and `gains` (the
/// rotor lag, the mixer and the cascaded controller: `mrl run` refuses what they refuse), with
/// its field names as paths under `quadrotor.params` and `quadrotor.gains`.
fn validate_vehicle(path: &FieldPath, params: &QuadrotorParams, gains: &QuadrotorGains) -> Check {
    let params_path = path.key("params");
    params
        .validate()
        .map_err(|e| check::from_robots(&params_path, e))?;
    gains
        .validate()
        .map_err(|e| check::from_robots(&path.key("gains"), e))?;
    // What the checks above leave to the constructors (the mixer must be invertible).
    QuadrotorController::new(params.clone(), gains.clone())
        .map(|_| ())
        .map_err(|e| check::from_robots(&params_path, e))
}
