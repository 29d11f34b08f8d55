//! The time series under `metrics/` and the temporal rows of the 3D entities, buffered and
//! sent as columns.

use rerun::{Ellipsoids3D, LineStrips3D, Points3D, Quaternion, Scalars, Transform3D};

use super::{RerunWriter, SERIES_FLUSH_S, entity, rr};
use crate::RecordingError;
use crate::frames::RunHeader;
#[cfg(doc)]
use crate::sink::FrameSink;

/// The temporal rows of one entity with one instance per row, buffered and sent as columns
/// (a row costs Rerun's SDK and batcher about 15 us; a column of many rows costs about as much
/// as one row). Their colours and radii are static, logged once.
#[derive(Debug, Clone)]
pub(super) struct Rows<T> {
    pub(super) path: String,
    pub(super) t_ns: Vec<i64>,
    pub(super) step: Vec<i64>,
    pub(super) data: Vec<T>,
}

impl<T> Rows<T> {
    pub(super) fn new(path: String) -> Self {
        Self {
            path,
            t_ns: Vec::new(),
            step: Vec::new(),
            data: Vec::new(),
        }
    }

    pub(super) fn push(&mut self, t_ns: i64, step: i64, value: T) {
        self.t_ns.push(t_ns);
        self.step.push(step);
        self.data.push(value);
    }

    /// The two time columns of the buffered rows (and empties them).
    pub(super) fn times(&mut self) -> [rerun::TimeColumn; 2] {
        [
            rerun::TimeColumn::new_duration_nanos("sim_time", self.t_ns.drain(..)),
            rerun::TimeColumn::new_sequence("step", self.step.drain(..)),
        ]
    }
}

/// One time series under `metrics/`, buffered until it is sent as columns.
#[derive(Debug, Clone, Default)]
pub(super) struct Series {
    pub(super) path: String,
    pub(super) t_ns: Vec<i64>,
    pub(super) step: Vec<i64>,
    pub(super) value: Vec<f64>,
}

/// Indices into [`RerunWriter::series`]: per estimator error x, y, z, NEES, NIS, the upper
/// ±3σ band on x, y, z and the lower one; per robot the position error; then DOP, SEP,
/// solvability, triad, and the NEES band's lower and upper edge.
pub(super) const PER_ESTIMATOR: usize = 11;
/// Offset of the upper ±3σ band on x within an estimator's series (then y, z, then lower x, y, z).
pub(super) const BAND_OFFSET: usize = 5;
pub(super) const AXES: [&str; 3] = ["x", "y", "z"];

/// The two-sided 95 % interval of a χ² with 3 degrees of freedom, the NEES of a consistent
/// estimator's 3D position at one step (Bar-Shalom's single-run test; statrs' inverse CDF).
pub(super) fn nees_band_95() -> [f64; 2] {
    use statrs::distribution::{ChiSquared, ContinuousCDF};
    ChiSquared::new(3.0).map_or([f64::NAN; 2], |chi2| {
        [chi2.inverse_cdf(0.025), chi2.inverse_cdf(0.975)]
    })
}

pub(super) fn series_paths(header: &RunHeader) -> Vec<Series> {
    let mut paths = Vec::new();
    for name in &header.estimators {
        for axis in AXES {
            paths.push(entity::error(name, axis));
        }
        paths.push(entity::nees(name));
        paths.push(entity::nis(name));
        for side in ["upper", "lower"] {
            for axis in AXES {
                paths.push(entity::three_sigma(name, axis, side));
            }
        }
    }
    for r in &header.robots {
        paths.push(entity::robot_error(r.id));
    }
    for p in [
        entity::DOP,
        entity::SEP,
        entity::SOLVABILITY_VALUE,
        entity::TRIAD_NUMBER,
    ] {
        paths.push(p.to_string());
    }
    paths.push(entity::nees_band("lower"));
    paths.push(entity::nees_band("upper"));
    paths
        .into_iter()
        .map(|path| Series {
            path,
            ..Series::default()
        })
        .collect()
}

impl RerunWriter {
    /// Samples the NEES band's two edges at `t_ns`.
    pub(super) fn sample_nees_band(&mut self, t_ns: i64) {
        let base = self.header.estimators.len() * PER_ESTIMATOR + self.header.robots.len() + 4;
        let [lower, upper] = nees_band_95();
        self.sample(base, t_ns, Some(lower));
        self.sample(base + 1, t_ns, Some(upper));
    }

