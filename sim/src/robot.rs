//! One simulated omni robot: its chassis in Rapier, its three wheels with their own spin,
//! motors and encoders (the plant), and the robot's own loop ([`robots::RobotLoop`]: odometry,
//! EKF, path follower, wheel-speed PIDs) fed by the encoders' counts.
//!
//! The physical robot uses the *true* geometry (wheel diameters and arms with
//! the world's deviations); its odometry uses the nominal geometry with its UMB
//! correction and its wheel setpoints the nominal geometry alone, exactly like the
//! real robots of Ch. 4 (Sec. 4.1's "inverted calibration": the robot does not drive
//! straighter for the calibration, it knows better where it went).
//! With `[robot.wheel_contact]` on, the wheels' effective rolling radii also wander
//! ([`RollingRadiusWander`]) and the robot's EKF adds the matching process noise.

use nalgebra::{Vector2, Vector3};
use rand_distr::{Distribution, Normal};
use rapier3d::prelude::RigidBodyHandle;
use robots::robot_ekf::LrfUpdate;
use robots::scan_match::ScanMatch;
use robots::{DcMotor, Encoder, OmniKinematics, Reference, RobotLoop, RobotLoopConfig, SegmentScript};
use worlds::{EncoderSensor, Floor, RobotSpec};

use crate::SimError;
use crate::omni::{self, OmniWheel, PlanarChassis, RollingRadiusWander, TractionStep, WheelLoad};
use crate::physics::{ChassisShape, Physics, PlanarState};
use crate::rng::{self, SimRng};

/// Spin inertia of one omni wheel itself, without the motor (kg m^2): a 60 mm
/// aluminium omni wheel of about 60 g.
const WHEEL_OWN_INERTIA_KG_M2: f64 = 3.0e-5;

/// Rolling-resistance coefficient of an omni wheel with its rollers. Omni
/// wheels are lossy (the rollers' bearings and their elastic covers); 0.03 is
/// within the 0.02-0.05 reported for small omni wheels on hard floors.
const ROLLING_RESISTANCE: f64 = 0.03;

/// What a robot's loop commands and measures, for the closed loop and the metrics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotTelemetry {
    /// World-frame speed command `[vx, vy, psi_dot]` of the last control tick.
    pub command: Vector3<f64>,
    /// Wheel spin setpoints (rad/s).
    pub wheel_setpoint_rad_s: [f64; 3],
    /// Last traction solve.
    pub traction: TractionStep,
}

/// One robot of the simulation.
pub struct RobotRig {
    /// Robot number (1-based).
    pub id: u32,
    /// Its chassis body.
    pub body: RigidBodyHandle,
    shape: ChassisShape,
    wheels: [OmniWheel; 3],
    motors: [DcMotor; 3],
    encoders: [Encoder; 3],
    /// Wheel spins (rad/s), the wheels' own state.
    spin_rad_s: [f64; 3],
    /// Wheel angles (rad), integrated from the spins.
    angle_rad: [f64; 3],
    voltage_v: [f64; 3],
    /// The robot's own loop: odometry, EKF, path follower, PIDs.
    pub control: RobotLoop,
    /// Last loop's telemetry.
    pub telemetry: RobotTelemetry,
    last_counts: [i64; 3],
    /// Rim-speed noise of each wheel's reading (m/s, Eq. 4.22); zero = exact encoders.
    speed_noise_mps: [f64; 3],
    rng: SimRng,
    /// The wheels' wandering effective rolling radii (`[robot.wheel_contact]`).
    contact: RollingRadiusWander,
}

