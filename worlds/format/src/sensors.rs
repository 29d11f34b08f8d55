//! `[sensors]`: the wheel encoders' noise (`[sensors.encoder]`), the laser range finder
//! (`[sensors.lrf]`) and the upward range camera (`[sensors.camera]`), shared by all robots.

use robots::robot_ekf::RobotEkfConfig;
use robots::scan_match::ScanMatchConfig;
use robots::{OdometryNoise, RobotsError};
use serde::Deserialize;

use crate::check::{self, Check};
use crate::field_path::FieldPath;

/// `[sensors]`: every sub-table is optional and defaults to the thesis' values.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensors {
    /// `[sensors.encoder]`.
    pub encoder: EncoderSensor,
    /// `[sensors.lrf]`.
    pub lrf: LrfSensor,
    /// `[sensors.camera]`.
    pub camera: CameraSensor,
}

/// `[sensors.encoder]`: noise of the odometry built from the encoders (Eq. 4.22-4.23).
///
/// `sigma` also configures every robot's EKF ([`RobotEkfConfig::with_odometry_noise`]):
/// `sigma_r` is its process noise whether `noise` is on or off, and must be positive (see
/// [`EncoderSensor::robot_ekf_config`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderSensor {
    /// Add the Gaussian odometry noise of Eq. (4.22) to the encoder readings. Default true.
    /// Off, the odometry drifts only through slip and the UMB deviations.
    pub noise: bool,
    /// `sigma_R^n` (Eq. 4.22) and `sigma_Q^n` (Eq. 4.23), as the robots' EKF uses them.
    pub sigma: OdometryNoise,
}

impl EncoderSensor {
    /// The configuration of each robot's EKF (Eq. 4.24-4.34) with these sigmas: `sigma_r` as the
    /// wheel-speed process noise `M_t` (Eq. 4.22), `sigma_q` as `Q^n` (Eq. 4.23, read only when
    /// the odometry pose is fused, which the simulator never does), the rest the defaults.
    pub fn robot_ekf_config(&self) -> RobotEkfConfig {
        RobotEkfConfig::with_odometry_noise(&self.sigma)
    }

    /// The robot EKF's own check of the sigmas ([`RobotEkfConfig::validate`], which `mrl run`
    /// applies to every robot), its field names turned back into this table's keys.
    ///
    /// It wants every sigma > 0, also with `noise = false`: the EKF's prediction
    /// `Sigma = G Sigma G^T + V M_t V^T` only stays positive definite for any measurement
    /// covariance because `M_t = diag(sigma_r^2)` is, and the odometry drifts without the white
    /// noise too (slip, UMB residuals, wheel contact), so `sigma_r` is the EKF's belief about its
    /// odometry, not a switch for the simulated noise.
    fn validate_for_robot_ekf(&self, path: &FieldPath) -> Check {
        let Err(error) = self.robot_ekf_config().validate() else {
            return Ok(());
        };
        let RobotsError::InvalidParameter { field, message } = &error else {
            return Err(check::inconsistent(path.clone(), error.to_string()));
        };
        let (key, why) = if let Some(index) = field.strip_prefix("wheel_speed_sigma_mps") {
            (
                format!("sigma_r{index}"),
                "sigma_r is also each robot EKF's process noise (Eq. 4.22), which keeps its pose \
                 covariance positive definite, so it is needed with noise = false too",
            )
        } else if let Some(index) = field.strip_prefix("odometry_pose_sigma") {
            (
                format!("sigma_q{index}"),
                "the robot EKF's configuration requires it, although it has no effect on a run \
                 (no world fuses the odometry pose, Eq. 4.32)",
            )
        } else {
            return Err(check::inconsistent(path.clone(), error.to_string()));
        };
        Err(check::out_of_range(
            path.join_zero_based(&key),
            format!("{message}: {why}"),
        ))
    }
}

impl Default for EncoderSensor {
    fn default() -> Self {
        Self {
            noise: true,
            sigma: OdometryNoise::default(),
        }
    }
}

/// `[sensors.lrf]`: a 2D laser range finder on each robot, scanning a horizontal plane
/// (Sec. 4.2). Defaults are those of a Hokuyo URG-04LX class scanner (240 deg, 0.36 deg steps,
/// 5.6 m, 10 Hz); the thesis names the sensor but not its data sheet.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LrfSensor {
    /// Whether robots carry and use the LRF. Default true.
    pub enabled: bool,
    /// Field of view, centred on the robot's +x axis \[deg\], in (0, 360]. Default 240.
    pub fov_deg: f64,
    /// Angle between beams \[deg\]. Default 0.36.
    pub resolution_deg: f64,
    /// Shortest measurable range \[m\]. Default 0.02.
    pub min_range_m: f64,
    /// Longest measurable range \[m\]. Default 5.6.
    pub max_range_m: f64,
    /// Standard deviation of each beam's range \[m\]. Default 0.01.
    pub range_sigma_m: f64,
    /// Scan rate \[Hz\]. Default 10.
    pub rate_hz: f64,
    /// Height of the scan plane above the floor \[m\] (chosen: 0.2, above the chassis, below
    /// the default 1 m walls).
    pub mount_height_m: f64,
}

