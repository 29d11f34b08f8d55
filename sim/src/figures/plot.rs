//! Drawing primitives of the figures on plotters: a line chart with legend and marks, a
//! heatmap of a grid with the stations, a colour bar, and a scatter of coloured points.
//! Every panel draws on a sub-area of one PNG.

use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::error::{FiguresError, draw_error};
use super::style::{LABEL_PX, TITLE_PX, line_colour, map_colour};

/// One drawing area of a bitmap.
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// A white bitmap of `size_px` at `path` (the font registered).
pub fn canvas(path: &Path, size_px: (u32, u32)) -> Result<Area<'_>, FiguresError> {
    if !super::style::register_font() {
        return Err(FiguresError::Draw {
            path: path.to_path_buf(),
            reason: "cannot load the shipped font".into(),
        });
    }
    let root = BitMapBackend::new(path, size_px).into_drawing_area();
    root.fill(&WHITE).map_err(draw_error(path))?;
    Ok(root)
}

/// A chart of f64 x and y on a bitmap.
pub type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws the legend of `ctx`'s labelled series at `position`.
pub fn draw_legend<'a, 'b: 'a>(
    ctx: &mut Chart<'a, 'b>,
    position: SeriesLabelPosition,
    path: &Path,
) -> Result<(), FiguresError> {
    ctx.configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", LABEL_PX))
        .draw()
        .map_err(draw_error(path))
}

/// One line of a chart.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// (x, y) points in order; a NaN y breaks the line.
    pub points: Vec<(f64, f64)>,
    /// Index into [`super::style::LINE_COLOURS`].
    pub colour: usize,
}

/// A vertical mark across a chart (an event such as the loss of tracking).
#[derive(Debug, Clone)]
pub struct Mark {
    /// Where, in x units.
    pub x: f64,
    /// Its label, drawn at the top.
    pub label: String,
}

/// A line chart.
#[derive(Debug, Clone)]
pub struct LineChart<'a> {
    /// Title above the chart.
    pub title: String,
    /// x axis label with its unit.
    pub x_desc: &'a str,
    /// y axis label with its unit.
    pub y_desc: &'a str,
    /// The lines.
    pub series: &'a [Series],
    /// x range.
    pub x_range: (f64, f64),
    /// y range.
    pub y_range: (f64, f64),
    /// Vertical marks.
    pub marks: &'a [Mark],
    /// Draw a dot at every point as well.
    pub dots: bool,
}

/// The smallest and largest finite value of `values`, widened by 5 % (or to +-0.5 around a
/// single value); `(0, 1)` for none.
pub fn padded_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 };
    (lo - pad, hi + pad)
}

/// Splits `points` at NaN y values into drawable runs.
fn runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for &(x, y) in points {
        if y.is_finite() {
            if let Some(last) = out.last_mut() {
                last.push((x, y));
            }
        } else if out.last().is_some_and(|l| !l.is_empty()) {
            out.push(Vec::new());
        }
    }
    out.retain(|r| !r.is_empty());
    out
}

/// Draws `chart` on `area` (`path` names the PNG in errors).
pub fn draw_lines(area: &Area<'_>, chart: &LineChart<'_>, path: &Path) -> Result<(), FiguresError> {
    let e = draw_error(path);
    let (x0, x1) = chart.x_range;
    let (y0, y1) = chart.y_range;
    let mut ctx = ChartBuilder::on(area)
        .caption(&chart.title, ("sans-serif", TITLE_PX))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    ctx.configure_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .x_desc(chart.x_desc)
        .y_desc(chart.y_desc)
        .label_style(("sans-serif", LABEL_PX))
        .draw()
        .map_err(&e)?;
    for s in chart.series {
        let colour = line_colour(s.colour);
        let style = colour.stroke_width(2);
        let mut first = true;
        for run in runs(&s.points) {
            let drawn = ctx
                .draw_series(LineSeries::new(run.iter().copied(), style))
                .map_err(&e)?;
            if first {
                drawn.label(s.label.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
                });
                first = false;
            }
            if chart.dots {
                ctx.draw_series(run.iter().map(|&p| Circle::new(p, 2, colour.filled())))
                    .map_err(&e)?;
            }
        }
    }
    for m in chart.marks {
        ctx.draw_series(std::iter::once(PathElement::new(
            vec![(m.x, y0), (m.x, y1)],
            BLACK.stroke_width(2),
        )))
        .map_err(&e)?;
        ctx.draw_series(std::iter::once(Text::new(
            m.label.clone(),
            (m.x, y1),
            ("sans-serif", LABEL_PX).into_font(),
        )))
        .map_err(&e)?;
    }
    if chart.series.iter().any(|s| !s.points.is_empty()) {
        draw_legend(&mut ctx, SeriesLabelPosition::UpperLeft, path)?;
    }
    Ok(())
}

