//! `plots/*.png`: the main metrics (each estimator's `rmse_m.xyz`, `tracked_fraction` and
//! `nees_mean`) against each numeric axis, the mean with its 95 % interval as error bars
//! and the runs' values as faint points, one series per combination of the other axes'
//! values; without axes, each main metric per seed.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::aggregate::Stats;
use super::error::CollectError;
use super::flatten::LeafValue;
use super::plan::{AxisType, SweepPlan, display_json};

/// The folder of the plots inside a sweep folder.
pub const PLOTS_DIR: &str = "plots";

/// At most this many faint points per plot: each grid point keeps the values of its first
/// `max(1, FAINT_POINTS_PER_PLOT / points)` ok runs in seed order, so that memory does not
/// grow with the run count.
pub const FAINT_POINTS_PER_PLOT: u64 = 20_000;

/// Series named in a legend; further series are drawn without a label.
const LEGEND_ENTRIES: usize = 30;

/// Plot size, pixels.
const SIZE_PX: (u32, u32) = (960, 640);

/// Width of the legend column right of a plot with several series: room for the longest
/// label at about 6 pixels a character, within these bounds (pixels).
const LEGEND_WIDTH_PX: (u32, u32) = (200, 760);

/// Whether `key` is a main metric: `estimators.<name>.rmse_m.xyz`, `.tracked_fraction` or
/// `.nees_mean`.
pub fn is_main_metric(key: &str) -> bool {
    let Some(rest) = key.strip_prefix("estimators.") else {
        return false;
    };
    ["rmse_m.xyz", "tracked_fraction", "nees_mean"].iter().any(|m| {
        rest.strip_suffix(m)
            .and_then(|name| name.strip_suffix('.'))
            .is_some_and(|name| !name.is_empty() && !name.contains('.'))
    })
}

/// One main metric at one grid point.
#[derive(Debug, Clone, Default)]
struct PointData {
    mean: Option<f64>,
    ci95: Option<(f64, f64)>,
    /// (seed index, value) of the first ok runs with a value.
    faint: Vec<(u32, f32)>,
}

/// What the plots need, gathered point by point.
#[derive(Debug, Clone)]
pub struct PlotData {
    /// (metric index among the summary columns, key) of the main metrics.
    metrics: Vec<(usize, String)>,
    /// Per summary column, its slot in `metrics`.
    slot_of_metric: Vec<Option<usize>>,
    faint_per_point: usize,
    /// `[slot][point]`.
    data: Vec<Vec<PointData>>,
}

impl PlotData {
    /// Collects the main metrics among `metric_keys` (the summary columns in order).
    pub fn new(plan: &SweepPlan, metric_keys: &[&str]) -> Self {
        let metrics: Vec<(usize, String)> = metric_keys
            .iter()
            .enumerate()
            .filter(|(_, k)| is_main_metric(k))
            .map(|(i, k)| (i, (*k).to_string()))
            .collect();
        let mut slot_of_metric = vec![None; metric_keys.len()];
        for (slot, (i, _)) in metrics.iter().enumerate() {
            slot_of_metric[*i] = Some(slot);
        }
        let faint_per_point = (FAINT_POINTS_PER_PLOT / plan.points().max(1)).max(1) as usize;
        Self {
            data: vec![Vec::new(); metrics.len()],
            metrics,
            slot_of_metric,
            faint_per_point,
        }
    }

    fn at(&mut self, slot: usize, point: u64) -> &mut PointData {
        let points = &mut self.data[slot];
        let p = point as usize;
        if points.len() <= p {
            points.resize_with(p + 1, PointData::default);
        }
        &mut points[p]
    }

    /// Records an ok run's values (one per summary column).
    pub fn observe_run(&mut self, point: u64, seed_index: u32, values: &[LeafValue]) {
        for slot in 0..self.metrics.len() {
            let Some(value) = values.get(self.metrics[slot].0).and_then(|v| v.as_f64()) else {
                continue;
            };
            let cap = self.faint_per_point;
            let at = self.at(slot, point);
            if at.faint.len() < cap {
                at.faint.push((seed_index, value as f32));
            }
        }
    }

    /// Records a point's statistics of summary column `metric`.
    pub fn observe_stats(&mut self, point: u64, metric: usize, stats: &Stats) {
        if let Some(Some(slot)) = self.slot_of_metric.get(metric).copied() {
            let at = self.at(slot, point);
            at.mean = stats.mean;
            at.ci95 = stats.ci95;
        }
    }
}

