//! Each robot's exteroceptive sensors in the loop: the LRF scan matched to the
//! map of walls (fused into the robot's EKF, Sec. 4.2) and the upward camera's
//! range to the tag (Sec. 4.3), each with its own seeded random stream.

use rapier3d::prelude::RigidBodyHandle;
use robots::scan_match::ScanMatcher;
use worlds::World;

use crate::SimError;
use crate::physics::{Physics, PlanarState};
use crate::rng::{self, SimRng};
use crate::robot::RobotRig;
use crate::scheduler::Periodic;
use crate::sensors::{Camera, CameraEvent, LaserScan, Lrf, SystematicErrors, wall_faces};

/// Counters of one robot's LRF localisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LrfStats {
    /// Scans taken.
    pub scans: u64,
    /// Scans whose match was fused into the EKF.
    pub fused: u64,
    /// Scans rejected by the matcher (poor match).
    pub rejected: u64,
    /// Matches the EKF's gate refused.
    pub gated: u64,
}

/// The LRF of one robot with its map matcher.
pub struct LrfUnit {
    lrf: Lrf,
    matcher: ScanMatcher,
    task: Periodic,
    rng: SimRng,
    /// The last scan (reused buffer).
    pub scan: LaserScan,
    /// Whether `scan` was taken in the last step.
    pub fresh: bool,
    /// Counters.
    pub stats: LrfStats,
}

/// One robot's sensors.
pub struct Perception {
    /// The LRF, if the world enables it and has walls to match against.
    pub lrf: Option<LrfUnit>,
    camera: Option<(Camera, SimRng)>,
}

impl Perception {
    /// The sensors of the `index`-th robot of `world`.
    pub fn new(world: &World, index: usize, robot_id: u32) -> Result<Self, SimError> {
        let seed = world.settings.seed;
        let walls = wall_faces(world);
        let fuses_lrf = world.robots.get(index).is_none_or(|spec| spec.lrf);
        let lrf = if world.sensors.lrf.enabled && fuses_lrf && !walls.is_empty() {
            let lrf = Lrf::new(&world.sensors.lrf, nalgebra::Vector3::zeros())?;
            let config = world.sensors.lrf.scan_match_config();
            let matcher = ScanMatcher::new(config, &walls).map_err(|e| SimError::Robot {
                id: robot_id,
                error: e,
            })?;
            let scan = lrf.empty_scan(robot_id);
            // Scans start one period in, staggered per robot by a physics step.
            let period_s = 1.0 / world.sensors.lrf.rate_hz;
            let start_ns =
                robots::ns_from_s(period_s) + index as i64 * robots::ns_from_s(world.settings.physics_step_s);
            Some(LrfUnit {
                lrf,
                matcher,
                task: Periodic::new(world.sensors.lrf.rate_hz, start_ns),
                rng: rng::stream(seed, rng::ids::LRF + index as u64),
                scan,
                fresh: false,
                stats: LrfStats::default(),
            })
        } else {
            None
        };
        let camera = if world.sensors.camera.enabled && world.quadrotor.is_some() {
            let mut rng = rng::stream(seed, rng::ids::CAMERA + index as u64);
            let systematic = SystematicErrors::draw(
                &world.sensors.camera,
                &mut rng::stream(seed, rng::ids::CAMERA_BIAS + index as u64),
            );
            let camera =
                Camera::new(&world.sensors.camera, robot_id, 0, &mut rng)?.with_systematic_errors(systematic);
            Some((camera, rng))
        } else {
            None
        };
        Ok(Self { lrf, camera })
    }

    /// Takes a scan when one is due, matches it to the walls seeded by the
    /// robot's EKF and fuses the match.
    pub fn lrf_tick(&mut self, now_ns: i64, physics: &Physics, robot: &mut RobotRig) -> Result<(), SimError> {
        let Some(unit) = &mut self.lrf else {
            return Ok(());
        };
        unit.fresh = false;
        if !unit.task.due(now_ns) {
            return Ok(());
        }
        let truth = physics.planar_state(robot.body);
        unit.lrf
            .scan(physics, robot.body, &truth, &mut unit.rng, &mut unit.scan);
        unit.fresh = true;
        unit.stats.scans += 1;
        match unit.matcher.match_scan_near(
            &unit.scan.as_lrf_scan(),
            &robot.control.ekf.pose(),
            &robot.control.ekf.covariance(),
        ) {
            Ok(found) => match robot.update_scan_match(&found)? {
                robots::robot_ekf::LrfUpdate::Gated { .. } => unit.stats.gated += 1,
                _ => unit.stats.fused += 1,
            },
            Err(_) => unit.stats.rejected += 1,
        }
        Ok(())
    }

    /// Polls the camera; a due measurement (a range or why there is none) is returned.
    pub fn camera_tick(
        &mut self,
        now_ns: i64,
        physics: &Physics,
        robot_body: RigidBodyHandle,
        robot_pose: &PlanarState,
        quad_body: Option<RigidBodyHandle>,
    ) -> Option<CameraEvent> {
        let (camera, rng) = self.camera.as_mut()?;
        camera.poll(now_ns, physics, robot_body, robot_pose, quad_body?, rng)
    }

    /// The camera's range sigma at `range_m` (m), if there is a camera.
    pub fn camera_sigma_m(&self, range_m: f64) -> Option<f64> {
        self.camera.as_ref().map(|(c, _)| c.sigma_at_m(range_m))
    }
}