/// A map over a regular x-y grid: `values[iy * nx + ix]` in `[0, 1]` at `(xs[ix], ys[iy])`.
#[derive(Debug, Clone)]
pub struct Heatmap<'a> {
    /// Title above the map.
    pub title: String,
    /// Cell centres along x (m), evenly spaced.
    pub xs: &'a [f64],
    /// Cell centres along y (m), evenly spaced.
    pub ys: &'a [f64],
    /// The values, row-major in y.
    pub values: &'a [f64],
    /// Stations drawn as numbered dots (x, y in m), robot 1 first.
    pub stations: &'a [(f64, f64)],
}

/// Half the spacing of evenly spaced `v` (0.5 for a single value).
fn half_step(v: &[f64]) -> f64 {
    if v.len() > 1 { 0.5 * (v[1] - v[0]) } else { 0.5 }
}

/// Draws `map` on `area` with the viridis scale ([`map_colour`]).
pub fn draw_heatmap(area: &Area<'_>, map: &Heatmap<'_>, path: &Path) -> Result<(), FiguresError> {
    let e = draw_error(path);
    let (hx, hy) = (half_step(map.xs), half_step(map.ys));
    let (Some(&xa), Some(&xb), Some(&ya), Some(&yb)) =
        (map.xs.first(), map.xs.last(), map.ys.first(), map.ys.last())
    else {
        return Ok(());
    };
    let mut ctx = ChartBuilder::on(area)
        .caption(&map.title, ("sans-serif", TITLE_PX))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d((xa - hx)..(xb + hx), (ya - hy)..(yb + hy))
        .map_err(&e)?;
    ctx.configure_mesh()
        .disable_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style(("sans-serif", LABEL_PX))
        .draw()
        .map_err(&e)?;
    let nx = map.xs.len();
    ctx.draw_series(map.values.iter().enumerate().map(|(i, &v)| {
        let (x, y) = (map.xs[i % nx], map.ys[i / nx]);
        Rectangle::new([(x - hx, y - hy), (x + hx, y + hy)], map_colour(v).filled())
    }))
    .map_err(&e)?;
    ctx.draw_series(map.stations.iter().enumerate().map(|(i, &(x, y))| {
        EmptyElement::at((x, y))
            + Circle::new((0, 0), 5, WHITE.filled())
            + Circle::new((0, 0), 5, BLACK.stroke_width(2))
            + Text::new(
                format!("{}", i + 1),
                (7, -18),
                ("sans-serif", LABEL_PX).into_font(),
            )
    }))
    .map_err(&e)?;
    Ok(())
}

/// A vertical colour bar of [`map_colour`] from 0 to 1 labelled `label`.
pub fn draw_colour_bar(area: &Area<'_>, label: &str, path: &Path) -> Result<(), FiguresError> {
    let e = draw_error(path);
    let mut cb = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(50)
        .margin_right(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)
        .map_err(&e)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(label)
        .y_labels(6)
        .label_style(("sans-serif", LABEL_PX))
        .draw()
        .map_err(&e)?;
    let steps = 200;
    cb.draw_series((0..steps).map(|i| {
        let (a, b) = (i as f64 / steps as f64, (i + 1) as f64 / steps as f64);
        Rectangle::new([(0.0, a), (1.0, b)], map_colour(0.5 * (a + b)).filled())
    }))
    .map_err(&e)?;
    Ok(())
}

/// Points of one colour with a legend entry.
#[derive(Debug, Clone)]
pub struct PointGroup {
    /// Legend text.
    pub label: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Their colour.
    pub colour: RGBColor,
    /// Dot radius (px).
    pub radius: u32,
}

/// A polyline (x, y in m) with its colour.
pub type Polyline = (Vec<(f64, f64)>, RGBColor);