/// A file name from a key: characters other than ASCII letters, digits, `-` and `_` become
/// `_`.
pub fn sanitize(key: &str) -> String {
    key.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Registers the shipped font once ([`crate::figures::register_font`]).
fn register_font(path: &Path) -> Result<(), CollectError> {
    if crate::figures::register_font() {
        Ok(())
    } else {
        Err(CollectError::Plot {
            path: path.to_path_buf(),
            reason: "cannot load the shipped font".to_string(),
        })
    }
}

/// Draws every plot into `dir/plots`, returning the files written (plots of a metric with
/// no finite value are not drawn).
pub fn draw_plots(dir: &Path, plan: &SweepPlan, data: &PlotData) -> Result<Vec<PathBuf>, CollectError> {
    let plots_dir = dir.join(PLOTS_DIR);
    if data.metrics.is_empty() {
        return Ok(Vec::new());
    }
    std::fs::create_dir_all(&plots_dir).map_err(CollectError::io(&plots_dir))?;
    register_font(&plots_dir)?;
    let mut written = Vec::new();
    let numeric_axes: Vec<usize> = (0..plan.axes.len())
        .filter(|&a| AxisType::of(&plan.axes[a]).is_numeric())
        .collect();
    for (slot, (_, metric)) in data.metrics.iter().enumerate() {
        let points = &data.data[slot];
        if plan.axes.is_empty() {
            let path = plots_dir.join(format!("seed__{}.png", sanitize(metric)));
            if draw_per_seed(&path, plan, metric, points).map_err(|reason| plot_failed(&path, reason))? {
                written.push(path);
            }
        }
        for &axis in &numeric_axes {
            let path = plots_dir.join(format!(
                "{}__{}.png",
                sanitize(&plan.axes[axis].key),
                sanitize(metric)
            ));
            if draw_against_axis(&path, plan, axis, metric, points)
                .map_err(|reason| plot_failed(&path, reason))?
            {
                written.push(path);
            }
        }
    }
    Ok(written)
}

fn plot_failed(path: &Path, reason: String) -> CollectError {
    CollectError::Plot {
        path: path.to_path_buf(),
        reason,
    }
}

/// One series of a plot against an axis: the points with the same values of the other axes.
struct Series {
    label: String,
    /// (x, point data), sorted by x.
    points: Vec<(f64, PointData)>,
}

/// The series of `axis` in point order of their first point.
fn series_against(plan: &SweepPlan, axis: usize, points: &[PointData]) -> Vec<Series> {
    let mut series: Vec<(Vec<usize>, Series)> = Vec::new();
    for point in 0..plan.points() {
        let indices = plan.point_indices(point);
        let Some(x) = plan.axes[axis].values[indices[axis]].as_f64() else {
            continue;
        };
        let others: Vec<usize> = indices
            .iter()
            .enumerate()
            .filter(|(a, _)| *a != axis)
            .map(|(_, &i)| i)
            .collect();
        let pd = points.get(point as usize).cloned().unwrap_or_default();
        match series.iter_mut().find(|(o, _)| *o == others) {
            Some((_, s)) => s.points.push((x, pd)),
            None => {
                let label = plan
                    .axes
                    .iter()
                    .enumerate()
                    .filter(|(a, _)| *a != axis)
                    .map(|(a, ax)| format!("{} = {}", ax.key, display_json(&ax.values[indices[a]])))
                    .collect::<Vec<_>>()
                    .join(", ");
                series.push((
                    others,
                    Series {
                        label,
                        points: vec![(x, pd)],
                    },
                ));
            }
        }
    }
    let mut series: Vec<Series> = series.into_iter().map(|(_, s)| s).collect();
    for s in &mut series {
        s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    series
}

/// A range around the finite values with a margin; `None` without finite values.
fn padded_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    let pad = if hi > lo {
        0.06 * (hi - lo)
    } else {
        (0.1 * lo.abs()).max(1e-3)
    };
    Some((lo - pad, hi + pad))
}

/// Every y value a point contributes to a plot.
fn y_values(pd: &PointData) -> impl Iterator<Item = f64> + '_ {
    pd.faint
        .iter()
        .map(|&(_, v)| f64::from(v))
        .chain(pd.mean)
        .chain(pd.ci95.into_iter().flat_map(|(a, b)| [a, b]))
}