    /// True at the first metrics frame and at the first one of each flush period (and the
    /// [`FrameSink::finish`] adds the last), so the NEES band spans the run.
    pub(super) fn nees_band_due(&mut self, t_ns: i64) -> bool {
        let due = self
            .nees_band_at_ns
            .is_none_or(|at| t_ns < at || t_ns - at >= (SERIES_FLUSH_S * robots::NS_PER_S as f64) as i64);
        if due {
            self.nees_band_at_ns = Some(t_ns);
        }
        self.last_metrics_ns = Some(t_ns);
        due
    }

    /// Buffers one sample of series `index` (non-finite and missing values are skipped).
    pub(super) fn sample(&mut self, index: usize, t_ns: i64, value: Option<f64>) {
        if let (Some(v), Some(series)) = (value.filter(|v| v.is_finite()), self.series.get_mut(index)) {
            series.t_ns.push(t_ns);
            series.step.push(self.step);
            series.value.push(v);
        }
    }

    /// Sends the buffered rows and samples when [`SERIES_FLUSH_S`] of simulated time passed
    /// since the last time (or time went back).
    pub(super) fn maybe_flush(&mut self, t_ns: i64) -> Result<(), RecordingError> {
        if t_ns < self.series_flushed_ns
            || t_ns - self.series_flushed_ns >= (SERIES_FLUSH_S * robots::NS_PER_S as f64) as i64
        {
            self.series_flushed_ns = t_ns;
            self.flush_series()?;
        }
        Ok(())
    }

    /// Sends every buffered row and sample as columns (one chunk per entity).
    pub(super) fn flush_series(&mut self) -> Result<(), RecordingError> {
        let rec = self.rec.as_ref().ok_or(RecordingError::Finished)?;
        for rows in &mut self.transforms {
            if rows.data.is_empty() {
                continue;
            }
            let times = rows.times();
            let (translations, rotations): (Vec<[f32; 3]>, Vec<Quaternion>) = rows.data.drain(..).unzip();
            let columns = Transform3D::update_fields()
                .with_many_translation(translations)
                .with_many_quaternion(rotations)
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(rows.path.as_str(), times, columns).map_err(rr)?;
        }
        for rows in &mut self.ellipsoids {
            if rows.data.is_empty() {
                continue;
            }
            let times = rows.times();
            let (mut centres, mut halves, mut quats) = (vec![], vec![], vec![]);
            for (c, h, q) in rows.data.drain(..) {
                centres.push(c);
                halves.push(h);
                quats.push(q);
            }
            let columns = Ellipsoids3D::update_fields()
                .with_centers(centres)
                .with_half_sizes(halves)
                .with_quaternions(quats)
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(rows.path.as_str(), times, columns).map_err(rr)?;
        }
        for rows in &mut self.points {
            if rows.data.is_empty() {
                continue;
            }
            let times = rows.times();
            let columns = Points3D::update_fields()
                .with_positions(rows.data.drain(..))
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(rows.path.as_str(), times, columns).map_err(rr)?;
        }
        for rows in &mut self.rays {
            if rows.data.is_empty() {
                continue;
            }
            let times = rows.times();
            let (mut strips, mut colours, mut radii) = (vec![], vec![], vec![]);
            for (a, b, c, r) in rows.data.drain(..) {
                strips.push([a, b]);
                colours.push(c);
                radii.push(r);
            }
            let columns = LineStrips3D::update_fields()
                .with_strips(strips)
                .with_colors(colours)
                .with_radii(radii)
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(rows.path.as_str(), times, columns).map_err(rr)?;
        }
        if !self.triad_rows.data.is_empty() {
            let rows = &mut self.triad_rows;
            let times = rows.times();
            let (strips, labels): (Vec<Vec<[f32; 3]>>, Vec<String>) = rows.data.drain(..).unzip();
            let columns = LineStrips3D::update_fields()
                .with_strips(strips)
                .with_labels(labels)
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(rows.path.as_str(), times, columns).map_err(rr)?;
        }
        for series in &mut self.series {
            if series.value.is_empty() {
                continue;
            }
            let times = [
                rerun::TimeColumn::new_duration_nanos("sim_time", series.t_ns.drain(..)),
                rerun::TimeColumn::new_sequence("step", series.step.drain(..)),
            ];
            let columns = Scalars::new(series.value.drain(..))
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(series.path.as_str(), times, columns)
                .map_err(rr)?;
        }
        Ok(())
    }
}
