//! Omni-wheel traction with slip: the force each wheel puts on the chassis.
//!
//! Model (the simulator's own, the thesis has no wheel-ground model): each omni
//! wheel pushes the chassis only along its rim direction `d_i` and rolls freely
//! along its axle (the rollers). The rim traction is a friction force between the
//! wheel's rim speed `R_i w_i` and the ground speed of its contact point along the
//! rim, `d_i . (v + w_z x r_i)`; their difference is the slip speed. Traction is a
//! stiff linear creep law `F = c_s * slip` that saturates at the Coulomb limit
//! `mu N_i`. Because the creep law is stiff (a millimetre per second of slip
//! carries the whole load) it is solved implicitly: the traction impulses of
//! the three wheels over one physics step are found together with the chassis'
//! and wheels' velocity changes they cause, from the soft constraint
//! `slip' - c P = 0` (`slip` the rim speed less the ground speed, `P` the traction
//! impulse, `c` its compliance: a slipping wheel pushes the ground forward), each
//! impulse within `mu N_i dt`: by a direct 3x3 solve where no wheel reaches its
//! limit, by projected Gauss-Seidel where one does.
//! The solve is exact for the planar rigid chassis and unconditionally stable.
//!
//! The wheel spin `w_i` is a state of its own, driven by the motor torque and
//! braked by the traction reaction, so an encoder reads the wheel, not the ground:
//! a spinning wheel on ice counts distance the chassis never travels.
//!
//! [`RollingRadiusWander`] adds what an encoder cannot see on a good floor: each
//! wheel's effective rolling radius wanders a little about its true radius as the
//! wheel rolls on (`worlds::WheelContact`), so calibrated odometry still drifts.

use nalgebra::{Matrix3, Vector2, Vector3};
use rand_distr::{Distribution, StandardNormal};
use worlds::WheelContact;

use crate::rng::SimRng;

/// A wheel of an omni drive, in the chassis frame (true geometry, not nominal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OmniWheel {
    /// Contact point relative to the chassis centre, chassis frame (m).
    pub position_m: Vector2<f64>,
    /// Unit rim direction (positive wheel spin drives along it), chassis frame.
    pub rim_direction: Vector2<f64>,
    /// True wheel radius (m).
    pub radius_m: f64,
    /// Spin inertia of the wheel including the gear-reflected rotor (kg m^2).
    pub inertia_kg_m2: f64,
}

/// Planar rigid chassis: what the traction solve needs of the Rapier body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarChassis {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Moment of inertia about z (kg m^2).
    pub inertia_z_kg_m2: f64,
    /// Heading (rad).
    pub yaw_rad: f64,
    /// World linear velocity (m/s) and yaw rate (rad/s) as `[vx, vy, wz]`.
    pub velocity: Vector3<f64>,
}

/// Per-wheel inputs of one physics step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelLoad {
    /// Motor torque at the wheel (after the gear), evaluated at the current spin (N m).
    pub drive_torque_nm: f64,
    /// Normal load (N).
    pub normal_n: f64,
    /// Friction coefficient of the floor under the wheel.
    pub mu: f64,
    /// Rolling-resistance coefficient of the wheel and its rollers: a force
    /// `c_rr N` opposing the contact point's ground velocity (any direction).
    pub rolling_resistance: f64,
}

/// Result of one traction solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TractionStep {
    /// Traction force of each wheel along its rim (N), averaged over the step.
    pub rim_force_n: [f64; 3],
    /// Total force on the chassis, world frame (N).
    pub force_world_n: Vector2<f64>,
    /// Total torque on the chassis about z (N m).
    pub torque_z_nm: f64,
    /// Wheel spins after the step (rad/s).
    pub wheel_speed_rad_s: [f64; 3],
    /// Slip speed of each wheel after the step, rim speed minus ground speed (m/s).
    pub slip_mps: [f64; 3],
    /// Whether each wheel hit the Coulomb limit.
    pub saturated: [bool; 3],
}

/// Stiffness of the creep law `F = c_s * slip`, N per m/s of slip.
pub const DEFAULT_CREEP_STIFFNESS_N_S_PER_M: f64 = 5000.0;

/// Speed below which rolling resistance fades out linearly (m/s), so that a
/// robot at rest feels none and the force stays smooth.
const ROLLING_FADE_MPS: f64 = 0.005;

/// Number of Gauss-Seidel sweeps of the traction solve when a wheel reaches its Coulomb limit.
const SWEEPS: usize = 12;

