//! Reference paths (hold, line, circle, square swipe, waypoints) and their exact position/velocity samples.
//!
//! Positions are `[x, y, z]` in the world frame; ground robots ignore `z`. Every moving path starts
//! at `start_time_s`: before it the sample holds the path's first point, after a finite path ends it
//! holds the last point, both with zero velocity. The heading is `heading_rad + yaw_rate_rad_s * t`
//! with `t` the time since the start (clamped to the path's duration), so a constant heading is the
//! default, as for the thesis' robots which do not rotate (Fig. 4.16).
//!
//! By default the speed jumps to `speed_mps` at the start (and to 0 at the end); with
//! `accel_mps2` it ramps there at that rate instead, along the same route, which is what a vehicle
//! can follow (a quadrotor cannot step its velocity, and its estimator's input `u_t` is the
//! commanded velocity, Eq. 5.2).

use crate::RobotsError;
use crate::check::{finite, non_negative, positive};
use nalgebra::Vector3;
use std::f64::consts::TAU;

mod reference_path;

use reference_path::Polyline;
pub use reference_path::ReferencePath;

/// A path as written in a world file: `kind = "circle"`, `center = [0, 0, 1.5]`, ...
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PathSpec {
    /// Stay at one position.
    Hold {
        /// The position \[m\].
        position: [f64; 3],
        /// Constant heading \[rad\].
        #[serde(default)]
        heading_rad: f64,
    },
    /// Straight line from `start`, either to `end` (then hold) or along `direction` forever.
    /// Exactly one of `end` and `direction` must be given.
    Line {
        /// First point \[m\].
        start: [f64; 3],
        /// Last point \[m\].
        #[serde(default, skip_serializing_if = "Option::is_none")]
        end: Option<[f64; 3]>,
        /// Direction of an unbounded line (any non-zero length).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        direction: Option<[f64; 3]>,
        /// Speed along the line [m/s].
        speed_mps: f64,
        /// Acceleration limit [m/s^2]: the speed ramps up from 0 to `speed_mps` at this rate
        /// (and, on a path that ends, down to 0 at its end) instead of jumping; absent: it jumps.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        accel_mps2: Option<f64>,
        /// Time the motion starts \[s\].
        #[serde(default)]
        start_time_s: f64,
        /// Heading at the start \[rad\].
        #[serde(default)]
        heading_rad: f64,
        /// Constant heading rate [rad/s].
        #[serde(default)]
        yaw_rate_rad_s: f64,
    },
    /// Horizontal circle at the height of `center`.
    Circle {
        /// Centre \[m\]; its z is the height of the circle.
        center: [f64; 3],
        /// Radius \[m\].
        radius_m: f64,
        /// Speed along the circle [m/s].
        speed_mps: f64,
        /// Acceleration limit [m/s^2]: the speed ramps up from 0 to `speed_mps` at this rate
        /// (and, on a path that ends, down to 0 at its end) instead of jumping; absent: it jumps.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        accel_mps2: Option<f64>,
        /// Polar angle of the first point about the centre \[rad\].
        #[serde(default)]
        start_angle_rad: f64,
        /// Travel clockwise seen from above (default counter-clockwise).
        #[serde(default)]
        clockwise: bool,
        /// Number of laps, then hold; absent means forever.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        laps: Option<f64>,
        /// Time the motion starts \[s\].
        #[serde(default)]
        start_time_s: f64,
        /// Heading at the start \[rad\].
        #[serde(default)]
        heading_rad: f64,
        /// Constant heading rate [rad/s].
        #[serde(default)]
        yaw_rate_rad_s: f64,
    },
    /// Boustrophedon sweep of a `side_m` square (Sec. 10.3, "swipes a square area of 2 by 2 m"):
    /// `lanes` passes parallel to +x/-x, from `corner` towards +y, joined by steps of
    /// `side_m / (lanes - 1)` along +y.
    SquareSwipe {
        /// First corner and start point \[m\].
        corner: [f64; 3],
        /// Side of the square \[m\].
        side_m: f64,
        /// Number of passes (at least 2).
        #[serde(default = "default_lanes")]
        lanes: u32,
        /// Speed along the sweep [m/s].
        speed_mps: f64,
        /// Acceleration limit [m/s^2]: the speed ramps up from 0 to `speed_mps` at this rate
        /// (and, on a path that ends, down to 0 at its end) instead of jumping; absent: it jumps.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        accel_mps2: Option<f64>,
        /// Time the motion starts \[s\].
        #[serde(default)]
        start_time_s: f64,
        /// Heading at the start \[rad\].
        #[serde(default)]
        heading_rad: f64,
        /// Constant heading rate [rad/s].
        #[serde(default)]
        yaw_rate_rad_s: f64,
    },
    /// Straight segments through `points` at constant speed; with `repeat`, back to the first point and again, forever.
    Waypoints {
        /// At least two points \[m\].
        points: Vec<[f64; 3]>,
        /// Speed along the segments [m/s].
        speed_mps: f64,
        /// Acceleration limit [m/s^2]: the speed ramps up from 0 to `speed_mps` at this rate
        /// (and, on a path that ends, down to 0 at its end) instead of jumping; absent: it jumps.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        accel_mps2: Option<f64>,
        /// Close the polyline and loop forever.
        #[serde(default)]
        repeat: bool,
        /// Time the motion starts \[s\].
        #[serde(default)]
        start_time_s: f64,
        /// Heading at the start \[rad\].
        #[serde(default)]
        heading_rad: f64,
        /// Constant heading rate [rad/s].
        #[serde(default)]
        yaw_rate_rad_s: f64,
    },
}

