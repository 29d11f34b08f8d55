//! The simulated laser range finder: a planar fan of Rapier rays at the scanner's mount height,
//! with Gaussian range noise, and the walls as 2D segments for the scan matcher's map (Sec. 4.2).

use std::f64::consts::PI;

use nalgebra::Vector3;
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;
use rapier3d::prelude::{Aabb, Collider, QueryFilter, Ray, RigidBodyHandle, Vector};
use robots::scan_match::{LrfScan, Segment};
use worlds::{LrfSensor, World};

use crate::SimError;
use crate::physics::{Physics, PlanarState};

/// One scan of one robot's LRF, in a buffer that [`Lrf::scan`] reuses.
///
/// Beam `k` points at `first_angle_rad + k * angle_step_rad` in the sensor frame, and
/// `ranges_m[k]` is its noisy range, or `None` when the beam had no return (nothing within
/// `max_range_m`, or the first surface nearer than `min_range_m`).
#[derive(Debug, Clone, PartialEq)]
pub struct LaserScan {
    /// Robot number (1-based, as `RobotRig::id`).
    pub robot_id: u32,
    /// Angle of beam 0 in the sensor frame (rad).
    pub first_angle_rad: f64,
    /// Angle between consecutive beams (rad).
    pub angle_step_rad: f64,
    /// Range of each beam (m), `None` without return.
    pub ranges_m: Vec<Option<f64>>,
    /// Pose of the sensor in the robot frame `[x_m, y_m, yaw_rad]`.
    pub sensor_in_robot: Vector3<f64>,
    /// True pose of the sensor in the world when the scan was taken `[x_m, y_m, yaw_rad]`
    /// (ground truth, for the recorder; the robot itself must not use it).
    pub sensor_in_world: Vector3<f64>,
    /// Number of beams with a return.
    pub return_count: usize,
}

impl LaserScan {
    /// The scan as the scan matcher takes it, borrowing this buffer.
    pub fn as_lrf_scan(&self) -> LrfScan<'_> {
        LrfScan {
            first_angle_rad: self.first_angle_rad,
            angle_increment_rad: self.angle_step_rad,
            ranges_m: &self.ranges_m,
            sensor_in_robot: self.sensor_in_robot,
        }
    }

    /// Angle of beam `k` in the sensor frame (rad).
    pub fn beam_angle_rad(&self, k: usize) -> f64 {
        self.first_angle_rad + k as f64 * self.angle_step_rad
    }
}

impl<'a> From<&'a LaserScan> for LrfScan<'a> {
    fn from(scan: &'a LaserScan) -> Self {
        scan.as_lrf_scan()
    }
}

/// A robot's LRF: the beam fan precomputed once, cast against the Rapier world on each scan.
///
/// The beams are laid out symmetrically about the sensor's +x axis: with `n = beam_count()`
/// beams `resolution_deg` apart, beam 0 is at `-(n - 1) / 2 * resolution`. The world file says
/// only that the field of view is centred on +x; a fan starting at exactly `-fov / 2` would be
/// lopsided whenever `fov / resolution` is not an integer (240 / 0.36 is not), and a beam would
/// miss the robot's own lateral axis.
#[derive(Debug, Clone)]
pub struct Lrf {
    first_angle_rad: f64,
    angle_step_rad: f64,
    /// `(cos, sin)` of each beam's angle in the sensor frame.
    directions: Vec<(f64, f64)>,
    min_range_m: f64,
    max_range_m: f64,
    range_sigma_m: f64,
    mount_height_m: f64,
    sensor_in_robot: Vector3<f64>,
}

fn invalid(field: &str, message: String) -> SimError {
    SimError::World(format!("sensors.lrf.{field}: {message}"))
}

