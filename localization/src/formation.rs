//! Formation geometry and the formation control law u_C (Ch. 8.3, Eq. 8.3-8.12,
//! Sec. 9.3): centre, orientation, rotation about the centre, the follow term
//! and the solvability-driven heading correction.
//!
//! The controller is plain math: it takes robot positions, the receiver (UAV)
//! estimate and a solvability oracle, and returns one planar velocity per
//! robot. The oracle is the [`RotationSolvability`] trait (any `Fn(f64) -> f64`
//! works), so this module does not depend on how solvability is computed.

use std::f64::consts::{PI, TAU};

use nalgebra::{Rotation2, Vector2, Vector3};
use robots::wrap_angle;
use serde::Deserialize;

use crate::{LocalizationError, Result};

/// Eq. (8.3): the formation centre p_C, the mean of the robots' (x, y).
/// Errors on an empty slice or non-finite positions.
pub fn formation_center(robots: &[Vector3<f64>]) -> Result<Vector2<f64>> {
    if robots.is_empty() {
        return Err(LocalizationError::TooFewStations { needed: 1, got: 0 });
    }
    if !robots.iter().all(|p| p.iter().all(|v| v.is_finite())) {
        return Err(LocalizationError::NonFinite {
            what: "robot position",
        });
    }
    let sum: Vector2<f64> = robots.iter().map(|p| p.xy()).sum();
    Ok(sum / robots.len() as f64)
}

/// The formation orientation psi_C (Sec. 8.3): the direction perpendicular to
/// `v12 = p2 - p1`, taken as `v12` turned +90 degrees about +z (z x v12), so
/// `psi_C = atan2(v12.y, v12.x) + pi/2`, wrapped to (-pi, pi].
///
/// The thesis does not say which of the two perpendiculars is meant. With the
/// frame of Eq. (10.1)-(10.5) (robot 1 at the origin, robot 2 on +x, robot 3 at
/// negative y) this choice points to +y, away from robot 3: edge 12 leads the
/// formation. Errors if robots 1 and 2 coincide in the plane.
///
/// Pointing psi_C at the UAV ([`HeadingRule::FaceReceiver`], Eq. 8.12) is
/// not the most solvable heading: with the crate's own
/// [`crate::solvability::solvability_exact`] the solvability at the UAV is
/// lowest with the UAV straight ahead (along psi_C) and highest with it
/// roughly along v12. For a 1.2/0.8/0.8 m triad, cameras 0.2 m above the
/// floor, the UAV 1.0 m above the floor and 1.4 m from p_C, sigma_p = 0.03 m,
/// sigma_l = 0.05 m: 0.81 with the UAV ahead, 0.96 at +-90 deg (along v12),
/// 0.86 behind; the maximum is 0.978 at psi_C - psi_u = +-78 deg. The same
/// order (ahead lowest) holds for UAV heights 1.0-2.0 m and distances 1-3 m.
/// For the 0.98/0.92/0.95 m triad of Ch. 10 (same setting) the maximum is
/// 0.969 at psi_C - psi_u = +63 deg (psi_e = -63 deg), 0.900 ahead. Test
/// `face_receiver_points_at_the_lowest_solvability_of_an_isosceles_triad`.
pub fn formation_heading(robots: &[Vector3<f64>]) -> Result<f64> {
    let (Some(p1), Some(p2)) = (robots.first(), robots.get(1)) else {
        return Err(LocalizationError::TooFewStations {
            needed: 2,
            got: robots.len(),
        });
    };
    let v12 = (p2 - p1).xy();
    let norm = v12.norm();
    if !norm.is_finite() {
        return Err(LocalizationError::NonFinite {
            what: "robot position",
        });
    }
    if norm <= 1e-9 {
        return Err(LocalizationError::IllConditioned {
            what: "|p2 - p1| of the formation heading",
            value: norm,
        });
    }
    Ok(wrap_angle(v12.y.atan2(v12.x) + PI / 2.0))
}

