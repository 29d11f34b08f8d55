//! Conversions between the plain frame arrays and nalgebra, quaternions of planar poses, and
//! covariance ellipsoids by eigen-decomposition, and the drawn camera ray.

use nalgebra::{Matrix2, Matrix3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};

use robots::wrap_angle;

use crate::RecordingError;
use crate::frames::{Mat3, Vec3, WallInfo};

/// A row-major [`Mat3`] as a nalgebra matrix.
pub fn mat3_to_na(m: &Mat3) -> Matrix3<f64> {
    Matrix3::new(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    )
}

/// A nalgebra matrix as a row-major [`Mat3`].
pub fn mat3_from_na(m: &Matrix3<f64>) -> Mat3 {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

/// A [`Vec3`] as a nalgebra vector.
pub fn vec3_to_na(v: &Vec3) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// A nalgebra vector as a [`Vec3`].
pub fn vec3_from_na(v: &Vector3<f64>) -> Vec3 {
    [v.x, v.y, v.z]
}

/// The quaternion `[x, y, z, w]` of a rotation by `yaw_rad` about +z.
pub fn yaw_to_quaternion(yaw_rad: f64) -> [f64; 4] {
    let half = 0.5 * yaw_rad;
    [0.0, 0.0, half.sin(), half.cos()]
}

/// The yaw of a quaternion `[x, y, z, w]` (the rotation's heading of body +x about world +z).
/// For a pure rotation about z, written by [`yaw_to_quaternion`], this is `2 atan2(z, w)`,
/// which returns the written yaw to within a few ulp (wrapped to (-π, π]).
pub fn quaternion_to_yaw(q: &[f64; 4]) -> f64 {
    let [x, y, z, w] = *q;
    if x == 0.0 && y == 0.0 {
        let yaw = 2.0 * z.atan2(w);
        wrap_angle(yaw)
    } else {
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    }
}

/// The `k_sigma` ellipsoid of a position covariance: half axes and orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipsoid {
    /// Half lengths of the principal axes, `k_sigma * sqrt(eigenvalue)`, m.
    pub half_sizes_m: Vec3,
    /// Rotation `[x, y, z, w]` taking the ellipsoid's axes (x, y, z) to the eigenvectors.
    pub orientation_xyzw: [f64; 4],
}

/// Eigenvalues below `-NEGATIVE_TOLERANCE * largest` mean the matrix is not a covariance.
const NEGATIVE_TOLERANCE: f64 = 1e-9;

/// The `k_sigma`-sigma ellipsoid of a symmetric 3x3 covariance (`k_sigma = 2` draws the
/// surface the 2-sigma contour): eigen-decomposition `Σ = V Λ V^T`, half axes
/// `k sqrt(λ_i)`, orientation `V` made a proper rotation. Tiny negative eigenvalues
/// (round-off) count as zero; a matrix with NaN or a clearly negative eigenvalue is an error.
pub fn covariance_ellipsoid(cov: &Mat3, k_sigma: f64) -> Result<Ellipsoid, RecordingError> {
    let m = mat3_to_na(cov);
    if !m.iter().all(|v| v.is_finite()) {
        return Err(not_covariance("covariance has a non-finite entry"));
    }
    let sym = (m + m.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let largest = eig.eigenvalues.iter().fold(0.0_f64, |a, &b| a.max(b.abs()));
    let mut half = [0.0; 3];
    for (h, &l) in half.iter_mut().zip(eig.eigenvalues.iter()) {
        if l < -NEGATIVE_TOLERANCE * largest.max(f64::MIN_POSITIVE) {
            return Err(not_covariance("covariance has a negative eigenvalue"));
        }
        *h = k_sigma * l.max(0.0).sqrt();
    }
    let mut v = eig.eigenvectors;
    if v.determinant() < 0.0 {
        v.set_column(2, &(-v.column(2)));
    }
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(v));
    Ok(Ellipsoid {
        half_sizes_m: half,
        orientation_xyzw: [q.i, q.j, q.k, q.w],
    })
}

/// The `k_sigma` ellipse of the x-y block of a planar pose covariance (x, y, yaw) as a flat
/// ellipsoid: half sizes `(a, b, thickness_m / 2)` and a rotation about z.
pub fn covariance_ellipse_xy(
    cov: &Mat3,
    k_sigma: f64,
    thickness_m: f64,
) -> Result<Ellipsoid, RecordingError> {
    let m = Matrix2::new(cov[0][0], cov[0][1], cov[1][0], cov[1][1]);
    if !m.iter().all(|v| v.is_finite()) {
        return Err(not_covariance("covariance has a non-finite entry"));
    }
    let sym = (m + m.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let largest = eig.eigenvalues.iter().fold(0.0_f64, |a, &b| a.max(b.abs()));
    if eig
        .eigenvalues
        .iter()
        .any(|&l| l < -NEGATIVE_TOLERANCE * largest.max(f64::MIN_POSITIVE))
    {
        return Err(not_covariance("covariance has a negative eigenvalue"));
    }
    let v0 = eig.eigenvectors.column(0);
    let yaw = v0[1].atan2(v0[0]);
    Ok(Ellipsoid {
        half_sizes_m: [
            k_sigma * eig.eigenvalues[0].max(0.0).sqrt(),
            k_sigma * eig.eigenvalues[1].max(0.0).sqrt(),
            0.5 * thickness_m,
        ],
        orientation_xyzw: yaw_to_quaternion(yaw),
    })
}

fn not_covariance(reason: &str) -> RecordingError {
    RecordingError::InvalidFrame {
        frame: "covariance",
        t_ns: 0,
        reason: reason.to_string(),
    }
}

/// A wall as an oriented box: centre, half sizes (length, thickness, height) and yaw.
pub(crate) fn wall_box(w: &WallInfo) -> (Vec3, Vec3, f64) {
    let dx = w.end_m[0] - w.start_m[0];
    let dy = w.end_m[1] - w.start_m[1];
    let length = dx.hypot(dy);
    let yaw = dy.atan2(dx);
    (
        [
            0.5 * (w.start_m[0] + w.end_m[0]),
            0.5 * (w.start_m[1] + w.end_m[1]),
            0.5 * w.height_m,
        ],
        [0.5 * length, 0.5 * w.thickness_m, 0.5 * w.height_m],
        yaw,
    )
}

/// Rotates `v` by the unit quaternion `q = [x, y, z, w]`.
pub(crate) fn rotate(q: &[f64; 4], v: &Vec3) -> Vec3 {
    let uq = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]));
    vec3_from_na(&(uq * vec3_to_na(v)))
}