impl Lrf {
    /// An LRF with the parameters of `[sensors.lrf]`, mounted at `sensor_in_robot = [x_m, y_m,
    /// yaw_rad]` in the robot frame (the scan plane is at `mount_height_m` above the floor).
    /// Fails on parameters the world file's validation would also reject.
    pub fn new(config: &LrfSensor, sensor_in_robot: Vector3<f64>) -> Result<Self, SimError> {
        let finite_positive = [
            ("fov_deg", config.fov_deg),
            ("resolution_deg", config.resolution_deg),
            ("max_range_m", config.max_range_m),
            ("mount_height_m", config.mount_height_m),
        ];
        for (field, value) in finite_positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(invalid(field, format!("must be finite and > 0, got {value}")));
            }
        }
        if config.fov_deg > 360.0 {
            return Err(invalid(
                "fov_deg",
                format!("must be at most 360, got {}", config.fov_deg),
            ));
        }
        if config.resolution_deg > config.fov_deg {
            return Err(invalid(
                "resolution_deg",
                format!(
                    "must not exceed fov_deg = {}, got {}",
                    config.fov_deg, config.resolution_deg
                ),
            ));
        }
        if !(config.min_range_m.is_finite()
            && config.min_range_m >= 0.0
            && config.min_range_m < config.max_range_m)
        {
            return Err(invalid(
                "min_range_m",
                format!(
                    "must be in [0, max_range_m = {}), got {}",
                    config.max_range_m, config.min_range_m
                ),
            ));
        }
        if !(config.range_sigma_m.is_finite() && config.range_sigma_m >= 0.0) {
            return Err(invalid(
                "range_sigma_m",
                format!("must be finite and >= 0, got {}", config.range_sigma_m),
            ));
        }
        if !sensor_in_robot.iter().all(|v| v.is_finite()) {
            return Err(invalid(
                "mount",
                format!("sensor pose in the robot must be finite, got {sensor_in_robot:?}"),
            ));
        }
        let n = config.beam_count();
        let angle_step_rad = config.resolution_deg.to_radians();
        let first_angle_rad = -0.5 * (n - 1) as f64 * angle_step_rad;
        let directions = (0..n)
            .map(|k| {
                let (s, c) = (first_angle_rad + k as f64 * angle_step_rad).sin_cos();
                (c, s)
            })
            .collect();
        Ok(Self {
            first_angle_rad,
            angle_step_rad,
            directions,
            min_range_m: config.min_range_m,
            max_range_m: config.max_range_m,
            range_sigma_m: config.range_sigma_m,
            mount_height_m: config.mount_height_m,
            sensor_in_robot,
        })
    }

    /// Number of beams per scan.
    pub fn beam_count(&self) -> usize {
        self.directions.len()
    }

    /// Angle of beam 0 in the sensor frame (rad).
    pub fn first_angle_rad(&self) -> f64 {
        self.first_angle_rad
    }

    /// Angle between consecutive beams (rad).
    pub fn angle_step_rad(&self) -> f64 {
        self.angle_step_rad
    }

    /// Pose of the sensor in the robot frame `[x_m, y_m, yaw_rad]`.
    pub fn sensor_in_robot(&self) -> Vector3<f64> {
        self.sensor_in_robot
    }

    /// A scan buffer of the right size for robot `robot_id`, all beams without return; allocate
    /// it once and hand it to every [`Lrf::scan`].
    pub fn empty_scan(&self, robot_id: u32) -> LaserScan {
        LaserScan {
            robot_id,
            first_angle_rad: self.first_angle_rad,
            angle_step_rad: self.angle_step_rad,
            ranges_m: vec![None; self.beam_count()],
            sensor_in_robot: self.sensor_in_robot,
            sensor_in_world: Vector3::zeros(),
            return_count: 0,
        }
    }

    /// True pose of the sensor in the world `[x_m, y_m, yaw_rad]` for the robot at `robot`.
    pub fn sensor_in_world(&self, robot: &PlanarState) -> Vector3<f64> {
        let (s, c) = robot.yaw_rad.sin_cos();
        let o = &self.sensor_in_robot;
        Vector3::new(
            robot.position_m.x + c * o.x - s * o.y,
            robot.position_m.y + s * o.x + c * o.y,
            robot.yaw_rad + o.z,
        )
    }

    /// Takes one scan from the robot whose chassis is `robot_body`, at its true planar state
    /// `robot`, into `out` (resized on first use only; no allocation once sized).
    ///
    /// Every beam is a horizontal ray from the sensor at `mount_height_m` against every collider
    /// except those of `robot_body` (walls, other chassis, the quadrotor when it is in the scan
    /// plane). A beam whose first hit is within `[min_range_m, max_range_m]` returns that
    /// distance plus `N(0, range_sigma_m^2)` noise (clamped at 0); any other beam has no return.
    ///
    /// The hits are Rapier's (parry's ray-shape test on each collider at its pose; upright
    /// cylinders, the chassis, and boxes turned about the vertical only, the walls, in closed
    /// form), but the scan is cast collider by collider rather
    /// than beam by beam: Rapier's broad phase gives the colliders whose bounding box meets the
    /// scan disc (the floor, whose top face is z = 0, is never among them), each collider's
    /// bounding box gives the fan of beams that can reach it, and only those beams are tested
    /// against it, nearest hit kept. Rapier's scene queries use the broad phase of the last
    /// `step` (or `detect_collisions`): in a world never stepped every beam misses.
    pub fn scan<R: Rng + ?Sized>(
        &self,
        physics: &Physics,
        robot_body: RigidBodyHandle,
        robot: &PlanarState,
        rng: &mut R,
        out: &mut LaserScan,
    ) {
        let n = self.beam_count();
        out.ranges_m.clear();
        out.ranges_m.resize(n, None);
        out.first_angle_rad = self.first_angle_rad;
        out.angle_step_rad = self.angle_step_rad;
        out.sensor_in_robot = self.sensor_in_robot;
        let pose = self.sensor_in_world(robot);
        out.sensor_in_world = pose;

        let z = self.mount_height_m;
        let origin = Vector::new(pose.x as f32, pose.y as f32, z as f32);
        let reach = self.max_range_m;
        let disc = Aabb::new(
            Vector::new((pose.x - reach) as f32, (pose.y - reach) as f32, z as f32),
            Vector::new((pose.x + reach) as f32, (pose.y + reach) as f32, z as f32),
        );
        let (s, c) = pose.z.sin_cos();
        let filter = QueryFilter::default().exclude_rigid_body(robot_body);
        let query = physics.world.query_pipeline_with_filter(filter);
        for (_, collider) in query.intersect_aabb_conservative(disc) {
            let bounds = collider.compute_aabb();
            if f64::from(bounds.mins.z) > z || f64::from(bounds.maxs.z) < z {
                continue;
            }
            let target = Target::of(collider, &pose);
            let mut cast = |first: usize, last: usize| {
                for k in first..=last {
                    let (bc, bs) = self.directions[k];
                    let dir = (c * bc - s * bs, s * bc + c * bs);
                    let best = out.ranges_m[k].unwrap_or(reach);
                    if let Some(toi) = target.cast(origin, dir, best) {
                        out.ranges_m[k] = Some(toi);
                    }
                }
            };
            match self.fan_towards(&pose, &bounds) {
                Fan::All => cast(0, n - 1),
                Fan::Spans(spans) => {
                    for (first, last) in spans.into_iter().flatten() {
                        cast(first, last);
                    }
                }
            }
        }

        let mut returns = 0;
        for range in &mut out.ranges_m {
            *range = match *range {
                Some(true_range_m)
                    if true_range_m >= self.min_range_m && true_range_m <= self.max_range_m =>
                {
                    returns += 1;
                    let noise: f64 = rng.sample(StandardNormal);
                    Some((true_range_m + self.range_sigma_m * noise).max(0.0))
                }
                _ => None,
            };
        }
        out.return_count = returns;
    }

    /// The beams (index ranges, both ends included) that can meet a box `bounds` seen from the
    /// sensor at `pose = [x, y, yaw]`: the angular interval of its corners, one beam of margin
    /// on each side, split in two where it wraps through +-pi.
    fn fan_towards(&self, pose: &Vector3<f64>, bounds: &Aabb) -> Fan {
        let (x0, y0) = (
            f64::from(bounds.mins.x) - pose.x,
            f64::from(bounds.mins.y) - pose.y,
        );
        let (x1, y1) = (
            f64::from(bounds.maxs.x) - pose.x,
            f64::from(bounds.maxs.y) - pose.y,
        );
        if x0 <= 0.0 && x1 >= 0.0 && y0 <= 0.0 && y1 >= 0.0 {
            return Fan::All;
        }
        // Outside the box, it subtends less than pi: measure the corners from its centre direction.
        let centre = (0.5 * (y0 + y1)).atan2(0.5 * (x0 + x1));
        let (mut lo, mut hi) = (0.0f64, 0.0f64);
        for (x, y) in [(x0, y0), (x1, y0), (x1, y1), (x0, y1)] {
            let d = robots::wrap_angle(y.atan2(x) - centre);
            lo = lo.min(d);
            hi = hi.max(d);
        }
        let margin = self.angle_step_rad;
        let start = robots::wrap_angle(centre + lo - margin - pose.z);
        let end = start + (hi - lo) + 2.0 * margin;
        if end <= PI {
            Fan::Spans([self.beams_between(start, end), None])
        } else {
            Fan::Spans([
                self.beams_between(start, PI),
                self.beams_between(-PI, end - 2.0 * PI),
            ])
        }
    }

    /// The beams with sensor-frame angles in `[lo, hi]` (rad, `-pi <= lo <= hi <= pi`), if any.
    fn beams_between(&self, lo: f64, hi: f64) -> Option<(usize, usize)> {
        let n = self.beam_count() as f64;
        let first = ((lo - self.first_angle_rad) / self.angle_step_rad)
            .ceil()
            .max(0.0);
        let last = ((hi - self.first_angle_rad) / self.angle_step_rad)
            .floor()
            .min(n - 1.0);
        // Within [0, n - 1] when first <= last, so the casts are exact (and saturate otherwise).
        (first <= last).then_some((first as usize, last as usize))
    }
}

