//! The simulation: the Rapier world, the robots and the quadrotor, stepped on a
//! fixed physics step with the slower loops scheduled on the integer clock.

use std::hash::Hasher;

use localization::formation::{FormationController, FormationStatus};
use localization::solvability::{TriadUncertainty, solvability_exact};
use localization::triad::all_triads;
use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
use worlds::{Feedback, World};

use crate::SimError;
use crate::metrics::{MetricsConfig, PlainSummary, RunInfo, RunMetrics, SolvabilityVerdict, Summary};
use crate::mrl::{FromWorld, MrlConfig, MrlNode};
use crate::perception::Perception;
use crate::physics::{BodyState, Physics, PlanarState};
use crate::quadrotor::{NavigationInput, QuadrotorRig};
use crate::robot::RobotRig;
use crate::scheduler::Periodic;
use crate::sensors::CameraEvent;
use robots::units::{ns_from_s, s_from_ns};

/// Longest wait for every robot's first camera range before the MRL starts (ns).
const MRL_START_WAIT_NS: i64 = robots::NS_PER_S;

/// Half extent of the floor slab (m).
const FLOOR_HALF_EXTENT_M: f64 = 200.0;

/// Eq. (7.20) for a formation turned by `rotation_rad` about its centre: the
/// best `exact` solvability over all triads at `receiver`. The robots move to
/// their turned positions without yawing (Sec. 8.3: the OWMR do not rotate), so
/// each keeps its position covariance as it is in the world frame.
fn best_solvability_after_rotation(
    stations: &[Vector3<f64>],
    covariances: &[Matrix3<f64>],
    sigma_l: f64,
    receiver: &Vector3<f64>,
    rotation_rad: f64,
) -> f64 {
    let n = stations.len() as f64;
    let centre = stations.iter().fold(Vector3::zeros(), |a, p| a + p) / n;
    let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), rotation_rad);
    let turned: Vec<Vector3<f64>> = stations
        .iter()
        .map(|p| centre + rotation * (p - centre))
        .collect();
    all_triads(stations.len())
        .iter()
        .filter_map(|triad| {
            let [a, b, c] = triad.indices();
            let t = TriadUncertainty::new(
                [turned[a], turned[b], turned[c]],
                [covariances[a], covariances[b], covariances[c]],
                sigma_l,
            )
            .ok()?;
            solvability_exact(&t, receiver).ok()
        })
        .fold(0.0, f64::max)
}

/// Ground truth of every body at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// Simulated time (ns).
    pub t_ns: i64,
    /// The robots' planar states, in robot order.
    pub robots: Vec<PlanarState>,
    /// The quadrotor, if the world has one.
    pub quadrotor: Option<BodyState>,
}

/// A whole co-simulation built from a world file.
pub struct Simulation {
    world: World,
    physics: Physics,
    /// The robots, in the world's order.
    pub robots: Vec<RobotRig>,
    /// The quadrotor, if any.
    pub quadrotor: Option<QuadrotorRig>,
    /// Each robot's LRF and camera, in robot order.
    pub perception: Vec<Perception>,
    /// Camera measurements taken in the last step (ranges and failures).
    pub camera_events: Vec<CameraEvent>,
    /// The multi-robot localisation of the quadrotor, when the world enables it.
    pub mrl: Option<MrlNode>,
    /// Whether the MRL node stepped in the last step.
    pub mrl_stepped: bool,
    /// That step's solvability check as the metrics evaluated it (its fingerprint and
    /// result, [`RunMetrics::observe_step`]), for the recording; `None` without one.
    pub mrl_solvability: Option<SolvabilityVerdict>,
    /// The run's metrics (fed at every MRL step).
    pub metrics: Option<RunMetrics>,
    /// What the formation controller computed at its last step (`u_C`, centre, heading).
    pub formation_status: Option<FormationStatus>,
    mrl_task: Periodic,
    mrl_started: bool,
    /// Whether each robot has reported a camera range yet.
    ranged: Vec<bool>,
    formation: Option<(FormationController, Periodic)>,
    /// Height of the cameras, the stations' z (m).
    camera_height_m: f64,
    dt_s: f64,
    dt_ns: i64,
    now_ns: i64,
    steps: u64,
    robot_loop: Periodic,
}

impl Simulation {
    /// Builds the Rapier world and every robot of `world`.
    pub fn new(world: &World) -> Result<Self, SimError> {
        Self::with_mrl_input_log(world, false)
    }