/// Eq. (8.5)-(8.9): the velocity that moves a robot at `robot` to its place
/// after the formation turns by `omega_rad_s * dt_s` about `center`:
/// `v = (R_C (p_i - p_C) + p_C - p_i) / dt`.
///
/// The thesis writes Eq. (8.7) as `p'_r = p'_t`; the rotation `R_C` of Eq.
/// (8.5) is clearly meant (`p'_r = R_C p'_t`), and is applied here. The result
/// is the chord of the step, so integrating it over `dt_s` lands exactly on the
/// circle about the centre; it is tangent to that circle at the half-step
/// angle, and it tends to `omega x (p_i - p_C)` as `dt_s -> 0`.
pub fn rotation_velocity(
    robot: &Vector2<f64>,
    center: &Vector2<f64>,
    omega_rad_s: f64,
    dt_s: f64,
) -> Vector2<f64> {
    let p_t = robot - center;
    let p_r = Rotation2::new(omega_rad_s * dt_s) * p_t;
    (p_r - p_t) / dt_s
}

/// Which parts of u_C are applied (Sec. 9.3, Fig. 9.17).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControlMode {
    /// No formation motion.
    None,
    /// Only the follow term of Eq. (8.10).
    Linear,
    /// Only the rotation about the centre, Eq. (8.5)-(8.9).
    Angular,
    /// Both, Eq. (8.11).
    #[default]
    Combined,
}

impl ControlMode {
    fn linear(self) -> bool {
        matches!(self, Self::Linear | Self::Combined)
    }

    fn angular(self) -> bool {
        matches!(self, Self::Angular | Self::Combined)
    }
}

/// How the heading error psi_e is found once the solvability at the receiver
/// has dropped below the threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HeadingRule {
    /// Eq. (8.12): `psi_e = psi_u - psi_C`, turn the formation's front
    /// (see [`formation_heading`]) towards the UAV.
    ///
    /// This is the thesis' rule and the default, but it does not follow the
    /// solvability map: for the triads used the solvability is lowest in the
    /// psi_C direction. 1.2/0.8/0.8 m triad, UAV 0.8 m above the cameras and
    /// 1.4 m out, sigma_p = 0.03 m, sigma_l = 0.05 m (`solvability_exact`):
    /// SM 0.81 with the UAV ahead (where this rule turns to), 0.96 at +-90 deg
    /// (along v12), 0.86 behind; the same order for heights 1.0-2.0 m and
    /// distances 1-3 m; for the 0.98/0.92/0.95 m triad the maximum is at
    /// psi_e = -63 deg. So a correction by this rule can end with the UAV
    /// still below the threshold (the rule stops on the angle, not on the
    /// solvability). [`HeadingRule::MaxSolvability`] is the rule that
    /// actually follows the map.
    #[default]
    FaceReceiver,
    /// Search the rotation about the centre that maximises the solvability at
    /// the receiver and turn to it. Sec. 9.3 says "the solvability is used
    /// to drive the orientation" without giving the rule; this is the direct
    /// reading of it. The target heading is locked when the rotation starts
    /// and moves only when another rotation is better by
    /// [`FormationControllerConfig::retarget_margin`], so equal mirror-image
    /// lobes (any isosceles triad with the UAV ahead) do not make it dither.
    MaxSolvability,
}

/// Solvability at the receiver if the whole formation were turned by
/// `rotation_rad` about its centre (0 = as it is now), in [0, 1]
/// (Eq. 7.2). Non-finite answers count as unsolvable (0).
pub trait RotationSolvability {
    /// The solvability after a rotation of `rotation_rad` about p_C.
    fn solvability_after_rotation(&self, rotation_rad: f64) -> f64;
}

impl<F: Fn(f64) -> f64> RotationSolvability for F {
    fn solvability_after_rotation(&self, rotation_rad: f64) -> f64 {
        self(rotation_rad)
    }
}

