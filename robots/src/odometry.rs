//! Odometry g^p of the omni robot with UMB correction (Eq. 4.18-4.21), its Jacobians (App. B) and noise model (4.22-4.23).

use crate::check;
use crate::kinematics::{rotation_b, rotation_b_dpsi};
use crate::{EncoderParams, OmniGeometry, OmniKinematics, RobotsError};
use nalgebra::{Matrix3, Vector3};

/// Table 4.1's wheel-diameter correction factors `c_UMB`, wheels 1, 2, 3.
pub(crate) const TABLE_4_1_C_UMB: [f64; 3] = [1.01378, 1.01060, 1.00719];

/// Table 4.1's wheelbase (arm) correction factors `E_b`, wheels 1, 2, 3.
pub(crate) const TABLE_4_1_E_B: [f64; 3] = [1.00056, 0.99883, 0.99605];

/// The UMB correction a robot's odometry applies (Eq. 4.18-4.20, Table 4.1).
///
/// `c_umb[i]` scales wheel `i`'s measured rim distance (the diagonal of `c_UMB`, Eq. 4.19),
/// `e_b[i]` scales its arm: `b_i = L e_b[i]` (Eq. 4.20, the `b_i` of App. B). The default is the
/// thesis' Table 4.1; [`UmbCorrection::identity`] is an uncalibrated robot.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct UmbCorrection {
    /// Wheel-diameter correction factors `c_UMB`.
    pub c_umb: [f64; 3],
    /// Wheelbase (arm) correction factors `E_b`.
    pub e_b: [f64; 3],
}

impl Default for UmbCorrection {
    fn default() -> Self {
        Self {
            c_umb: TABLE_4_1_C_UMB,
            e_b: TABLE_4_1_E_B,
        }
    }
}

impl UmbCorrection {
    /// Checks every factor is finite and within `(0.5, 2)`.
    pub fn validate(&self) -> Result<(), RobotsError> {
        check::each(&[("c_umb", &self.c_umb), ("e_b", &self.e_b)], check::factor)
    }

    /// No correction (all factors 1).
    pub fn identity() -> Self {
        Self {
            c_umb: [1.0; 3],
            e_b: [1.0; 3],
        }
    }
}

/// Odometry noise standard deviations (Eq. 4.22-4.23).
///
/// `sigma_r` is `sigma_R^n`, the rim-speed noise of wheels 1, 2, 3 \[m/s\] (see
/// [`OdometryNoise::wheel_speed_covariance`]), and `sigma_q` is `sigma_Q^n` (measurement noise of
/// the odometric pose, x, y \[m\], psi \[rad\]). The thesis fits `sigma_R^n` from 100 Hz
/// encoder logs and `sigma_Q^n` from the odometric poses' errors against OptiTrack
/// (Fig. 4.14), and gives them as plain numbers; see
/// [`OdometryNoise::process_covariance`] for how they are scaled.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryNoise {
    /// `sigma_R^n = [0.0075, 0.0075, 0.007]` (Eq. 4.22).
    pub sigma_r: [f64; 3],
    /// `sigma_Q^n = [0.095, 0.095, 0.06]` (Eq. 4.23).
    pub sigma_q: [f64; 3],
}

impl Default for OdometryNoise {
    fn default() -> Self {
        Self {
            sigma_r: [0.0075, 0.0075, 0.007],
            sigma_q: [0.095, 0.095, 0.06],
        }
    }
}

impl OdometryNoise {
    /// Checks every sigma is finite and non-negative.
    pub fn validate(&self) -> Result<(), RobotsError> {
        check::each(
            &[("sigma_r", &self.sigma_r), ("sigma_q", &self.sigma_q)],
            check::non_negative,
        )
    }

    /// `R^n = diag(sigma_R^2)`: covariance of the three measured rim speeds [(m/s)^2].
    ///
    /// The thesis fits `sigma_R^n` to "the encoder readings in each wheel compared against the real
    /// input" (Fig. 4.9-4.11), one value per wheel; this code reads it as the rim-speed noise of
    /// wheels 1, 2, 3 in m/s, which is what [`Odometry::jacobian_wheel_speeds`] maps to the pose.
    pub fn wheel_speed_covariance(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::from(self.sigma_r).map(|s| s * s))
    }

    /// Pose covariance added by one odometry step, `V_t^p R^n (V_t^p)^T` (the input term of Eq. 4.30),
    /// with `v_t` from [`Odometry::jacobian_wheel_speeds`].
    pub fn process_covariance(&self, v_t: &Matrix3<f64>) -> Matrix3<f64> {
        v_t * self.wheel_speed_covariance() * v_t.transpose()
    }

    /// `Q^n = diag(sigma_Q^2)`: covariance of the odometric pose as a measurement (Eq. 4.34).
    pub fn measurement_covariance(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::from(self.sigma_q).map(|s| s * s))
    }
}