/// One collider as a target of the scan's horizontal rays.
enum Target<'a> {
    /// An upright cylinder crossing the scan plane (a robot chassis): its circle in the plane,
    /// centre relative to the sensor (m) and radius (m). Parry casts rays on cylinders with GJK,
    /// an iterative method; a horizontal ray on an upright cylinder is a ray-circle problem,
    /// solved here in closed form (same result to float precision, see the equivalence test).
    Circle {
        /// Centre minus sensor position, x (m).
        dx: f64,
        /// Centre minus sensor position, y (m).
        dy: f64,
        /// Radius (m).
        radius: f64,
    },
    /// A box turned about the vertical only, crossing the scan plane (a wall): its rectangle in
    /// the plane. Parry's ray-cuboid test is a slab test in the box frame, in f32; a horizontal
    /// ray on such a box is the same slab test on the rectangle, done here in f64 without the
    /// shape's dynamic dispatch and 3D pose (same result to f32 precision, see the equivalence
    /// test).
    Rectangle {
        /// Centre minus sensor position, x (m).
        dx: f64,
        /// Centre minus sensor position, y (m).
        dy: f64,
        /// Cosine and sine of the box's yaw.
        cos: f64,
        sin: f64,
        /// Half extents along the box's own x and y (m).
        hx: f64,
        hy: f64,
    },
    /// Any other shape: parry's ray cast at the collider's pose.
    Shape(&'a Collider),
}

