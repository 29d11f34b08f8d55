//! UMB calibration (Borenstein's UMBmark) of the diameters and arms of a three-wheeled omni robot (Sec. 4.1, Eq. 4.18-4.20, Table 4.1).
//!
//! The thesis runs the differential-drive UMBmark once per wheel, "as if it were the right wheel"
//! (Fig. 4.7-4.8), but gives no formulas for the adaptation. This module makes it exact to first
//! order:
//!
//! * **Per-wheel squares.** For wheel `i` the robot drives as a differential drive whose forward
//!   direction is wheel `i`'s rolling direction `d_i`: wheel `i` is then on the right, and wheels `j`,
//!   `k` turning together at `-v/2` act as one virtual left wheel at `2L` on the other side, so the
//!   virtual wheelbase is `3L`. It drives a CW and a CCW square of side `S` with 90-degree turns in
//!   place (four turns, so it ends at its start heading). The classic formulas
//!   ([`umbmark_differential`]) give the per-leg heading drift `beta_i`, hence
//!   `E_d,i = D_i / mean(D_j, D_k)`, and the turn error `alpha_i`.
//! * **Diameters.** The three `E_d,i` fix the diameters relative to their mean
//!   (`k_i - mean(k) = 2/3 ln E_d,i`, to first order). Closed squares cannot see a common scale, and
//!   classic UMBmark assumes it is nominal (`c_L + c_R = 2`); Table 4.1's factors average 1.0105, so
//!   the scale was measured. Here it comes from a straight run of length `S` along `d_1` (Borenstein's
//!   separate scale test): distance ratio `= sum_j w_j k_j`, `w = 2/3 (d_j . d_1)^2 = [2/3, 1/6, 1/6]`.
//! * **Arms.** A turn rotates by `mean(k) / mean(a)` times the command (`a_i` = arm factors), so the
//!   mean `alpha` gives the mean arm factor: the classic `E_b` scaled by the diameter scale.
//!   Unequal arms are a shift of the wheel triangle against the robot's reference point; over the
//!   four turns of a square that shift cancels exactly (to first order), so squares cannot see it.
//!   A half turn in place moves the reference point by twice the shift, and [`UmbRun::Spin`]
//!   measures that to split the arms (a sub-millimetre effect for Table 4.1's values: in a real or
//!   simulated robot with slip this part is noisy, the rest is robust).
//!
//! All runs start at the origin with heading 0 and are driven by the nominal kinematics (the robot
//! believes it drives a perfect path); the inputs are the true end positions. The result is the
//! true/nominal factor of each wheel, i.e. the [`UmbCorrection`] that makes the odometry match.

use crate::kinematics::integrate_body_increment;
use crate::{OmniGeometry, OmniKinematics, RobotsError, UmbCorrection, WheelDeviations};
use nalgebra::{Matrix2, Matrix3x2, Vector2, Vector3};
use std::f64::consts::{FRAC_PI_2, PI};

/// The classic UMBmark result of one differential-drive test pair (Borenstein and Feng, 1996).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Umbmark {
    /// Type-B error: extra rotation of each 90-degree turn \[rad\] (positive = overshoot).
    pub alpha_rad: f64,
    /// Type-A error: heading drift over one leg \[rad\] (positive = curving left, right wheel larger).
    pub beta_rad: f64,
    /// Diameter ratio `E_d = D_R / D_L`.
    pub e_d: f64,
    /// Wheelbase factor `E_b = b_true / b_nominal`, assuming the mean diameter is nominal.
    pub e_b: f64,
    /// Left-wheel correction `c_L = 2 / (E_d + 1)`.
    pub c_left: f64,
    /// Right-wheel correction `c_R = 2 / (1/E_d + 1)`.
    pub c_right: f64,
}

