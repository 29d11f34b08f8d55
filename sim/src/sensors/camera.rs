//! The simulated upward camera: the centre-to-centre range `l_iu` from a robot to the tag on the
//! quadrotor, seen through a cone, blocked by any collider in between, noisy, jittered in time
//! and sometimes lost (Sec. 4.3).

use nalgebra::Vector3;
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;
use rapier3d::prelude::{Collider, ColliderHandle, QueryFilter, Ray, RigidBodyHandle};
use worlds::CameraSensor;

use crate::SimError;
use crate::physics::{Physics, PlanarState, to_na, to_na_quat, to_rapier};

/// Ranges below this are degenerate: the tag is on the lens and has no direction (m).
const MIN_RANGE_M: f64 = 1e-6;

/// What became of one due camera measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraOutcome {
    /// The tag was detected: `range_m` is the noisy range, drawn with standard deviation `sigma_m`.
    Range {
        /// Measured range `l_iu` (m).
        range_m: f64,
        /// Standard deviation it was drawn with (m).
        sigma_m: f64,
    },
    /// The tag was visible but the detection was lost (`dropout_probability`).
    Dropout,
    /// The tag is outside the view cone: `off_axis_rad` from the zenith, more than half the
    /// field of view (also reported, with `off_axis_rad = 0`, for a tag on the lens itself,
    /// whose direction is undefined).
    OutOfView {
        /// Angle between the line of sight and +z (rad).
        off_axis_rad: f64,
    },
    /// The tag is farther than `max_range_m`.
    OutOfRange,
    /// A collider (wall, ceiling, another robot) blocks the line of sight.
    Occluded {
        /// The blocking collider.
        by: ColliderHandle,
        /// Distance from the camera to the blocking surface (m).
        at_m: f64,
    },
    /// The quadrotor body does not exist in the Rapier world.
    NoTag,
}

/// One due camera measurement, successful or not, with its time stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraEvent {
    /// Time the measurement was taken, i.e. the time of the physics state it saw (ns).
    pub t_ns: i64,
    /// Robot number (1-based, as `RobotRig::id`).
    pub robot_id: u32,
    /// True centre-to-centre range at `t_ns` (m); 0 for [`CameraOutcome::NoTag`].
    pub true_range_m: f64,
    /// What became of it.
    pub outcome: CameraOutcome,
}

impl CameraEvent {
    /// The measured range, if the tag was detected (m).
    pub fn range_m(&self) -> Option<f64> {
        match self.outcome {
            CameraOutcome::Range { range_m, .. } => Some(range_m),
            _ => None,
        }
    }
}

/// A camera's constant errors, drawn once per run (`[sensors.camera]` `range_bias_sigma_m`,
/// `range_scale_sigma`, `height_bias_sigma_m`, `tag_offset_m`; all zero by default).
///
/// The thesis attributes its larger z errors (Sec. 10.2) to nothing specific; its real robots'
/// cameras had calibration, mounting and tag-placement errors that it does not quantify. These
/// terms let a world add them: the camera reads `(1 + scale) l_true + bias_m + noise`, where
/// `l_true` runs from the lens, `height_error_m` above where the localisation places the
/// station, to the tag, `tag_offset_m` from the quadrotor's centre in its body frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SystematicErrors {
    /// Constant range bias (m).
    pub bias_m: f64,
    /// Constant range scale error (dimensionless).
    pub scale: f64,
    /// Lens height above `mount_height_m` (m).
    pub height_error_m: f64,
    /// Tag centre in the quadrotor's body frame (m).
    pub tag_offset_m: Vector3<f64>,
}

impl SystematicErrors {
    /// Draws one camera's errors from `rng` (its own stream, `rng::ids::CAMERA_BIAS + index`, so
    /// turning them on leaves the range noise's draws as they were). Three normals are drawn
    /// whatever the sigmas, and a zero sigma gives an exact zero.
    pub fn draw<R: Rng + ?Sized>(config: &CameraSensor, rng: &mut R) -> Self {
        let mut normal = || -> f64 { rng.sample(StandardNormal) };
        let [x, y, z] = config.tag_offset_m;
        Self {
            bias_m: config.range_bias_sigma_m * normal(),
            scale: config.range_scale_sigma * normal(),
            height_error_m: config.height_bias_sigma_m * normal(),
            tag_offset_m: Vector3::new(x, y, z),
        }
    }
}