impl Default for LrfSensor {
    fn default() -> Self {
        Self {
            enabled: true,
            fov_deg: 240.0,
            resolution_deg: 0.36,
            min_range_m: 0.02,
            max_range_m: 5.6,
            range_sigma_m: 0.01,
            rate_hz: 10.0,
            mount_height_m: 0.2,
        }
    }
}

/// Most beams an LRF scan may have (the thesis' Hokuyo has 667; this allows 0.004 deg over
/// 360 deg): every scan, and every recorded one, holds all its beams, so a tiny
/// `resolution_deg` would run the machine out of memory instead of failing with a message.
pub const MAX_LRF_BEAMS: usize = 100_000;

impl LrfSensor {
    /// The configuration of the scan matcher (`robots::scan_match`) that every robot fusing this
    /// LRF runs against the walls, as the simulator builds it: this LRF's beam noise and its
    /// shortest and longest ranges, the matcher's defaults otherwise.
    pub fn scan_match_config(&self) -> ScanMatchConfig {
        ScanMatchConfig {
            range_sigma_m: self.range_sigma_m,
            min_range_m: self.min_range_m,
            max_range_m: self.max_range_m,
            ..ScanMatchConfig::default()
        }
    }

    /// Number of beams per scan: `floor(fov / resolution) + 1` (both ends included).
    pub fn beam_count(&self) -> usize {
        // Values are validated to be finite and positive, so the cast is exact and small.
        (self.fov_deg / self.resolution_deg + 1e-9).floor() as usize + 1
    }
}

/// `[sensors.camera]`: an upward camera on each robot measuring the centre-to-centre range to
/// the AprilTag on the quadrotor (Sec. 4.3). Range noise sigma at range `l` is
/// `range_sigma_m + sigma_growth_per_m * l`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSensor {
    /// Whether robots measure ranges to the quadrotor. Default true.
    pub enabled: bool,
    /// Full cone angle of the view about the vertical \[deg\], in (0, 180). Default 120 (chosen;
    /// the thesis does not state its cameras' field of view).
    pub fov_deg: f64,
    /// Longest range at which the tag is detected \[m\]. Default 4.0 (chosen).
    pub max_range_m: f64,
    /// Range noise standard deviation at zero range \[m\]. Default 0.05 ("around 0.05 m", Sec. 4.3).
    pub range_sigma_m: f64,
    /// Growth of the sigma per metre of range [m/m]. Default 0 (the thesis reports one value).
    pub sigma_growth_per_m: f64,
    /// Slowest measurement rate \[Hz\]. Default 5 (Sec. 10: "5 to 7 Hz").
    pub rate_min_hz: f64,
    /// Fastest measurement rate \[Hz\]; each interval is drawn between the two. Default 7.
    pub rate_max_hz: f64,
    /// Probability that a due measurement is lost, in [0, 1). Default 0.
    pub dropout_probability: f64,
    /// Height of the camera lens above the floor \[m\] (chosen: 0.15, on top of the chassis).
    pub mount_height_m: f64,
    /// Standard deviation of each camera's constant range bias, drawn once per run \[m\].
    /// Default 0 (off). One of the error sources of the thesis' real cameras that the thesis
    /// does not quantify (a tag-size or focal-length calibration error).
    pub range_bias_sigma_m: f64,
    /// Standard deviation of each camera's constant range scale error `s` (the camera reads
    /// `(1 + s) l`), drawn once per run. Default 0 (off).
    pub range_scale_sigma: f64,
    /// Standard deviation of each lens' height error about `mount_height_m`, drawn once per run
    /// \[m\]: the lens is there, while the localisation places the station at `mount_height_m`.
    /// Default 0 (off).
    pub height_bias_sigma_m: f64,
    /// The tag's centre in the quadrotor's body frame \[m\]: the cameras range to it, while the
    /// localisation error is scored at the body's centre. Default `[0, 0, 0]`.
    pub tag_offset_m: [f64; 3],
}

impl CameraSensor {
    /// Whether any systematic error term (bias, scale, height error, tag offset) is on.
    pub fn has_systematic_errors(&self) -> bool {
        self.range_bias_sigma_m > 0.0
            || self.range_scale_sigma > 0.0
            || self.height_bias_sigma_m > 0.0
            || self.tag_offset_m.iter().any(|&c| c != 0.0)
    }
}