    /// [`Simulation::new`], with the MRL node's input log on from its first step when `log`
    /// (for recordings: drain it with [`MrlNode::take_inputs`] after each step).
    pub fn with_mrl_input_log(world: &World, log: bool) -> Result<Self, SimError> {
        let dt_s = world.settings.physics_step_s;
        let mut physics = Physics::new(dt_s);
        physics.add_floor(FLOOR_HALF_EXTENT_M, world.floor.mu);
        physics.add_walls(&world.wall_segments());
        let robots = world
            .robots
            .iter()
            .enumerate()
            .map(|(i, spec)| {
                RobotRig::new(
                    spec,
                    i,
                    &world.sensors.encoder,
                    world.sensors.lrf.enabled && spec.lrf,
                    world.settings.seed,
                    &mut physics,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let perception = world
            .robots
            .iter()
            .enumerate()
            .map(|(i, spec)| Perception::new(world, i, spec.id))
            .collect::<Result<Vec<_>, _>>()?;
        let quadrotor = match &world.quadrotor {
            Some(spec) => Some(QuadrotorRig::new(spec, &mut physics)?),
            None => None,
        };
        let (mrl, metrics) = if world.localization.enabled && quadrotor.is_some() && robots.len() >= 3 {
            let config = MrlConfig::from_world(&world.localization, robots.len(), world.settings.seed)?;
            // The pose history must reach back over the whole range window, or an old range
            // would silently take the oldest pose kept.
            let span_s = (config.pose_history_len - 1) as f64 / world.settings.robot_loop_hz;
            if config.range_window_s > span_s {
                return Err(SimError::World(format!(
                    "localization.range_window_s = {} s is longer than the {} robot poses the MRL node \
                     keeps span at the {} Hz robot loop ({span_s:.2} s)",
                    config.range_window_s, config.pose_history_len, world.settings.robot_loop_hz
                )));
            }
            let metrics = RunMetrics::new(MetricsConfig::for_node(&config));
            (Some(MrlNode::new(config)?), Some(metrics))
        } else {
            (None, None)
        };
        let formation = if world.formation_control.enabled && mrl.is_some() {
            let mut config = world.formation_control.controller.clone();
            config.dt_s = 1.0 / world.formation_control.rate_hz;
            let controller = FormationController::new(config).map_err(SimError::Localization)?;
            Some((controller, Periodic::new(world.formation_control.rate_hz, 0)))
        } else {
            None
        };
        // Scene queries (LRF, camera) need the broad phase built once.
        physics.world.detect_collisions(&(), &());
        let mut sim = Self {
            world: world.clone(),
            physics,
            robots,
            quadrotor,
            camera_events: Vec::with_capacity(perception.len()),
            mrl,
            mrl_stepped: false,
            mrl_solvability: None,
            metrics,
            formation_status: None,
            mrl_task: Periodic::new(world.localization.rate_hz, 0),
            mrl_started: false,
            ranged: vec![false; world.robots.len()],
            formation,
            camera_height_m: world.sensors.camera.mount_height_m,
            perception,
            dt_s,
            dt_ns: ns_from_s(dt_s),
            now_ns: 0,
            steps: 0,
            robot_loop: Periodic::new(world.settings.robot_loop_hz, 0),
        };
        if let Some(node) = sim.mrl.as_mut() {
            node.set_input_log(log);
        }
        sim.run_loops()?;
        Ok(sim)
    }

    /// The world this simulation was built from.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The Rapier side.
    pub fn physics(&self) -> &Physics {
        &self.physics
    }

    /// Simulated time (ns).
    pub fn now_ns(&self) -> i64 {
        self.now_ns
    }

    /// Simulated time (s).
    pub fn now_s(&self) -> f64 {
        s_from_ns(self.now_ns)
    }

    /// Physics steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The physics step (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Advances the simulation by one physics step, then runs every loop due
    /// at the new time on the new state.
    ///
    /// Order within a step: the actuators (wheel motors, rotors) act over
    /// `[now, now + dt]` with the commands set at `now`; Rapier steps; the clock
    /// advances; then the loops due at the new `now` run on the state at `now`
    /// (robot loop: encoders, odometry, EKF, wheel PIDs; sensors: LRF scans and
    /// camera ranges). So after `step()` returns, every estimate is of the
    /// instant `now_ns()`, the same instant as [`Simulation::truth`].
    pub fn step(&mut self) -> Result<(), SimError> {
        let t_s = self.now_s();
        for robot in &mut self.robots {
            robot.physics_step(&mut self.physics, &self.world.floor, self.dt_s)?;
        }
        let navigation = self.navigation_input();
        if let Some(quad) = &mut self.quadrotor {
            quad.physics_step(&mut self.physics, t_s, self.dt_s, navigation)?;
        }
        self.physics.step();
        self.now_ns += self.dt_ns;
        self.steps += 1;
        self.run_loops()
    }

    /// Runs the loops due at the current time.
    fn run_loops(&mut self) -> Result<(), SimError> {
        let t_s = self.now_s();
        if self.robot_loop.due(self.now_ns) {
            let dt = s_from_ns(self.robot_loop.period_ns());
            for robot in &mut self.robots {
                robot.control_tick(t_s, dt)?;
            }
        }
        self.camera_events.clear();
        let quad_body = self.quadrotor.as_ref().map(|q| q.body);
        for (robot, sensors) in self.robots.iter_mut().zip(self.perception.iter_mut()) {
            sensors.lrf_tick(self.now_ns, &self.physics, robot)?;
            let pose = self.physics.planar_state(robot.body);
            if let Some(event) = sensors.camera_tick(self.now_ns, &self.physics, robot.body, &pose, quad_body)
            {
                self.camera_events.push(event);
            }
        }
        self.mrl_tick()?;
        self.formation_tick()
    }

    /// Feeds the MRL node with the robots' poses (each robot-loop tick) and the
    /// camera ranges, steps it at its rate and feeds the metrics.
    fn mrl_tick(&mut self) -> Result<(), SimError> {
        self.mrl_stepped = false;
        let Some(node) = &mut self.mrl else {
            return Ok(());
        };
        let robot_tick = self.robot_loop.next_ns() - self.robot_loop.period_ns() == self.now_ns;
        if robot_tick {
            for (i, robot) in self.robots.iter().enumerate() {
                let pose = robot.control.ekf.pose();
                let station = Vector3::new(pose.x, pose.y, self.camera_height_m);
                node.push_robot_pose(
                    i,
                    self.now_ns,
                    station,
                    robot.control.ekf.position_covariance_xyz(),
                )?;
            }
        }
        for event in &self.camera_events {
            if let (Some(range_m), Some(index)) = (
                event.range_m(),
                self.robots.iter().position(|r| r.id == event.robot_id),
            ) {
                let sigma_m = self.perception[index].camera_sigma_m(range_m).unwrap_or(0.0);
                node.push_range(index, event.t_ns, range_m, sigma_m)?;
                self.ranged[index] = true;
            }
        }
        if !self.mrl_task.due(self.now_ns) {
            return Ok(());
        }
        // Start-up: the MRL starts once every robot's camera has reported a
        // range (one camera period, <= 0.2 s), or after MRL_START_WAIT_NS.
        // Otherwise the first triad would be whichever three robots happened
        // to report first, and a DOP-threshold policy keeps a usable triad:
        // on linear_five the run began on f124 instead of f123.
        if !self.mrl_started {
            if self.now_ns < MRL_START_WAIT_NS && !self.ranged.iter().all(|r| *r) {
                return Ok(());
            }
            self.mrl_started = true;
        }
        let u_t = self
            .quadrotor
            .as_ref()
            .map(|q| q.commanded_velocity_mps)
            .unwrap_or_else(Vector3::zeros);
        let out = node.step(self.now_ns, u_t);
        self.mrl_stepped = true;
        self.mrl_solvability = None;
        let (Some(metrics), Some(quad)) = (&mut self.metrics, &self.quadrotor) else {
            return Ok(());
        };
        let Some(truth) = self.physics.body_state(quad.body) else {
            return Ok(());
        };
        self.mrl_solvability = metrics.observe_step(out, &truth.position_m);
        metrics.observe_uav_path_error((truth.position_m - quad.setpoint.position_m).norm());
        let mut robot12 = [None, None];
        for robot in &self.robots {
            let t = self.physics.planar_state(robot.body);
            let e = robot.control.ekf.pose();
            metrics
                .observe_robot_pose_error(robot.id as usize, (Vector2::new(e.x, e.y) - t.position_m).norm());
            if let Some(slot) = (robot.id as usize)
                .checked_sub(1)
                .and_then(|i| robot12.get_mut(i))
            {
                *slot = Some(t.position_m);
            }
        }
        if let [Some(r1), Some(r2)] = robot12 {
            metrics.observe_formation(&r1, &r2);
        }
        Ok(())
    }

    /// Formation control (Eq. 8.3-8.12) at its rate: each robot's share of
    /// `u_C` from the active estimate and the solvability at the receiver.
    fn formation_tick(&mut self) -> Result<(), SimError> {
        let (Some((controller, task)), Some(node)) = (&mut self.formation, &self.mrl) else {
            return Ok(());
        };
        if !task.due(self.now_ns) {
            return Ok(());
        }
        let Some(estimate) = node.active_estimate() else {
            return Ok(());
        };
        let stations: Vec<Vector3<f64>> = self
            .robots
            .iter()
            .map(|r| {
                let p = r.control.ekf.pose();
                Vector3::new(p.x, p.y, self.camera_height_m)
            })
            .collect();
        let covariances: Vec<Matrix3<f64>> = self
            .robots
            .iter()
            .map(|r| r.control.ekf.position_covariance_xyz())
            .collect();
        let sigma_l = self.world.sensors.camera.range_sigma_m;
        let receiver = estimate.position;
        let oracle = |rotation_rad: f64| {
            best_solvability_after_rotation(&stations, &covariances, sigma_l, &receiver, rotation_rad)
        };
        let command = controller
            .control(&stations, &receiver, &oracle)
            .map_err(SimError::Localization)?;
        self.formation_status = Some(command.status);
        for (robot, v) in self.robots.iter_mut().zip(command.velocities_m_s.iter()) {
            robot.control.extra_command = Vector3::new(v.x, v.y, 0.0);
        }
        Ok(())
    }

    /// What the quadrotor's controller flies on: the active estimate when the
    /// world says `feedback = "estimate"` and the MRL has one, else truth.
    fn navigation_input(&self) -> Option<NavigationInput> {
        let feedback = self.world.quadrotor.as_ref()?.feedback;
        if feedback != Feedback::Estimate {
            return None;
        }
        let estimate = self.mrl.as_ref()?.active_estimate()?;
        // Position from the MRL estimate; velocity from the vehicle's own
        // inertial/flow odometry (ideal here). The estimators' velocity under
        // Eq. 5.4 is the command itself, so feeding it back would close the
        // velocity loop on its own setpoint and never correct (measured: the
        // quadrotor 0.76 m off its path while the EKF was 0.17 m off).
        let quad = self.quadrotor.as_ref()?;
        let truth = self.physics.body_state(quad.body)?;
        Some(NavigationInput {
            position_m: estimate.position,
            velocity_mps: truth.velocity_mps,
        })
    }

    /// The run's summary (`summary.json`), if the world runs the MRL.
    pub fn summary(&self, wall_time_s: f64) -> Option<Summary> {
        let node = self.mrl.as_ref()?;
        let metrics = self.metrics.as_ref()?;
        Some(metrics.summary(&RunInfo {
            world: self.world.settings.name.clone(),
            seed: self.world.settings.seed,
            sim_time_s: self.now_s(),
            wall_time_s,
            active_estimator: node.config().active,
        }))
    }

    /// The summary of a run without localisation ([`Simulation::summary`] is `None`).
    pub fn plain_summary(&self, wall_time_s: f64) -> PlainSummary {
        PlainSummary {
            world: self.world.settings.name.clone(),
            seed: self.world.settings.seed,
            sim_time_s: self.now_s(),
            wall_time_s,
            real_time_factor: self.now_s() / wall_time_s,
            localization: false,
            overrides: Vec::new(),
        }
    }

    /// Steps until the simulated time reaches `t_s` (or passes it by less than a step).
    pub fn run_until(&mut self, t_s: f64) -> Result<(), SimError> {
        let end_ns = ns_from_s(t_s);
        while self.now_ns + self.dt_ns <= end_ns {
            self.step()?;
        }
        Ok(())
    }

    /// Ground truth now.
    pub fn truth(&self) -> Truth {
        Truth {
            t_ns: self.now_ns,
            robots: self
                .robots
                .iter()
                .map(|r| self.physics.planar_state(r.body))
                .collect(),
            quadrotor: self
                .quadrotor
                .as_ref()
                .and_then(|q| self.physics.body_state(q.body)),
        }
    }

    /// A hash of every body's state and every internal state (wheel spins,
    /// odometry, rotor speeds): equal hashes mean bit-identical runs.
    pub fn state_hash(&self) -> u64 {
        let mut hasher = std::hash::DefaultHasher::new();
        hasher.write_i64(self.now_ns);
        for (_, body) in self.physics.world.bodies.iter() {
            let p = body.position();
            for v in [
                p.translation.x,
                p.translation.y,
                p.translation.z,
                p.rotation.x,
                p.rotation.y,
                p.rotation.z,
                p.rotation.w,
            ] {
                hasher.write_u32(v.to_bits());
            }
            let (lv, av) = (body.linvel(), body.angvel());
            for v in [lv.x, lv.y, lv.z, av.x, av.y, av.z] {
                hasher.write_u32(v.to_bits());
            }
        }
        for robot in &self.robots {
            robot.hash_into(&mut hasher);
        }
        if let Some(quad) = &self.quadrotor {
            quad.hash_into(&mut hasher);
        }
        hasher.finish()
    }
}