impl RobotRig {
    /// Builds the robot of `spec` (the `index`-th robot of the world) in `physics`;
    /// its encoder noise is drawn from the world's seeded stream for this robot.
    pub fn new(
        spec: &RobotSpec,
        index: usize,
        encoder_sensor: &EncoderSensor,
        lrf_enabled: bool,
        seed: u64,
        physics: &mut Physics,
    ) -> Result<Self, SimError> {
        let err = |e: robots::RobotsError| SimError::Robot {
            id: spec.id,
            error: e,
        };
        let truth = OmniKinematics::with_deviations(&spec.geometry, &spec.deviations).map_err(err)?;
        let motor = DcMotor::new(spec.motor.clone(), spec.encoder.gear_ratio).map_err(err)?;
        let inertia = WHEEL_OWN_INERTIA_KG_M2 + motor.reflected_inertia_kg_m2();
        let mut wheels = [OmniWheel {
            position_m: Vector2::zeros(),
            rim_direction: Vector2::zeros(),
            radius_m: 0.0,
            inertia_kg_m2: inertia,
        }; 3];
        for (i, wheel) in wheels.iter_mut().enumerate() {
            let p = truth.wheel_position_m(i).unwrap_or([0.0, 0.0]);
            let d = truth.drive_direction(i).unwrap_or([0.0, 0.0]);
            wheel.position_m = Vector2::new(p[0], p[1]);
            wheel.rim_direction = Vector2::new(d[0], d[1]);
            wheel.radius_m = truth.wheel_radii_m()[i];
        }
        let encoder = Encoder::new(&spec.encoder, 0.0).map_err(err)?;
        let shape = ChassisShape {
            mass_kg: spec.chassis.mass_kg,
            radius_m: spec.chassis.radius_m,
            height_m: spec.chassis.height_m,
        };
        let start = PlanarState {
            position_m: Vector2::new(spec.start_pose.x_m, spec.start_pose.y_m),
            yaw_rad: spec.start_pose.yaw_rad,
            ..PlanarState::default()
        };
        let body = physics.add_robot(&start, &shape);
        let mut ekf = encoder_sensor.robot_ekf_config();
        ekf.lrf_enabled = lrf_enabled;
        let config = RobotLoopConfig {
            geometry: spec.geometry.clone(),
            encoder: spec.encoder.clone(),
            umb_correction: spec.umb_correction.clone(),
            pid: spec.pid.clone(),
            ekf,
            contact_noise: spec.wheel_contact.contact_noise(),
        };
        let control = RobotLoop::new(
            &config,
            Vector3::new(start.position_m.x, start.position_m.y, start.yaw_rad),
            Reference::from(spec.world_path()),
        )
        .map_err(err)?;
        Ok(Self {
            id: spec.id,
            body,
            shape,
            wheels,
            motors: [motor.clone(), motor.clone(), motor],
            encoders: [encoder.clone(), encoder.clone(), encoder],
            spin_rad_s: [0.0; 3],
            angle_rad: [0.0; 3],
            voltage_v: [0.0; 3],
            control,
            telemetry: RobotTelemetry::default(),
            last_counts: [0; 3],
            speed_noise_mps: if encoder_sensor.noise {
                encoder_sensor.sigma.sigma_r
            } else {
                [0.0; 3]
            },
            rng: rng::stream(seed, rng::ids::ENCODER + index as u64),
            contact: RollingRadiusWander::new(
                &spec.wheel_contact,
                rng::stream(seed, rng::ids::WHEEL_CONTACT + index as u64),
            ),
        })
    }

    /// Replaces the robot's path by a scripted sequence of moves.
    pub fn set_script(&mut self, script: SegmentScript) {
        self.control.set_reference(Reference::Script(script));
    }

    /// Wheel angles (rad): what the encoders read.
    pub fn wheel_angles_rad(&self) -> [f64; 3] {
        self.angle_rad
    }

    /// Wheel spins (rad/s).
    pub fn wheel_speeds_rad_s(&self) -> [f64; 3] {
        self.spin_rad_s
    }

    /// Count increments of the last control tick.
    pub fn last_counts(&self) -> [i64; 3] {
        self.last_counts
    }

    /// One 100 Hz tick (Fig. 4.4): the encoders read the wheels, with the wheel-speed noise of
    /// Eq. (4.22), and the robot's loop turns the counts into motor voltages.
    pub fn control_tick(&mut self, t_s: f64, dt_s: f64) -> Result<(), SimError> {
        let err = |id: u32| move |e: robots::RobotsError| SimError::Robot { id, error: e };
        let mut counts = [0i64; 3];
        let m_per_count = *self.control.odometry().m_per_count();
        for i in 0..3 {
            counts[i] = self.encoders[i].read(self.angle_rad[i]).map_err(err(self.id))?;
            // Eq. (4.22): the wheel-speed reading is noisy; the noise enters the
            // counts of this tick (it is speed noise, so it does not accumulate
            // in the encoder itself, only in what is integrated from it).
            if self.speed_noise_mps[i] > 0.0
                && let Ok(normal) = Normal::new(0.0, self.speed_noise_mps[i] * dt_s / m_per_count[i])
            {
                counts[i] += normal.sample(&mut self.rng).round() as i64;
            }
        }
        self.last_counts = counts;
        let out = self.control.tick(t_s, dt_s, counts).map_err(err(self.id))?;
        self.voltage_v = out.voltage_v;
        self.telemetry.command = out.command;
        self.telemetry.wheel_setpoint_rad_s = out.wheel_setpoint_rad_s;
        Ok(())
    }

