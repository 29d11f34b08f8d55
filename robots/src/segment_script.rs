//! A scripted reference for the UMB runs (Sec. 4.1): [`UmbSegment`]s driven one after the other
//! with trapezoidal speed profiles (0.1 m/s, 0.2 m/s²; 0.5 rad/s, 1 rad/s²), slow enough that
//! wheel slip at the starts and stops stays negligible, as a careful experimenter would drive a
//! real UMBmark.

use nalgebra::Vector3;

use crate::{PathSample, UmbSegment};

/// Cruise speed of a translation (m/s).
const SPEED_MPS: f64 = 0.1;
/// Acceleration and deceleration of a translation (m/s²).
const ACCEL_MPS2: f64 = 0.2;
/// Turn rate of a rotation (rad/s).
const TURN_RATE_RAD_S: f64 = 0.5;
/// Angular acceleration and deceleration of a rotation (rad/s²).
const TURN_ACCEL_RAD_S2: f64 = 1.0;
/// A trapezoidal move of length `distance` at `speed` with `accel`: (duration,
/// covered fraction at `t`, rate at `t`).
fn trapezoid(distance: f64, speed: f64, accel: f64, t: f64) -> (f64, f64, f64) {
    let d = distance.abs();
    let sign = distance.signum();
    if d == 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let (t_acc, v_peak) = if d >= speed * speed / accel {
        (speed / accel, speed)
    } else {
        let v = (d * accel).sqrt();
        (v / accel, v)
    };
    let t_cruise = (d - v_peak * t_acc) / v_peak;
    let duration = 2.0 * t_acc + t_cruise;
    let t = t.clamp(0.0, duration);
    let (s, v) = if t < t_acc {
        (0.5 * accel * t * t, accel * t)
    } else if t < t_acc + t_cruise {
        (0.5 * v_peak * t_acc + v_peak * (t - t_acc), v_peak)
    } else {
        let r = duration - t;
        (d - 0.5 * accel * r * r, accel * r)
    };
    (duration, sign * s, sign * v)
}

/// A scripted reference: UMB segments as a function of time, from a start pose.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentScript {
    segments: Vec<UmbSegment>,
    start: Vector3<f64>,
}

impl SegmentScript {
    /// The script of `segments` from `start` (`[x, y, psi]`).
    pub fn new(segments: Vec<UmbSegment>, start: Vector3<f64>) -> Self {
        Self { segments, start }
    }

    fn profile(segment: &UmbSegment, t: f64) -> (f64, f64, f64) {
        match *segment {
            UmbSegment::Translate { distance_m, .. } => trapezoid(distance_m, SPEED_MPS, ACCEL_MPS2, t),
            UmbSegment::Rotate { angle_rad } => trapezoid(angle_rad, TURN_RATE_RAD_S, TURN_ACCEL_RAD_S2, t),
        }
    }

    /// Total duration of the script (s).
    pub fn duration_s(&self) -> f64 {
        self.segments.iter().map(|s| Self::profile(s, 0.0).0).sum()
    }

    /// The reference at `t_s` after the start.
    pub fn sample(&self, t_s: f64) -> PathSample {
        let mut pose = self.start;
        let mut t = t_s.max(0.0);
        for segment in &self.segments {
            let (duration, covered, rate) = Self::profile(segment, t);
            let last = t < duration;
            let covered = if last {
                covered
            } else {
                Self::profile(segment, duration).1
            };
            let rate = if last { rate } else { 0.0 };
            let mut velocity = Vector3::zeros();
            let mut yaw_rate = 0.0;
            match *segment {
                UmbSegment::Translate { direction_rad, .. } => {
                    let (s, c) = (pose.z + direction_rad).sin_cos();
                    pose.x += c * covered;
                    pose.y += s * covered;
                    velocity = Vector3::new(c * rate, s * rate, 0.0);
                }
                UmbSegment::Rotate { .. } => {
                    pose.z += covered;
                    yaw_rate = rate;
                }
            }
            if last {
                return PathSample {
                    position: Vector3::new(pose.x, pose.y, 0.0),
                    velocity,
                    heading_rad: pose.z,
                    yaw_rate_rad_s: yaw_rate,
                    acceleration: Vector3::zeros(),
                };
            }
            t -= duration;
        }
        PathSample {
            position: Vector3::new(pose.x, pose.y, 0.0),
            velocity: Vector3::zeros(),
            heading_rad: pose.z,
            yaw_rate_rad_s: 0.0,
            acceleration: Vector3::zeros(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_covers_the_distance_with_bounded_rate() {
        let (duration, _, _) = trapezoid(2.0, 0.1, 0.2, 0.0);
        assert!((duration - 20.5).abs() < 1e-12, "duration {duration}");
        let (_, end, v_end) = trapezoid(2.0, 0.1, 0.2, duration);
        assert!((end - 2.0).abs() < 1e-12 && v_end.abs() < 1e-12);
        let (_, mid, v_mid) = trapezoid(2.0, 0.1, 0.2, 10.0);
        assert!((mid - (0.025 + 0.1 * 9.5)).abs() < 1e-12 && (v_mid - 0.1).abs() < 1e-12);
    }
}
