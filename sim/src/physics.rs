//! The Rapier world: floor, walls, robot chassis and the quadrotor body, and the
//! conversions at the boundary between Rapier's glam math (f32) and the f64
//! nalgebra math of the rest of the project.

use nalgebra::{UnitQuaternion, Vector2, Vector3};
use rapier3d::prelude::*;

/// A planar chassis pose and velocity, world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarState {
    /// Position of the chassis centre at floor height (m).
    pub position_m: Vector2<f64>,
    /// Heading (rad).
    pub yaw_rad: f64,
    /// Linear velocity (m/s).
    pub velocity_mps: Vector2<f64>,
    /// Yaw rate (rad/s).
    pub yaw_rate_rad_s: f64,
}

/// A free body pose and velocity, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Position of the centre of mass (m).
    pub position_m: Vector3<f64>,
    /// Orientation, world from body.
    pub world_from_body: UnitQuaternion<f64>,
    /// Linear velocity (m/s).
    pub velocity_mps: Vector3<f64>,
    /// Angular velocity, world frame (rad/s).
    pub angular_velocity_rad_s: Vector3<f64>,
}

/// Size and mass of a robot chassis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChassisShape {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Radius of the round chassis (m).
    pub radius_m: f64,
    /// Height of the chassis (m).
    pub height_m: f64,
}

impl ChassisShape {
    /// Moment of inertia of a uniform disc about z (kg m^2).
    pub fn inertia_z_kg_m2(&self) -> f64 {
        0.5 * self.mass_kg * self.radius_m * self.radius_m
    }
}

/// Collision groups: who touches whom. The chassis is carried by the wheel
/// model, so robots never touch the floor (a floor contact would add friction
/// the wheel model already accounts for, and a stiff vertical contact on a
/// z-locked body); only the quadrotor lands on it. Ray casts (LRF, camera) can
/// filter on these too.
pub mod groups {
    use rapier3d::prelude::{Group, InteractionGroups, InteractionTestMode};

    /// The floor slab.
    pub const FLOOR: Group = Group::GROUP_1;
    /// Walls.
    pub const WALL: Group = Group::GROUP_2;
    /// Robot chassis.
    pub const ROBOT: Group = Group::GROUP_3;
    /// The quadrotor.
    pub const QUADROTOR: Group = Group::GROUP_4;

    /// Interaction groups of the floor: only the quadrotor lands on it.
    pub const fn floor() -> InteractionGroups {
        InteractionGroups::new(FLOOR, QUADROTOR, InteractionTestMode::And)
    }
    /// Interaction groups of a wall.
    pub const fn wall() -> InteractionGroups {
        InteractionGroups::new(WALL, Group::ALL, InteractionTestMode::And)
    }
    /// Interaction groups of a robot chassis.
    pub const fn robot() -> InteractionGroups {
        InteractionGroups::new(
            ROBOT,
            WALL.union(ROBOT).union(QUADROTOR),
            InteractionTestMode::And,
        )
    }
    /// Interaction groups of the quadrotor.
    pub const fn quadrotor() -> InteractionGroups {
        InteractionGroups::new(QUADROTOR, Group::ALL, InteractionTestMode::And)
    }
}

/// Clearance between the floor and the chassis collider: the chassis is carried
/// by the wheel model, not by a contact with the floor.
const CHASSIS_CLEARANCE_M: f64 = 0.01;