/// Solves the traction of three omni wheels over one step of `dt_s`.
///
/// `wheel_speed_rad_s` are the spins at the start of the step. The returned
/// forces, applied to the chassis for the step, and the returned spins are
/// consistent: after the step the slip of each wheel satisfies the creep law or
/// its traction is saturated at `mu N`.
pub fn solve_traction(
    wheels: &[OmniWheel; 3],
    chassis: &PlanarChassis,
    loads: &[WheelLoad; 3],
    wheel_speed_rad_s: [f64; 3],
    dt_s: f64,
    creep_stiffness: f64,
) -> TractionStep {
    let (s, c) = chassis.yaw_rad.sin_cos();
    let rotate = |v: &Vector2<f64>| Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y);
    let inv_m = 1.0 / chassis.mass_kg;
    let inv_i = 1.0 / chassis.inertia_z_kg_m2;

    // World-frame lever arms, rim directions and their angular coupling (r x d)_z.
    let mut r = [Vector2::zeros(); 3];
    let mut d = [Vector2::zeros(); 3];
    let mut rxd = [0.0; 3];
    for i in 0..3 {
        r[i] = rotate(&wheels[i].position_m);
        d[i] = rotate(&wheels[i].rim_direction);
        rxd[i] = r[i].x * d[i].y - r[i].y * d[i].x;
    }

    // Free (no traction) velocities after the step.
    let mut v = Vector2::new(chassis.velocity.x, chassis.velocity.y);
    let mut wz = chassis.velocity.z;
    let mut spin = [0.0; 3];
    for i in 0..3 {
        spin[i] = wheel_speed_rad_s[i] + loads[i].drive_torque_nm * dt_s / wheels[i].inertia_kg_m2;
    }

    // Rolling resistance, explicit: it is soft (fade speed) and small.
    let mut resist_force = Vector2::zeros();
    let mut resist_torque = 0.0;
    for i in 0..3 {
        let contact_velocity = v + Vector2::new(-wz * r[i].y, wz * r[i].x);
        let speed = contact_velocity.norm();
        if speed > 0.0 {
            let magnitude = loads[i].rolling_resistance.max(0.0)
                * loads[i].normal_n.max(0.0)
                * (speed / ROLLING_FADE_MPS).min(1.0);
            let f = -contact_velocity / speed * magnitude;
            resist_force += f;
            resist_torque += r[i].x * f.y - r[i].y * f.x;
        }
    }
    v += resist_force * (dt_s * inv_m);
    wz += resist_torque * dt_s * inv_i;

    let compliance = 1.0 / (creep_stiffness.max(1e-9) * dt_s);
    let limit: [f64; 3] = core::array::from_fn(|i| (loads[i].mu * loads[i].normal_n).max(0.0) * dt_s);
    let mut impulse = [0.0f64; 3];
    let mut saturated = [false; 3];
    // Impulse `applied` of wheel `i` along its rim direction on the chassis, reaction on its rim.
    let apply = |i: usize, applied: f64, v: &mut Vector2<f64>, wz: &mut f64, spin: &mut [f64; 3]| {
        *v += d[i] * (applied * inv_m);
        *wz += rxd[i] * applied * inv_i;
        spin[i] -= applied * wheels[i].radius_m / wheels[i].inertia_kg_m2;
    };

    // The impulses solve `(A + c I) P = slip_0`: `slip_0` the free slips, `A` the slips' response
    // to unit impulses (the wheels' spin inertia, the chassis' mass and inertia), `c` the
    // compliance. Where no impulse reaches its Coulomb limit that is the answer, solved directly.
    let mut system = Matrix3::zeros();
    let mut free_slip = Vector3::zeros();
    for i in 0..3 {
        let radius = wheels[i].radius_m;
        free_slip[i] = radius * spin[i] - (d[i].dot(&v) + wz * rxd[i]);
        for j in 0..3 {
            system[(i, j)] = d[i].dot(&d[j]) * inv_m + rxd[i] * rxd[j] * inv_i;
        }
        system[(i, i)] += radius * radius / wheels[i].inertia_kg_m2 + compliance;
    }
    let direct = system
        .lu()
        .solve(&free_slip)
        .filter(|p| (0..3).all(|i| p[i].is_finite() && p[i].abs() < limit[i]));
    if let Some(p) = direct {
        for i in 0..3 {
            impulse[i] = p[i];
            apply(i, p[i], &mut v, &mut wz, &mut spin);
        }
    }

    // Otherwise projected Gauss-Seidel with the impulses clamped to `mu N dt`: `k` is each soft
    // constraint's effective inverse mass along its slip direction.
    let mut k = [0.0; 3];
    for i in 0..3 {
        let radius = wheels[i].radius_m;
        k[i] = radius * radius / wheels[i].inertia_kg_m2 + inv_m + rxd[i] * rxd[i] * inv_i + compliance;
    }
    let sweeps = if direct.is_some() { 0 } else { SWEEPS };
    for _ in 0..sweeps {
        for i in 0..3 {
            let ground = d[i].dot(&v) + wz * rxd[i];
            let slip = wheels[i].radius_m * spin[i] - ground;
            // Soft constraint: slip' - compliance * P = 0.
            let delta = (slip - compliance * impulse[i]) / k[i];
            let new = (impulse[i] + delta).clamp(-limit[i], limit[i]);
            saturated[i] = (new.abs() - limit[i]).abs() <= 1e-12 * limit[i].max(1e-30) && limit[i] > 0.0;
            let applied = new - impulse[i];
            impulse[i] = new;
            apply(i, applied, &mut v, &mut wz, &mut spin);
        }
    }

    let mut out = TractionStep {
        wheel_speed_rad_s: spin,
        saturated,
        force_world_n: resist_force,
        torque_z_nm: resist_torque,
        ..TractionStep::default()
    };
    for i in 0..3 {
        let force = impulse[i] / dt_s;
        out.rim_force_n[i] = force;
        out.force_world_n += d[i] * force;
        out.torque_z_nm += rxd[i] * force;
        out.slip_mps[i] = wheels[i].radius_m * spin[i] - (d[i].dot(&v) + wz * rxd[i]);
    }
    out
}