/// Parameters of the formation controller. The thesis gives no gains; the
/// defaults are chosen for the 0.98/0.92/0.95 m formation at 20 Hz and say so.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FormationControllerConfig {
    /// Which parts of u_C are applied.
    pub mode: ControlMode,
    /// How psi_e is found.
    pub heading_rule: HeadingRule,
    /// `k_xy` of Eq. (8.10), 1/s (not in the thesis; default 0.2).
    pub k_xy: f64,
    /// The l_Cu threshold of Eq. (8.10) beyond which the formation follows the
    /// UAV, m (not in the thesis; default 0.5).
    pub follow_distance_m: f64,
    /// Gain from psi_e to omega_C, 1/s (the thesis only says psi_e "causes the
    /// formation to rotate"; default 1.0).
    pub k_omega: f64,
    /// Limit on |omega_C|, rad/s (default 0.5).
    pub max_omega_rad_s: f64,
    /// Limit on any robot's speed, m/s; the follow velocity and omega_C are
    /// scaled by the same factor so the formation keeps its shape (see
    /// `fill_velocities`). `None` (the default): no limit.
    pub max_speed_m_s: Option<f64>,
    /// SM_thres: the angular control starts when the solvability at the
    /// receiver drops below it (Sec. 8.3; 0.97 as in Sec. 7.2, Fig. 7.17).
    pub solvability_threshold: f64,
    /// The angular control stops once |psi_e| is below this, rad (hysteresis
    /// the thesis does not specify; default 0.02).
    pub angle_tolerance_rad: f64,
    /// Number of rotations tried over a full turn by the max-solvability
    /// search (default 72, every 5 degrees, then a parabolic refinement).
    pub search_samples: usize,
    /// [`HeadingRule::MaxSolvability`] only: once a rotation has started it
    /// turns to a locked target heading; the search moves the target only if
    /// another rotation's solvability beats the locked one's by more than this
    /// (solvability units, in [0, 1]; not in the thesis). Without it the
    /// search, re-run every step, flips between mirror-image lobes of equal
    /// solvability on millimetre noise in the robot positions and the
    /// formation dithers in place. Default 0.02: about the largest error of
    /// the `exact` solvability method against Monte Carlo (0.021 at
    /// sigma_p = 0.3 m, see [`crate::solvability::solvability_exact`]), so a
    /// difference the solvability cannot resolve never moves the target.
    pub retarget_margin: f64,
    /// The time step delta_t of Eq. (8.5)/(8.9), s (20 Hz formation loop).
    pub dt_s: f64,
}

impl Default for FormationControllerConfig {
    fn default() -> Self {
        Self {
            mode: ControlMode::Combined,
            heading_rule: HeadingRule::FaceReceiver,
            k_xy: 0.2,
            follow_distance_m: 0.5,
            k_omega: 1.0,
            max_omega_rad_s: 0.5,
            max_speed_m_s: None,
            solvability_threshold: 0.97,
            angle_tolerance_rad: 0.02,
            search_samples: 72,
            retarget_margin: 0.02,
            dt_s: 0.05,
        }
    }
}

impl FormationControllerConfig {
    /// Checks every parameter; the controller only holds valid configs.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("dt_s", self.dt_s),
            ("angle_tolerance_rad", self.angle_tolerance_rad),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(LocalizationError::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite and positive",
                });
            }
        }
        let non_negative = [
            ("k_xy", self.k_xy),
            ("follow_distance_m", self.follow_distance_m),
            ("k_omega", self.k_omega),
            ("max_omega_rad_s", self.max_omega_rad_s),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(LocalizationError::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite and non-negative",
                });
            }
        }
        if let Some(v) = self.max_speed_m_s
            && !(v.is_finite() && v > 0.0)
        {
            return Err(LocalizationError::InvalidParameter {
                name: "max_speed_m_s",
                value: v,
                reason: "must be finite and positive",
            });
        }
        if !(0.0..=1.0).contains(&self.solvability_threshold) {
            return Err(LocalizationError::InvalidParameter {
                name: "solvability_threshold",
                value: self.solvability_threshold,
                reason: "must be in [0, 1]",
            });
        }
        if !(0.0..=1.0).contains(&self.retarget_margin) {
            return Err(LocalizationError::InvalidParameter {
                name: "retarget_margin",
                value: self.retarget_margin,
                reason: "must be in [0, 1]",
            });
        }
        if self.search_samples < 3 {
            return Err(LocalizationError::InvalidParameter {
                name: "search_samples",
                value: self.search_samples as f64,
                reason: "need at least 3 samples",
            });
        }
        Ok(())
    }
}