fn default_lanes() -> u32 {
    3
}

/// The reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    /// Position \[m\].
    pub position: Vector3<f64>,
    /// Exact time derivative of `position` [m/s] (zero at the instants where the path has a corner,
    /// the velocity of the segment being entered is given).
    pub velocity: Vector3<f64>,
    /// Heading \[rad\].
    pub heading_rad: f64,
    /// Exact time derivative of `heading_rad` [rad/s].
    pub yaw_rate_rad_s: f64,
    /// Exact time derivative of `velocity` [m/s^2] (the circle's centripetal term; zero on straight
    /// segments, the impulses at polyline corners are left out).
    pub acceleration: Vector3<f64>,
}

/// The parts every moving path shares.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Timing {
    start_time_s: f64,
    heading_rad: f64,
    yaw_rate_rad_s: f64,
    /// Motion time after the start at constant speed, `None` = forever.
    motion_s: Option<f64>,
    /// Speed along the path and the acceleration limit of its ramps (`None`: none).
    speed_mps: f64,
    accel_mps2: Option<f64>,
}

impl Timing {
    /// Time the speed takes to ramp from 0 to full at the acceleration limit (0 without).
    fn ramp_s(&self) -> f64 {
        self.accel_mps2.map_or(0.0, |a| self.speed_mps / a)
    }

    /// With an acceleration limit, the constant-speed path's time `tau` at time `t` after the
    /// start and its first two derivatives: the speed ramps linearly from 0 to full over
    /// `ramp_s` (`tau = t^2 / (2 ramp_s)`), holds, and on a path that ends ramps down to 0
    /// over the last `ramp_s`, so the path takes `ramp_s` longer. `None` without a limit.
    fn warp(&self, t: f64) -> Option<(f64, f64, f64)> {
        self.accel_mps2?;
        let ramp = self.ramp_s();
        Some(match self.motion_s {
            _ if t < ramp => (t * t / (2.0 * ramp), t / ramp, 1.0 / ramp),
            Some(m) if t > m => {
                let left = (m + ramp - t).max(0.0);
                (m - left * left / (2.0 * ramp), left / ramp, -1.0 / ramp)
            }
            _ => (t - 0.5 * ramp, 1.0, 0.0),
        })
    }
}

/// Position, velocity and acceleration at time `t` after the start.
type Motion = (Vector3<f64>, Vector3<f64>, Vector3<f64>);

fn finite_point(field: &str, p: &[f64; 3]) -> Result<(), RobotsError> {
    if p.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(RobotsError::invalid(
            field,
            format!("must have finite coordinates, got {p:?}"),
        ))
    }
}