/// A labelled marker at (x, y) in m.
pub type Label = ((f64, f64), String);

/// A view from above: groups of points and plain polylines (walls, robot paths), equal
/// scales on both axes.
#[derive(Debug, Clone)]
pub struct TopView<'a> {
    /// Title above the view.
    pub title: String,
    /// The point groups, drawn in order.
    pub groups: &'a [PointGroup],
    /// Polylines drawn under the points (x, y in m), with their colour.
    pub lines: &'a [Polyline],
    /// Labelled markers (robots at their start: "1", "2", ...).
    pub labels: &'a [Label],
}

/// Draws `view` on `area`, the axes scaled equally (the larger extent sets the range).
pub fn draw_top_view(area: &Area<'_>, view: &TopView<'_>, path: &Path) -> Result<(), FiguresError> {
    let e = draw_error(path);
    let all = view
        .groups
        .iter()
        .flat_map(|g| g.points.iter().copied())
        .chain(view.lines.iter().flat_map(|(l, _)| l.iter().copied()))
        .chain(view.labels.iter().map(|(p, _)| *p));
    let (xs, ys): (Vec<f64>, Vec<f64>) = all.unzip();
    let (x0, x1) = padded_range(xs);
    let (y0, y1) = padded_range(ys);
    let (w_px, h_px) = area.dim_in_pixel();
    // Equal metres per pixel on both axes (the plot area is about the panel less margins).
    let (pw, ph) = (
        w_px.saturating_sub(80).max(1) as f64,
        h_px.saturating_sub(90).max(1) as f64,
    );
    let scale = ((x1 - x0) / pw).max((y1 - y0) / ph);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (hw, hh) = (0.5 * scale * pw, 0.5 * scale * ph);
    let mut ctx = ChartBuilder::on(area)
        .caption(&view.title, ("sans-serif", TITLE_PX))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d((cx - hw)..(cx + hw), (cy - hh)..(cy + hh))
        .map_err(&e)?;
    ctx.configure_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style(("sans-serif", LABEL_PX))
        .draw()
        .map_err(&e)?;
    for (line, colour) in view.lines {
        ctx.draw_series(std::iter::once(PathElement::new(
            line.clone(),
            colour.stroke_width(2),
        )))
        .map_err(&e)?;
    }
    for g in view.groups {
        let (colour, r) = (g.colour, g.radius);
        ctx.draw_series(g.points.iter().map(|&p| Circle::new(p, r, colour.filled())))
            .map_err(&e)?
            .label(g.label.clone())
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
    }
    ctx.draw_series(view.labels.iter().map(|(p, text)| {
        EmptyElement::at(*p)
            + Rectangle::new([(-5, -5), (5, 5)], BLACK.filled())
            + Text::new(text.clone(), (8, -18), ("sans-serif", LABEL_PX).into_font())
    }))
    .map_err(&e)?;
    if !view.groups.is_empty() {
        draw_legend(&mut ctx, SeriesLabelPosition::UpperRight, path)?;
    }
    Ok(())
}

/// Writes `caption` (the thesis figure number and what is shown) into `foot`, the strip at
/// the bottom of `root`, and writes the PNG.
pub fn finish(root: &Area<'_>, foot: &Area<'_>, caption: &str, path: &Path) -> Result<(), FiguresError> {
    let (_, h) = foot.dim_in_pixel();
    foot.draw(&Text::new(
        caption.to_string(),
        (12, h as i32 / 2 - 8),
        ("sans-serif", LABEL_PX).into_font(),
    ))
    .map_err(draw_error(path))?;
    root.present().map_err(draw_error(path))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn nan_values_split_a_line_into_runs() {
        let r = runs(&[
            (0.0, 1.0),
            (1.0, f64::NAN),
            (2.0, 2.0),
            (3.0, 3.0),
            (4.0, f64::NAN),
        ]);
        assert_eq!(r, vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]);
    }

    #[test]
    fn padded_range_widens_by_five_percent_and_handles_one_value() {
        assert_eq!(padded_range([0.0, 10.0]), (-0.5, 10.5));
        assert_eq!(padded_range([2.0]), (1.5, 2.5));
        assert_eq!(padded_range([f64::NAN]), (0.0, 1.0));
    }
}