/// What the controller computed in one step besides the velocities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FormationStatus {
    /// p_C, Eq. (8.3), m.
    pub center: Vector2<f64>,
    /// psi_C (see [`formation_heading`]), rad.
    pub psi_c_rad: f64,
    /// psi_u, the angle of `v_Cu = p_u - p_C` (Eq. 8.12), rad.
    pub psi_u_rad: f64,
    /// l_Cu, the planar distance from p_C to the UAV, m.
    pub l_cu_m: f64,
    /// Solvability at the receiver as the formation stands (oracle at 0).
    pub solvability: f64,
    /// psi_e (Eq. 8.12 or the locked target of the solvability search), rad.
    /// It is computed on every step on which a rotation was in progress or
    /// starts, including the step on which |psi_e| falls below
    /// `angle_tolerance_rad`: that step reports its small nonzero psi_e with
    /// `angular_active = false` and omega_C = 0. It is 0 on the steps on which
    /// no rotation was in progress (and in the modes without rotation).
    pub psi_e_rad: f64,
    /// u_C of Eq. (8.4): (u_x, u_y) the common velocity, u_omega = omega_C,
    /// after the speed limit.
    pub u_c: Vector3<f64>,
    /// Whether the follow term was applied this step.
    pub linear_active: bool,
    /// Whether the rotation was applied this step.
    pub angular_active: bool,
}

/// Velocities for every robot plus the step's [`FormationStatus`].
#[derive(Debug, Clone, PartialEq)]
pub struct FormationCommand {
    /// v_Ci of Eq. (8.11) for each robot (x, y), m/s, in the order given.
    /// The robots do not turn within the formation (psi_i is ignored, Sec. 8.3).
    pub velocities_m_s: Vec<Vector2<f64>>,
    /// What was computed.
    pub status: FormationStatus,
}

/// The formation controller of Sec. 8.3: u_C from the receiver estimate and
/// the solvability. Holds whether a rotation is in progress (hysteresis) and,
/// for [`HeadingRule::MaxSolvability`], the locked target heading.
#[derive(Debug, Clone)]
pub struct FormationController {
    config: FormationControllerConfig,
    rotating: bool,
    /// psi_target (absolute, rad) of the max-solvability rule while a rotation
    /// is in progress; `None` otherwise.
    target_heading_rad: Option<f64>,
    /// The sign of the rotation in progress (+1 counter-clockwise, -1
    /// clockwise; 0 when none): see [`REVERSAL_MARGIN_RAD`].
    turn_sign: f64,
}

/// While a rotation is in progress and its psi_e lies within this of ±pi
/// (the target about half a turn away), psi_e keeps the rotation's sign: the
/// wrap of Eq. (8.12) would otherwise flip omega_C between `+max` and `-max`
/// from one step to the next on estimate noise alone (a UAV 1.4 m away with
/// 5 cm of error moves psi_u by about 0.036 rad, more than one step of a
/// 0.5 rad/s turn at 20 Hz). Not in the thesis, which does not discuss the
/// target behind the formation.
pub const REVERSAL_MARGIN_RAD: f64 = 0.2;

