//! Per-robot pose EKF: odometry prediction and LRF-pose update of `p_i = [x, y, psi]` (Eq. 4.24-4.34, App. B).
//!
//! # What the thesis writes and what this filter does
//!
//! * Prediction (4.24-4.25, 4.29-4.31): `mu = g^p(u_t, p_{t-1})`, `Sigma = G Sigma G^T + R_t` with
//!   `R_t = V M_t V^T`, `M_t` the covariance of the odometry input `u_t` (the wheel rim speeds, noise
//!   sigma of Eq. 4.22). Eq. (4.30) writes `R_t = G Sigma G^T + V R_{t-1} V^T`, which would add
//!   `G Sigma G^T` twice per step and feed the process noise back into itself; that is not a Kalman
//!   prediction, so the code uses the standard `V M_t V^T`.
//! * Gain (4.26): the thesis shows `(C Sigma C^T + Q)^T`; the Kalman gain needs the inverse,
//!   `K = Sigma C^T (C Sigma C^T + Q)^-1`, which is what the code computes.
//! * Covariance update (4.28): `(I - K C) Sigma` is replaced by the Joseph form
//!   `(I - K C) Sigma (I - K C)^T + K Q K^T`, equal in exact arithmetic and symmetric positive definite
//!   in floating point.
//! * Measurements (4.32-4.34): `z = [p^n; p^r]`, `C = [I; I]`, `Q = diag(Q^n, Q^r)`. With a block-diagonal
//!   `Q` the stacked update equals two sequential updates, one per block, so the filter exposes
//!   [`RobotEkf::update_lrf`] (`p^r`, `Q^r` from the scan matcher, whenever a scan matched) and
//!   [`RobotEkf::update_odometry_pose`] (`p^n`, constant `Q^n` of Eq. 4.23). The thesis' "adjust the
//!   equations if only `p^n` is available" is then simply the `p^n` update alone.
//! * The `p^n` update double counts: `p^n` is integrated from the very wheel increments the prediction
//!   already used, so it carries no information the prediction lacks. Fused with a constant `Q^n` it
//!   stops `Sigma` from growing (fake precision on odometry-only robots, against the thesis' own
//!   Fig. 4.16) and, after LRF corrections, pulls the estimate back to the drifting dead-reckoning
//!   pose. It is therefore off by default ([`RobotEkfConfig::fuse_odometry_pose`]); the odometry
//!   enters through the prediction, as in a standard EKF.
//! * Yaw innovations are wrapped to (-pi, pi], and so is the yaw of the state.
//!
//! # How to call it (robot loop at 100 Hz)
//!
//! Each tick, integrate the wheel rim speeds with the odometry model from the *filter's* pose and pass
//! the new pose with its Jacobians `G_t^p` (wrt the pose, Eq. B.1) and `V_t^p` (wrt the three rim
//! speeds in m/s, Eq. B.4, which contains the `delta_t` factor) as an [`OdometryStep`] to
//! [`RobotEkf::predict`], or call [`RobotEkf::predict_with`] with an [`OdometryModel`]: the crate's
//! [`Odometry`] is one (`ekf.predict_with(&odometry, &OdometryInput { delta_counts, dt_s })`). When a
//! scan matched, call [`RobotEkf::update_scan_match`]. Read [`RobotEkf::pose`],
//! [`RobotEkf::covariance`] and [`RobotEkf::position_covariance_xyz`].

use crate::check;
use crate::scan_match::ScanMatch;
use crate::units::wrap_angle;
use crate::{Odometry, OdometryNoise, RobotsError};
use nalgebra::{Matrix3, Vector3};

/// One odometry prediction: the new pose `g^p(u_t, p_{t-1})` (Eq. 4.21, 4.24) and its Jacobians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryStep {
    /// Predicted pose `[x_m, y_m, yaw_rad]`, integrated from the filter's current pose.
    pub pose: Vector3<f64>,
    /// `G_t^p = d g^p / d p_{t-1}`, Eq. (4.29), (B.1).
    pub g: Matrix3<f64>,
    /// `V_t^p = d g^p / d u_t`, Eq. (4.31), (B.4). For [`RobotEkf::predict`] `u_t` must be the three
    /// wheel rim speeds [m/s] so that the wheel-speed noise of Eq. (4.22) applies.
    pub v: Matrix3<f64>,
}