/// Classic UMBmark for a differential drive: from the end positions of a CW and a CCW square of
/// side `side_m`, each starting at the origin facing +x (left = +y) and ending after its fourth turn.
///
/// First-order error model in this frame: `end_ccw = 2S(alpha + beta) (1, -1)`,
/// `end_cw = 2S(alpha - beta) (1, 1)`; both coordinates are used. Then
/// `R = (S/2) / sin(beta/2)`, `E_d = (R + b/2) / (R - b/2)` and `E_b = (pi/2) / (pi/2 + alpha)`
/// (Borenstein's `90 / (90 - alpha)` with his opposite sign of alpha).
pub fn umbmark_differential(
    side_m: f64,
    wheelbase_m: f64,
    cw_end_m: [f64; 2],
    ccw_end_m: [f64; 2],
) -> Result<Umbmark, RobotsError> {
    if !(side_m.is_finite() && side_m > 0.0) {
        return Err(RobotsError::DegenerateCalibration {
            message: format!("side must be finite and > 0, got {side_m}"),
        });
    }
    if !(wheelbase_m.is_finite() && wheelbase_m > 0.0) {
        return Err(RobotsError::DegenerateCalibration {
            message: format!("wheelbase must be finite and > 0, got {wheelbase_m}"),
        });
    }
    if !cw_end_m.iter().chain(ccw_end_m.iter()).all(|v| v.is_finite()) {
        return Err(RobotsError::DegenerateCalibration {
            message: "end positions must be finite".into(),
        });
    }
    let [xcw, ycw] = cw_end_m;
    let [xccw, yccw] = ccw_end_m;
    let alpha = (xcw + xccw + ycw - yccw) / (8.0 * side_m);
    let beta = (xccw - xcw - ycw - yccw) / (8.0 * side_m);
    // E_d = (R + b/2)/(R - b/2) with R = (S/2)/sin(beta/2), written without dividing by sin.
    let h = wheelbase_m * (0.5 * beta).sin();
    if h.abs() >= side_m || (FRAC_PI_2 + alpha) <= 0.0 {
        return Err(RobotsError::DegenerateCalibration {
            message: format!("errors too large for UMBmark: alpha {alpha} rad, beta {beta} rad"),
        });
    }
    let e_d = (side_m + h) / (side_m - h);
    Ok(Umbmark {
        alpha_rad: alpha,
        beta_rad: beta,
        e_d,
        e_b: FRAC_PI_2 / (FRAC_PI_2 + alpha),
        c_left: 2.0 / (e_d + 1.0),
        c_right: 2.0 / (1.0 / e_d + 1.0),
    })
}

/// One commanded motion of a UMB run, in the robot frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UmbSegment {
    /// Translate `distance_m` along the robot-frame direction at `direction_rad` from the robot's x axis.
    Translate {
        /// Direction in the robot frame \[rad\].
        direction_rad: f64,
        /// Distance \[m\].
        distance_m: f64,
    },
    /// Rotate in place about the robot centre (positive = counter-clockwise).
    Rotate {
        /// Angle \[rad\].
        angle_rad: f64,
    },
}

impl UmbSegment {
    /// The commanded body increment `[dx_local, dy_local, dpsi]`.
    pub fn body_increment(&self) -> Vector3<f64> {
        match *self {
            Self::Translate {
                direction_rad,
                distance_m,
            } => Vector3::new(
                distance_m * direction_rad.cos(),
                distance_m * direction_rad.sin(),
                0.0,
            ),
            Self::Rotate { angle_rad } => Vector3::new(0.0, 0.0, angle_rad),
        }
    }
}

/// The eight runs of the three-wheel UMB procedure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UmbRun {
    /// Square with wheel `wheel` (0-based) as the right wheel of a virtual differential drive.
    Square {
        /// Wheel index 0..=2.
        wheel: usize,
        /// Clockwise (right turns) or counter-clockwise.
        clockwise: bool,
    },
    /// Straight run of the square's side along wheel 1's rolling direction (scale).
    Straight,
    /// Half turn in place, counter-clockwise (arm split).
    Spin,
}

impl UmbRun {
    /// All runs, in the order [`UmbMeasurements`] stores them: squares CW then CCW for wheels 1-3,
    /// then the straight run and the spin.
    pub const ALL: [UmbRun; 8] = [
        UmbRun::Square {
            wheel: 0,
            clockwise: true,
        },
        UmbRun::Square {
            wheel: 0,
            clockwise: false,
        },
        UmbRun::Square {
            wheel: 1,
            clockwise: true,
        },
        UmbRun::Square {
            wheel: 1,
            clockwise: false,
        },
        UmbRun::Square {
            wheel: 2,
            clockwise: true,
        },
        UmbRun::Square {
            wheel: 2,
            clockwise: false,
        },
        UmbRun::Straight,
        UmbRun::Spin,
    ];