impl FormationController {
    /// A controller with a validated config.
    pub fn new(config: FormationControllerConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            rotating: false,
            target_heading_rad: None,
            turn_sign: 0.0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &FormationControllerConfig {
        &self.config
    }

    /// Whether a heading correction is in progress.
    pub fn is_rotating(&self) -> bool {
        self.rotating
    }

    /// The locked target heading psi_target of the max-solvability rule, rad
    /// (absolute, like psi_C), while a rotation is in progress; `None` when
    /// idle or with [`HeadingRule::FaceReceiver`].
    pub fn target_heading_rad(&self) -> Option<f64> {
        self.target_heading_rad
    }

    /// One control step; see [`FormationController::control_into`].
    pub fn control(
        &mut self,
        robots: &[Vector3<f64>],
        receiver_estimate: &Vector3<f64>,
        solvability: &impl RotationSolvability,
    ) -> Result<FormationCommand> {
        let mut velocities_m_s = vec![Vector2::zeros(); robots.len()];
        let status = self.control_into(robots, receiver_estimate, solvability, &mut velocities_m_s)?;
        Ok(FormationCommand {
            velocities_m_s,
            status,
        })
    }

    /// One control step, allocation-free: writes v_Ci (Eq. 8.11) of robot `i`
    /// to `velocities_out[i]`.
    ///
    /// - Follow (Eq. 8.10): if `l_Cu > follow_distance_m`, every robot gets
    ///   `k_xy l_Cu n_Cu`.
    /// - Rotation (Eq. 8.5-8.9, 8.12): when the solvability at the receiver is
    ///   below `solvability_threshold` a heading correction starts; it lasts
    ///   until `|psi_e| < angle_tolerance_rad`. `omega_C = k_omega psi_e`,
    ///   clipped to `max_omega_rad_s`. If the UAV is above p_C (l_Cu ~ 0), the
    ///   face-receiver rule has no direction and psi_e = 0. Within
    ///   [`REVERSAL_MARGIN_RAD`] of half a turn psi_e keeps the rotation's sign
    ///   (and is reported beyond ±pi then).
    /// - Max-solvability target lock: when a rotation starts, the target
    ///   `psi_target = psi_C + best_rotation` is locked and every step uses
    ///   `psi_e = wrap(psi_target - psi_C)`. The search still runs each step;
    ///   it moves the target only if its best rotation's solvability beats the
    ///   locked rotation's by more than `retarget_margin`. The lock is cleared
    ///   when the rotation ends.
    pub fn control_into(
        &mut self,
        robots: &[Vector3<f64>],
        receiver_estimate: &Vector3<f64>,
        solvability: &impl RotationSolvability,
        velocities_out: &mut [Vector2<f64>],
    ) -> Result<FormationStatus> {
        if velocities_out.len() != robots.len() {
            return Err(LocalizationError::InvalidParameter {
                name: "velocities_out",
                value: velocities_out.len() as f64,
                reason: "needs one slot per robot",
            });
        }
        if !receiver_estimate.iter().all(|v| v.is_finite()) {
            return Err(LocalizationError::NonFinite {
                what: "receiver estimate",
            });
        }
        let cfg = &self.config;
        let center = formation_center(robots)?;
        let psi_c_rad = formation_heading(robots)?;
        let v_cu = receiver_estimate.xy() - center;
        let l_cu_m = v_cu.norm();
        let psi_u_rad = if l_cu_m > 1e-9 {
            v_cu.y.atan2(v_cu.x)
        } else {
            psi_c_rad
        };
        let s_now = sanitize(solvability.solvability_after_rotation(0.0));

        // Eq. (8.10).
        let linear_active = cfg.mode.linear() && l_cu_m > cfg.follow_distance_m;
        let v_xy = if linear_active {
            cfg.k_xy * v_cu
        } else {
            Vector2::zeros()
        };

        // Eq. (8.12) and the rotation it drives.
        let mut psi_e_rad = 0.0;
        if cfg.mode.angular() {
            if !self.rotating && s_now < cfg.solvability_threshold {
                self.rotating = true;
                self.target_heading_rad = None;
            }
            if self.rotating {
                psi_e_rad = match cfg.heading_rule {
                    HeadingRule::FaceReceiver if l_cu_m > 1e-9 => wrap_angle(psi_u_rad - psi_c_rad),
                    HeadingRule::FaceReceiver => 0.0,
                    HeadingRule::MaxSolvability => {
                        let best = best_rotation(solvability, cfg.search_samples, s_now);
                        let target = match self.target_heading_rad {
                            Some(locked) => {
                                let s_locked = sanitize(
                                    solvability.solvability_after_rotation(wrap_angle(locked - psi_c_rad)),
                                );
                                let s_best = sanitize(solvability.solvability_after_rotation(best));
                                if s_best > s_locked + cfg.retarget_margin {
                                    wrap_angle(psi_c_rad + best)
                                } else {
                                    locked
                                }
                            }
                            None => wrap_angle(psi_c_rad + best),
                        };
                        self.target_heading_rad = Some(target);
                        wrap_angle(target - psi_c_rad)
                    }
                };
                // Half a turn away: keep turning the way the rotation goes.
                if self.turn_sign != 0.0
                    && psi_e_rad.abs() > PI - REVERSAL_MARGIN_RAD
                    && psi_e_rad.signum() != self.turn_sign
                {
                    psi_e_rad += self.turn_sign * TAU;
                }
                if psi_e_rad.abs() < cfg.angle_tolerance_rad {
                    self.rotating = false;
                }
            }
        } else {
            self.rotating = false;
        }
        if !self.rotating {
            self.target_heading_rad = None;
        }
        let angular_active = self.rotating;
        let omega = if angular_active {
            (cfg.k_omega * psi_e_rad).clamp(-cfg.max_omega_rad_s, cfg.max_omega_rad_s)
        } else {
            0.0
        };
        self.turn_sign = if omega != 0.0 { omega.signum() } else { 0.0 };

        // Eq. (8.11), then one common scale for the speed limit.
        let scale = fill_velocities(velocities_out, robots, &center, v_xy, omega, cfg);
        let u_xy = v_xy * scale;
        Ok(FormationStatus {
            center,
            psi_c_rad,
            psi_u_rad,
            l_cu_m,
            solvability: s_now,
            psi_e_rad,
            u_c: Vector3::new(u_xy.x, u_xy.y, omega * scale),
            linear_active,
            angular_active,
        })
    }
}

/// Eq. (8.11) for every robot, `v_i = s v_xy + (R(s omega dt) - I)(p_i - p_C) / dt`,
/// with the largest `s <= 1` that keeps every robot within `max_speed_m_s`
/// (`s = 1` without a limit); returns `s`. Scaling `v_xy` and `omega` (not
/// the summed velocities) keeps the formation's shape: the rotation part stays
/// the exact chord of a circle about the centre, where scaled chords would
/// cut inside it and shrink the formation a little at every limited step. The
/// chord is not linear in `omega` (its length nor its direction, the
/// half-step angle), so `s` comes from fixed-point steps
/// `s <- s limit / fastest(s)` until the fastest robot is within 1e-13 of the
/// limit (each step cuts the error by a factor of about `omega dt`); a last
/// remaining overshoot is scaled away uniformly.
fn fill_velocities(
    velocities_out: &mut [Vector2<f64>],
    robots: &[Vector3<f64>],
    center: &Vector2<f64>,
    v_xy: Vector2<f64>,
    omega: f64,
    cfg: &FormationControllerConfig,
) -> f64 {
    let fill = |out: &mut [Vector2<f64>], s: f64| {
        let mut fastest: f64 = 0.0;
        for (v, p) in out.iter_mut().zip(robots) {
            *v = s * v_xy + rotation_velocity(&p.xy(), center, s * omega, cfg.dt_s);
            fastest = fastest.max(v.norm());
        }
        fastest
    };
    let mut fastest = fill(velocities_out, 1.0);
    let Some(limit) = cfg.max_speed_m_s else {
        return 1.0;
    };
    if fastest <= limit {
        return 1.0;
    }
    let mut scale = 1.0;
    for _ in 0..8 {
        if (fastest - limit).abs() <= 1e-13 * limit {
            break;
        }
        scale = (scale * limit / fastest).min(1.0);
        fastest = fill(velocities_out, scale);
    }
    if fastest > limit {
        velocities_out.iter_mut().for_each(|v| *v *= limit / fastest);
    }
    scale
}

/// Non-finite solvability counts as 0 (unsolvable).
fn sanitize(s: f64) -> f64 {
    if s.is_finite() { s } else { 0.0 }
}

/// The rotation in (-pi, pi] that maximises the solvability: a grid of
/// `samples` angles `2 pi k / samples` (which includes 0), ties to the smaller
/// |angle|, then the vertex of the parabola through the best sample and its
/// two neighbours (also when the best sample is 0, so the search resolves
/// errors below one grid step). A flat solvability gives 0.
fn best_rotation(solvability: &impl RotationSolvability, samples: usize, s_now: f64) -> f64 {
    let step = TAU / samples as f64;
    let angle = |k: usize| wrap_angle(step * k as f64);
    let eval = |a: f64| sanitize(solvability.solvability_after_rotation(a));
    let (mut best_k, mut best_s) = (0, s_now);
    for k in 1..samples {
        let a = angle(k);
        let s = eval(a);
        if s > best_s || (s == best_s && a.abs() < angle(best_k).abs()) {
            best_k = k;
            best_s = s;
        }
    }
    let a0 = angle(best_k);
    let s_minus = eval(a0 - step);
    let s_plus = eval(a0 + step);
    let curvature = s_minus - 2.0 * best_s + s_plus;
    let offset = if curvature < 0.0 {
        (0.5 * step * (s_minus - s_plus) / curvature).clamp(-step, step)
    } else {
        0.0
    };
    wrap_angle(a0 + offset)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// A 1 m-based triangle whose heading psi_C is +y.
    fn triangle() -> [Vector3<f64>; 3] {
        [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.5, -0.8, 0.0),
        ]
    }