/// The robot's own odometry `g^p` (Eq. 4.18-4.21): encoder counts to a pose `[x, y, psi]`.
///
/// It uses the *nominal* geometry corrected by a [`UmbCorrection`]: rim distance of wheel `i` is
/// `c_m c_UMB,i enc_i` (Eq. 4.19 with Eq. 4.3-4.4) and the arms are `b_i = L E_b,i` (Eq. 4.20).
///
/// Update rule: with the body increment `delta = G(b) v' dt`,
/// `p_t = p_{t-1} + B(psi + delta_psi / 2) delta`. The thesis' Eq. (4.21) is the Euler step
/// `p_{t-1} + B(psi) G v' dt`, while its App. B differentiates a rotation at the *updated* heading
/// `psi' = psi + delta_psi` (B.5-B.6). This code uses the midpoint heading, which is exact for
/// straight motion and second-order accurate on arcs, and its Jacobians are the exact derivatives
/// of this rule (derived here, not copied from App. B; they have App. B's structure, B.1 and B.4,
/// with `psi'` replaced by the midpoint and the `G'` term halved). Headings are not wrapped.
#[derive(Debug, Clone, PartialEq)]
pub struct Odometry {
    kinematics: OmniKinematics,
    m_per_count: Vector3<f64>,
}

impl Odometry {
    /// Odometry of a robot with nominal `geometry`, `encoder` and UMB `correction`.
    pub fn new(
        geometry: &OmniGeometry,
        encoder: &EncoderParams,
        correction: &UmbCorrection,
    ) -> Result<Self, RobotsError> {
        geometry.validate()?;
        encoder.validate()?;
        correction.validate()?;
        let c_m = encoder.c_m(geometry.wheel_diameter_m());
        let m_per_count = Vector3::from(correction.c_umb) * c_m;
        let kinematics = OmniKinematics::with_wheels(
            geometry.wheel_angles_rad,
            Vector3::from(correction.e_b) * geometry.arm_length_m,
            Vector3::from(correction.c_umb) * geometry.wheel_radius_m,
        )?;
        Ok(Self {
            kinematics,
            m_per_count,
        })
    }

    /// The calibrated kinematics the odometry uses (arms `L E_b`, radii `r c_UMB`).
    pub fn kinematics(&self) -> &OmniKinematics {
        &self.kinematics
    }

    /// Corrected rim distance per count of each wheel, `c_m c_UMB,i` \[m\].
    pub fn m_per_count(&self) -> &Vector3<f64> {
        &self.m_per_count
    }

    /// Corrected rim distances of a step, `v'_123 dt` (Eq. 4.19), from count increments.
    pub fn rim_increments_m(&self, delta_counts: &Vector3<f64>) -> Vector3<f64> {
        delta_counts.component_mul(&self.m_per_count)
    }

    /// Body-frame increment `[dx_local, dy_local, dpsi] = G(b) v' dt` from count increments.
    pub fn body_increment(&self, delta_counts: &Vector3<f64>) -> Vector3<f64> {
        self.kinematics.g() * self.rim_increments_m(delta_counts)
    }

    /// One odometry step `g^p` (Eq. 4.21, midpoint heading): the pose after the count increments.
    pub fn step(&self, pose: &Vector3<f64>, delta_counts: &Vector3<f64>) -> Vector3<f64> {
        let delta = self.body_increment(delta_counts);
        pose + rotation_b(pose.z + 0.5 * delta.z) * delta
    }

    /// [`Odometry::step`] for integer counts as read from [`crate::Encoder`].
    pub fn step_counts(&self, pose: &Vector3<f64>, delta_counts: [i64; 3]) -> Vector3<f64> {
        self.step(pose, &counts_vector(delta_counts))
    }