/// End point of a camera range drawn as a ray: from `station` towards `target` (the quadrotor,
/// true or estimated) over `range_m`, straight up without a target or when the target sits on
/// the station (the camera looks up). The range is a scalar; its direction is only for the eye.
pub fn camera_ray_end(station: &Vec3, range_m: f64, target: Option<Vec3>) -> Vec3 {
    let s = station;
    let dir = target
        .map(|p| [p[0] - s[0], p[1] - s[1], p[2] - s[2]])
        .and_then(|d| {
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            (n > 1e-9).then(|| [d[0] / n, d[1] / n, d[2] / n])
        })
        .unwrap_or([0.0, 0.0, 1.0]);
    [
        s[0] + range_m * dir[0],
        s[1] + range_m * dir[1],
        s[2] + range_m * dir[2],
    ]
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn ellipsoid_axes_are_sigmas_along_eigenvectors() {
        // Σ = R diag(4, 1, 0.25) R^T with R a 30° yaw: 2-sigma half axes 4, 2, 1.
        let r = Rotation3::from_euler_angles(0.0, 0.0, 30f64.to_radians());
        let d = Matrix3::from_diagonal(&Vector3::new(4.0, 1.0, 0.25));
        let cov = r.matrix() * d * r.matrix().transpose();
        let e = covariance_ellipsoid(&mat3_from_na(&cov), 2.0).unwrap();
        let q = e.orientation_xyzw;
        // Each axis of the ellipsoid, rotated to the world, satisfies a^T Σ^-1 a = k^2.
        let inv = cov.try_inverse().unwrap();
        for i in 0..3 {
            let mut axis = [0.0; 3];
            axis[i] = e.half_sizes_m[i];
            let a = vec3_to_na(&rotate(&q, &axis));
            let m = (a.transpose() * inv * a)[(0, 0)];
            assert!((m - 4.0).abs() < 1e-9, "axis {i}: a^T Σ^-1 a = {m}, expected 4");
        }
        let mut sizes = e.half_sizes_m;
        sizes.sort_by(f64::total_cmp);
        for (got, want) in sizes.iter().zip([1.0, 2.0, 4.0]) {
            assert!((got - want).abs() < 1e-12, "half size {got}, expected {want}");
        }
    }

    #[test]
    fn rejects_a_matrix_with_a_negative_eigenvalue() {
        let cov = [[1.0, 0.0, 0.0], [0.0, -0.5, 0.0], [0.0, 0.0, 1.0]];
        assert!(covariance_ellipsoid(&cov, 2.0).is_err());
    }

    #[test]
    fn yaw_survives_the_quaternion_within_a_few_ulp() {
        for i in -300..=300 {
            let yaw = f64::from(i) * 0.0104;
            let back = quaternion_to_yaw(&yaw_to_quaternion(yaw));
            assert!((back - wrap_angle(yaw)).abs() < 1e-15, "yaw {yaw}: back {back}");
        }
    }

    #[test]
    fn xy_ellipse_follows_the_correlation() {
        // Correlated x-y: major axis along the diagonal.
        let cov = [[1.0, 0.9, 0.0], [0.9, 1.0, 0.0], [0.0, 0.0, 0.1]];
        let e = covariance_ellipse_xy(&cov, 1.0, 0.01).unwrap();
        let yaw = quaternion_to_yaw(&e.orientation_xyzw);
        let (major, yaw_major) = if e.half_sizes_m[0] > e.half_sizes_m[1] {
            (e.half_sizes_m[0], yaw)
        } else {
            (e.half_sizes_m[1], yaw + std::f64::consts::FRAC_PI_2)
        };
        assert!((major - 1.9f64.sqrt()).abs() < 1e-12, "major {major}");
        let off = wrap_angle(2.0 * (yaw_major - std::f64::consts::FRAC_PI_4));
        assert!(off.abs() < 1e-9, "major axis at {yaw_major} rad, expected ±π/4");
    }

    #[test]
    fn camera_ray_points_at_the_target_over_the_range_or_straight_up() {
        let end = camera_ray_end(&[1.0, 0.0, 0.2], 2.0, Some([1.0, 3.0, 4.2]));
        // direction (0, 3, 4) / 5, length 2
        assert!(
            (end[0] - 1.0).abs() < 1e-12 && (end[1] - 1.2).abs() < 1e-12 && (end[2] - 1.8).abs() < 1e-12,
            "{end:?}"
        );
        assert_eq!(camera_ray_end(&[1.0, 0.0, 0.2], 2.0, None), [1.0, 0.0, 2.2]);
        assert_eq!(
            camera_ray_end(&[1.0, 0.0, 0.2], 2.0, Some([1.0, 0.0, 0.2])),
            [1.0, 0.0, 2.2]
        );
    }
}