/// An odometry model `g^p` that can step a pose and give its Jacobians (Eq. 4.21, 4.29, 4.31).
pub trait OdometryModel {
    /// The input `u_t` of one step (e.g. wheel rim speeds and the step length).
    type Input;

    /// Integrates one step from `pose` and returns the new pose with `G_t^p` and `V_t^p`.
    fn odometry_step(&self, pose: &Vector3<f64>, input: &Self::Input) -> Result<OdometryStep, RobotsError>;
}

/// Input of one step of the robot's own [`Odometry`] as an [`OdometryModel`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryInput {
    /// Encoder count increments of wheels 1, 2, 3 over the step (see [`crate::counts_vector`]).
    pub delta_counts: Vector3<f64>,
    /// Step length \[s\] (10 ms in the 100 Hz robot loop).
    pub dt_s: f64,
}

/// The crate's odometry `g^p` (midpoint heading, UMB-corrected) with its exact Jacobians:
/// `G_t^p` from [`Odometry::jacobian_pose`] and `V_t^p` wrt the rim speeds from
/// [`Odometry::jacobian_wheel_speeds`], so [`RobotEkf::predict_with`] applies the wheel-speed noise.
impl OdometryModel for Odometry {
    type Input = OdometryInput;

    fn odometry_step(&self, pose: &Vector3<f64>, input: &OdometryInput) -> Result<OdometryStep, RobotsError> {
        Ok(OdometryStep {
            pose: self.step(pose, &input.delta_counts),
            g: self.jacobian_pose(pose, &input.delta_counts),
            v: self.jacobian_wheel_speeds(pose, &input.delta_counts, input.dt_s)?,
        })
    }
}

/// Noise and switches of [`RobotEkf`]; the defaults are the thesis' numbers.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotEkfConfig {
    /// Wheel rim speed noise `sigma_R^n` per wheel [m/s], Eq. (4.22): `M_t = diag(sigma^2)`.
    pub wheel_speed_sigma_mps: [f64; 3],
    /// Odometry pose noise `sigma_Q^n` [m, m, rad], Eq. (4.23): `Q^n = diag(sigma^2)`; used only when
    /// [`Self::fuse_odometry_pose`] is on.
    pub odometry_pose_sigma: [f64; 3],
    /// Initial pose sigma [m, m, rad]. The thesis starts `Sigma^p` at `R^n`, i.e. the numbers of
    /// Eq. (4.22) read as pose sigmas; that is the default.
    pub initial_pose_sigma: [f64; 3],
    /// Fuse the LRF pose `p^r` (robots with SLAM, the "worker" robots of Fig. 4.2a). Off: LRF updates
    /// are ignored and the covariance only grows.
    pub lrf_enabled: bool,
    /// Fuse the odometry pose `p^n` as the thesis' Eq. (4.32) does. Off by default because it double
    /// counts the odometry (see the module doc).
    pub fuse_odometry_pose: bool,
    /// Chi-square gate on the normalised innovation squared of an update (3 DOF); an update above it is
    /// skipped. Default 16.27 = 99.9 % quantile; `f64::INFINITY` disables gating. There is no
    /// recovery: a filter whose process noise does not cover the real odometry error (slip, an
    /// unmodelled bias growing linearly in time while the modelled sigma grows as sqrt(t)) can end
    /// up gating every LRF pose for good, so the process noise must cover it (the simulator adds
    /// the wheel-contact model's noise for this reason).
    pub gate_chi2: f64,
}

impl Default for RobotEkfConfig {
    fn default() -> Self {
        Self {
            wheel_speed_sigma_mps: [0.0075, 0.0075, 0.007],
            odometry_pose_sigma: [0.095, 0.095, 0.06],
            initial_pose_sigma: [0.0075, 0.0075, 0.007],
            lrf_enabled: true,
            fuse_odometry_pose: false,
            gate_chi2: 16.27,
        }
    }
}