/// Cosine above which a cylinder's axis counts as vertical.
const UPRIGHT_COS: f32 = 1.0 - 1e-6;

impl<'a> Target<'a> {
    fn of(collider: &'a Collider, sensor: &Vector3<f64>) -> Self {
        let at = collider.position();
        if let Some(cylinder) = collider.shape().as_cylinder()
            && (at.rotation * Vector::Y).z.abs() > UPRIGHT_COS
        {
            return Self::Circle {
                dx: f64::from(at.translation.x) - sensor.x,
                dy: f64::from(at.translation.y) - sensor.y,
                radius: f64::from(cylinder.radius),
            };
        }
        if let Some(cuboid) = collider.shape().as_cuboid()
            && (at.rotation * Vector::Z).z.abs() > UPRIGHT_COS
        {
            let x_axis = at.rotation * Vector::X;
            let yaw = f64::from(x_axis.y).atan2(f64::from(x_axis.x));
            let (sin, cos) = yaw.sin_cos();
            return Self::Rectangle {
                dx: f64::from(at.translation.x) - sensor.x,
                dy: f64::from(at.translation.y) - sensor.y,
                cos,
                sin,
                hx: f64::from(cuboid.half_extents.x),
                hy: f64::from(cuboid.half_extents.y),
            };
        }
        Self::Shape(collider)
    }