    /// `G_t^p = d g^p / d p_{t-1}` (Eq. 4.29, App. B.1): identity plus the heading column.
    pub fn jacobian_pose(&self, pose: &Vector3<f64>, delta_counts: &Vector3<f64>) -> Matrix3<f64> {
        let delta = self.body_increment(delta_counts);
        let u = rotation_b_dpsi(pose.z + 0.5 * delta.z) * delta;
        let mut g = Matrix3::identity();
        g[(0, 2)] = u.x;
        g[(1, 2)] = u.y;
        g
    }

    /// `d g^p / d v'` with respect to the corrected rim distances of the step (the bracket of B.4).
    pub fn jacobian_rim_increments(&self, pose: &Vector3<f64>, delta_counts: &Vector3<f64>) -> Matrix3<f64> {
        let g = self.kinematics.g();
        let delta = self.body_increment(delta_counts);
        let psi_mid = pose.z + 0.5 * delta.z;
        let u = rotation_b_dpsi(psi_mid) * delta;
        rotation_b(psi_mid) * g + 0.5 * u * g.row(2)
    }

    /// `d g^p / d enc` with respect to the count increments of the step.
    pub fn jacobian_counts(&self, pose: &Vector3<f64>, delta_counts: &Vector3<f64>) -> Matrix3<f64> {
        self.jacobian_rim_increments(pose, delta_counts) * Matrix3::from_diagonal(&self.m_per_count)
    }

    /// `V_t^p = d g^p / d v'_123` with respect to the corrected rim *speeds* held over `dt_s`
    /// (Eq. 4.31, App. B.4), the Jacobian that maps `R^n` ([`OdometryNoise`]) to the pose.
    pub fn jacobian_wheel_speeds(
        &self,
        pose: &Vector3<f64>,
        delta_counts: &Vector3<f64>,
        dt_s: f64,
    ) -> Result<Matrix3<f64>, RobotsError> {
        check::time_step(dt_s)?;
        Ok(self.jacobian_rim_increments(pose, delta_counts) * dt_s)
    }
}

