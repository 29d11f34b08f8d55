//! Three-wheeled omnidirectional robot (OWMR) kinematics: wheel geometry G, rotation B, plant P (Eq. 4.5-4.10, 4.16-4.17).
//!
//! Wheel `i` sits at `b_i (cos theta_i, sin theta_i)` from the robot centre and drives along the
//! tangent `(-sin theta_i, cos theta_i)` (positive = counter-clockwise about the centre, which is
//! the thesis' "rotates to the inside" sign of Fig. 4.1). Its rim speed is
//! `v_ti = -sin(theta_i) v + cos(theta_i) v_n + b_i psi_dot`. With the thesis layout
//! `theta = [0, 2pi/3, 4pi/3]` and equal arms `b_i = L`, the inverse of this map is exactly G of Eq. (4.8).

use crate::RobotsError;
use crate::check::{self, positive};
use crate::odometry::{TABLE_4_1_C_UMB, TABLE_4_1_E_B};
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;

/// Nominal geometry of a three-wheeled omni robot (Fig. 4.6).
///
/// The thesis gives no numbers for `d` or `L`; the defaults are those of a small omni robot
/// of the "mini worker" size: 60 mm omni wheels on 0.15 m arms.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct OmniGeometry {
    /// Wheel radius `d/2` \[m\].
    pub wheel_radius_m: f64,
    /// Arm length `L`, robot centre to wheel contact \[m\].
    pub arm_length_m: f64,
    /// Angle of each wheel's position from the robot x axis \[rad\]; thesis layout `[0, 2pi/3, 4pi/3]`
    /// (wheel 1 on the +x axis, driving along +y, which gives G of Eq. 4.8).
    pub wheel_angles_rad: [f64; 3],
}

impl OmniGeometry {
    /// Checks radius and arm are finite and positive and the angles finite.
    pub fn validate(&self) -> Result<(), RobotsError> {
        positive("wheel_radius_m", self.wheel_radius_m)?;
        positive("arm_length_m", self.arm_length_m)?;
        for (i, a) in self.wheel_angles_rad.iter().enumerate() {
            if !a.is_finite() {
                return Err(RobotsError::invalid(
                    format!("wheel_angles_rad[{i}]"),
                    format!("must be finite, got {a}"),
                ));
            }
        }
        OmniKinematics::nominal(self).map(|_| ())
    }

    /// Nominal wheel diameter `d` \[m\].
    pub fn wheel_diameter_m(&self) -> f64 {
        2.0 * self.wheel_radius_m
    }
}

impl Default for OmniGeometry {
    fn default() -> Self {
        Self {
            wheel_radius_m: 0.03,
            arm_length_m: 0.15,
            wheel_angles_rad: [0.0, 2.0 * PI / 3.0, 4.0 * PI / 3.0],
        }
    }
}

/// True multiplicative deviations of each wheel from the nominal [`OmniGeometry`]: the systematic
/// errors that UMB calibration removes (Sec. 4.1, Table 4.1).
///
/// True diameter of wheel `i` is `d * diameter_factor[i]`, true arm length is `L * arm_factor[i]`.
/// Mapping of Table 4.1: the calibrated correction is exactly what makes nominal odometry match the
/// true robot, so `c_UMB,i = diameter_factor[i]` (Eq. 4.19 scales the measured rim speed by the
/// true/nominal diameter ratio) and `E_b,i = arm_factor[i]` (Eq. 4.20: `L' = L E_b`, the thesis
/// lists one `E_b` per wheel, the `b_i` of App. B). The defaults are therefore the Table 4.1 values,
/// and a robot whose odometry uses the default [`crate::UmbCorrection`] is perfectly calibrated.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelDeviations {
    /// True / nominal wheel diameter, per wheel.
    pub diameter_factor: [f64; 3],
    /// True / nominal arm length, per wheel.
    pub arm_factor: [f64; 3],
}