/// Largest relative radius error [`RollingRadiusWander`] applies: a guard that keeps the
/// effective radius positive for any accepted sigma (at the calibrated sigma it is 100 sigma
/// away and never reached).
const MAX_RADIUS_ERROR: f64 = 0.5;

/// The wandering effective rolling radius of the three wheels of one robot
/// (`[robot.wheel_contact]`, see [`worlds::WheelContact`] for what it models and why).
///
/// State: the relative radius error `eps_i` of each wheel, a first-order Gauss-Markov
/// process in the distance the wheel's rim has rolled,
/// `eps(s + ds) = a eps(s) + sqrt(1 - a^2) sigma n`, `a = exp(-|ds| / l)`: the exact
/// discretisation of the Ornstein-Uhlenbeck process, so the statistics do not depend on the
/// physics step. Inactive (`enabled = false` or `sigma = 0`) it draws nothing and every
/// factor is exactly 1.
#[derive(Debug, Clone)]
pub struct RollingRadiusWander {
    sigma: f64,
    correlation_length_m: f64,
    active: bool,
    eps: [f64; 3],
    rng: SimRng,
}

impl RollingRadiusWander {
    /// The wander of `params`, drawing from `rng` (the robot's own stream). An active wander
    /// starts in its stationary distribution `eps_i ~ N(0, sigma^2)`.
    pub fn new(params: &WheelContact, mut rng: SimRng) -> Self {
        let active = params.is_active();
        let mut eps = [0.0; 3];
        if active {
            for e in &mut eps {
                let n: f64 = StandardNormal.sample(&mut rng);
                *e = (params.radius_sigma * n).clamp(-MAX_RADIUS_ERROR, MAX_RADIUS_ERROR);
            }
        }
        Self {
            sigma: params.radius_sigma,
            correlation_length_m: params.correlation_length_m,
            active,
            eps,
            rng,
        }
    }

    /// Advances each wheel's error by the rim distance it rolled `rolled_m` (sign ignored).
    pub fn advance(&mut self, rolled_m: [f64; 3]) {
        if !self.active {
            return;
        }
        for (e, ds) in self.eps.iter_mut().zip(rolled_m) {
            let a = (-ds.abs() / self.correlation_length_m).exp();
            let n: f64 = StandardNormal.sample(&mut self.rng);
            let next = a * *e + (1.0 - a * a).max(0.0).sqrt() * self.sigma * n;
            *e = next.clamp(-MAX_RADIUS_ERROR, MAX_RADIUS_ERROR);
        }
    }