impl PathSpec {
    /// Checks every field; the error names the offending field relative to the path
    /// (`speed_mps`, `points[2]`, ...), so a world-file reader can prefix its own path.
    pub fn validate(&self) -> Result<(), RobotsError> {
        match self {
            Self::Hold {
                position,
                heading_rad,
            } => {
                finite_point("position", position)?;
                finite("heading_rad", *heading_rad)
            }
            Self::Line {
                start,
                end,
                direction,
                speed_mps,
                ..
            } => {
                finite_point("start", start)?;
                positive("speed_mps", *speed_mps)?;
                match (end, direction) {
                    (Some(e), None) => {
                        finite_point("end", e)?;
                        if (Vector3::from(*e) - Vector3::from(*start)).norm() < 1e-9 {
                            return Err(RobotsError::invalid("end", "must differ from `start`"));
                        }
                    }
                    (None, Some(d)) => {
                        finite_point("direction", d)?;
                        if Vector3::from(*d).norm() < 1e-12 {
                            return Err(RobotsError::invalid("direction", "must not be zero"));
                        }
                    }
                    (Some(_), Some(_)) => {
                        return Err(RobotsError::invalid(
                            "direction",
                            "give either `end` or `direction`, not both",
                        ));
                    }
                    (None, None) => {
                        return Err(RobotsError::invalid("end", "a line needs `end` or `direction`"));
                    }
                }
                self.validate_timing()
            }
            Self::Circle {
                center,
                radius_m,
                speed_mps,
                start_angle_rad,
                laps,
                ..
            } => {
                finite_point("center", center)?;
                positive("radius_m", *radius_m)?;
                positive("speed_mps", *speed_mps)?;
                finite("start_angle_rad", *start_angle_rad)?;
                if let Some(l) = laps {
                    positive("laps", *l)?;
                }
                self.validate_timing()
            }
            Self::SquareSwipe {
                corner,
                side_m,
                lanes,
                speed_mps,
                ..
            } => {
                finite_point("corner", corner)?;
                positive("side_m", *side_m)?;
                positive("speed_mps", *speed_mps)?;
                if *lanes < 2 {
                    return Err(RobotsError::invalid(
                        "lanes",
                        format!("must be at least 2, got {lanes}"),
                    ));
                }
                self.validate_timing()
            }
            Self::Waypoints {
                points, speed_mps, ..
            } => {
                if points.len() < 2 {
                    return Err(RobotsError::invalid(
                        "points",
                        format!("needs at least 2 points, got {}", points.len()),
                    ));
                }
                for (i, p) in points.iter().enumerate() {
                    finite_point(&format!("points[{i}]"), p)?;
                }
                positive("speed_mps", *speed_mps)?;
                if self.polyline_length_m() < 1e-9 {
                    return Err(RobotsError::invalid("points", "all points coincide"));
                }
                self.validate_timing()
            }
        }
    }