/// A robot's upward camera and its measurement clock.
///
/// The lens is on the robot's vertical axis at `mount_height_m`, looking along world +z (the
/// chassis does not roll or pitch). The thesis measures ranges "center to center" from the
/// camera to the tag (Fig. 4.22) at 5-7 Hz (Ch. 10) with an error "around 0.05 m" (Fig. 4.24);
/// it gives no field of view or maximum range, which come from `[sensors.camera]`.
///
/// Timing: the first measurement is due at `start_ns + U[0, T_max]` so that robots do not fire
/// in lock-step, and each next one `U[T_min, T_max]` after the previous due time, with
/// `T_min = 1 / rate_max_hz` and `T_max = 1 / rate_min_hz` (whole nanoseconds). Scheduling from
/// the due time, not from the poll time, keeps the mean rate independent of how often
/// [`Camera::poll`] is called; a measurement is taken at the first poll at or after its due time
/// and stamped with that poll's time.
#[derive(Debug, Clone)]
pub struct Camera {
    robot_id: u32,
    half_fov_rad: f64,
    cos_half_fov: f64,
    max_range_m: f64,
    range_sigma_m: f64,
    sigma_growth_per_m: f64,
    dropout_probability: f64,
    mount_height_m: f64,
    systematic: SystematicErrors,
    period_min_ns: i64,
    period_max_ns: i64,
    next_due_ns: i64,
}

fn invalid(field: &str, message: String) -> SimError {
    SimError::World(format!("sensors.camera.{field}: {message}"))
}