impl Default for WheelDeviations {
    fn default() -> Self {
        Self {
            diameter_factor: TABLE_4_1_C_UMB,
            arm_factor: TABLE_4_1_E_B,
        }
    }
}

impl WheelDeviations {
    /// No deviation: the true robot is the nominal one.
    pub fn none() -> Self {
        Self {
            diameter_factor: [1.0; 3],
            arm_factor: [1.0; 3],
        }
    }

    /// Checks that every factor is finite and within `(0.5, 2)`.
    pub fn validate(&self) -> Result<(), RobotsError> {
        check::each(
            &[
                ("diameter_factor", &self.diameter_factor),
                ("arm_factor", &self.arm_factor),
            ],
            check::factor,
        )
    }
}

/// Rotation `B(psi)` from local (robot) to world speeds (Eq. 4.9).
pub fn rotation_b(psi_rad: f64) -> Matrix3<f64> {
    let (s, c) = psi_rad.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Derivative `dB/dpsi` of [`rotation_b`].
pub fn rotation_b_dpsi(psi_rad: f64) -> Matrix3<f64> {
    let (s, c) = psi_rad.sin_cos();
    Matrix3::new(-s, -c, 0.0, c, -s, 0.0, 0.0, 0.0, 0.0)
}

/// Local speeds `v_npsi = [v, v_n, psi_dot]` to world speeds `v_xypsi = [x_dot, y_dot, psi_dot]` (Eq. 4.9).
pub fn world_from_local(psi_rad: f64, v_npsi: &Vector3<f64>) -> Vector3<f64> {
    rotation_b(psi_rad) * v_npsi
}

/// World speeds to local speeds, the inverse of [`world_from_local`] (`B^T`, B is a rotation).
pub fn local_from_world(psi_rad: f64, v_xypsi: &Vector3<f64>) -> Vector3<f64> {
    rotation_b(psi_rad).transpose() * v_xypsi
}

/// Kinematics of one three-wheeled omni robot: the map between body speeds and wheel rim speeds,
/// and between rim speeds and wheel rotation rates.
///
/// `wheel_from_body` is `G^{-1}`: row `i` is `[-sin theta_i, cos theta_i, b_i]`; `body_from_wheel`
/// is G (Eq. 4.8; for the thesis' wheel layout with unequal arms `b_i` its columns are App. B's
/// `G'_i / (b_1 + b_2 + b_3)`; other layouts from `with_wheels` have no such closed form).
#[derive(Debug, Clone, PartialEq)]
pub struct OmniKinematics {
    wheel_from_body: Matrix3<f64>,
    body_from_wheel: Matrix3<f64>,
    wheel_radii_m: Vector3<f64>,
    arm_lengths_m: Vector3<f64>,
    wheel_angles_rad: [f64; 3],
}

impl OmniKinematics {
    /// The nominal robot: equal arms `L`, equal radii `d/2`.
    pub fn nominal(geometry: &OmniGeometry) -> Result<Self, RobotsError> {
        Self::with_wheels(
            geometry.wheel_angles_rad,
            Vector3::repeat(geometry.arm_length_m),
            Vector3::repeat(geometry.wheel_radius_m),
        )
    }

    /// The true robot: arms `L * arm_factor[i]`, radii `d/2 * diameter_factor[i]`.
    pub fn with_deviations(
        geometry: &OmniGeometry,
        deviations: &WheelDeviations,
    ) -> Result<Self, RobotsError> {
        deviations.validate()?;
        Self::with_wheels(
            geometry.wheel_angles_rad,
            Vector3::from(deviations.arm_factor) * geometry.arm_length_m,
            Vector3::from(deviations.diameter_factor) * geometry.wheel_radius_m,
        )
    }

    /// Any wheel set: position angles, per-wheel arm lengths `b_i` and radii.
    pub fn with_wheels(
        wheel_angles_rad: [f64; 3],
        arm_lengths_m: Vector3<f64>,
        wheel_radii_m: Vector3<f64>,
    ) -> Result<Self, RobotsError> {
        for (i, (b, r)) in arm_lengths_m.iter().zip(wheel_radii_m.iter()).enumerate() {
            positive(&format!("arm_lengths_m[{i}]"), *b)?;
            positive(&format!("wheel_radii_m[{i}]"), *r)?;
        }
        let mut wheel_from_body = Matrix3::zeros();
        for (i, theta) in wheel_angles_rad.iter().enumerate() {
            let (s, c) = theta.sin_cos();
            wheel_from_body[(i, 0)] = -s;
            wheel_from_body[(i, 1)] = c;
            wheel_from_body[(i, 2)] = arm_lengths_m[i];
        }
        // Scale-free singularity test: det relative to the arms' magnitude.
        let det = wheel_from_body.determinant() / arm_lengths_m.mean();
        if !det.is_finite() || det.abs() < 1e-6 {
            return Err(RobotsError::SingularGeometry { det });
        }
        let body_from_wheel = wheel_from_body
            .try_inverse()
            .ok_or(RobotsError::SingularGeometry { det })?;
        Ok(Self {
            wheel_from_body,
            body_from_wheel,
            wheel_radii_m,
            arm_lengths_m,
            wheel_angles_rad,
        })
    }

    /// G of Eq. (4.8): local speeds from rim speeds, `v_npsi = G v_123`.
    pub fn g(&self) -> &Matrix3<f64> {
        &self.body_from_wheel
    }

    /// `G^{-1}`: rim speeds from local speeds.
    pub fn g_inv(&self) -> &Matrix3<f64> {
        &self.wheel_from_body
    }

    /// Plant `P = B G` of Eq. (4.10) / (4.16): world speeds from rim speeds.
    pub fn plant(&self, psi_rad: f64) -> Matrix3<f64> {
        rotation_b(psi_rad) * self.body_from_wheel
    }

    /// `P^{-1} = G^{-1} B^T`: rim speeds from world speeds.
    pub fn plant_inv(&self, psi_rad: f64) -> Matrix3<f64> {
        self.wheel_from_body * rotation_b(psi_rad).transpose()
    }

    /// Local speeds from rim speeds (Eq. 4.8).
    pub fn local_from_rim(&self, v123_mps: &Vector3<f64>) -> Vector3<f64> {
        self.body_from_wheel * v123_mps
    }

    /// Rim speeds from local speeds (inverse of Eq. 4.8).
    pub fn rim_from_local(&self, v_npsi: &Vector3<f64>) -> Vector3<f64> {
        self.wheel_from_body * v_npsi
    }

    /// World speeds from rim speeds at heading `psi` (Eq. 4.10).
    pub fn world_from_rim(&self, psi_rad: f64, v123_mps: &Vector3<f64>) -> Vector3<f64> {
        self.plant(psi_rad) * v123_mps
    }

    /// Rim speeds from world speeds at heading `psi` (inverse of Eq. 4.10).
    pub fn rim_from_world(&self, psi_rad: f64, v_xypsi: &Vector3<f64>) -> Vector3<f64> {
        self.plant_inv(psi_rad) * v_xypsi
    }

    /// Wheel rotation rates [rad/s] from rim speeds [m/s]: `omega_i = v_ti / r_i`.
    pub fn wheel_rates_from_rim(&self, v123_mps: &Vector3<f64>) -> Vector3<f64> {
        v123_mps.component_div(&self.wheel_radii_m)
    }

    /// Rim speeds [m/s] from wheel rotation rates [rad/s]: `v_ti = omega_i r_i`.
    pub fn rim_from_wheel_rates(&self, omega_rad_s: &Vector3<f64>) -> Vector3<f64> {
        omega_rad_s.component_mul(&self.wheel_radii_m)
    }

    /// Wheel rotation rates [rad/s] that realise the local speeds `v_npsi`.
    pub fn wheel_rates_from_local(&self, v_npsi: &Vector3<f64>) -> Vector3<f64> {
        self.wheel_rates_from_rim(&self.rim_from_local(v_npsi))
    }

    /// Local speeds produced by wheel rotation rates [rad/s] (no slip).
    pub fn local_from_wheel_rates(&self, omega_rad_s: &Vector3<f64>) -> Vector3<f64> {
        self.local_from_rim(&self.rim_from_wheel_rates(omega_rad_s))
    }

    /// Wheel radii \[m\].
    pub fn wheel_radii_m(&self) -> &Vector3<f64> {
        &self.wheel_radii_m
    }

    /// Arm lengths `b_i` \[m\].
    pub fn arm_lengths_m(&self) -> &Vector3<f64> {
        &self.arm_lengths_m
    }

    /// Contact point of wheel `i` (0-based) in the robot frame \[m\]: `b_i (cos theta_i, sin theta_i)`.
    /// Returns `None` for `i > 2`.
    pub fn wheel_position_m(&self, i: usize) -> Option<[f64; 2]> {
        let theta = self.wheel_angles_rad.get(i)?;
        let b = self.arm_lengths_m[i];
        Some([b * theta.cos(), b * theta.sin()])
    }

    /// Unit rolling (drive) direction of wheel `i` in the robot frame: `(-sin theta_i, cos theta_i)`.
    /// A positive rim speed `v_ti` is the speed of the wheel centre along this direction when the
    /// wheel rolls without slip; the axle (free-roller) direction is the radial `(cos theta_i, sin theta_i)`.
    /// Returns `None` for `i > 2`.
    pub fn drive_direction(&self, i: usize) -> Option<[f64; 2]> {
        let theta = self.wheel_angles_rad.get(i)?;
        Some([-theta.sin(), theta.cos()])
    }
}

/// One exact pose step for a constant body twist: the robot moves by `body_increment =
/// [dx_local, dy_local, dpsi]` (the local speeds times the step, i.e. `G v_123 dt`) along a circular
/// arc, the SE(2) exponential. Use it for ground truth; [`crate::Odometry`] uses the thesis' simpler update.
pub fn integrate_body_increment(pose: &Vector3<f64>, body_increment: &Vector3<f64>) -> Vector3<f64> {
    let th = body_increment.z;
    // V(th) = [[sin th/th, -(1-cos th)/th], [(1-cos th)/th, sin th/th]], series near 0.
    let (a, b) = if th.abs() < 1e-4 {
        let th2 = th * th;
        (1.0 - th2 / 6.0, th / 2.0 - th * th2 / 24.0)
    } else {
        (th.sin() / th, (1.0 - th.cos()) / th)
    };
    let dx = a * body_increment.x - b * body_increment.y;
    let dy = b * body_increment.x + a * body_increment.y;
    let (s, c) = pose.z.sin_cos();
    Vector3::new(pose.x + c * dx - s * dy, pose.y + s * dx + c * dy, pose.z + th)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn assert_close(measured: f64, expected: f64, tol: f64, what: &str) {
        assert!(
            (measured - expected).abs() <= tol,
            "{what}: measured {measured}, expected {expected} (tol {tol})"
        );
    }

    #[test]
    fn nominal_g_is_eq_4_8() {
        let geo = OmniGeometry::default();
        let k = OmniKinematics::nominal(&geo).unwrap();
        let l = geo.arm_length_m;
        let s3 = 3f64.sqrt() / 3.0;
        let expected = Matrix3::new(
            0.0,
            -s3,
            s3,
            2.0 / 3.0,
            -1.0 / 3.0,
            -1.0 / 3.0,
            1.0 / (3.0 * l),
            1.0 / (3.0 * l),
            1.0 / (3.0 * l),
        );
        for r in 0..3 {
            for c in 0..3 {
                assert_close(k.g()[(r, c)], expected[(r, c)], 1e-12, &format!("G[{r},{c}]"));
            }
        }
    }

    #[test]
    fn unequal_arms_give_app_b_columns() {
        // App. B.7-B.9: G'_i / (b1 + b2 + b3) are the columns of G with per-wheel arms.
        let (b1, b2, b3) = (0.151, 0.148, 0.153);
        let k = OmniKinematics::with_wheels(
            OmniGeometry::default().wheel_angles_rad,
            Vector3::new(b1, b2, b3),
            Vector3::repeat(0.03),
        )
        .unwrap();
        let s3 = 3f64.sqrt() / 3.0;
        let sum = b1 + b2 + b3;
        let cols = [
            Vector3::new(s3 * (b2 - b3), b2 + b3, 1.0) / sum,
            Vector3::new(-s3 * (b1 + 2.0 * b3), -b1, 1.0) / sum,
            Vector3::new(s3 * (b1 + 2.0 * b2), -b1, 1.0) / sum,
        ];
        for (c, col) in cols.iter().enumerate() {
            for r in 0..3 {
                assert_close(k.g()[(r, c)], col[r], 1e-12, &format!("G[{r},{c}]"));
            }
        }
    }

    #[test]
    fn world_speed_round_trips_through_wheels() {
        let k = OmniKinematics::nominal(&OmniGeometry::default()).unwrap();
        let psi = 0.7;
        let v_world = Vector3::new(0.1, -0.05, 0.3);
        let rim = k.rim_from_world(psi, &v_world);
        let back = k.world_from_rim(psi, &rim);
        for i in 0..3 {
            assert_close(back[i], v_world[i], 1e-12, &format!("component {i}"));
        }
        let local = local_from_world(psi, &v_world);
        let rates = k.wheel_rates_from_local(&local);
        assert_close(rates[0], rim[0] / 0.03, 1e-12, "wheel 1 rate");
        // Plant = B G (Eq. 4.10).
        let p = k.plant(psi) * rim;
        let bg = rotation_b(psi) * k.local_from_rim(&rim);
        assert_close(p.x, bg.x, 1e-12, "P v vs B G v");
    }

    #[test]
    fn moving_along_local_y_spins_wheel_1_forward_and_others_back_at_half_speed() {
        // Thesis PID test: 0.1 m/s in y.
        let k = OmniKinematics::nominal(&OmniGeometry::default()).unwrap();
        let rim = k.rim_from_local(&Vector3::new(0.0, 0.1, 0.0));
        assert_close(rim[0], 0.1, 1e-12, "v_t1");
        assert_close(rim[1], -0.05, 1e-12, "v_t2");
        assert_close(rim[2], -0.05, 1e-12, "v_t3");
    }

    #[test]
    fn rejects_wheels_driving_in_parallel() {
        let err = OmniKinematics::with_wheels([0.0, PI, 0.0], Vector3::repeat(0.15), Vector3::repeat(0.03))
            .unwrap_err();
        assert!(matches!(err, RobotsError::SingularGeometry { .. }), "{err:?}");
        let bad = OmniGeometry {
            wheel_radius_m: 0.0,
            ..OmniGeometry::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn body_increment_integration_follows_exact_arc() {
        // Quarter circle of radius 1: forward pi/2 m while turning pi/2 rad.
        let p = integrate_body_increment(
            &Vector3::new(1.0, 2.0, 0.0),
            &Vector3::new(PI / 2.0, 0.0, PI / 2.0),
        );
        assert_close(p.x, 2.0, 1e-12, "x");
        assert_close(p.y, 3.0, 1e-12, "y");
        assert_close(p.z, PI / 2.0, 1e-12, "psi");
        // Near-zero rotation uses the series and matches a straight step.
        let q = integrate_body_increment(&Vector3::zeros(), &Vector3::new(1.0, 0.5, 1e-9));
        assert_close(q.x, 1.0, 1e-9, "x straight");
        assert_close(q.y, 0.5, 1e-9, "y straight");
    }
}
