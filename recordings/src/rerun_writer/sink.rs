//! [`FrameSink`] for [`RerunWriter`]: each frame to its entities.

use rerun::components::Colormap;
use rerun::{Arrows3D, ChannelDatatype, ColorModel, GridMap, Points3D, TextLog, components::ImageFormat};

use super::series::{BAND_OFFSET, PER_ESTIMATOR};
use super::{LIVE_FLUSH_TIMEOUT, RerunOutput, RerunWriter, colour, entity, f32v, quat, rr};
use crate::RecordingError;
use crate::frames::{
    CameraRangeFrame, FormationFrame, Frame, LaserScanFrame, LogEvent, LogLevel, MetricsFrame,
    MrlInputsFrame, MrlStepFrame, RobotEstimateFrame, SolvabilitySliceFrame, TruthFrame,
};
use crate::geometry::{
    covariance_ellipse_xy, covariance_ellipsoid, mat3_from_na, rotate, vec3_from_na, yaw_to_quaternion,
};
use crate::sink::FrameSink;
use crate::style;

impl FrameSink for RerunWriter {
    fn write_truth(&mut self, frame: &TruthFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        if !self.truth_views.due(frame.t_ns) {
            match &mut self.last_truth {
                Some(last) => last.clone_from(frame),
                None => self.last_truth = Some(frame.clone()),
            }
            return Ok(());
        }
        let (t, step) = (frame.t_ns, self.step);
        for (rows, p) in self.transforms.iter_mut().zip(&frame.robots) {
            rows.push(
                t,
                step,
                (
                    [p.x_m as f32, p.y_m as f32, 0.0],
                    quat(&yaw_to_quaternion(p.yaw_rad)),
                ),
            );
        }
        if let Some(rows) = self.transforms.get_mut(self.header.robots.len()) {
            rows.push(
                t,
                step,
                (f32v(&frame.uav.position_m), quat(&frame.uav.orientation_xyzw)),
            );
        }
        self.last_truth = Some(frame.clone());
        self.maybe_flush(t)
    }

    fn write_robot_estimate(&mut self, frame: &RobotEstimateFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        let Some(j) = self.header.robots.iter().position(|r| r.id == frame.robot_id) else {
            return Ok(());
        };
        let (t, step) = (frame.t_ns, self.step);
        let n = self.header.robots.len();
        let p = &frame.pose;
        if self.robot_views[j].due(t)
            && let Some(rows) = self.transforms.get_mut(n + 1 + j)
        {
            rows.push(
                t,
                step,
                (
                    [p.x_m as f32, p.y_m as f32, 0.0],
                    quat(&yaw_to_quaternion(p.yaw_rad)),
                ),
            );
        }
        if self.robot_ellipses[j].due(t)
            && let Ok(e) = covariance_ellipse_xy(
                &frame.covariance,
                style::COVARIANCE_SIGMAS,
                style::ROBOT_ELLIPSE_THICKNESS_M,
            )
            && let Some(rows) = self.ellipsoids.get_mut(j)
        {
            rows.push(
                t,
                step,
                (
                    [p.x_m as f32, p.y_m as f32, 0.01],
                    f32v(&e.half_sizes_m),
                    quat(&e.orientation_xyzw),
                ),
            );
        }
        self.maybe_flush(t)
    }

    fn write_laser_scan(&mut self, frame: &LaserScanFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        let mut pts = std::mem::take(&mut self.scratch);
        pts.clear();
        let pose = &frame.world_from_sensor;
        for (i, &r) in frame.ranges_m.iter().enumerate().step_by(self.config.lrf_stride) {
            if r.is_finite() {
                let a = frame.start_angle_rad + frame.angle_step_rad * i as f64;
                let r = f64::from(r);
                let local = [r * a.cos(), r * a.sin(), 0.0];
                let w = rotate(&pose.orientation_xyzw, &local);
                pts.push(f32v(&[
                    w[0] + pose.position_m[0],
                    w[1] + pose.position_m[1],
                    w[2] + pose.position_m[2],
                ]));
            }
        }
        let result = self.at(frame.t_ns).and_then(|rec| {
            let points = Points3D::new(pts.iter().copied())
                .with_colors([colour(style::LRF)])
                .with_radii([0.01]);
            rec.log(entity::lrf(frame.robot_id), &points).map_err(rr)
        });
        self.scratch = pts;
        result
    }