    /// The commanded segments of this run for a square of side `side_m`.
    pub fn segments(&self, geometry: &OmniGeometry, side_m: f64) -> Result<Vec<UmbSegment>, RobotsError> {
        let forward = |wheel: usize| -> Result<f64, RobotsError> {
            geometry
                .wheel_angles_rad
                .get(wheel)
                .map(|theta| theta + FRAC_PI_2)
                .ok_or_else(|| RobotsError::invalid("wheel", format!("must be 0..=2, got {wheel}")))
        };
        Ok(match *self {
            Self::Square { wheel, clockwise } => {
                let direction_rad = forward(wheel)?;
                let turn = if clockwise { -FRAC_PI_2 } else { FRAC_PI_2 };
                let mut v = Vec::with_capacity(8);
                for _ in 0..4 {
                    // The robot turns, so the leg direction stays d_i in the robot frame.
                    v.push(UmbSegment::Translate {
                        direction_rad,
                        distance_m: side_m,
                    });
                    v.push(UmbSegment::Rotate { angle_rad: turn });
                }
                v
            }
            Self::Straight => vec![UmbSegment::Translate {
                direction_rad: forward(0)?,
                distance_m: side_m,
            }],
            Self::Spin => vec![UmbSegment::Rotate { angle_rad: PI }],
        })
    }
}

/// Drives commanded segments open loop on an ideal (no-slip) robot: each segment's wheel rotations
/// come from the `nominal` kinematics, the motion they cause from the `truth` kinematics. Returns
/// the true end pose. This is a UMB run in a pure kinematic simulation.
pub fn drive_segments(
    truth: &OmniKinematics,
    nominal: &OmniKinematics,
    segments: &[UmbSegment],
    start_pose: &Vector3<f64>,
) -> Vector3<f64> {
    segments.iter().fold(*start_pose, |pose, seg| {
        let wheel_angles = nominal.wheel_rates_from_local(&seg.body_increment());
        let body = truth.local_from_wheel_rates(&wheel_angles);
        integrate_body_increment(&pose, &body)
    })
}

/// True end positions `[x, y]` \[m\] of the UMB runs (see [`UmbRun::ALL`]), each started at the
/// origin with heading 0.
#[derive(Debug, Clone, PartialEq)]
pub struct UmbMeasurements {
    /// Side of the squares and length of the straight run \[m\].
    pub side_m: f64,
    /// End of the clockwise square with wheel `i` as the right wheel.
    pub square_cw_end_m: [[f64; 2]; 3],
    /// End of the counter-clockwise square with wheel `i` as the right wheel.
    pub square_ccw_end_m: [[f64; 2]; 3],
    /// End of the straight run.
    pub straight_end_m: [f64; 2],
    /// End of the half turn in place.
    pub spin_end_m: [f64; 2],
}

impl UmbMeasurements {
    /// The measurements an ideal robot with these true `deviations` would give
    /// ([`drive_segments`] for every run): for tests, and to check a simulator's calibration runs.
    pub fn from_kinematic_model(
        geometry: &OmniGeometry,
        deviations: &WheelDeviations,
        side_m: f64,
    ) -> Result<Self, RobotsError> {
        let truth = OmniKinematics::with_deviations(geometry, deviations)?;
        let nominal = OmniKinematics::nominal(geometry)?;
        let mut ends = [[0.0; 2]; 8];
        for (end, run) in ends.iter_mut().zip(UmbRun::ALL.iter()) {
            let p = drive_segments(
                &truth,
                &nominal,
                &run.segments(geometry, side_m)?,
                &Vector3::zeros(),
            );
            *end = [p.x, p.y];
        }
        Ok(Self {
            side_m,
            square_cw_end_m: [ends[0], ends[2], ends[4]],
            square_ccw_end_m: [ends[1], ends[3], ends[5]],
            straight_end_m: ends[6],
            spin_end_m: ends[7],
        })
    }
}

/// Result of [`calibrate_umb`].
#[derive(Debug, Clone, PartialEq)]
pub struct UmbCalibration {
    /// The estimated true/nominal factors: use as the odometry's correction.
    pub correction: UmbCorrection,
    /// The first-order (non-iterated) estimate, for comparison.
    pub first_order: UmbCorrection,
    /// The classic UMBmark result of each wheel's virtual differential drive (wheelbase `3L`).
    pub per_wheel: [Umbmark; 3],
    /// Distance ratio of the straight run (true / commanded).
    pub scale: f64,
}

/// Most refinement passes of [`calibrate_umb`].
const REFINEMENT_PASSES: usize = 100;
/// The last pass's update beyond which [`calibrate_umb`] reports no convergence.
const REFINEMENT_TOLERANCE: f64 = 1e-6;