/// A drawing result with plotters' error as text.
type Drawn<T> = Result<T, String>;

fn text(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// The metric against one axis; `false` when there is nothing to draw.
fn draw_against_axis(
    path: &Path,
    plan: &SweepPlan,
    axis: usize,
    metric: &str,
    points: &[PointData],
) -> Drawn<bool> {
    let series = series_against(plan, axis, points);
    let Some((y0, y1)) = padded_range(
        series
            .iter()
            .flat_map(|s| s.points.iter().flat_map(|(_, pd)| y_values(pd))),
    ) else {
        return Ok(false);
    };
    let Some((x0, x1)) = padded_range(series.iter().flat_map(|s| s.points.iter().map(|(x, _)| *x))) else {
        return Ok(false);
    };
    let several = series.len() > 1;
    let longest_label = series.iter().map(|s| s.label.chars().count()).max().unwrap_or(0);
    let legend_px = (longest_label as u32 * 6 + 50).clamp(LEGEND_WIDTH_PX.0, LEGEND_WIDTH_PX.1);
    let size = (SIZE_PX.0 + if several { legend_px } else { 0 }, SIZE_PX.1);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(text)?;
    let (plot_area, legend_area) = root.split_horizontally(SIZE_PX.0);
    let key = &plan.axes[axis].key;
    let caption = format!("{}: {metric} against {key}", plan.name);
    let mut chart = chart_on(&plot_area, &caption, (x0, x1), (y0, y1), (key.as_str(), metric))?;
    let seeds = plan.seeds.len();
    for (i, s) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(s.points.iter().flat_map(|(x, pd)| {
                pd.faint
                    .iter()
                    .map(move |&(_, v)| Circle::new((*x, f64::from(v)), 2, color.mix(0.2).filled()))
            }))
            .map_err(text)?;
        draw_error_bars(&mut chart, s.points.iter().map(|(x, pd)| (*x, pd)), color)?;
        let means: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter_map(|(x, pd)| Some((*x, pd.mean?)))
            .collect();
        chart
            .draw_series(LineSeries::new(means.iter().copied(), color.stroke_width(2)))
            .map_err(text)?;
        chart
            .draw_series(means.iter().map(|&p| Circle::new(p, 4, color.filled())))
            .map_err(text)?;
        if several && i < LEGEND_ENTRIES {
            legend_entry(&legend_area, i, &s.label, color)?;
        }
    }
    if series.len() > LEGEND_ENTRIES {
        let more = format!("... {} more series, not named", series.len() - LEGEND_ENTRIES);
        legend_line(&legend_area, LEGEND_ENTRIES, &more)?;
    }
    footer(
        &plot_area,
        &format!("mean and 95 % t interval over {seeds} seeds per point; faint: runs"),
    )?;
    root.present().map_err(text)?;
    Ok(true)
}

/// Legend rows, pixels from the top.
fn legend_y(row: usize) -> i32 {
    40 + 18 * row as i32
}

/// One legend row: a line in the series' colour and its label.
fn legend_entry(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    row: usize,
    label: &str,
    color: RGBAColor,
) -> Drawn<()> {
    let y = legend_y(row);
    area.draw(&PathElement::new(vec![(4, y), (28, y)], color.stroke_width(3)))
        .map_err(text)?;
    area.draw(&Text::new(
        label.to_string(),
        (34, y - 7),
        ("sans-serif", 12).into_font().color(&BLACK),
    ))
    .map_err(text)
}

/// A legend row of text only.
fn legend_line(area: &DrawingArea<BitMapBackend<'_>, Shift>, row: usize, line: &str) -> Drawn<()> {
    area.draw(&Text::new(
        line.to_string(),
        (34, legend_y(row) - 7),
        ("sans-serif", 12).into_font().color(&BLACK.mix(0.7)),
    ))
    .map_err(text)
}

/// A tick label with at most six decimals and no trailing zeros (`200`, `0.05`).
fn tick_label(x: &f64) -> String {
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".to_string() } else { s.to_string() }
}