impl RobotEkfConfig {
    /// The default config with the sigmas of an [`OdometryNoise`] (`sigma_r` as the wheel-speed
    /// noise, `sigma_q` as `Q^n`), so the filter and the odometry share one noise description.
    pub fn with_odometry_noise(noise: &OdometryNoise) -> Self {
        Self {
            wheel_speed_sigma_mps: noise.sigma_r,
            odometry_pose_sigma: noise.sigma_q,
            ..Self::default()
        }
    }

    /// Checks that all sigmas are finite and positive and the gate is positive (may be infinite).
    pub fn validate(&self) -> Result<(), RobotsError> {
        check::each(
            &[
                ("wheel_speed_sigma_mps", &self.wheel_speed_sigma_mps),
                ("odometry_pose_sigma", &self.odometry_pose_sigma),
                ("initial_pose_sigma", &self.initial_pose_sigma),
            ],
            check::positive,
        )?;
        if self.gate_chi2.is_nan() || self.gate_chi2 <= 0.0 {
            return Err(RobotsError::invalid(
                "gate_chi2",
                format!("must be > 0 (infinity disables the gate), got {}", self.gate_chi2),
            ));
        }
        Ok(())
    }
}

/// What the robot EKF's LRF update (Eq. 4.32-4.34) did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LrfUpdate {
    /// The measurement was fused; `nis` is its normalised innovation squared `y^T S^-1 y`.
    Applied {
        /// Normalised innovation squared (chi-square with 3 DOF for a consistent filter).
        nis: f64,
    },
    /// The innovation failed the chi-square gate; the state is unchanged.
    Gated {
        /// Normalised innovation squared that exceeded [`RobotEkfConfig::gate_chi2`].
        nis: f64,
    },
    /// This kind of update is switched off in the config; the state is unchanged.
    Disabled,
}

/// The robot pose EKF of Sec. 4.2: state `p_i = [x, y, psi]` and covariance `Sigma_pi`.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotEkf {
    config: RobotEkfConfig,
    pose: Vector3<f64>,
    covariance: Matrix3<f64>,
    /// `M_t = diag(sigma_R^n)^2` (Eq. 4.22).
    wheel_speed_cov: Matrix3<f64>,
    /// `Q^n = diag(sigma_Q^n)^2` (Eq. 4.23).
    odometry_pose_cov: Matrix3<f64>,
}

fn diag_sq(sigma: &[f64; 3]) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(
        sigma[0] * sigma[0],
        sigma[1] * sigma[1],
        sigma[2] * sigma[2],
    ))
}

/// Checks a covariance is finite, symmetric (relative 1e-9) and positive definite.
fn check_spd(name: &str, m: &Matrix3<f64>) -> Result<(), RobotsError> {
    let scale = m.amax().max(f64::MIN_POSITIVE);
    let symmetric = (m - m.transpose()).amax() <= 1e-9 * scale;
    if m.iter().all(|v| v.is_finite()) && symmetric && m.cholesky().is_some() {
        Ok(())
    } else {
        Err(RobotsError::NotPositiveDefinite {
            name: name.to_string(),
        })
    }
}

/// A measurement covariance need only be positive semi-definite: symmetric, finite and without a
/// negative eigenvalue beyond rounding (`-1e-12` of the largest). A singular one (an exactly known
/// component) is valid; the innovation covariance `S = Sigma + Q` decides whether an update can be
/// made.
fn check_psd(name: &str, m: &Matrix3<f64>) -> Result<(), RobotsError> {
    let scale = m.amax().max(f64::MIN_POSITIVE);
    let symmetric = (m - m.transpose()).amax() <= 1e-9 * scale;
    let finite = m.iter().all(|v| v.is_finite());
    let psd = finite && symmetric && {
        let eig = m.symmetric_eigenvalues();
        eig.min() >= -1e-12 * eig.amax().max(f64::MIN_POSITIVE)
    };
    if psd {
        Ok(())
    } else {
        Err(RobotsError::NotPositiveDefinite {
            name: name.to_string(),
        })
    }
}

