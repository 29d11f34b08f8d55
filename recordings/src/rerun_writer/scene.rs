//! The static scene (coordinates, walls, floor patches, bodies, styles) and the triad's line.

use rerun::components::FillMode;
use rerun::{
    Arrows3D, Boxes3D, Cylinders3D, Ellipsoids3D, LineStrips3D, Points3D, SeriesLines, ViewCoordinates,
};

use super::series::AXES;
use super::{RerunWriter, colour, entity, f32v, quat, rr};
use crate::RecordingError;
use crate::geometry::{wall_box, yaw_to_quaternion};
use crate::style;

impl RerunWriter {
    pub(super) fn log_static_scene(&mut self) -> Result<(), RecordingError> {
        let rec = self.rec()?;
        rec.log_static(entity::WORLD, &ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(rr)?;
        if !self.header.walls.is_empty() {
            let (mut centers, mut halves, mut quats) = (vec![], vec![], vec![]);
            for w in &self.header.walls {
                let (c, h, yaw) = wall_box(w);
                centers.push(f32v(&c));
                halves.push(f32v(&h));
                quats.push(quat(&yaw_to_quaternion(yaw)));
            }
            let boxes = Boxes3D::from_centers_and_half_sizes(centers, halves)
                .with_quaternions(quats)
                .with_colors([colour(style::WALL)])
                .with_fill_mode(FillMode::Solid);
            rec.log_static(entity::WALLS, &boxes).map_err(rr)?;
        }
        if !self.header.floor_patches.is_empty() {
            let centers: Vec<[f32; 3]> = self
                .header
                .floor_patches
                .iter()
                .map(|p| {
                    f32v(&[
                        0.5 * (p.min_m[0] + p.max_m[0]),
                        0.5 * (p.min_m[1] + p.max_m[1]),
                        0.001,
                    ])
                })
                .collect();
            let halves: Vec<[f32; 3]> = self
                .header
                .floor_patches
                .iter()
                .map(|p| {
                    f32v(&[
                        0.5 * (p.max_m[0] - p.min_m[0]),
                        0.5 * (p.max_m[1] - p.min_m[1]),
                        0.001,
                    ])
                })
                .collect();
            let labels: Vec<String> = self
                .header
                .floor_patches
                .iter()
                .map(|p| format!("mu {}", p.mu))
                .collect();
            let boxes = Boxes3D::from_centers_and_half_sizes(centers, halves)
                .with_colors([colour(style::FLOOR_PATCH)])
                .with_fill_mode(FillMode::Solid)
                .with_labels(labels);
            rec.log_static(entity::FLOOR_PATCHES, &boxes).map_err(rr)?;
        }
        for r in &self.header.robots {
            for (path, c) in [
                (entity::robot_truth(r.id), style::TRUTH),
                (entity::robot_estimate(r.id), style::ROBOT_ESTIMATE),
            ] {
                let body = Cylinders3D::from_lengths_and_radii([r.height_m as f32], [r.radius_m as f32])
                    .with_centers([[0.0, 0.0, 0.5 * r.height_m as f32]])
                    .with_colors([colour(c)]);
                rec.log_static(format!("{path}/body"), &body).map_err(rr)?;
                let heading = Arrows3D::from_vectors([[r.radius_m as f32, 0.0, 0.0]])
                    .with_origins([[0.0, 0.0, r.height_m as f32 + 0.01]])
                    .with_colors([colour(style::LRF)]);
                rec.log_static(format!("{path}/heading"), &heading).map_err(rr)?;
            }
        }
        let arm = self.header.uav_arm_length_m as f32;
        let s = std::f32::consts::FRAC_1_SQRT_2 * arm;
        let arms = LineStrips3D::new([[[-s, -s, 0.0], [s, s, 0.0]], [[-s, s, 0.0], [s, -s, 0.0]]])
            .with_colors([colour(style::TRUTH)])
            .with_radii([0.01]);
        rec.log_static(format!("{}/body", entity::UAV_TRUTH), &arms)
            .map_err(rr)?;
        let rotors = Points3D::new([[s, s, 0.02], [-s, s, 0.02], [-s, -s, 0.02], [s, -s, 0.02]])
            .with_radii([0.3 * arm])
            .with_colors([colour([80, 80, 80, 160])]);
        rec.log_static(format!("{}/rotors", entity::UAV_TRUTH), &rotors)
            .map_err(rr)?;
        // Styles of the entities sent as columns (positions only).
        let triad = LineStrips3D::update_fields()
            .with_colors([colour(style::TRIAD)])
            .with_radii([0.01]);
        rec.log_static(entity::TRIAD, &triad).map_err(rr)?;
        for r in &self.header.robots {
            let style = Ellipsoids3D::update_fields().with_colors([colour(style::ROBOT_ESTIMATE)]);
            rec.log_static(entity::robot_covariance(r.id), &style)
                .map_err(rr)?;
        }
        let band = colour(style::BAND);
        for side in ["upper", "lower"] {
            let name = format!("χ² 95 % {side}");
            let line = SeriesLines::new()
                .with_colors([band])
                .with_names([name])
                .with_widths([1.0]);
            rec.log_static(entity::nees_band(side), &line).map_err(rr)?;
        }
        for (i, name) in self.header.estimators.iter().enumerate() {
            for axis in AXES {
                let error = SeriesLines::new()
                    .with_colors([colour(style::estimator_colour(i))])
                    .with_names([format!("{name} {axis} error")]);
                rec.log_static(entity::error(name, axis), &error).map_err(rr)?;
                for (side, sign) in [("upper", "+"), ("lower", "−")] {
                    let line = SeriesLines::new()
                        .with_colors([band])
                        .with_names([format!("{sign}3σ")])
                        .with_widths([1.0]);
                    rec.log_static(entity::three_sigma(name, axis, side), &line)
                        .map_err(rr)?;
                }
            }
            let c = colour(style::estimator_colour(i));
            let nees = SeriesLines::new().with_colors([c]).with_names([name.clone()]);
            rec.log_static(entity::nees(name), &nees).map_err(rr)?;
            let points = Points3D::update_fields().with_colors([c]).with_radii([0.03]);
            rec.log_static(entity::uav_estimate(name), &points).map_err(rr)?;
            let ellipsoid = Ellipsoids3D::update_fields().with_colors([c]);
            rec.log_static(entity::uav_covariance(name), &ellipsoid)
                .map_err(rr)?;
        }
        Ok(())
    }

    pub(super) fn log_triad(&mut self, t_ns: i64) -> Result<(), RecordingError> {
        match (&self.triad, &self.last_truth) {
            (Some(triad), Some(truth)) => {
                let mut pts: Vec<[f32; 3]> = triad
                    .robots
                    .iter()
                    .filter_map(|id| self.header.robots.iter().position(|r| r.id == *id))
                    .map(|i| [truth.robots[i].x_m as f32, truth.robots[i].y_m as f32, 0.02])
                    .collect();
                if let Some(first) = pts.first().copied() {
                    pts.push(first);
                }
                let [a, b, c] = triad.robots;
                let label = format!("f_{a}{b}{c} (#{})", triad.number);
                self.triad_rows.push(t_ns, self.step, (pts, label));
                Ok(())
            }
            _ => {
                // Rare (no triad): send what is buffered first so the clear comes after it.
                self.flush_series()?;
                self.at(t_ns)?
                    .log(entity::TRIAD, &LineStrips3D::clear_fields())
                    .map_err(rr)
            }
        }
    }
}