    fn write_camera_range(&mut self, frame: &CameraRangeFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        let s = frame.station_m;
        let target = self.last_truth.as_ref().map(|t| t.uav.position_m);
        let end = crate::geometry::camera_ray_end(&s, frame.range_m, target);
        let in_triad = self.triad.is_some_and(|t| t.robots.contains(&frame.robot_id));
        let (c, radius) = if in_triad {
            (style::RAY_IN_TRIAD, 0.008)
        } else {
            (style::RAY_OTHER, 0.004)
        };
        if let Some(j) = self.header.robots.iter().position(|r| r.id == frame.robot_id) {
            self.rays[j].push(frame.t_ns, self.step, (f32v(&s), f32v(&end), colour(c), radius));
        }
        self.maybe_flush(frame.t_ns)
    }

    fn write_mrl_step(&mut self, frame: &MrlStepFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        self.step = i64::try_from(frame.step).unwrap_or(i64::MAX);
        let scene = self.scene.due(frame.t_ns);
        let points = self.uav_views.due(frame.t_ns);
        let (t, step) = (frame.t_ns, self.step);
        let n = self.header.robots.len();
        for (i, e) in frame.estimators.iter().enumerate() {
            let Some(belief) = &e.belief else { continue };
            if let Some(k) = self.header.estimators.iter().position(|n| *n == e.name) {
                let base = k * PER_ESTIMATOR + BAND_OFFSET;
                for axis in 0..3 {
                    let three_sigma = 3.0 * belief.position_cov[(axis, axis)].sqrt();
                    self.sample(base + axis, t, Some(three_sigma));
                    self.sample(base + 3 + axis, t, Some(-three_sigma));
                }
            }
            if points && let Some(rows) = self.points.get_mut(i) {
                rows.push(t, step, f32v(&vec3_from_na(&belief.position)));
            }
            if scene
                && let Ok(ell) =
                    covariance_ellipsoid(&mat3_from_na(&belief.position_cov), style::COVARIANCE_SIGMAS)
                && let Some(rows) = self.ellipsoids.get_mut(n + i)
            {
                rows.push(
                    t,
                    step,
                    (
                        f32v(&vec3_from_na(&belief.position)),
                        f32v(&ell.half_sizes_m),
                        quat(&ell.orientation_xyzw),
                    ),
                );
            }
        }
        self.maybe_flush(t)?;
        let changed = frame.triad != self.triad;
        self.triad = frame.triad;
        if changed || scene {
            self.log_triad(frame.t_ns)?;
        }
        Ok(())
    }