/// Converts a glam vector of Rapier to nalgebra f64.
#[inline]
pub fn to_na(v: Vector) -> Vector3<f64> {
    Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// Converts an nalgebra f64 vector to Rapier's glam f32.
#[inline]
pub fn to_rapier(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// The Rapier world and the handles of what the simulator drives.
pub struct Physics {
    /// Rapier's bundle of sets and pipelines.
    pub world: PhysicsWorld,
    /// The chassis bodies, in robot order.
    pub robots: Vec<RigidBodyHandle>,
    /// The quadrotor body.
    pub quadrotor: Option<RigidBodyHandle>,
}

impl Physics {
    /// An empty world with gravity along -z and a fixed step of `dt_s`.
    pub fn new(dt_s: f64) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -robots::GRAVITY_MPS2 as f32);
        world.integration_parameters.dt = dt_s as f32;
        Self {
            world,
            robots: Vec::new(),
            quadrotor: None,
        }
    }

    /// Adds the floor: a fixed slab whose top face is z = 0.
    pub fn add_floor(&mut self, half_extent_m: f64, mu: f64) -> ColliderHandle {
        let body = self.world.insert_body(RigidBodyBuilder::fixed());
        let h = half_extent_m as f32;
        self.world.insert_collider(
            ColliderBuilder::cuboid(h, h, 0.05)
                .translation(Vector::new(0.0, 0.0, -0.05))
                .friction(mu as f32)
                .collision_groups(groups::floor()),
            Some(body),
        )
    }

    /// Adds a wall: a box along the segment from `start` to `end` (floor plane),
    /// `thickness_m` wide and `height_m` high, standing on the floor.
    pub fn add_wall(
        &mut self,
        start: Vector2<f64>,
        end: Vector2<f64>,
        thickness_m: f64,
        height_m: f64,
    ) -> ColliderHandle {
        let mid = (start + end) * 0.5;
        let along = end - start;
        let yaw = along.y.atan2(along.x);
        let body = self.world.insert_body(
            RigidBodyBuilder::fixed()
                .translation(Vector::new(mid.x as f32, mid.y as f32, (height_m * 0.5) as f32))
                .rotation(Vector::new(0.0, 0.0, yaw as f32)),
        );
        let collider = ColliderBuilder::cuboid(
            (along.norm() * 0.5 + thickness_m * 0.5) as f32,
            (thickness_m * 0.5) as f32,
            (height_m * 0.5) as f32,
        )
        .collision_groups(groups::wall());
        self.world.insert_collider(collider, Some(body))
    }

    /// Adds every wall of a world file ([`Self::add_wall`] each).
    pub fn add_walls(&mut self, walls: &[worlds::WallSegment]) {
        for wall in walls {
            self.add_wall(
                Vector2::from(wall.start_m),
                Vector2::from(wall.end_m),
                wall.thickness_m,
                wall.height_m,
            );
        }
    }

    /// Adds a robot chassis: a dynamic round body that moves in the floor plane
    /// only (z translation and roll/pitch locked); its wheels are forces.
    pub fn add_robot(&mut self, pose: &PlanarState, shape: &ChassisShape) -> RigidBodyHandle {
        let z = CHASSIS_CLEARANCE_M + shape.height_m * 0.5;
        let builder = RigidBodyBuilder::dynamic()
            .translation(Vector::new(
                pose.position_m.x as f32,
                pose.position_m.y as f32,
                z as f32,
            ))
            .rotation(Vector::new(0.0, 0.0, pose.yaw_rad as f32))
            .locked_axes(
                LockedAxes::TRANSLATION_LOCKED_Z
                    | LockedAxes::ROTATION_LOCKED_X
                    | LockedAxes::ROTATION_LOCKED_Y,
            )
            .gravity_scale(0.0)
            .linear_damping(0.0)
            .angular_damping(0.0)
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(
                Vector::ZERO,
                shape.mass_kg as f32,
                Vector::new(1.0, 1.0, shape.inertia_z_kg_m2() as f32),
            ));
        let handle = self.world.insert_body(builder);
        // Rapier's cylinder axis is y: turn it upright.
        let collider = ColliderBuilder::cylinder((shape.height_m * 0.5) as f32, shape.radius_m as f32)
            .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0))
            .density(0.0)
            .friction(0.3)
            .collision_groups(groups::robot());
        self.world.insert_collider(collider, Some(handle));
        self.robots.push(handle);
        handle
    }

    /// Adds the quadrotor: a free dynamic body with gravity, carried only by the
    /// rotor forces the simulator applies. Its collider is a flat box spanning the arms.
    pub fn add_quadrotor(
        &mut self,
        position_m: &Vector3<f64>,
        mass_kg: f64,
        inertia_kg_m2: [f64; 3],
        arm_length_m: f64,
    ) -> RigidBodyHandle {
        let builder = RigidBodyBuilder::dynamic()
            .translation(to_rapier(position_m))
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(
                Vector::ZERO,
                mass_kg as f32,
                Vector::new(
                    inertia_kg_m2[0] as f32,
                    inertia_kg_m2[1] as f32,
                    inertia_kg_m2[2] as f32,
                ),
            ));
        let handle = self.world.insert_body(builder);
        let half = (arm_length_m * std::f64::consts::FRAC_1_SQRT_2) as f32;
        let collider = ColliderBuilder::cuboid(half, half, 0.03)
            .density(0.0)
            .friction(0.5);
        self.world.insert_collider(collider, Some(handle));
        self.quadrotor = Some(handle);
        handle
    }

    /// Planar state of a chassis.
    pub fn planar_state(&self, handle: RigidBodyHandle) -> PlanarState {
        let Some(body) = self.world.bodies.get(handle) else {
            return PlanarState::default();
        };
        let t = body.translation();
        let yaw = f64::from(yaw_of(*body.rotation()));
        let v = body.linvel();
        let w = body.angvel();
        PlanarState {
            position_m: Vector2::new(f64::from(t.x), f64::from(t.y)),
            yaw_rad: yaw,
            velocity_mps: Vector2::new(f64::from(v.x), f64::from(v.y)),
            yaw_rate_rad_s: f64::from(w.z),
        }
    }

    /// Full state of a free body.
    pub fn body_state(&self, handle: RigidBodyHandle) -> Option<BodyState> {
        let body = self.world.bodies.get(handle)?;
        Some(BodyState {
            position_m: to_na(body.translation()),
            world_from_body: to_na_quat(*body.rotation()),
            velocity_mps: to_na(body.linvel()),
            angular_velocity_rad_s: to_na(body.angvel()),
        })
    }

    /// Sets the force and torque (world frame) that act on a body during the next step.
    pub fn set_wrench(&mut self, handle: RigidBodyHandle, force_n: &Vector3<f64>, torque_nm: &Vector3<f64>) {
        if let Some(body) = self.world.bodies.get_mut(handle) {
            body.reset_forces(false);
            body.reset_torques(false);
            body.add_force(to_rapier(force_n), false);
            body.add_torque(to_rapier(torque_nm), false);
        }
    }

    /// Advances the Rapier world by one fixed step, then holds every chassis
    /// exactly planar.
    ///
    /// Rapier's locked rotation axes zero the inverse inertia about x and y but
    /// do not stop f32 round-off from feeding roll and pitch rates into the
    /// integrated orientation; over minutes a chassis visibly tilts (a 2 m
    /// swipe showed roll and pitch near 1 rad after 300 s). After each step the
    /// orientation is projected back onto its yaw and the roll/pitch rates are
    /// cleared, which is the planar constraint the lock means.
    pub fn step(&mut self) {
        self.world.step();
        for &handle in &self.robots {
            if let Some(body) = self.world.bodies.get_mut(handle) {
                let yaw = yaw_of(*body.rotation());
                body.set_rotation(Rotation::from_rotation_z(yaw), false);
                let w = body.angvel();
                body.set_angvel(Vector::new(0.0, 0.0, w.z), false);
            }
        }
    }
}

/// Heading of a rotation: the angle of its x axis in the floor plane.
#[inline]
fn yaw_of(q: Rotation) -> f32 {
    let x_axis = q * Vector::X;
    x_axis.y.atan2(x_axis.x)
}

/// Converts Rapier's glam quaternion to nalgebra f64.
#[inline]
pub fn to_na_quat(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
        f64::from(q.w),
        f64::from(q.x),
        f64::from(q.y),
        f64::from(q.z),
    ))
}