    #[test]
    fn wrap_angle_maps_into_half_open_interval() {
        for (a, w) in [
            (PI, PI),
            (-PI, PI),
            (3.0 * PI, PI),
            (0.5, 0.5),
            (-7.0, -7.0 + TAU),
        ] {
            let got = wrap_angle(a);
            assert!((got - w).abs() < 1e-12, "wrap({a}) = {got}, expected {w}");
        }
    }

    #[test]
    fn heading_is_perpendicular_to_v12_away_from_robot_3_in_the_init_frame() {
        let robots = triangle();
        let psi = formation_heading(&robots).unwrap();
        assert!((psi - PI / 2.0).abs() < 1e-12, "psi_C = {psi}");
        let same = [robots[0], robots[0], robots[2]];
        assert!(matches!(
            formation_heading(&same),
            Err(LocalizationError::IllConditioned { .. })
        ));
    }

    #[test]
    fn rejects_invalid_config() {
        let cfg = FormationControllerConfig {
            dt_s: 0.0,
            ..Default::default()
        };
        assert!(FormationController::new(cfg).is_err());
        let cfg = FormationControllerConfig {
            solvability_threshold: 1.5,
            ..Default::default()
        };
        assert!(FormationController::new(cfg).is_err());
    }

    /// Two lobes of solvability at rotations +1 and -1 rad (relative to the
    /// formation as it stands), peaks `a` and `b`.
    fn two_lobes(a: f64, b: f64) -> impl Fn(f64) -> f64 {
        move |r: f64| {
            let g = |x: f64| (-wrap_angle(x).powi(2) / 0.18).exp();
            0.5 + (a - 0.5) * g(r - 1.0) + (b - 0.5) * g(r + 1.0)
        }
    }