/// Three-wheel UMB calibration (see the module doc) for the thesis' 120-degree wheel layout.
///
/// The first-order formulas are refined by iteration: the runs are simulated on the ideal
/// kinematic model with the current estimate ([`UmbMeasurements::from_kinematic_model`]) and the
/// first-order inverse of the difference between measured and simulated ends is added, until the
/// update is below 1e-12 (a few passes for consistent data; noisy ends converge more slowly). If
/// the last of its 100 refinement passes still moves a factor by more than 1e-6,
/// the estimate is not a calibration of the data and the result is
/// [`RobotsError::DegenerateCalibration`] rather than an estimate whose last update still moved
/// (up to 5e-2 for robots 15 % off with 7 cm end errors). With ideal-robot data this recovers the factors to
/// rounding; the first-order pass alone is good to about `|beta| + |alpha|` relative to each
/// deviation. `per_wheel` and `scale` report the classic first-order numbers of the measured data.
pub fn calibrate_umb(geometry: &OmniGeometry, m: &UmbMeasurements) -> Result<UmbCalibration, RobotsError> {
    let measured = first_order(geometry, m)?;
    let mut c = Vector3::from(measured.correction.c_umb);
    let mut a = Vector3::from(measured.correction.e_b);
    let mut last_update = f64::INFINITY;
    for _ in 0..REFINEMENT_PASSES {
        let estimate = WheelDeviations {
            diameter_factor: c.into(),
            arm_factor: a.into(),
        };
        let simulated = UmbMeasurements::from_kinematic_model(geometry, &estimate, m.side_m)?;
        let predicted = first_order(geometry, &simulated)?;
        let dc = Vector3::from(measured.correction.c_umb) - Vector3::from(predicted.correction.c_umb);
        let da = Vector3::from(measured.correction.e_b) - Vector3::from(predicted.correction.e_b);
        c += dc;
        a += da;
        last_update = dc.amax().max(da.amax());
        if last_update < 1e-12 {
            break;
        }
    }
    if last_update.is_nan() || last_update >= REFINEMENT_TOLERANCE {
        return Err(RobotsError::DegenerateCalibration {
            message: format!(
                "the refinement did not converge in {REFINEMENT_PASSES} passes (last update {last_update:.1e})"
            ),
        });
    }
    let correction = UmbCorrection {
        c_umb: c.into(),
        e_b: a.into(),
    };
    validate_result(&correction)?;
    Ok(UmbCalibration {
        correction,
        first_order: measured.correction.clone(),
        ..measured
    })
}

/// [`UmbCorrection::validate`] of a calibration's result, whose failure means the runs were
/// degenerate.
fn validate_result(correction: &UmbCorrection) -> Result<(), RobotsError> {
    correction
        .validate()
        .map_err(|e| RobotsError::DegenerateCalibration {
            message: format!("calibration result out of range: {e}"),
        })
}