    /// Fuses a map-based LRF pose (a scan match) into the robot's EKF.
    pub fn update_scan_match(&mut self, scan_match: &ScanMatch) -> Result<LrfUpdate, SimError> {
        self.control
            .ekf
            .update_scan_match(scan_match)
            .map_err(|e| SimError::Robot {
                id: self.id,
                error: e,
            })
    }

    /// One physics step of the wheels: motor torques, traction with slip, the
    /// force and torque on the chassis, and the wheels' new spin and angle.
    pub fn physics_step(&mut self, physics: &mut Physics, floor: &Floor, dt_s: f64) -> Result<(), SimError> {
        let state = physics.planar_state(self.body);
        let chassis = PlanarChassis {
            mass_kg: self.shape.mass_kg,
            inertia_z_kg_m2: self.shape.inertia_z_kg_m2(),
            yaw_rad: state.yaw_rad,
            velocity: Vector3::new(state.velocity_mps.x, state.velocity_mps.y, state.yaw_rate_rad_s),
        };
        let (s, c) = state.yaw_rad.sin_cos();
        let normal_n = self.shape.mass_kg * robots::GRAVITY_MPS2 / 3.0;
        let mut loads = [WheelLoad {
            drive_torque_nm: 0.0,
            normal_n,
            mu: floor.mu,
            rolling_resistance: ROLLING_RESISTANCE,
        }; 3];
        for i in 0..3 {
            let p = self.wheels[i].position_m;
            let contact = state.position_m + Vector2::new(c * p.x - s * p.y, s * p.x + c * p.y);
            loads[i].mu = floor.mu_at(contact.x, contact.y);
            loads[i].drive_torque_nm = self.motors[i]
                .step(self.voltage_v[i], self.spin_rad_s[i], dt_s)
                .map_err(|e| SimError::Robot {
                    id: self.id,
                    error: e,
                })?;
        }
        let wheels = self.contact.effective_wheels(&self.wheels);
        let step = omni::solve_traction(
            &wheels,
            &chassis,
            &loads,
            self.spin_rad_s,
            dt_s,
            omni::DEFAULT_CREEP_STIFFNESS_N_S_PER_M,
        );
        let mut rolled_m = [0.0; 3];
        for i in 0..3 {
            // Trapezoidal angle: the spin changed linearly over the step.
            let turned_rad = 0.5 * (self.spin_rad_s[i] + step.wheel_speed_rad_s[i]) * dt_s;
            self.angle_rad[i] += turned_rad;
            self.spin_rad_s[i] = step.wheel_speed_rad_s[i];
            rolled_m[i] = turned_rad * wheels[i].radius_m;
        }
        self.contact.advance(rolled_m);
        physics.set_wrench(
            self.body,
            &Vector3::new(step.force_world_n.x, step.force_world_n.y, 0.0),
            &Vector3::new(0.0, 0.0, step.torque_z_nm),
        );
        self.telemetry.traction = step;
        Ok(())
    }

    /// Feeds the state hash.
    pub fn hash_into(&self, hasher: &mut impl std::hash::Hasher) {
        for i in 0..3 {
            hasher.write_u64(self.spin_rad_s[i].to_bits());
            hasher.write_u64(self.angle_rad[i].to_bits());
            hasher.write_u64(self.contact.radius_errors()[i].to_bits());
        }
        for v in self
            .control
            .odometry_pose
            .iter()
            .chain(self.control.ekf.pose().iter())
        {
            hasher.write_u64(v.to_bits());
        }
    }
}