/// The metric per seed for a sweep without axes; `false` when there is nothing to draw.
fn draw_per_seed(path: &Path, plan: &SweepPlan, metric: &str, points: &[PointData]) -> Drawn<bool> {
    let pd = points.first().cloned().unwrap_or_default();
    let seed_x = |i: u32| plan.seeds.get(i as usize).map_or(f64::NAN, |&s| s as f64);
    let Some((y0, y1)) = padded_range(y_values(&pd)) else {
        return Ok(false);
    };
    let Some((x0, x1)) = padded_range(plan.seeds.iter().map(|&s| s as f64)) else {
        return Ok(false);
    };
    let root = BitMapBackend::new(path, SIZE_PX).into_drawing_area();
    root.fill(&WHITE).map_err(text)?;
    let caption = format!("{}: {metric} per seed", plan.name);
    let mut chart = chart_on(&root, &caption, (x0, x1), (y0, y1), ("seed", metric))?;
    let color = Palette99::pick(0).to_rgba();
    chart
        .draw_series(
            pd.faint
                .iter()
                .map(|&(i, v)| Circle::new((seed_x(i), f64::from(v)), 3, color.filled())),
        )
        .map_err(text)?;
    if let Some(mean) = pd.mean {
        chart
            .draw_series(LineSeries::new([(x0, mean), (x1, mean)], BLACK.stroke_width(2)))
            .map_err(text)?;
    }
    if let Some((lo, hi)) = pd.ci95 {
        for y in [lo, hi] {
            chart
                .draw_series(LineSeries::new(
                    [(x0, y), (x1, y)],
                    BLACK.mix(0.5).stroke_width(1),
                ))
                .map_err(text)?;
        }
    }
    footer(&root, "runs; black: mean, grey: its 95 % t interval")?;
    root.present().map_err(text)?;
    Ok(true)
}

type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn chart_on<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    caption: &str,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    (x_desc, y_desc): (&str, &str),
) -> Drawn<Chart<'a, 'b>> {
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 18))
        .margin(14)
        .margin_bottom(28)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(text)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&tick_label)
        .y_label_formatter(&tick_label)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(text)?;
    Ok(chart)
}

/// Vertical bars from each point's interval low to high, with caps.
fn draw_error_bars<'p>(
    chart: &mut Chart<'_, '_>,
    points: impl Iterator<Item = (f64, &'p PointData)>,
    color: RGBAColor,
) -> Drawn<()> {
    let style = color.stroke_width(2);
    let bars: Vec<(f64, f64, f64)> = points
        .filter_map(|(x, pd)| pd.ci95.map(|(lo, hi)| (x, lo, hi)))
        .collect();
    chart
        .draw_series(
            bars.iter()
                .map(|&(x, lo, hi)| PathElement::new(vec![(x, lo), (x, hi)], style)),
        )
        .map_err(text)?;
    for (x, lo, hi) in bars {
        for y in [lo, hi] {
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((x, y)) + PathElement::new(vec![(-5, 0), (5, 0)], style),
                ))
                .map_err(text)?;
        }
    }
    Ok(())
}

/// A line of small text at the bottom of the plot.
fn footer(root: &DrawingArea<BitMapBackend<'_>, Shift>, line: &str) -> Drawn<()> {
    root.draw(&Text::new(
        line.to_string(),
        (14, root.dim_in_pixel().1 as i32 - 20),
        ("sans-serif", 12).into_font().color(&BLACK.mix(0.7)),
    ))
    .map_err(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn main_metrics_are_each_estimators_rmse_tracking_and_nees() {
        assert!(is_main_metric("estimators.ekf.rmse_m.xyz"));
        assert!(is_main_metric("estimators.range_ekf.tracked_fraction"));
        assert!(is_main_metric("estimators.pf.nees_mean"));
        assert!(!is_main_metric("estimators.ekf.rmse_m.x"));
        assert!(!is_main_metric("crlb_rms_m.xyz"));
        assert!(!is_main_metric("estimators..nees_mean"));
        assert!(!is_main_metric("estimators.a.b.nees_mean"));
    }

    #[test]
    fn tick_labels_drop_trailing_zeros() {
        assert_eq!(tick_label(&200.0), "200");
        assert_eq!(tick_label(&0.05), "0.05");
        assert_eq!(tick_label(&(0.1 + 0.2)), "0.3");
        assert_eq!(tick_label(&-0.0), "0");
    }

    #[test]
    fn file_names_keep_only_safe_characters() {
        assert_eq!(
            sanitize("sensors.camera.range_sigma_m"),
            "sensors_camera_range_sigma_m"
        );
        assert_eq!(sanitize("a/b c"), "a_b_c");
    }
}