    fn validate_timing(&self) -> Result<(), RobotsError> {
        let t = self.timing();
        non_negative("start_time_s", t.start_time_s)?;
        finite("heading_rad", t.heading_rad)?;
        finite("yaw_rate_rad_s", t.yaw_rate_rad_s)?;
        if let Some(a) = t.accel_mps2 {
            positive("accel_mps2", a)?;
            let ramp_s = t.ramp_s();
            if let Some(m) = t.motion_s
                && m < ramp_s
            {
                return Err(RobotsError::invalid(
                    "accel_mps2",
                    format!(
                        "{a} m/s^2 is too low for this path to reach its speed and stop again: it \
                         needs at least {:.3} m/s^2 (speed^2 / length)",
                        t.speed_mps / m
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Time at which the path is complete \[s\] (start time plus motion time, which an acceleration
    /// limit lengthens by `speed / accel`), `None` for paths that
    /// run forever (unbounded line, circle without `laps`, repeating waypoints). A hold is complete at 0.
    pub fn duration_s(&self) -> Option<f64> {
        let t = self.timing();
        t.motion_s.map(|m| t.start_time_s + m + t.ramp_s())
    }

    /// Time the motion starts \[s\] (0 for a hold).
    pub fn start_time_s(&self) -> f64 {
        self.timing().start_time_s
    }

    /// The first point of the path.
    pub fn start_position(&self) -> Vector3<f64> {
        self.motion(0.0, &Polyline::new(self)).0
    }

    /// The reference at time `t_s` (absolute, same clock as `start_time_s`). It lays out the
    /// path's polyline on each call; to sample one path many times, make it a [`ReferencePath`].
    pub fn sample(&self, t_s: f64) -> PathSample {
        self.sample_with(&self.timing(), &Polyline::new(self), t_s)
    }

    /// [`Self::sample`] with the path's timing and polyline already laid out.
    fn sample_with(&self, timing: &Timing, polyline: &Polyline, t_s: f64) -> PathSample {
        let t_rel = t_s - timing.start_time_s;
        let (t_motion, moving) = match timing.motion_s {
            _ if t_rel < 0.0 => (0.0, false),
            Some(m) if t_rel > m + timing.ramp_s() => (m + timing.ramp_s(), false),
            _ => (t_rel, true),
        };
        let (position, velocity, acceleration) = match timing.warp(t_motion) {
            None => self.motion(t_motion, polyline),
            Some((tau, d_tau, dd_tau)) => {
                let (p, v, a) = self.motion(tau, polyline);
                (p, v * d_tau, a * (d_tau * d_tau) + v * dd_tau)
            }
        };
        if moving {
            PathSample {
                position,
                velocity,
                heading_rad: timing.heading_rad + timing.yaw_rate_rad_s * t_motion,
                yaw_rate_rad_s: timing.yaw_rate_rad_s,
                acceleration,
            }
        } else {
            PathSample {
                position,
                velocity: Vector3::zeros(),
                heading_rad: timing.heading_rad + timing.yaw_rate_rad_s * t_motion,
                yaw_rate_rad_s: 0.0,
                acceleration: Vector3::zeros(),
            }
        }
    }

    fn timing(&self) -> Timing {
        match self {
            Self::Hold { heading_rad, .. } => Timing {
                start_time_s: 0.0,
                heading_rad: *heading_rad,
                yaw_rate_rad_s: 0.0,
                motion_s: Some(0.0),
                speed_mps: 0.0,
                accel_mps2: None,
            },
            Self::Line {
                speed_mps,
                accel_mps2,
                start_time_s,
                heading_rad,
                yaw_rate_rad_s,
                ..
            }
            | Self::Circle {
                speed_mps,
                accel_mps2,
                start_time_s,
                heading_rad,
                yaw_rate_rad_s,
                ..
            }
            | Self::SquareSwipe {
                speed_mps,
                accel_mps2,
                start_time_s,
                heading_rad,
                yaw_rate_rad_s,
                ..
            }
            | Self::Waypoints {
                speed_mps,
                accel_mps2,
                start_time_s,
                heading_rad,
                yaw_rate_rad_s,
                ..
            } => Timing {
                start_time_s: *start_time_s,
                heading_rad: *heading_rad,
                yaw_rate_rad_s: *yaw_rate_rad_s,
                motion_s: self.motion_s(*speed_mps),
                speed_mps: *speed_mps,
                accel_mps2: *accel_mps2,
            },
        }
    }

    /// Motion time at the constant `speed_mps` from the start to the end, `None` = forever (0 for
    /// a hold).
    fn motion_s(&self, speed_mps: f64) -> Option<f64> {
        match self {
            Self::Hold { .. } => Some(0.0),
            Self::Line { start, end, .. } => {
                end.map(|e| (Vector3::from(e) - Vector3::from(*start)).norm() / speed_mps)
            }
            Self::Circle { radius_m, laps, .. } => laps.map(|l| l * TAU * radius_m / speed_mps),
            Self::SquareSwipe { .. } => Some(self.polyline_length_m() / speed_mps),
            Self::Waypoints { repeat, .. } => (!repeat).then(|| self.polyline_length_m() / speed_mps),
        }
    }

    /// Number of polyline vertices (closing vertex included for repeating waypoints).
    fn vertex_count(&self) -> usize {
        match self {
            Self::SquareSwipe { lanes, .. } => 2 * (*lanes as usize),
            Self::Waypoints { points, repeat, .. } => points.len() + usize::from(*repeat),
            _ => 0,
        }
    }

    /// Polyline vertex `k` (SquareSwipe computes it, so sampling never allocates).
    fn vertex(&self, k: usize) -> Vector3<f64> {
        match self {
            Self::SquareSwipe {
                corner,
                side_m,
                lanes,
                ..
            } => {
                let lane = k / 2;
                let step = side_m / f64::from(lanes.saturating_sub(1).max(1));
                // Even lanes run +x, odd lanes -x: vertices 2j, 2j+1 are the lane's ends.
                let at_far_end = (k % 2 == 1) != (lane % 2 == 1);
                let x = if at_far_end { *side_m } else { 0.0 };
                Vector3::from(*corner) + Vector3::new(x, step * lane as f64, 0.0)
            }
            Self::Waypoints { points, .. } => {
                let n = points.len().max(1);
                points
                    .get(k % n)
                    .map_or_else(Vector3::zeros, |p| Vector3::from(*p))
            }
            _ => Vector3::zeros(),
        }
    }

    fn polyline_length_m(&self) -> f64 {
        let n = self.vertex_count();
        (1..n).map(|k| (self.vertex(k) - self.vertex(k - 1)).norm()).sum()
    }

    /// Position, velocity and acceleration at time `t` of the constant-speed motion; `polyline`
    /// is this path's (empty for paths that are not polylines).
    fn motion(&self, t: f64, polyline: &Polyline) -> Motion {
        match self {
            Self::Hold { position, .. } => (Vector3::from(*position), Vector3::zeros(), Vector3::zeros()),
            Self::Line {
                start,
                end,
                direction,
                speed_mps,
                ..
            } => {
                let start = Vector3::from(*start);
                let dir = match (end, direction) {
                    (Some(e), _) => Vector3::from(*e) - start,
                    (None, Some(d)) => Vector3::from(*d),
                    (None, None) => Vector3::zeros(),
                };
                let dir = dir.try_normalize(1e-12).unwrap_or_else(Vector3::zeros);
                (start + dir * (speed_mps * t), dir * *speed_mps, Vector3::zeros())
            }
            Self::Circle {
                center,
                radius_m,
                speed_mps,
                start_angle_rad,
                clockwise,
                ..
            } => {
                let omega = if *clockwise { -1.0 } else { 1.0 } * speed_mps / radius_m;
                let phi = start_angle_rad + omega * t;
                let (s, c) = phi.sin_cos();
                (
                    Vector3::from(*center) + Vector3::new(c, s, 0.0) * *radius_m,
                    Vector3::new(-s, c, 0.0) * (radius_m * omega),
                    Vector3::new(-c, -s, 0.0) * (radius_m * omega * omega),
                )
            }
            Self::SquareSwipe { speed_mps, .. } => polyline.motion(speed_mps * t, *speed_mps, false),
            Self::Waypoints {
                speed_mps, repeat, ..
            } => polyline.motion(speed_mps * t, *speed_mps, *repeat),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// Every kind of path, then (indices 6-8) the second line, the circle (1.5 laps) and the
    /// unbounded line again with acceleration limits.
    fn all_kinds() -> Vec<PathSpec> {
        let mut kinds = plain_kinds();
        let mut circle = with_ramp(kinds[3].clone(), 0.5, 0.25);
        if let PathSpec::Circle { laps, .. } = &mut circle {
            *laps = Some(1.5);
        }
        let ramped = [
            with_ramp(kinds[1].clone(), 1.0, 0.5),
            circle,
            with_ramp(kinds[2].clone(), 0.2, 0.1),
        ];
        kinds.extend(ramped);
        kinds
    }

    /// `path` at `speed` with the acceleration limit `accel`.
    fn with_ramp(mut path: PathSpec, speed: f64, accel: f64) -> PathSpec {
        match &mut path {
            PathSpec::Hold { .. } => {}
            PathSpec::Line {
                speed_mps,
                accel_mps2,
                ..
            }
            | PathSpec::Circle {
                speed_mps,
                accel_mps2,
                ..
            }
            | PathSpec::SquareSwipe {
                speed_mps,
                accel_mps2,
                ..
            }
            | PathSpec::Waypoints {
                speed_mps,
                accel_mps2,
                ..
            } => {
                *speed_mps = speed;
                *accel_mps2 = Some(accel);
            }
        }
        path
    }

    fn plain_kinds() -> Vec<PathSpec> {
        vec![
            PathSpec::Hold {
                position: [1.0, 2.0, 1.5],
                heading_rad: 0.3,
            },
            PathSpec::Line {
                start: [0.0, 0.0, 1.0],
                end: Some([3.0, 4.0, 1.0]),
                direction: None,
                speed_mps: 0.5,
                accel_mps2: None,
                start_time_s: 1.0,
                heading_rad: 0.0,
                yaw_rate_rad_s: 0.1,
            },
            PathSpec::Line {
                start: [0.0, 0.0, 0.0],
                end: None,
                direction: Some([1.0, 1.0, 0.0]),
                speed_mps: 0.2,
                accel_mps2: None,
                start_time_s: 0.0,
                heading_rad: 0.0,
                yaw_rate_rad_s: 0.0,
            },
            PathSpec::Circle {
                center: [0.5, -0.5, 1.5],
                radius_m: 1.0,
                speed_mps: 0.5,
                accel_mps2: None,
                start_angle_rad: 0.4,
                clockwise: true,
                laps: Some(2.0),
                start_time_s: 2.0,
                heading_rad: 0.0,
                yaw_rate_rad_s: -0.5,
            },
            PathSpec::SquareSwipe {
                corner: [-1.0, -1.0, 0.0],
                side_m: 2.0,
                lanes: 3,
                speed_mps: 0.1,
                accel_mps2: None,
                start_time_s: 0.0,
                heading_rad: 0.0,
                yaw_rate_rad_s: 0.0,
            },
            PathSpec::Waypoints {
                points: vec![[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 2.0]],
                speed_mps: 0.3,
                accel_mps2: None,
                repeat: true,
                start_time_s: 0.5,
                heading_rad: 1.0,
                yaw_rate_rad_s: 0.0,
            },
        ]
    }

    #[test]
    fn velocity_acceleration_and_yaw_rate_match_finite_differences() {
        let h = 1e-5;
        for path in all_kinds() {
            path.validate().unwrap();
            for i in 0..400 {
                let t = 0.173 * f64::from(i);
                let (a, b, c) = (path.sample(t - h), path.sample(t), path.sample(t + h));
                let fd_v = (c.position - a.position) / (2.0 * h);
                // Skip samples within h of a corner or of the start/end (one-sided kinks).
                let left = (b.position - a.position) / h;
                let right = (c.position - b.position) / h;
                if (left - right).norm() > 1e-6 {
                    continue;
                }
                // And within h of where an acceleration limit's ramp starts or ends (the
                // acceleration jumps there, by design of a trapezoidal speed profile).
                let accel_left = (b.velocity - a.velocity) / h;
                let accel_right = (c.velocity - b.velocity) / h;
                if (accel_left - accel_right).norm() > 1e-3 {
                    continue;
                }
                let err_v = (fd_v - b.velocity).norm();
                assert!(
                    err_v < 1e-7,
                    "{path:?} t={t}: velocity {} vs fd {fd_v}",
                    b.velocity
                );
                let fd_a = (c.velocity - a.velocity) / (2.0 * h);
                assert!(
                    (fd_a - b.acceleration).norm() < 1e-5,
                    "{path:?} t={t}: acceleration {} vs fd {fd_a}",
                    b.acceleration
                );
                let fd_yaw = (c.heading_rad - a.heading_rad) / (2.0 * h);
                if (b.heading_rad - a.heading_rad - (c.heading_rad - b.heading_rad)).abs() < 1e-9 {
                    assert!(
                        (fd_yaw - b.yaw_rate_rad_s).abs() < 1e-7,
                        "{path:?} t={t}: yaw rate {} vs fd {fd_yaw}",
                        b.yaw_rate_rad_s
                    );
                }
            }
        }
    }

    #[test]
    fn an_acceleration_limit_ramps_the_speed_up_and_down_and_keeps_the_route() {
        let ramped = &all_kinds()[6];
        // Line of 5 m at 1 m/s with 0.5 m/s^2: 2 s up, 3 s at speed, 2 s down.
        assert!((ramped.duration_s().unwrap() - (1.0 + 5.0 + 2.0)).abs() < 1e-12);
        let speed = |t: f64| ramped.sample(t).velocity.norm();
        assert_eq!(speed(0.9), 0.0);
        assert!(
            (speed(1.0 + 1.0) - 0.5).abs() < 1e-12,
            "half speed after half the ramp"
        );
        assert!((speed(1.0 + 2.5) - 1.0).abs() < 1e-12);
        assert!(
            (speed(1.0 + 6.0) - 0.5).abs() < 1e-12,
            "half speed 1 s before the end"
        );
        let s = ramped.sample(1.0 + 1.0);
        let along = s.acceleration.dot(&s.velocity.normalize());
        assert!((along - 0.5).abs() < 1e-12, "accelerates at the limit: {along}");
        // Distance covered: 1 m by the end of the ramp, then 1 m/s.
        let from_start = |t: f64| (ramped.sample(t).position - Vector3::new(0.0, 0.0, 1.0)).norm();
        assert!((from_start(3.0) - 1.0).abs() < 1e-12);
        assert!((from_start(5.0) - 3.0).abs() < 1e-12);
        let end = ramped.sample(20.0);
        assert!((end.position - Vector3::new(3.0, 4.0, 1.0)).norm() < 1e-12);
        assert_eq!(end.velocity, Vector3::zeros());
        // A circle keeps its radius while it ramps, and lands where 1.5 laps do.
        let circle = &all_kinds()[7];
        for i in 0..100 {
            let r = (circle.sample(2.0 + 0.21 * f64::from(i)).position - Vector3::new(0.5, -0.5, 1.5)).norm();
            assert!((r - 1.0).abs() < 1e-12, "radius {r}");
        }
        let (a, b) = (circle.sample(1e6).position, all_kinds()[3].sample(0.0).position);
        let opposite = Vector3::new(0.5, -0.5, 1.5) * 2.0 - b;
        assert!(
            (a - Vector3::new(opposite.x, opposite.y, 1.5)).norm() < 1e-9,
            "{a} vs {opposite}"
        );
    }

    #[test]
    fn an_acceleration_limit_too_low_for_the_path_is_an_error() {
        let mut line = all_kinds()[6].clone();
        if let PathSpec::Line { accel_mps2, .. } = &mut line {
            *accel_mps2 = Some(0.1); // 5 m at 1 m/s needs 0.2 m/s^2
        }
        let err = line.validate().unwrap_err().to_string();
        assert!(err.contains("accel_mps2") && err.contains("0.200"), "{err}");
        if let PathSpec::Line { accel_mps2, .. } = &mut line {
            *accel_mps2 = Some(-1.0);
        }
        assert!(line.validate().unwrap_err().to_string().contains("accel_mps2"));
        // An unbounded path only ramps up: any positive limit will do.
        all_kinds()[8].validate().unwrap();
    }

    #[test]
    fn circle_keeps_radius_and_ends_where_it_started_after_whole_laps() {
        let path = &all_kinds()[3];
        let d = path.duration_s().unwrap();
        let expected = 2.0 + 2.0 * TAU * 1.0 / 0.5;
        assert!((d - expected).abs() < 1e-12, "duration {d} vs {expected}");
        for i in 0..85 {
            let s = path.sample(2.0 + 0.29 * f64::from(i));
            let r = (s.position - Vector3::new(0.5, -0.5, 1.5)).norm();
            assert!((r - 1.0).abs() < 1e-12, "radius {r}");
            assert!(
                (s.velocity.norm() - 0.5).abs() < 1e-12,
                "speed {}",
                s.velocity.norm()
            );
        }
        let start = path.sample(0.0);
        let end = path.sample(d + 5.0);
        assert!((start.position - end.position).norm() < 1e-9);
        assert_eq!(end.velocity, Vector3::zeros());
        // Clockwise: at the start angle 0.4 the velocity points along -tangent.
        let s = path.sample(2.0);
        let tangent = Vector3::new(-0.4f64.sin(), 0.4f64.cos(), 0.0);
        assert!((s.velocity.normalize() + tangent).norm() < 1e-12);
    }

    #[test]
    fn square_swipe_sweeps_lanes_and_takes_lanes_plus_one_sides() {
        let path = &all_kinds()[4];
        // 3 lanes of 2 m plus 2 steps of 1 m = 8 m at 0.1 m/s.
        let d = path.duration_s().unwrap();
        assert!((d - 80.0).abs() < 1e-9, "duration {d}");
        let at = |t: f64| path.sample(t).position;
        assert!(
            (at(20.0) - Vector3::new(1.0, -1.0, 0.0)).norm() < 1e-9,
            "{}",
            at(20.0)
        );
        assert!(
            (at(25.0) - Vector3::new(1.0, -0.5, 0.0)).norm() < 1e-9,
            "{}",
            at(25.0)
        );
        assert!(
            (at(40.0) - Vector3::new(0.0, 0.0, 0.0)).norm() < 1e-9,
            "{}",
            at(40.0)
        );
        assert!(
            (at(80.0) - Vector3::new(1.0, 1.0, 0.0)).norm() < 1e-9,
            "{}",
            at(80.0)
        );
    }

    #[test]
    fn holds_first_point_before_start_and_last_after_end() {
        let path = &all_kinds()[1];
        let before = path.sample(0.5);
        assert_eq!(before.position, Vector3::new(0.0, 0.0, 1.0));
        assert_eq!(before.velocity, Vector3::zeros());
        assert_eq!(path.duration_s(), Some(11.0));
        let after = path.sample(20.0);
        assert!((after.position - Vector3::new(3.0, 4.0, 1.0)).norm() < 1e-12);
        assert!(
            (after.heading_rad - 1.0).abs() < 1e-12,
            "heading {}",
            after.heading_rad
        );
        assert_eq!(after.yaw_rate_rad_s, 0.0);
    }

    #[test]
    fn repeating_waypoints_wrap_to_the_first_point() {
        let path = &all_kinds()[5];
        assert_eq!(path.duration_s(), None);
        let lap = (1.0 + 2f64.sqrt() + 3f64.sqrt()) / 0.3;
        let a = path.sample(0.5 + 0.7);
        let b = path.sample(0.5 + 0.7 + lap);
        assert!(
            (a.position - b.position).norm() < 1e-9,
            "{} vs {}",
            a.position,
            b.position
        );
    }

    #[test]
    fn validation_names_the_offending_field() {
        let field_of = |p: &PathSpec| match p.validate() {
            Err(RobotsError::InvalidParameter { field, .. }) => field,
            other => panic!("expected InvalidParameter, got {other:?}"),
        };
        let mut kinds = all_kinds();
        if let PathSpec::Waypoints { points, .. } = &mut kinds[5] {
            points[1][2] = f64::NAN;
        }
        assert_eq!(field_of(&kinds[5]), "points[1]");
        if let PathSpec::Circle { speed_mps, .. } = &mut kinds[3] {
            *speed_mps = 0.0;
        }
        assert_eq!(field_of(&kinds[3]), "speed_mps");
        if let PathSpec::Line { direction, .. } = &mut kinds[1] {
            *direction = Some([1.0, 0.0, 0.0]);
        }
        assert_eq!(field_of(&kinds[1]), "direction");
        if let PathSpec::SquareSwipe { lanes, .. } = &mut kinds[4] {
            *lanes = 1;
        }
        assert_eq!(field_of(&kinds[4]), "lanes");
    }

    #[test]
    fn parses_from_toml_and_rejects_unknown_fields() {
        let ok: PathSpec =
            toml::from_str("kind = \"circle\"\ncenter = [0.0, 0.0, 1.5]\nradius_m = 1.0\nspeed_mps = 0.5\n")
                .unwrap();
        assert!(matches!(
            ok,
            PathSpec::Circle {
                clockwise: false,
                laps: None,
                ..
            }
        ));
        let swipe: PathSpec = toml::from_str(
            "kind = \"square-swipe\"\ncorner = [0.0, 0.0, 0.0]\nside_m = 2.0\nspeed_mps = 0.1\n",
        )
        .unwrap();
        assert!(matches!(swipe, PathSpec::SquareSwipe { lanes: 3, .. }));
        let bad = toml::from_str::<PathSpec>(
            "kind = \"circle\"\ncenter = [0.0, 0.0, 1.5]\nradius_m = 1.0\nspeed_mps = 0.5\nradius = 2.0\n",
        );
        assert!(bad.is_err(), "unknown field accepted: {bad:?}");
        let round = toml::to_string(&ok).unwrap();
        assert_eq!(toml::from_str::<PathSpec>(&round).unwrap(), ok);
    }
}