impl Camera {
    /// The camera of robot `robot_id` with the parameters of `[sensors.camera]`; its first
    /// measurement falls in `[start_ns, start_ns + T_max]`, drawn from `rng` (the robot's camera
    /// stream, `rng::ids::CAMERA + index`). Fails on parameters the world file's validation would
    /// also reject.
    pub fn new<R: Rng + ?Sized>(
        config: &CameraSensor,
        robot_id: u32,
        start_ns: i64,
        rng: &mut R,
    ) -> Result<Self, SimError> {
        if !(config.fov_deg.is_finite() && config.fov_deg > 0.0 && config.fov_deg < 180.0) {
            return Err(invalid(
                "fov_deg",
                format!("must be in (0, 180), got {}", config.fov_deg),
            ));
        }
        for (field, value) in [
            ("max_range_m", config.max_range_m),
            ("mount_height_m", config.mount_height_m),
            ("rate_min_hz", config.rate_min_hz),
            ("rate_max_hz", config.rate_max_hz),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(invalid(field, format!("must be finite and > 0, got {value}")));
            }
        }
        for (field, value) in [
            ("range_sigma_m", config.range_sigma_m),
            ("sigma_growth_per_m", config.sigma_growth_per_m),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(invalid(field, format!("must be finite and >= 0, got {value}")));
            }
        }
        if config.rate_max_hz < config.rate_min_hz {
            return Err(invalid(
                "rate_max_hz",
                format!(
                    "must be at least rate_min_hz = {}, got {}",
                    config.rate_min_hz, config.rate_max_hz
                ),
            ));
        }
        if !(0.0..1.0).contains(&config.dropout_probability) {
            return Err(invalid(
                "dropout_probability",
                format!("must be in [0, 1), got {}", config.dropout_probability),
            ));
        }
        // Rates are positive and finite, so the periods are positive; a rate above 1 GHz rounds
        // to a zero period, which the simulator's step-rate check already excludes.
        let period_min_ns = ((robots::NS_PER_S as f64 / config.rate_max_hz).round() as i64).max(1);
        let period_max_ns =
            ((robots::NS_PER_S as f64 / config.rate_min_hz).round() as i64).max(period_min_ns);
        let half_fov_rad = 0.5 * config.fov_deg.to_radians();
        Ok(Self {
            robot_id,
            half_fov_rad,
            cos_half_fov: half_fov_rad.cos(),
            max_range_m: config.max_range_m,
            range_sigma_m: config.range_sigma_m,
            sigma_growth_per_m: config.sigma_growth_per_m,
            dropout_probability: config.dropout_probability,
            mount_height_m: config.mount_height_m,
            systematic: SystematicErrors::default(),
            period_min_ns,
            period_max_ns,
            next_due_ns: start_ns + rng.random_range(0..=period_max_ns),
        })
    }

    /// The camera with these constant errors (see [`SystematicErrors`]).
    pub fn with_systematic_errors(mut self, systematic: SystematicErrors) -> Self {
        self.systematic = systematic;
        self
    }

    /// The camera's constant errors.
    pub fn systematic_errors(&self) -> &SystematicErrors {
        &self.systematic
    }

    /// Robot number this camera belongs to.
    pub fn robot_id(&self) -> u32 {
        self.robot_id
    }

    /// When the next measurement is due (ns).
    pub fn next_due_ns(&self) -> i64 {
        self.next_due_ns
    }

    /// Shortest and longest interval between measurements (ns).
    pub fn period_range_ns(&self) -> (i64, i64) {
        (self.period_min_ns, self.period_max_ns)
    }

    /// Standard deviation of a range reading at true range `range_m`:
    /// `range_sigma_m + sigma_growth_per_m * range_m` (m).
    pub fn sigma_at_m(&self, range_m: f64) -> f64 {
        self.range_sigma_m + self.sigma_growth_per_m * range_m
    }

    /// World position of the lens for the robot at `robot_pose` (m), with its height error.
    pub fn lens_in_world(&self, robot_pose: &PlanarState) -> Vector3<f64> {
        Vector3::new(
            robot_pose.position_m.x,
            robot_pose.position_m.y,
            self.mount_height_m + self.systematic.height_error_m,
        )
    }

    /// Returns the measurement due at `now_ns`, or `None` when none is due yet.
    ///
    /// The measurement looks from the lens of the robot whose chassis is `robot_body` (at its true
    /// planar state `robot_pose`) to the centre of `quad_body`. In this order: a tag beyond
    /// `max_range_m` is [`CameraOutcome::OutOfRange`]; one more than `fov / 2` from the zenith
    /// is [`CameraOutcome::OutOfView`]; a Rapier ray along the line of sight that hits any
    /// collider other than those of `robot_body` and `quad_body` makes it
    /// [`CameraOutcome::Occluded`]; then with `dropout_probability` it is a
    /// [`CameraOutcome::Dropout`]; otherwise the range is the true range plus
    /// `N(0, sigma^2)` with `sigma = range_sigma_m + sigma_growth_per_m * range` (clamped at 0).
    pub fn poll<R: Rng + ?Sized>(
        &mut self,
        now_ns: i64,
        physics: &Physics,
        robot_body: RigidBodyHandle,
        robot_pose: &PlanarState,
        quad_body: RigidBodyHandle,
        rng: &mut R,
    ) -> Option<CameraEvent> {
        if now_ns < self.next_due_ns {
            return None;
        }
        let period_ns = rng.random_range(self.period_min_ns..=self.period_max_ns);
        self.next_due_ns += period_ns;
        if self.next_due_ns <= now_ns {
            // Polled after a gap longer than a period: skip the missed measurements.
            self.next_due_ns = now_ns + period_ns;
        }
        let (true_range_m, outcome) = self.measure(physics, robot_body, robot_pose, quad_body, rng);
        Some(CameraEvent {
            t_ns: now_ns,
            robot_id: self.robot_id,
            true_range_m,
            outcome,
        })
    }

    fn measure<R: Rng + ?Sized>(
        &self,
        physics: &Physics,
        robot_body: RigidBodyHandle,
        robot_pose: &PlanarState,
        quad_body: RigidBodyHandle,
        rng: &mut R,
    ) -> (f64, CameraOutcome) {
        let Some(quad) = physics.world.bodies.get(quad_body) else {
            return (0.0, CameraOutcome::NoTag);
        };
        let lens = self.lens_in_world(robot_pose);
        let tag = to_na(quad.translation()) + to_na_quat(*quad.rotation()) * self.systematic.tag_offset_m;
        let line_of_sight = tag - lens;
        let range_m = line_of_sight.norm();
        if range_m > self.max_range_m {
            return (range_m, CameraOutcome::OutOfRange);
        }
        if range_m < MIN_RANGE_M {
            return (range_m, CameraOutcome::OutOfView { off_axis_rad: 0.0 });
        }
        let cos_off_axis = line_of_sight.z / range_m;
        if cos_off_axis < self.cos_half_fov {
            return (
                range_m,
                CameraOutcome::OutOfView {
                    off_axis_rad: cos_off_axis.clamp(-1.0, 1.0).acos(),
                },
            );
        }
        let not_quad = |_: ColliderHandle, co: &Collider| co.parent() != Some(quad_body);
        let filter = QueryFilter::default()
            .exclude_rigid_body(robot_body)
            .predicate(&not_quad);
        let ray = Ray::new(to_rapier(&lens), to_rapier(&(line_of_sight / range_m)));
        if let Some((by, toi)) = physics.world.cast_ray(&ray, range_m as f32, true, filter) {
            return (
                range_m,
                CameraOutcome::Occluded {
                    by,
                    at_m: f64::from(toi),
                },
            );
        }
        if self.dropout_probability > 0.0 && rng.random_bool(self.dropout_probability) {
            return (range_m, CameraOutcome::Dropout);
        }
        let sigma_m = self.sigma_at_m(range_m);
        let noise: f64 = rng.sample(StandardNormal);
        (
            range_m,
            CameraOutcome::Range {
                range_m: ((1.0 + self.systematic.scale) * range_m + self.systematic.bias_m + sigma_m * noise)
                    .max(0.0),
                sigma_m,
            },
        )
    }

    /// Half the field of view (rad).
    pub fn half_fov_rad(&self) -> f64 {
        self.half_fov_rad
    }
}