    #[test]
    fn max_solvability_target_moves_only_by_more_than_the_margin() {
        let robots = triangle();
        let psi_c = formation_heading(&robots).unwrap();
        let receiver = Vector3::new(0.5, 3.0, 1.0);
        let cfg = FormationControllerConfig {
            mode: ControlMode::Angular,
            heading_rule: HeadingRule::MaxSolvability,
            ..Default::default()
        };
        assert_eq!(cfg.retarget_margin, 0.02);
        let mut ctl = FormationController::new(cfg).unwrap();
        // Lobe +1 is better: the target is locked there.
        let first = ctl.control(&robots, &receiver, &two_lobes(0.99, 0.97)).unwrap();
        assert!(
            (first.status.psi_e_rad - 1.0).abs() < 5e-3,
            "psi_e {}",
            first.status.psi_e_rad
        );
        let locked = ctl.target_heading_rad().unwrap();
        assert!((locked - wrap_angle(psi_c + first.status.psi_e_rad)).abs() < 1e-12);
        // Lobe -1 now better by 0.01 < margin: the target stays.
        let kept = ctl.control(&robots, &receiver, &two_lobes(0.97, 0.98)).unwrap();
        assert_eq!(ctl.target_heading_rad(), Some(locked));
        assert!((kept.status.psi_e_rad - first.status.psi_e_rad).abs() < 1e-12);
        // Better by 0.05 > margin: the target moves to lobe -1.
        let moved = ctl.control(&robots, &receiver, &two_lobes(0.93, 0.98)).unwrap();
        assert!(
            (moved.status.psi_e_rad + 1.0).abs() < 5e-3,
            "psi_e {}",
            moved.status.psi_e_rad
        );
        let target = ctl.target_heading_rad().unwrap();
        assert!((target - wrap_angle(psi_c - 1.0)).abs() < 5e-3, "target {target}");
        // At the target the rotation ends and the lock is cleared; that step
        // reports its (small) psi_e with angular_active = false.
        let turned = robots.map(|p| {
            let r = Rotation2::new(moved.status.psi_e_rad) * (p.xy() - first.status.center);
            Vector3::new(first.status.center.x + r.x, first.status.center.y + r.y, 0.0)
        });
        let done = ctl
            .control(&turned, &receiver, &|r: f64| two_lobes(0.93, 0.98)(r - 1.0))
            .unwrap();
        assert!(!done.status.angular_active && done.status.u_c.z == 0.0);
        assert!(
            done.status.psi_e_rad.abs() < 0.02,
            "psi_e {}",
            done.status.psi_e_rad
        );
        assert_eq!(ctl.target_heading_rad(), None);
        assert!(!ctl.is_rotating());
    }