    /// The input stream is for replays; the viewer has no use for it (checked, not logged).
    fn write_mrl_inputs(&mut self, frame: &MrlInputsFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)
    }

    fn write_metrics(&mut self, frame: &MetricsFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        self.step = i64::try_from(frame.step).unwrap_or(i64::MAX);
        let t = frame.t_ns;
        for e in &frame.estimators {
            let Some(k) = self.header.estimators.iter().position(|n| *n == e.name) else {
                continue;
            };
            let base = k * PER_ESTIMATOR;
            for (axis, v) in e.error_m.iter().enumerate() {
                self.sample(base + axis, t, Some(*v));
            }
            self.sample(base + 3, t, e.nees);
            self.sample(base + 4, t, e.nis);
        }
        let robots_base = self.header.estimators.len() * PER_ESTIMATOR;
        for r in &frame.robots {
            if let Some(j) = self.header.robots.iter().position(|h| h.id == r.robot_id) {
                self.sample(robots_base + j, t, Some(r.error_xy_m[0].hypot(r.error_xy_m[1])));
            }
        }
        let base = robots_base + self.header.robots.len();
        self.sample(base, t, frame.dop);
        self.sample(base + 1, t, frame.sep_m);
        self.sample(base + 2, t, frame.solvability);
        self.sample(base + 3, t, frame.triad_number.map(f64::from));
        // The band is constant: a point per flush period draws it across the plot.
        if self.nees_band_due(t) {
            self.sample_nees_band(t);
        }
        self.maybe_flush(t)
    }

    fn write_formation(&mut self, frame: &FormationFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        let rec = self.at(frame.t_ns)?;
        let c = [frame.center_m[0] as f32, frame.center_m[1] as f32, 0.02];
        rec.log(
            entity::FORMATION_CENTER,
            &Points3D::new([c])
                .with_colors([colour(style::FORMATION)])
                .with_radii([0.04]),
        )
        .map_err(rr)?;
        let (s, co) = frame.heading_rad.sin_cos();
        rec.log(
            entity::FORMATION_HEADING,
            &Arrows3D::from_vectors([[0.3 * co as f32, 0.3 * s as f32, 0.0]])
                .with_origins([c])
                .with_colors([colour(style::FORMATION)]),
        )
        .map_err(rr)
    }

    fn write_solvability(&mut self, frame: &SolvabilitySliceFrame) -> Result<(), RecordingError> {
        self.rec()?;
        frame.validate(&self.header)?;
        let data = grid_image_top_row_first(frame);
        let format =
            ImageFormat::from_color_model([frame.columns, frame.rows], ColorModel::L, ChannelDatatype::U8);
        let grid = GridMap::new(data, format, frame.cell_size_m as f32)
            .with_translation([
                frame.origin_m[0] as f32,
                frame.origin_m[1] as f32,
                frame.z_m as f32,
            ])
            .with_colormap(Colormap::Viridis)
            .with_opacity(0.6);
        self.at(frame.t_ns)?.log(entity::SOLVABILITY, &grid).map_err(rr)
    }

    fn write_event(&mut self, event: &LogEvent) -> Result<(), RecordingError> {
        self.rec()?;
        event.validate(&self.header)?;
        let level = match event.level {
            LogLevel::Debug => "DEBUG",
            LogLevel::Info => "INFO",
            LogLevel::Warning => "WARN",
            LogLevel::Error => "ERROR",
        };
        let text = if event.source.is_empty() {
            event.text.clone()
        } else {
            format!("[{}] {}", event.source, event.text)
        };
        self.at(event.t_ns)?
            .log(entity::EVENTS, &TextLog::new(text).with_level(level))
            .map_err(rr)
    }

    fn finish(&mut self) -> Result<(), RecordingError> {
        if self.rec.is_none() {
            return Ok(());
        }
        if let Some(t_ns) = self.last_metrics_ns.filter(|t| Some(*t) != self.nees_band_at_ns) {
            self.sample_nees_band(t_ns);
        }
        let flushed = self.flush_series();
        let Some(rec) = self.rec.take() else {
            return flushed;
        };
        // A file flush waits as long as it takes; a viewer that went away must not hang the
        // simulator, so live outputs get a bounded flush.
        match self.config.output {
            RerunOutput::File(_) => rec.flush_blocking().map_err(rr)?,
            _ => rec.flush_with_timeout(LIVE_FLUSH_TIMEOUT).map_err(rr)?,
        }
        rec.finalize_deferred_sinks();
        drop(rec);
        flushed
    }
}

/// The slice as `GridMap` image bytes (solvability 0-1 as 0-255). The slice's rows run from its
/// origin (lowest y) upwards, as in `foxglove.Grid` and ROS maps; a Rerun image buffer is read
/// top row first, with the translation at its lower-left corner, so the rows go in reverse
/// (as Rerun's own ROS `OccupancyGrid` importer does).
fn grid_image_top_row_first(frame: &SolvabilitySliceFrame) -> Vec<u8> {
    let columns = frame.columns as usize;
    if columns == 0 {
        return Vec::new();
    }
    frame
        .values
        .chunks(columns)
        .rev()
        .flatten()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod grid_tests {
    use super::*;

    #[test]
    fn grid_image_puts_the_slice_highest_row_first() {
        // 3 columns, 2 rows: row 0 (lowest y) all 0, row 1 (highest y) 1, 0.5, 0.
        let frame = SolvabilitySliceFrame {
            t_ns: 0,
            z_m: 1.0,
            origin_m: [-1.0, -1.0],
            cell_size_m: 0.5,
            columns: 3,
            rows: 2,
            values: vec![0.0, 0.0, 0.0, 1.0, 0.5, 0.0],
        };
        assert_eq!(grid_image_top_row_first(&frame), vec![255, 128, 0, 0, 0, 0]);
    }
}