    /// The relative radius errors `eps_i`.
    pub fn radius_errors(&self) -> [f64; 3] {
        self.eps
    }

    /// `wheels` with their radii scaled by `1 + eps_i`: the wheels as the floor feels them.
    pub fn effective_wheels(&self, wheels: &[OmniWheel; 3]) -> [OmniWheel; 3] {
        let mut out = *wheels;
        if self.active {
            for (w, e) in out.iter_mut().zip(self.eps) {
                w.radius_m *= 1.0 + e;
            }
        }
        out
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn wheels() -> [OmniWheel; 3] {
        core::array::from_fn(|i| {
            let a = i as f64 * 2.0 * std::f64::consts::PI / 3.0;
            OmniWheel {
                position_m: Vector2::new(a.cos(), a.sin()) * 0.15,
                rim_direction: Vector2::new(-a.sin(), a.cos()),
                radius_m: 0.03,
                inertia_kg_m2: 4e-4,
            }
        })
    }

    fn chassis(velocity: Vector3<f64>) -> PlanarChassis {
        PlanarChassis {
            mass_kg: 6.0,
            inertia_z_kg_m2: 0.08,
            yaw_rad: 0.3,
            velocity,
        }
    }

    fn loads(mu: f64, torque: [f64; 3]) -> [WheelLoad; 3] {
        core::array::from_fn(|i| WheelLoad {
            drive_torque_nm: torque[i],
            normal_n: 6.0 * robots::GRAVITY_MPS2 / 3.0,
            mu,
            rolling_resistance: 0.0,
        })
    }

    #[test]
    fn rolling_wheels_without_torque_exert_no_force() {
        // Chassis moving at 0.1 m/s with wheels spinning at exactly the rolling speed.
        let w = wheels();
        let ch = chassis(Vector3::new(0.1, 0.0, 0.0));
        let (s, c) = ch.yaw_rad.sin_cos();
        let spins: [f64; 3] = core::array::from_fn(|i| {
            let d = Vector2::new(
                c * w[i].rim_direction.x - s * w[i].rim_direction.y,
                s * w[i].rim_direction.x + c * w[i].rim_direction.y,
            );
            d.dot(&Vector2::new(0.1, 0.0)) / w[i].radius_m
        });
        let step = solve_traction(
            &w,
            &ch,
            &loads(0.8, [0.0; 3]),
            spins,
            0.002,
            DEFAULT_CREEP_STIFFNESS_N_S_PER_M,
        );
        assert!(step.force_world_n.norm() < 1e-9, "force {}", step.force_world_n);
        assert!(
            step.slip_mps.iter().all(|s| s.abs() < 1e-12),
            "slip {:?}",
            step.slip_mps
        );
    }

    #[test]
    fn small_torque_grips_and_huge_torque_saturates_at_mu_n() {
        let w = wheels();
        let ch = chassis(Vector3::zeros());
        let small = solve_traction(
            &w,
            &ch,
            &loads(0.8, [0.01, 0.0, 0.0]),
            [0.0; 3],
            0.002,
            DEFAULT_CREEP_STIFFNESS_N_S_PER_M,
        );
        assert!(!small.saturated[0]);
        // Nearly all of the torque goes into the chassis: slip small.
        assert!(small.slip_mps[0].abs() < 1e-3, "slip {}", small.slip_mps[0]);
        let huge = solve_traction(
            &w,
            &ch,
            &loads(0.1, [50.0, 0.0, 0.0]),
            [0.0; 3],
            0.002,
            DEFAULT_CREEP_STIFFNESS_N_S_PER_M,
        );
        let limit = 0.1 * 6.0 * robots::GRAVITY_MPS2 / 3.0;
        assert!(huge.saturated[0]);
        assert!(
            (huge.rim_force_n[0] - limit).abs() < 1e-9,
            "force {} limit {limit}",
            huge.rim_force_n[0]
        );
        assert!(huge.slip_mps[0] > 0.1, "slip {}", huge.slip_mps[0]);
    }

    #[test]
    fn a_gripping_wheel_satisfies_the_creep_law_exactly() {
        // Three wheels driven unevenly while the chassis turns: every wheel grips, and after the
        // step each slip is its traction over the creep stiffness, to rounding.
        let w = wheels();
        let ch = chassis(Vector3::new(0.05, -0.02, 0.3));
        let step = solve_traction(
            &w,
            &ch,
            &loads(0.8, [0.02, -0.01, 0.005]),
            [1.0, -2.0, 0.5],
            0.002,
            DEFAULT_CREEP_STIFFNESS_N_S_PER_M,
        );
        assert_eq!(step.saturated, [false; 3]);
        for i in 0..3 {
            let creep = step.rim_force_n[i] / DEFAULT_CREEP_STIFFNESS_N_S_PER_M;
            assert!(
                (step.slip_mps[i] - creep).abs() <= 1e-12 * creep.abs().max(1e-6),
                "wheel {i}: slip {} m/s, force / stiffness {creep} m/s",
                step.slip_mps[i]
            );
        }
    }

    #[test]
    fn momentum_is_exchanged_between_wheels_and_chassis() {
        // The impulse on the chassis equals the angular impulse taken from the wheels / R.
        let w = wheels();
        let ch = chassis(Vector3::new(0.05, -0.02, 0.1));
        let torque = [0.05, -0.02, 0.03];
        let step = solve_traction(
            &w,
            &ch,
            &loads(0.8, torque),
            [1.0, -2.0, 0.5],
            0.002,
            DEFAULT_CREEP_STIFFNESS_N_S_PER_M,
        );
        for i in 0..3 {
            let free = [1.0, -2.0, 0.5][i] + torque[i] * 0.002 / w[i].inertia_kg_m2;
            let taken = (free - step.wheel_speed_rad_s[i]) * w[i].inertia_kg_m2 / w[i].radius_m;
            assert!(
                (taken - step.rim_force_n[i] * 0.002).abs() < 1e-12,
                "wheel {i}: {taken} vs {}",
                step.rim_force_n[i] * 0.002
            );
        }
    }

    fn contact(sigma: f64, length_m: f64) -> WheelContact {
        WheelContact {
            enabled: true,
            radius_sigma: sigma,
            correlation_length_m: length_m,
        }
    }

    #[test]
    fn inactive_wander_leaves_the_wheels_exact() {
        let off = WheelContact::default();
        let mut wander = RollingRadiusWander::new(&off, crate::rng::stream(1, 2));
        wander.advance([0.1, -0.2, 0.3]);
        assert_eq!(wander.radius_errors(), [0.0; 3]);
        assert_eq!(wander.effective_wheels(&wheels()), wheels());
    }

    #[test]
    fn wander_has_its_stationary_sigma_and_decorrelates_over_its_length() {
        // 0.3 m correlation length, rolled in 1 mm steps; samples every 0.3 m over 3 km.
        let (sigma, length) = (0.01, 0.3);
        let mut wander = RollingRadiusWander::new(&contact(sigma, length), crate::rng::stream(5, 9));
        let mut samples = Vec::new();
        for _ in 0..10_000 {
            samples.push(wander.radius_errors()[0]);
            for _ in 0..300 {
                wander.advance([0.001, -0.001, 0.0]);
            }
        }
        let n = samples.len() as f64;
        let std = (samples.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        let lag1 = samples.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (n - 1.0) / (std * std);
        // Std of a std of 10^4 correlated (rho = 1/e) draws: about 1 %; of the lag-1 correlation: about 1.5 %.
        assert!((std / sigma - 1.0).abs() < 0.05, "std {std}, expected {sigma}");
        assert!(
            (lag1 - (-1.0f64).exp()).abs() < 0.05,
            "lag-1 correlation {lag1}, expected 1/e"
        );
        // Wheel 3 did not roll: its error never moved.
        let mut still = RollingRadiusWander::new(&contact(sigma, length), crate::rng::stream(5, 9));
        let start = still.radius_errors()[2];
        still.advance([0.5, 0.5, 0.0]);
        assert_eq!(still.radius_errors()[2], start);
        assert_ne!(still.radius_errors()[0], start);
    }

    #[test]
    fn effective_wheels_scale_only_the_radius() {
        let mut wander = RollingRadiusWander::new(&contact(0.01, 0.3), crate::rng::stream(3, 4));
        wander.advance([0.2, 0.2, 0.2]);
        let eps = wander.radius_errors();
        let w = wheels();
        let eff = wander.effective_wheels(&w);
        for i in 0..3 {
            assert!((eff[i].radius_m - w[i].radius_m * (1.0 + eps[i])).abs() < 1e-15);
            assert_eq!(eff[i].position_m, w[i].position_m);
            assert_eq!(eff[i].rim_direction, w[i].rim_direction);
        }
    }
}