impl RobotEkf {
    /// A filter at `initial_pose` with `Sigma_0 = diag(initial_pose_sigma)^2`.
    pub fn new(config: RobotEkfConfig, initial_pose: Vector3<f64>) -> Result<Self, RobotsError> {
        let covariance = diag_sq(&config.initial_pose_sigma);
        Self::with_covariance(config, initial_pose, covariance)
    }

    /// A filter at `initial_pose` with the given initial covariance (must be SPD).
    pub fn with_covariance(
        config: RobotEkfConfig,
        initial_pose: Vector3<f64>,
        covariance: Matrix3<f64>,
    ) -> Result<Self, RobotsError> {
        config.validate()?;
        if !initial_pose.iter().all(|v| v.is_finite()) {
            return Err(RobotsError::invalid("initial_pose", "must be finite"));
        }
        check_spd("initial covariance", &covariance)?;
        Ok(Self {
            wheel_speed_cov: diag_sq(&config.wheel_speed_sigma_mps),
            odometry_pose_cov: diag_sq(&config.odometry_pose_sigma),
            config,
            pose: Vector3::new(initial_pose.x, initial_pose.y, wrap_angle(initial_pose.z)),
            covariance,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &RobotEkfConfig {
        &self.config
    }

    /// Estimated pose `p_i = [x_m, y_m, yaw_rad]`, yaw in (-pi, pi].
    pub fn pose(&self) -> Vector3<f64> {
        self.pose
    }

    /// Full covariance `Sigma_pi` over (x, y, psi).
    pub fn covariance(&self) -> Matrix3<f64> {
        self.covariance
    }

    /// Position covariance over (x, y, z) for the multi-robot localisation: the (x, y) block of
    /// `Sigma_pi`, zero z row and column (the robots move in the plane, Sec. 4.1 footnote 2).
    pub fn position_covariance_xyz(&self) -> Matrix3<f64> {
        let c = &self.covariance;
        Matrix3::new(
            c[(0, 0)],
            c[(0, 1)],
            0.0,
            c[(1, 0)],
            c[(1, 1)],
            0.0,
            0.0,
            0.0,
            0.0,
        )
    }

    /// Prediction, Eq. (4.24)-(4.25) with `R_t = V M_t V^T` and `M_t` the wheel-speed covariance of
    /// Eq. (4.22) (the module doc says why not Eq. 4.30 literally). `step.v` must be wrt the rim speeds.
    pub fn predict(&mut self, step: &OdometryStep) -> Result<(), RobotsError> {
        let m = self.wheel_speed_cov;
        self.predict_with_input_covariance(step, &m)
    }

    /// Prediction with an explicit input covariance `M_t` (for an odometry model whose input is not
    /// the three rim speeds): `Sigma = G Sigma G^T + V M_t V^T`.
    pub fn predict_with_input_covariance(
        &mut self,
        step: &OdometryStep,
        input_covariance: &Matrix3<f64>,
    ) -> Result<(), RobotsError> {
        let finite = |m: &Matrix3<f64>| m.iter().all(|v| v.is_finite());
        if !(step.pose.iter().all(|v| v.is_finite()) && finite(&step.g) && finite(&step.v)) {
            return Err(RobotsError::invalid(
                "odometry_step",
                "pose and Jacobians must be finite",
            ));
        }
        if !finite(input_covariance) {
            return Err(RobotsError::invalid("input_covariance", "must be finite"));
        }
        // An indefinite M_t would make Sigma lose positive definiteness silently (found only at
        // a later update's Cholesky, if at all).
        check_psd("input_covariance", input_covariance)?;
        let predicted =
            step.g * self.covariance * step.g.transpose() + step.v * input_covariance * step.v.transpose();
        let predicted = 0.5 * (predicted + predicted.transpose());
        if !finite(&predicted) {
            return Err(RobotsError::invalid(
                "odometry_step",
                "predicted covariance is not finite",
            ));
        }
        self.pose = Vector3::new(step.pose.x, step.pose.y, wrap_angle(step.pose.z));
        self.covariance = predicted;
        Ok(())
    }

    /// Steps `model` from the current pose and predicts with the result (see [`Self::predict`]).
    pub fn predict_with<M: OdometryModel>(&mut self, model: &M, input: &M::Input) -> Result<(), RobotsError> {
        let step = model.odometry_step(&self.pose, input)?;
        self.predict(&step)
    }

    /// Update with the LRF pose `p^r` and its covariance `Q^r` (Eq. 4.26-4.28, the `p^r` block of
    /// 4.32-4.34). Returns [`LrfUpdate::Disabled`] when [`RobotEkfConfig::lrf_enabled`] is off.
    pub fn update_lrf(
        &mut self,
        lrf_pose: &Vector3<f64>,
        lrf_covariance: &Matrix3<f64>,
    ) -> Result<LrfUpdate, RobotsError> {
        if !self.config.lrf_enabled {
            return Ok(LrfUpdate::Disabled);
        }
        self.update_pose(lrf_pose, lrf_covariance, "lrf_covariance")
    }

    /// [`Self::update_lrf`] with a scan match's pose and covariance.
    pub fn update_scan_match(&mut self, scan_match: &ScanMatch) -> Result<LrfUpdate, RobotsError> {
        self.update_lrf(&scan_match.pose, &scan_match.covariance)
    }

    /// Update with the dead-reckoning pose `p^n` and the constant `Q^n` of Eq. (4.23) (the `p^n` block
    /// of Eq. 4.32-4.34). Returns [`LrfUpdate::Disabled`] unless
    /// [`RobotEkfConfig::fuse_odometry_pose`] is on; the module doc says why that is the default.
    pub fn update_odometry_pose(&mut self, odometry_pose: &Vector3<f64>) -> Result<LrfUpdate, RobotsError> {
        if !self.config.fuse_odometry_pose {
            return Ok(LrfUpdate::Disabled);
        }
        let q = self.odometry_pose_cov;
        self.update_pose(odometry_pose, &q, "odometry_pose_cov")
    }

    /// Direct pose measurement `z = p + noise(Q)`, `C = I`: Eq. (4.26)-(4.28), gain with the inverse and
    /// Joseph-form covariance.
    fn update_pose(
        &mut self,
        z: &Vector3<f64>,
        q: &Matrix3<f64>,
        name: &str,
    ) -> Result<LrfUpdate, RobotsError> {
        if !z.iter().all(|v| v.is_finite()) {
            return Err(RobotsError::invalid("measured pose", "must be finite"));
        }
        check_psd(name, q)?;
        let mut innovation = z - self.pose;
        innovation.z = wrap_angle(innovation.z);
        let s = self.covariance + q;
        let Some(s_chol) = s.cholesky() else {
            return Err(RobotsError::NotPositiveDefinite {
                name: "innovation covariance".to_string(),
            });
        };
        let nis = innovation.dot(&s_chol.solve(&innovation));
        if !nis.is_finite() {
            return Err(RobotsError::NotPositiveDefinite {
                name: "innovation covariance".to_string(),
            });
        }
        if nis > self.config.gate_chi2 {
            return Ok(LrfUpdate::Gated { nis });
        }
        // K = Sigma S^-1 (C = I); S and Sigma are symmetric, so K^T = S^-1 Sigma.
        let gain = s_chol.solve(&self.covariance).transpose();
        let i_minus_k = Matrix3::identity() - gain;
        let joseph = i_minus_k * self.covariance * i_minus_k.transpose() + gain * q * gain.transpose();
        let joseph = 0.5 * (joseph + joseph.transpose());
        let mut pose = self.pose + gain * innovation;
        pose.z = wrap_angle(pose.z);
        self.pose = pose;
        self.covariance = joseph;
        Ok(LrfUpdate::Applied { nis })
    }
}