impl Default for CameraSensor {
    fn default() -> Self {
        Self {
            enabled: true,
            fov_deg: 120.0,
            max_range_m: 4.0,
            range_sigma_m: 0.05,
            sigma_growth_per_m: 0.0,
            rate_min_hz: 5.0,
            rate_max_hz: 7.0,
            dropout_probability: 0.0,
            mount_height_m: 0.15,
            range_bias_sigma_m: 0.0,
            range_scale_sigma: 0.0,
            height_bias_sigma_m: 0.0,
            tag_offset_m: [0.0; 3],
        }
    }
}

impl Sensors {
    pub(crate) fn validate(&self, path: &FieldPath, physics_step_s: f64) -> Check {
        let sigma = path.key("encoder").key("sigma");
        self.encoder
            .sigma
            .validate()
            .map_err(|e| check::from_robots(&sigma, e))?;
        self.encoder.validate_for_robot_ekf(&sigma)?;

        let lrf = &self.lrf;
        let p = path.key("lrf");
        check::in_left_open(&p.key("fov_deg"), lrf.fov_deg, 0.0, 360.0)?;
        check::in_left_open(&p.key("resolution_deg"), lrf.resolution_deg, 0.0, lrf.fov_deg)?;
        if lrf.beam_count() > MAX_LRF_BEAMS {
            return Err(check::out_of_range(
                p.key("resolution_deg"),
                format!(
                    "gives {} beams over fov_deg = {}, more than the {MAX_LRF_BEAMS} a scan may have \
                     (every scan holds all its beams)",
                    lrf.beam_count(),
                    lrf.fov_deg
                ),
            ));
        }
        check::non_negative(&p.key("min_range_m"), lrf.min_range_m)?;
        check::positive(&p.key("max_range_m"), lrf.max_range_m)?;
        if lrf.max_range_m <= lrf.min_range_m {
            return Err(check::inconsistent(
                p.key("max_range_m"),
                format!(
                    "must exceed min_range_m = {}, got {}",
                    lrf.min_range_m, lrf.max_range_m
                ),
            ));
        }
        check::non_negative(&p.key("range_sigma_m"), lrf.range_sigma_m)?;
        check::step_rate(&p.key("rate_hz"), lrf.rate_hz, physics_step_s)?;
        check::positive(&p.key("mount_height_m"), lrf.mount_height_m)?;

        let cam = &self.camera;
        let p = path.key("camera");
        check::in_open(&p.key("fov_deg"), cam.fov_deg, 0.0, 180.0)?;
        check::positive(&p.key("max_range_m"), cam.max_range_m)?;
        check::non_negative(&p.key("range_sigma_m"), cam.range_sigma_m)?;
        check::non_negative(&p.key("sigma_growth_per_m"), cam.sigma_growth_per_m)?;
        let largest_sigma_m = cam.range_sigma_m + cam.sigma_growth_per_m * cam.max_range_m;
        let max_sigma_m = ::localization::solvability::MAX_SIGMA_M;
        if largest_sigma_m > max_sigma_m {
            return Err(check::out_of_range(
                p.key("range_sigma_m"),
                format!(
                    "range_sigma_m + sigma_growth_per_m * max_range_m = {largest_sigma_m} m exceeds the \
                     {max_sigma_m} m the solvability maps take (they would read 0 at every step)"
                ),
            ));
        }
        check::in_left_open(&p.key("rate_min_hz"), cam.rate_min_hz, 0.0, 1.0 / physics_step_s)?;
        check::in_left_open(&p.key("rate_max_hz"), cam.rate_max_hz, 0.0, 1.0 / physics_step_s)?;
        if cam.rate_max_hz < cam.rate_min_hz {
            return Err(check::inconsistent(
                p.key("rate_max_hz"),
                format!(
                    "must be at least rate_min_hz = {}, got {}",
                    cam.rate_min_hz, cam.rate_max_hz
                ),
            ));
        }
        if !(0.0..1.0).contains(&cam.dropout_probability) {
            return Err(check::out_of_range(
                p.key("dropout_probability"),
                format!(
                    "must be in [0, 1) (disable the camera instead of losing every range), got {}",
                    cam.dropout_probability
                ),
            ));
        }
        check::positive(&p.key("mount_height_m"), cam.mount_height_m)?;
        check::in_closed(&p.key("range_bias_sigma_m"), cam.range_bias_sigma_m, 0.0, 1.0)?;
        check::in_closed(&p.key("range_scale_sigma"), cam.range_scale_sigma, 0.0, 0.2)?;
        check::in_closed(
            &p.key("height_bias_sigma_m"),
            cam.height_bias_sigma_m,
            0.0,
            0.25 * cam.mount_height_m,
        )?;
        let tag = p.key("tag_offset_m");
        cam.tag_offset_m
            .iter()
            .enumerate()
            .try_for_each(|(i, &c)| check::in_closed(&tag.index(i), c, -1.0, 1.0))
    }
}