    /// Distance along the unit horizontal direction `dir` from `origin` to the first hit nearer
    /// than `max_m` (0 if the origin is inside the solid), if any. The caller has checked that
    /// the collider's bounding box spans the scan plane, so an upright cylinder is cut there.
    fn cast(&self, origin: Vector, dir: (f64, f64), max_m: f64) -> Option<f64> {
        match *self {
            Self::Circle { dx, dy, radius } => {
                // |t dir - d|^2 = r^2, d = centre - origin: t^2 - 2 b t + (|d|^2 - r^2) = 0.
                let b = dir.0 * dx + dir.1 * dy;
                let inside = dx * dx + dy * dy - radius * radius;
                if inside <= 0.0 {
                    return Some(0.0);
                }
                let disc = b * b - inside;
                if b <= 0.0 || disc < 0.0 {
                    return None;
                }
                let t = b - disc.sqrt();
                (t <= max_m).then_some(t)
            }
            Self::Rectangle {
                dx,
                dy,
                cos,
                sin,
                hx,
                hy,
            } => {
                // The origin and the direction in the box frame (the origin is at -d from the centre).
                let (ox, oy) = (-(cos * dx + sin * dy), sin * dx - cos * dy);
                let (ux, uy) = (cos * dir.0 + sin * dir.1, -sin * dir.0 + cos * dir.1);
                if ox.abs() <= hx && oy.abs() <= hy {
                    return Some(0.0);
                }
                let (mut near, mut far) = (f64::NEG_INFINITY, f64::INFINITY);
                for (o, u, h) in [(ox, ux, hx), (oy, uy, hy)] {
                    if u == 0.0 {
                        if o.abs() > h {
                            return None;
                        }
                        continue;
                    }
                    let inv = 1.0 / u;
                    let (t1, t2) = ((-h - o) * inv, (h - o) * inv);
                    near = near.max(t1.min(t2));
                    far = far.min(t1.max(t2));
                }
                (near <= far && near >= 0.0 && near <= max_m).then_some(near)
            }
            Self::Shape(collider) => {
                let ray = Ray::new(origin, Vector::new(dir.0 as f32, dir.1 as f32, 0.0));
                collider
                    .shape()
                    .cast_ray(collider.position(), &ray, max_m as f32, true)
                    .map(f64::from)
            }
        }
    }
}

/// The beams of a scan that can reach one collider.
enum Fan {
    /// The sensor is inside the collider's bounding box.
    All,
    /// Up to two index ranges, both ends included.
    Spans([Option<(usize, usize)>; 2]),
}

/// The wall boxes of `world` seen from above, as the scan matcher's map: the four faces of each
/// wall, built with exactly the box that `Physics::add_wall` puts in Rapier (centred on the
/// segment, extended by half the thickness past each end, `thickness_m` wide).
pub fn wall_faces(world: &World) -> Vec<Segment> {
    world
        .wall_segments()
        .iter()
        .flat_map(|wall| wall.faces())
        .collect()
}