    #[test]
    fn a_uav_behind_the_formation_does_not_flip_the_turn_on_noise() {
        // psi_u alternates 0.01 rad either side of psi_C + pi: the wrap of Eq.
        // (8.12) alone would flip omega_C between +max and -max every step.
        let robots = triangle();
        let psi_c = formation_heading(&robots).unwrap();
        let center = formation_center(&robots).unwrap();
        let cfg = FormationControllerConfig {
            mode: ControlMode::Angular,
            heading_rule: HeadingRule::FaceReceiver,
            ..Default::default()
        };
        let mut ctl = FormationController::new(cfg.clone()).unwrap();
        let mut signs = Vec::new();
        for k in 0..10 {
            let psi_u = psi_c + PI + if k % 2 == 0 { 0.01 } else { -0.01 };
            let receiver = Vector3::new(center.x + 1.4 * psi_u.cos(), center.y + 1.4 * psi_u.sin(), 1.0);
            let status = ctl.control(&robots, &receiver, &|_: f64| 0.5).unwrap().status;
            assert!(status.angular_active);
            signs.push(status.u_c.z.signum());
        }
        assert!(signs.iter().all(|s| *s == signs[0]), "omega_C signs {signs:?}");
        // Once the turn has stopped, a UAV on the other side starts it the other way.
        let mut ctl = FormationController::new(cfg).unwrap();
        let psi_u = psi_c - PI / 2.0;
        let receiver = Vector3::new(center.x + 1.4 * psi_u.cos(), center.y + 1.4 * psi_u.sin(), 1.0);
        let status = ctl.control(&robots, &receiver, &|_: f64| 0.5).unwrap().status;
        assert_eq!(status.u_c.z.signum(), -1.0);
    }

    #[test]
    fn the_speed_limit_keeps_the_formation_shape() {
        // 200 steps of a limited rotation (no follow term): the sides stay as they were.
        let mut robots = triangle();
        let sides =
            |r: &[Vector3<f64>; 3]| [(r[1] - r[0]).norm(), (r[2] - r[0]).norm(), (r[2] - r[1]).norm()];
        let before = sides(&robots);
        let cfg = FormationControllerConfig {
            mode: ControlMode::Angular,
            heading_rule: HeadingRule::MaxSolvability,
            max_speed_m_s: Some(0.1),
            solvability_threshold: 0.99,
            angle_tolerance_rad: 1e-6,
            ..Default::default()
        };
        let dt_s = cfg.dt_s;
        let mut ctl = FormationController::new(cfg).unwrap();
        let receiver = Vector3::new(0.5, 3.0, 1.0);
        let mut limited = 0;
        for _ in 0..200 {
            // Best after half a turn: the formation keeps rotating at the limit.
            let cmd = ctl
                .control(&robots, &receiver, &|r: f64| {
                    0.5 + 0.4 * (wrap_angle(r - PI) / 2.0).cos()
                })
                .unwrap();
            let fastest = cmd.velocities_m_s.iter().map(|v| v.norm()).fold(0.0, f64::max);
            assert!(fastest <= 0.1 * (1.0 + 1e-15), "fastest robot {fastest} m/s");
            limited += usize::from(fastest > 0.1 * (1.0 - 1e-9));
            for (p, v) in robots.iter_mut().zip(&cmd.velocities_m_s) {
                p.x += v.x * dt_s;
                p.y += v.y * dt_s;
            }
        }
        assert!(limited > 100, "only {limited} steps at the limit");
        let after = sides(&robots);
        for (b, a) in before.iter().zip(after) {
            assert!((a - b).abs() < 1e-9, "side {b} -> {a}");
        }
    }

    #[test]
    fn rejects_a_retarget_margin_outside_0_1() {
        for margin in [-0.01, 1.5, f64::NAN] {
            let cfg = FormationControllerConfig {
                retarget_margin: margin,
                ..Default::default()
            };
            assert!(
                matches!(
                    FormationController::new(cfg),
                    Err(LocalizationError::InvalidParameter {
                        name: "retarget_margin",
                        ..
                    })
                ),
                "margin {margin}"
            );
        }
    }

    #[test]
    fn best_rotation_refines_between_grid_samples() {
        let peak = 0.3;
        let s = |a: f64| (-(wrap_angle(a - peak)).powi(2) / 0.5).exp();
        let got = best_rotation(&s, 72, s(0.0));
        assert!((got - peak).abs() < 5e-3, "found {got}, peak at {peak}");
    }
}
