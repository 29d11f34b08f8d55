//! The run's quality numbers and its other states: metrics against the truth, the formation,
//! solvability slices and events.

use super::check::{Checker, finite};
use super::{Frame, RunHeader, Vec3};
use crate::RecordingError;

/// Errors of one MRL estimator against the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorMetrics {
    /// Estimator name.
    pub name: String,
    /// `estimate - truth` per axis, m.
    pub error_m: Vec3,
    /// NEES, if defined.
    pub nees: Option<f64>,
    /// NIS of this step's update, if any.
    pub nis: Option<f64>,
}

/// Errors of one robot's own pose estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotMetrics {
    /// 1-based robot id.
    pub robot_id: u32,
    /// `estimate - truth` in x and y, m.
    pub error_xy_m: [f64; 2],
    /// `estimate - truth` of the heading, wrapped to (-π, π], rad.
    pub error_yaw_rad: f64,
}

/// Quality numbers at one instant (usually every MRL step).
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsFrame {
    /// Simulated time, ns.
    pub t_ns: i64,
    /// MRL step counter.
    pub step: u64,
    /// Per estimator, in the order of [`RunHeader::estimators`].
    pub estimators: Vec<EstimatorMetrics>,
    /// Per robot.
    pub robots: Vec<RobotMetrics>,
    /// Dilution of precision of the chosen triad at the estimate (Eq. 6.8).
    pub dop: Option<f64>,
    /// Spherical error probable of `Q_t` (Eq. 6.9), m.
    pub sep_m: Option<f64>,
    /// Solvability of the chosen triad at the estimate (Ch. 7), in [0, 1].
    pub solvability: Option<f64>,
    /// Table 9.1 number of the chosen triad.
    pub triad_number: Option<u32>,
}

/// The formation controller's state (Ch. 8.2, Eq. 8.3-8.12).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FormationFrame {
    /// Simulated time, ns.
    pub t_ns: i64,
    /// Formation centre `C`, world x-y, m.
    pub center_m: [f64; 2],
    /// Formation heading `ψ_C`, rad.
    pub heading_rad: f64,
    /// Command `u_C = [ẋ_C (m/s), ẏ_C (m/s), ψ̇_C (rad/s)]`.
    pub u_c: Vec3,
    /// Solvability at the quadrotor estimate, if evaluated.
    pub solvability: Option<f64>,
}

/// A horizontal slice of a solvability map at the quadrotor's height (Ch. 7).
#[derive(Debug, Clone, PartialEq)]
pub struct SolvabilitySliceFrame {
    /// Simulated time, ns.
    pub t_ns: i64,
    /// Height of the slice, m.
    pub z_m: f64,
    /// World x-y of the corner of cell (0, 0) nearest the origin, m.
    pub origin_m: [f64; 2],
    /// Side of a square cell, m.
    pub cell_size_m: f64,
    /// Number of cells along x.
    pub columns: u32,
    /// Number of cells along y.
    pub rows: u32,
    /// `rows * columns` values in [0, 1], row-major: `values[row * columns + col]` is the cell
    /// at `origin + (col, row) * cell_size`.
    pub values: Vec<f32>,
}

/// Severity of a [`LogEvent`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogLevel {
    /// Debug detail.
    Debug,
    /// Normal event (triad switch, estimator reset).
    Info,
    /// Something degraded (lost fix, gated measurement).
    Warning,
    /// Something failed.
    Error,
}

/// A discrete event of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEvent {
    /// Simulated time, ns.
    pub t_ns: i64,
    /// Severity.
    pub level: LogLevel,
    /// Which part of the simulator reported it ("mrl", "robot_2", "formation").
    pub source: String,
    /// The message.
    pub text: String,
}

impl Frame for MetricsFrame {
    const NAME: &'static str = "MetricsFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        for e in &self.estimators {
            if !header.estimators.contains(&e.name) {
                return Err(c.invalid(format!("estimator {:?} is not in the header", e.name)));
            }
            let bad = |v: Option<f64>| v.is_some_and(|v| !v.is_finite());
            if !finite(&e.error_m) || bad(e.nees) || bad(e.nis) {
                c.all(&format!("{}.error_m", e.name), &e.error_m)?;
                c.opt(&format!("{}.nees", e.name), e.nees)?;
                c.opt(&format!("{}.nis", e.name), e.nis)?;
            }
        }
        for r in &self.robots {
            c.robot(header, r.robot_id)?;
            let errors = [r.error_xy_m[0], r.error_xy_m[1], r.error_yaw_rad];
            if !finite(&errors) {
                c.all(&format!("robot_{}.errors", r.robot_id), &errors)?;
            }
        }
        c.opt("dop", self.dop)?;
        c.opt("sep_m", self.sep_m)?;
        c.opt("solvability", self.solvability)
    }
}

impl Frame for FormationFrame {
    const NAME: &'static str = "FormationFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, _header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        c.all("center_m", &self.center_m)?;
        c.f("heading_rad", self.heading_rad)?;
        c.all("u_c", &self.u_c)?;
        c.opt("solvability", self.solvability)
    }
}

impl Frame for SolvabilitySliceFrame {
    const NAME: &'static str = "SolvabilitySliceFrame";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, _header: &RunHeader) -> Result<(), RecordingError> {
        let c = Checker::new(Self::NAME, self.t_ns)?;
        c.all(
            "geometry",
            &[self.z_m, self.origin_m[0], self.origin_m[1], self.cell_size_m],
        )?;
        if self.cell_size_m <= 0.0 {
            return Err(c.invalid(format!("cell_size_m = {} must be positive", self.cell_size_m)));
        }
        let n = self.columns as usize * self.rows as usize;
        if n == 0 || self.values.len() != n {
            return Err(c.invalid(format!(
                "{} values for {} x {} cells",
                self.values.len(),
                self.columns,
                self.rows
            )));
        }
        if let Some(i) = self.values.iter().position(|v| !v.is_finite()) {
            return Err(c.invalid(format!("values[{i}] = {} is not finite", self.values[i])));
        }
        Ok(())
    }
}

impl Frame for LogEvent {
    const NAME: &'static str = "LogEvent";
    fn t_ns(&self) -> i64 {
        self.t_ns
    }
    fn validate(&self, _header: &RunHeader) -> Result<(), RecordingError> {
        Checker::new(Self::NAME, self.t_ns).map(|_| ())
    }
}