/// The first-order three-wheel UMB inverse.
fn first_order(geometry: &OmniGeometry, m: &UmbMeasurements) -> Result<UmbCalibration, RobotsError> {
    geometry.validate()?;
    let l = geometry.arm_length_m;
    let s = m.side_m;
    // Robot-frame rolling directions as the rows of D (3x2).
    let mut d = Matrix3x2::zeros();
    for (i, theta) in geometry.wheel_angles_rad.iter().enumerate() {
        d[(i, 0)] = -theta.sin();
        d[(i, 1)] = theta.cos();
    }
    let dtd = d.transpose() * d;
    let col_sums = d.row_sum();
    if (dtd - Matrix2::identity() * 1.5).abs().max() > 1e-9 || col_sums.abs().max() > 1e-9 {
        return Err(RobotsError::DegenerateCalibration {
            message: "the three-wheel UMB adaptation needs wheels 120 degrees apart".into(),
        });
    }
    let classic = |i: usize| {
        // Test frame: +x along d_i (the robot starts at heading 0, so robot = world frame).
        let phi = geometry.wheel_angles_rad[i] + FRAC_PI_2;
        let (sn, cs) = phi.sin_cos();
        let to_test = |p: [f64; 2]| [cs * p[0] + sn * p[1], -sn * p[0] + cs * p[1]];
        umbmark_differential(
            s,
            3.0 * l,
            to_test(m.square_cw_end_m[i]),
            to_test(m.square_ccw_end_m[i]),
        )
    };
    let per_wheel = [classic(0)?, classic(1)?, classic(2)?];
    // Relative diameters: rho_i = ln E_d,i = (k_i - mean(k_j, k_k)) / mean(a), first order.
    let rho = Vector3::from_fn(|i, _| per_wheel[i].e_d.ln());
    let rho = rho.add_scalar(-rho.mean());
    let scale = Vector2::from(m.straight_end_m).norm() / s;
    let w = Vector3::from_fn(|j, _| 2.0 / 3.0 * d.row(j).dot(&d.row(0)).powi(2));
    let alpha = per_wheel.iter().map(|u| u.alpha_rad).sum::<f64>() / 3.0;
    let turn_ratio = (FRAC_PI_2 + alpha) / FRAC_PI_2; // = mean(k) / mean(a)
    if !(scale.is_finite() && scale > 0.5 && scale < 2.0) || turn_ratio <= 0.0 {
        return Err(RobotsError::DegenerateCalibration {
            message: format!("straight run ratio {scale} or turn ratio {turn_ratio} is implausible"),
        });
    }
    // Fixed point in the mean arm factor (enters rho's scale only), converges in a few passes.
    let mut a_mean = 1.0;
    let mut k = Vector3::repeat(1.0);
    for _ in 0..5 {
        let c = rho * (2.0 / 3.0 * a_mean);
        let k_mean = scale - w.dot(&c);
        k = c.add_scalar(k_mean);
        a_mean = k_mean / turn_ratio;
    }
    let k_mean = k.mean();
    // Spin: end = A(Psi) (2/3) L D^T x with x = k a_mean / k_mean - a (zero mean), Psi = pi k/a.
    let psi = PI * k_mean / a_mean;
    let a_mat = Matrix2::new(psi.sin(), -(1.0 - psi.cos()), 1.0 - psi.cos(), psi.sin());
    let a_inv = a_mat
        .try_inverse()
        .ok_or_else(|| RobotsError::DegenerateCalibration {
            message: format!("spin of {psi} rad is not invertible"),
        })?;
    let x = d * (a_inv * Vector2::from(m.spin_end_m)) / l;
    let a = k * (a_mean / k_mean) - x;
    let correction = UmbCorrection {
        c_umb: [k[0], k[1], k[2]],
        e_b: [a[0], a[1], a[2]],
    };
    validate_result(&correction)?;
    Ok(UmbCalibration {
        first_order: correction.clone(),
        correction,
        per_wheel,
        scale,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::{EncoderParams, Odometry};

    #[test]
    fn every_calibration_returned_reproduces_its_measurements() {
        // Measurements of robots with deviations up to +-15 % and end errors up to +-7.5 cm
        // (xorshift-drawn, fixed seed). Every calibration returned is a fixed point of the
        // refinement: the ideal robot with its factors gives the measured first-order numbers.
        // Before the convergence check, 20 passes ended on updates up to 5e-2 and returned the
        // estimate anyway.
        let g = OmniGeometry::default();
        let mut state = 12345u64;
        let mut rnd = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % 1_000_000) as f64 / 1_000_000.0 - 0.5
        };
        let (mut returned, mut not_converged) = (0, 0);
        for k in 0..600 {
            let amp = 0.3 * f64::from(k) / 600.0;
            let mut factor = || 1.0 + amp * rnd();
            let dev = WheelDeviations {
                diameter_factor: [factor(), factor(), factor()],
                arm_factor: [factor(), factor(), factor()],
            };
            let Ok(mut m) = UmbMeasurements::from_kinematic_model(&g, &dev, 2.0) else {
                continue;
            };
            let noise = 0.5 * amp;
            for e in m.square_cw_end_m.iter_mut().chain(m.square_ccw_end_m.iter_mut()) {
                e[0] += noise * rnd();
                e[1] += noise * rnd();
            }
            m.spin_end_m[0] += noise * rnd();
            m.spin_end_m[1] += noise * rnd();
            match calibrate_umb(&g, &m) {
                Ok(cal) => {
                    returned += 1;
                    let estimate = WheelDeviations {
                        diameter_factor: cal.correction.c_umb,
                        arm_factor: cal.correction.e_b,
                    };
                    let simulated = UmbMeasurements::from_kinematic_model(&g, &estimate, 2.0).unwrap();
                    let (want, got) = (first_order(&g, &m).unwrap(), first_order(&g, &simulated).unwrap());
                    for (w, o) in want
                        .correction
                        .c_umb
                        .iter()
                        .chain(&want.correction.e_b)
                        .zip(got.correction.c_umb.iter().chain(&got.correction.e_b))
                    {
                        assert!(
                            (w - o).abs() < 1e-5,
                            "case {k}: first order {w} measured, {o} reproduced"
                        );
                    }
                }
                Err(RobotsError::DegenerateCalibration { message }) if message.contains("converge") => {
                    not_converged += 1;
                }
                Err(_) => {}
            }
        }
        assert!(returned > 500, "only {returned} calibrations returned");
        assert!(not_converged > 0, "the sweep never reaches the convergence check");
    }

    /// A differential drive driving the UMBmark square from nominal wheel commands, with true
    /// wheel factors `k_r`, `k_l` and true wheelbase `b_true` (exact arcs).
    fn diff_drive_square(k_r: f64, k_l: f64, b_nom: f64, b_true: f64, cw: bool) -> [f64; 2] {
        let side = 2.0;
        let turn = if cw { -FRAC_PI_2 } else { FRAC_PI_2 };
        let mut pose = Vector3::zeros();
        let mut drive = |s_r: f64, s_l: f64| {
            let (tr, tl) = (s_r * k_r, s_l * k_l);
            let inc = Vector3::new(0.5 * (tr + tl), 0.0, (tr - tl) / b_true);
            pose = integrate_body_increment(&pose, &inc);
        };
        for _ in 0..4 {
            drive(side, side);
            drive(0.5 * b_nom * turn, -0.5 * b_nom * turn);
        }
        [pose.x, pose.y]
    }

    #[test]
    fn classic_umbmark_recovers_diameter_ratio_and_wheelbase() {
        // Realistic UMBmark errors: beta ~ 0.01 rad, alpha ~ -0.008 rad. The classic formulas are
        // first order, good to about |alpha| + |beta| = 2 % of each deviation: 4e-5 on E_d, 1e-4 on E_b.
        let (k_r, k_l, b_nom, b_true) = (1.001, 0.999, 0.40, 0.402);
        let cw = diff_drive_square(k_r, k_l, b_nom, b_true, true);
        let ccw = diff_drive_square(k_r, k_l, b_nom, b_true, false);
        let u = umbmark_differential(2.0, b_nom, cw, ccw).unwrap();
        let (e_d, e_b) = (k_r / k_l, b_true / b_nom);
        println!("E_d {} (true {e_d}), E_b {} (true {e_b})", u.e_d, u.e_b);
        assert!((u.e_d / e_d - 1.0).abs() < 2e-4, "E_d {} vs {e_d}", u.e_d);
        assert!((u.e_b / e_b - 1.0).abs() < 2e-4, "E_b {} vs {e_b}", u.e_b);
        assert!((u.c_left + u.c_right - 2.0).abs() < 1e-12);
    }

    fn recover(deviations: &WheelDeviations) -> (UmbCalibration, f64, f64) {
        let geo = OmniGeometry::default();
        let m = UmbMeasurements::from_kinematic_model(&geo, deviations, 2.0).unwrap();
        let cal = calibrate_umb(&geo, &m).unwrap();
        let rel = |a: f64, b: f64| (a / b - 1.0).abs();
        let d_err = (0..3)
            .map(|i| rel(cal.correction.c_umb[i], deviations.diameter_factor[i]))
            .fold(0.0, f64::max);
        let a_err = (0..3)
            .map(|i| rel(cal.correction.e_b[i], deviations.arm_factor[i]))
            .fold(0.0, f64::max);
        println!(
            "estimated c_UMB {:?} E_b {:?}; true {:?} {:?}; max errors {:.4} % / {:.4} %",
            cal.correction.c_umb,
            cal.correction.e_b,
            deviations.diameter_factor,
            deviations.arm_factor,
            d_err * 100.0,
            a_err * 100.0
        );
        (cal, d_err, a_err)
    }

    #[test]
    fn three_wheel_umb_recovers_table_4_1_factors() {
        let dev = WheelDeviations::default();
        let (cal, d_err, a_err) = recover(&dev);
        assert!(d_err < 0.002, "diameter error {:.4} %", d_err * 100.0);
        assert!(a_err < 0.005, "arm error {:.4} %", a_err * 100.0);
        // Each virtual differential drive sees D_i / mean(D_j, D_k) (first order, beta ~ 0.02 rad).
        let k = dev.diameter_factor;
        let e_d1 = k[0] / (0.5 * (k[1] + k[2]));
        let got = cal.per_wheel[0].e_d;
        println!("classic E_d,1 {got} vs D_1 / mean(D_2, D_3) = {e_d1}");
        // The first-order pass alone already meets the tolerances.
        for (i, k_i) in k.iter().enumerate() {
            let dc = cal.first_order.c_umb[i] / k_i - 1.0;
            let da = cal.first_order.e_b[i] / dev.arm_factor[i] - 1.0;
            println!(
                "first order wheel {i}: diameter {:.4} %, arm {:.4} %",
                dc * 100.0,
                da * 100.0
            );
            assert!(dc.abs() < 0.002 && da.abs() < 0.005, "wheel {i}: {dc} {da}");
        }
        assert!((got / e_d1 - 1.0).abs() < 2e-4, "E_d,1 {got} vs {e_d1}");
    }

    #[test]
    fn three_wheel_umb_recovers_large_unequal_deviations() {
        let dev = WheelDeviations {
            diameter_factor: [0.985, 1.021, 1.004],
            arm_factor: [1.012, 0.990, 1.003],
        };
        let (cal, d_err, a_err) = recover(&dev);
        assert!(d_err < 0.002, "diameter error {:.4} %", d_err * 100.0);
        assert!(a_err < 0.005, "arm error {:.4} %", a_err * 100.0);
        assert!(cal.per_wheel.iter().all(|u| u.e_d.is_finite()));
    }

    #[test]
    fn calibrated_odometry_closes_the_square_the_nominal_one_misses() {
        let geo = OmniGeometry::default();
        let enc = EncoderParams::default();
        let dev = WheelDeviations::default();
        let m = UmbMeasurements::from_kinematic_model(&geo, &dev, 2.0).unwrap();
        let cal = calibrate_umb(&geo, &m).unwrap();
        let truth = OmniKinematics::with_deviations(&geo, &dev).unwrap();
        let nominal = OmniKinematics::nominal(&geo).unwrap();
        let raw = Odometry::new(&geo, &enc, &UmbCorrection::identity()).unwrap();
        let fixed = Odometry::new(&geo, &enc, &cal.correction).unwrap();
        // A 2 m square driven without rotating, in 100 Hz steps (continuous counts).
        let segs = [0.0, FRAC_PI_2, PI, -FRAC_PI_2].map(|dir| UmbSegment::Translate {
            direction_rad: dir,
            distance_m: 2.0,
        });
        let (mut p_true, mut p_raw, mut p_fixed) = (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
        let steps = 2000;
        for seg in &segs {
            let inc = seg.body_increment() / f64::from(steps);
            for _ in 0..steps {
                let wheel = nominal.wheel_rates_from_local(&inc);
                let counts = wheel / enc.wheel_rad_per_count();
                p_true = integrate_body_increment(&p_true, &truth.local_from_wheel_rates(&wheel));
                p_raw = raw.step(&p_raw, &counts);
                p_fixed = fixed.step(&p_fixed, &counts);
            }
        }
        let e_raw = (p_raw - p_true).xy().norm();
        let e_fixed = (p_fixed - p_true).xy().norm();
        println!("odometry end error: uncalibrated {e_raw:.4} m, calibrated {e_fixed:.6} m");
        assert!(e_raw > 0.02, "uncalibrated error {e_raw}");
        assert!(
            e_fixed < 0.01 * e_raw,
            "calibrated {e_fixed} vs uncalibrated {e_raw}"
        );
    }

    #[test]
    fn rejects_degenerate_inputs() {
        let geo = OmniGeometry::default();
        let mut m = UmbMeasurements::from_kinematic_model(&geo, &WheelDeviations::none(), 2.0).unwrap();
        let skew = OmniGeometry {
            wheel_angles_rad: [0.0, 2.0, 4.0],
            ..geo.clone()
        };
        assert!(matches!(
            calibrate_umb(&skew, &m),
            Err(RobotsError::DegenerateCalibration { .. })
        ));
        m.straight_end_m = [0.0, 0.0];
        assert!(matches!(
            calibrate_umb(&geo, &m),
            Err(RobotsError::DegenerateCalibration { .. })
        ));
        assert!(umbmark_differential(0.0, 0.4, [0.0; 2], [0.0; 2]).is_err());
    }
}