/// Integer count increments as the float vector the odometry functions take.
pub fn counts_vector(delta_counts: [i64; 3]) -> Vector3<f64> {
    // Counts per step are far below 2^53, so the conversion is exact.
    Vector3::new(
        delta_counts[0] as f64,
        delta_counts[1] as f64,
        delta_counts[2] as f64,
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn odometry() -> Odometry {
        Odometry::new(
            &OmniGeometry::default(),
            &EncoderParams::default(),
            &UmbCorrection::default(),
        )
        .unwrap()
    }

    fn central_difference(
        f: impl Fn(&Vector3<f64>) -> Vector3<f64>,
        x: &Vector3<f64>,
        h: f64,
    ) -> Matrix3<f64> {
        let mut j = Matrix3::zeros();
        for c in 0..3 {
            let mut xp = *x;
            let mut xm = *x;
            xp[c] += h;
            xm[c] -= h;
            j.set_column(c, &((f(&xp) - f(&xm)) / (2.0 * h)));
        }
        j
    }

    fn assert_matrix_close(measured: &Matrix3<f64>, expected: &Matrix3<f64>, tol: f64, what: &str) {
        let err = (measured - expected).abs().max();
        assert!(
            err <= tol,
            "{what}: max error {err:e} > {tol:e}\nmeasured {measured}\nexpected {expected}"
        );
    }

    #[test]
    fn one_wheel_revolution_is_one_corrected_circumference() {
        let enc = EncoderParams::default();
        let geo = OmniGeometry::default();
        let corr = UmbCorrection::default();
        let odo = odometry();
        let counts = Vector3::repeat(enc.counts_per_wheel_rev());
        let rim = odo.rim_increments_m(&counts);
        for i in 0..3 {
            let expected = std::f64::consts::PI * geo.wheel_diameter_m() * corr.c_umb[i];
            assert!(
                (rim[i] - expected).abs() < 1e-12,
                "wheel {i}: measured {}, expected {expected}",
                rim[i]
            );
        }
    }

    #[test]
    fn straight_counts_move_pose_along_heading() {
        let odo = Odometry::new(
            &OmniGeometry::default(),
            &EncoderParams::default(),
            &UmbCorrection::identity(),
        )
        .unwrap();
        // 0.1 m along local y at heading 90 deg -> world -x.
        let rim = odo.kinematics().rim_from_local(&Vector3::new(0.0, 0.1, 0.0));
        let counts = rim.component_div(odo.m_per_count());
        let p = odo.step(&Vector3::new(1.0, 1.0, std::f64::consts::FRAC_PI_2), &counts);
        assert!((p.x - 0.9).abs() < 1e-12, "x {}", p.x);
        assert!((p.y - 1.0).abs() < 1e-12, "y {}", p.y);
    }

    #[test]
    fn jacobians_match_central_differences() {
        let odo = odometry();
        let pose = Vector3::new(0.3, -0.2, 0.9);
        let counts = Vector3::new(350.0, -120.0, 410.0);
        let g = odo.jacobian_pose(&pose, &counts);
        let g_fd = central_difference(|p| odo.step(p, &counts), &pose, 1e-6);
        assert_matrix_close(&g, &g_fd, 1e-9, "G_t^p");
        let v = odo.jacobian_counts(&pose, &counts);
        let v_fd = central_difference(|c| odo.step(&pose, c), &counts, 1e-3);
        assert_matrix_close(&v, &v_fd, 1e-12, "d g / d enc");
        let dt = 0.01;
        let vs = odo.jacobian_wheel_speeds(&pose, &counts, dt).unwrap();
        let mpc = *odo.m_per_count();
        let vs_fd = central_difference(
            |speed| odo.step(&pose, &(speed * dt).component_div(&mpc)),
            &(odo.rim_increments_m(&counts) / dt),
            1e-6,
        );
        assert_matrix_close(&vs, &vs_fd, 1e-10, "V_t^p");
    }

    #[test]
    fn heading_column_matches_app_b_g_x_and_g_y() {
        // B.2-B.3 with v' = rim speeds, evaluated at the heading the update uses.
        let odo = odometry();
        let pose = Vector3::new(0.0, 0.0, 0.4);
        let counts = Vector3::new(500.0, -200.0, 300.0);
        let dt = 0.01;
        let v = odo.rim_increments_m(&counts) / dt;
        let b = odo.kinematics().arm_lengths_m();
        let (b1, b2, b3) = (b[0], b[1], b[2]);
        let psi = pose.z + 0.5 * odo.body_increment(&counts).z;
        let (s, c) = psi.sin_cos();
        let r3 = 3f64.sqrt() / 3.0;
        let sum = b1 + b2 + b3;
        let gx = (v[2] * (b1 * c - r3 * (b1 + 2.0 * b2) * s) + v[1] * (b1 * c + r3 * (b1 + 2.0 * b3) * s)
            - v[0] * ((b2 + b3) * c + r3 * (b2 - b3) * s))
            / sum;
        let gy = (v[2] * (b1 * s + r3 * (b1 + 2.0 * b2) * c) + v[1] * (b1 * s - r3 * (b1 + 2.0 * b3) * c)
            - v[0] * ((b2 + b3) * s - r3 * (b2 - b3) * c))
            / sum;
        let g = odo.jacobian_pose(&pose, &counts);
        assert!(
            (g[(0, 2)] - gx * dt).abs() < 1e-14,
            "G_x: {} vs {}",
            g[(0, 2)],
            gx * dt
        );
        assert!(
            (g[(1, 2)] - gy * dt).abs() < 1e-14,
            "G_y: {} vs {}",
            g[(1, 2)],
            gy * dt
        );
    }

    #[test]
    fn noise_model_maps_wheel_sigmas_to_pose_covariance() {
        let odo = odometry();
        let noise = OdometryNoise::default();
        let dt = 0.01;
        let v = odo
            .jacobian_wheel_speeds(&Vector3::zeros(), &Vector3::zeros(), dt)
            .unwrap();
        let cov = noise.process_covariance(&v);
        // At rest and psi = 0: x variance = dt^2 * sum_i G[0,i]^2 sigma_i^2.
        let g = odo.kinematics().g();
        let expected: f64 = (0..3).map(|i| (g[(0, i)] * noise.sigma_r[i] * dt).powi(2)).sum();
        assert!(
            (cov[(0, 0)] - expected).abs() < 1e-18,
            "{} vs {expected}",
            cov[(0, 0)]
        );
        assert!((noise.measurement_covariance()[(2, 2)] - 0.0036).abs() < 1e-15);
        assert!(matches!(
            odo.jacobian_wheel_speeds(&Vector3::zeros(), &Vector3::zeros(), 0.0),
            Err(RobotsError::InvalidTimeStep { .. })
        ));
    }
}
