//! `mrl solvability`: solvability maps (thesis Ch. 7) from the command line, as
//! CSV (stdout or a file) and a PNG heatmap per slice.
//!
//! ```text
//! mrl solvability --stations "X,Y,Z;X,Y,Z;X,Y,Z[;...]" --sigma-p 0.1 --sigma-l 0.1 \
//!     --method exact|exact-mc|pairwise|pairwise-mc [--samples N] [--seed S] \
//!     ( --x MIN:MAX:STEP --y MIN:MAX:STEP --z Z[,Z...] | --points FILE.csv ) \
//!     [--triads all|123,234,...] [--threshold 0.97] [--csv OUT.csv] [--png OUT.png]
//! ```

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow, bail};
use localization::solvability::{
    GridAxis, MapGrid, MapParams, Method, NoiseParams, SolvabilityMap, SolvabilityMapper,
};
use nalgebra::Vector3;
use plotters::prelude::*;

use super::CliError;

/// Arguments of `mrl solvability`.
#[derive(Debug, Clone, clap::Args)]
pub struct SolvabilityArgs {
    /// Station positions in metres, robot 1 first: "X,Y,Z;X,Y,Z;X,Y,Z[;...]".
    #[arg(long, allow_hyphen_values = true)]
    pub stations: String,
    /// Standard deviation of each station's x and y (m).
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub sigma_p: f64,
    /// Standard deviation of each station's z (m).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub sigma_pz: f64,
    /// Standard deviation of each range (m).
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub sigma_l: f64,
    /// exact, exact-mc, pairwise or pairwise-mc.
    #[arg(long, default_value = "exact")]
    pub method: String,
    /// Monte Carlo samples per point.
    #[arg(long, default_value_t = 1000)]
    pub samples: usize,
    /// Seed of the Monte Carlo draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Grid x axis "MIN:MAX:STEP" (m).
    #[arg(long, allow_hyphen_values = true)]
    pub x: Option<String>,
    /// Grid y axis "MIN:MAX:STEP" (m).
    #[arg(long, allow_hyphen_values = true)]
    pub y: Option<String>,
    /// Slice heights "Z[,Z...]" (m).
    #[arg(long, allow_hyphen_values = true)]
    pub z: Option<String>,
    /// Receiver positions from a CSV file with header `x,y,z` (instead of a grid).
    #[arg(long)]
    pub points: Option<PathBuf>,
    /// "all" or triads as robot ids, "123,234" (or "1-2-3" for ids above 9).
    #[arg(long, default_value = "all")]
    pub triads: String,
    /// SM_thres: report the solvable fraction and a 0/1 `solvable` column.
    #[arg(long, allow_negative_numbers = true)]
    pub threshold: Option<f64>,
    /// Write the CSV here instead of stdout.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write a heatmap of each slice here (grid input only).
    #[arg(long)]
    pub png: Option<PathBuf>,
}

/// Runs `mrl solvability`.
pub fn run(args: &SolvabilityArgs) -> Result<(), CliError> {
    let input = Input::parse(args).map_err(super::bad_input)?;
    for path in [&args.csv, &args.png].into_iter().flatten() {
        super::writable_file(path).map_err(super::bad_input)?;
    }
    let mapper = SolvabilityMapper::new(&input.stations, &input.params)
        .map_err(|e| super::bad_input(anyhow!(e).context("cannot map these stations")))?;
    let map = mapper
        .map(&input.points)
        .map_err(|e| super::bad_input(anyhow!(e)))?;

    let csv = render_csv(&map, input.stations.len() > 3, args.threshold);
    match &args.csv {
        Some(path) => std::fs::write(path, csv)
            .with_context(|| format!("cannot write {}", path.display()))
            .map_err(super::failed)?,
        None => std::io::stdout()
            .lock()
            .write_all(csv.as_bytes())
            .context("cannot write to stdout")
            .map_err(super::failed)?,
    }
    // The summary goes where it does not mix with CSV on stdout.
    let summary = summary(&input, &map, args.threshold);
    if args.csv.is_some() {
        print!("{summary}");
    } else {
        eprint!("{summary}");
    }
    if let (Some(path), Some(grid)) = (&args.png, &input.grid) {
        draw_png(path, grid, &input, &map).map_err(super::failed)?;
    }
    Ok(())
}

/// Validated input of one run.
struct Input {
    stations: Vec<Vector3<f64>>,
    params: MapParams,
    points: Vec<Vector3<f64>>,
    grid: Option<MapGrid>,
}

impl Input {
    fn parse(args: &SolvabilityArgs) -> anyhow::Result<Self> {
        let stations = parse_stations(&args.stations)?;
        let method: Method = args.method.parse()?;
        if method.is_monte_carlo() && args.samples == 0 {
            bail!("--samples must be at least 1 for {method}");
        }
        if let Some(t) = args.threshold
            && !(0.0..=1.0).contains(&t)
        {
            bail!("--threshold {t} is not a probability in [0, 1]");
        }
        let triads = parse_triads(&args.triads)?;
        let (points, grid) = match (&args.points, &args.x, &args.y, &args.z) {
            (Some(_), Some(_), _, _) | (Some(_), _, Some(_), _) | (Some(_), _, _, Some(_)) => {
                bail!("give either --points or --x/--y/--z, not both")
            }
            (Some(path), None, None, None) => (read_points(path)?, None),
            (None, Some(x), Some(y), Some(z)) => {
                let grid = MapGrid {
                    x: parse_axis("--x", x)?,
                    y: parse_axis("--y", y)?,
                    z_m: parse_list("--z", z)?,
                };
                let points = grid.points().context("empty or invalid grid")?;
                (points, Some(grid))
            }
            _ => bail!(
                "give a grid with all of --x MIN:MAX:STEP, --y MIN:MAX:STEP and --z Z[,Z...], or --points FILE.csv"
            ),
        };
        if points.is_empty() {
            bail!("no receiver points to evaluate");
        }
        if args.png.is_some() && grid.is_none() {
            bail!("--png needs a grid (--x/--y/--z), not --points");
        }
        let params = MapParams {
            method,
            noise: NoiseParams {
                sigma_p_m: args.sigma_p,
                sigma_pz_m: args.sigma_pz,
                sigma_l_m: args.sigma_l,
            },
            samples: args.samples,
            seed: args.seed,
            triads,
        };
        // Noise errors (negative sigma, ...) surface here with their names.
        params.noise.station_cov().context("bad --sigma-p/--sigma-pz")?;
        Ok(Self {
            stations,
            params,
            points,
            grid,
        })
    }
}

/// A finite number, or an error naming `what` and the text.
fn parse_number(what: &str, text: &str) -> anyhow::Result<f64> {
    let t = text.trim();
    match t.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => bail!("{what}: '{t}' is not a finite number"),
    }
}

/// `"X,Y,Z;X,Y,Z;..."`, at least three stations.
fn parse_stations(text: &str) -> anyhow::Result<Vec<Vector3<f64>>> {
    let mut out = Vec::new();
    for (i, part) in text
        .split(';')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .enumerate()
    {
        let what = format!("--stations, station {}", i + 1);
        let c: Vec<&str> = part.split(',').collect();
        if c.len() != 3 {
            bail!("{what}: '{part}' must be X,Y,Z (three numbers)");
        }
        out.push(Vector3::new(
            parse_number(&what, c[0])?,
            parse_number(&what, c[1])?,
            parse_number(&what, c[2])?,
        ));
    }
    if out.len() < 3 {
        bail!(
            "--stations: trilateration needs at least 3 stations, got {}",
            out.len()
        );
    }
    Ok(out)
}

/// `"MIN:MAX:STEP"`.
fn parse_axis(flag: &str, text: &str) -> anyhow::Result<GridAxis> {
    let p: Vec<&str> = text.split(':').collect();
    if p.len() != 3 {
        bail!("{flag} '{text}' must be MIN:MAX:STEP");
    }
    let axis = GridAxis::new(
        parse_number(flag, p[0])?,
        parse_number(flag, p[1])?,
        parse_number(flag, p[2])?,
    );
    axis.count().map_err(|e| anyhow!("{flag} '{text}': {e}"))?;
    Ok(axis)
}

/// `"Z[,Z...]"`.
fn parse_list(flag: &str, text: &str) -> anyhow::Result<Vec<f64>> {
    let v = text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| parse_number(flag, s))
        .collect::<anyhow::Result<Vec<_>>>()?;
    if v.is_empty() {
        bail!("{flag} needs at least one height");
    }
    Ok(v)
}

/// `"all"`, or `"123,234"`, or `"1-2-10,..."`.
fn parse_triads(text: &str) -> anyhow::Result<Option<Vec<[usize; 3]>>> {
    let t = text.trim();
    if t.eq_ignore_ascii_case("all") {
        return Ok(None);
    }
    let mut out = Vec::new();
    for item in t.split(',').map(str::trim) {
        let ids: Vec<usize> = if item.contains('-') {
            item.split('-')
                .map(|s| s.trim().parse::<usize>())
                .collect::<Result<_, _>>()
                .unwrap_or_default()
        } else {
            item.chars()
                .map(|c| c.to_digit(10).map(|d| d as usize))
                .collect::<Option<_>>()
                .unwrap_or_default()
        };
        match ids[..] {
            [a, b, c] => out.push([a, b, c]),
            _ => bail!("--triads: '{item}' is not a triad (three robot ids like 123 or 1-2-10, or 'all')"),
        }
    }
    Ok(Some(out))
}

/// Points from a CSV with header `x,y,z`.
fn read_points(path: &Path) -> anyhow::Result<Vec<Vector3<f64>>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read --points {}", path.display()))?;
    let name = path.display();
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let header: Vec<String> = match lines.next() {
        Some((_, h)) => h.split(',').map(|s| s.trim().to_ascii_lowercase()).collect(),
        None => bail!("{name}: empty file, expected a header x,y,z"),
    };
    if header != ["x", "y", "z"] {
        bail!("{name} line 1: header must be x,y,z, got '{}'", header.join(","));
    }
    let mut pts = Vec::new();
    for (i, line) in lines {
        let what = format!("{name} line {}", i + 1);
        let c: Vec<&str> = line.split(',').collect();
        if c.len() != 3 {
            bail!("{what}: '{line}' must have three values x,y,z");
        }
        pts.push(Vector3::new(
            parse_number(&what, c[0])?,
            parse_number(&what, c[1])?,
            parse_number(&what, c[2])?,
        ));
    }
    if pts.is_empty() {
        bail!("{name}: no points after the header");
    }
    Ok(pts)
}

/// `x,y,z,sm[,triad][,solvable]`.
fn render_csv(map: &SolvabilityMap, with_triad: bool, threshold: Option<f64>) -> String {
    let mut s = String::with_capacity(40 * map.sm.len() + 32);
    s.push_str("x,y,z,sm");
    if with_triad {
        s.push_str(",triad");
    }
    if threshold.is_some() {
        s.push_str(",solvable");
    }
    s.push('\n');
    for ((p, sm), triad) in map.points.iter().zip(&map.sm).zip(&map.triad) {
        let _ = write!(s, "{},{},{},{sm:.4}", round_mm(p.x), round_mm(p.y), round_mm(p.z));
        if with_triad {
            let _ = write!(s, ",{}", triad.number);
        }
        if let Some(t) = threshold {
            s.push_str(if *sm >= t { ",1" } else { ",0" });
        }
        s.push('\n');
    }
    s
}

/// Grid values come from `min + i * step`; print them without float noise.
fn round_mm(v: f64) -> f64 {
    let r = (v * 1e6).round() / 1e6;
    if r == 0.0 { 0.0 } else { r }
}

/// The lines printed after the CSV.
fn summary(input: &Input, map: &SolvabilityMap, threshold: Option<f64>) -> String {
    let mut s = String::new();
    let n = map.sm.len() as f64;
    let mean = map.sm.iter().sum::<f64>() / n;
    let min = map.sm.iter().copied().fold(f64::INFINITY, f64::min);
    let max = map.sm.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let _ = writeln!(
        s,
        "solvability ({}): {} points, SM min {min:.4} mean {mean:.4} max {max:.4}",
        input.params.method,
        map.sm.len()
    );
    if let Some(t) = threshold {
        let _ = writeln!(
            s,
            "solvable fraction (SM >= {t}): {:.4}",
            map.solvable_fraction(t)
        );
        if let Some(grid) = &input.grid
            && grid.z_m.len() > 1
        {
            let per = map.sm.len() / grid.z_m.len();
            for (k, z) in grid.z_m.iter().enumerate() {
                let slice = &map.sm[k * per..(k + 1) * per];
                let f = slice.iter().filter(|&&v| v >= t).count() as f64 / per as f64;
                let _ = writeln!(s, "  z = {z} m: {f:.4}");
            }
        }
    }
    s
}

/// Registers the shipped font once under the family name "sans-serif"
/// ([`crate::figures::register_font`]).
fn register_font() -> anyhow::Result<()> {
    if crate::figures::register_font() {
        Ok(())
    } else {
        Err(anyhow!("cannot load the shipped font"))
    }
}

/// One heatmap per slice, side by side, the stations as numbered dots, and a
/// colour bar (viridis, 0 to 1).
fn draw_png(path: &Path, grid: &MapGrid, input: &Input, map: &SolvabilityMap) -> anyhow::Result<()> {
    register_font()?;
    let (nx, ny, nz) = grid.shape()?;
    let (xs, ys) = (grid.x.values()?, grid.y.values()?);
    let (dx, dy) = (grid.x.step_m, grid.y.step_m);
    let (x0, x1) = (xs[0] - dx / 2.0, xs[nx - 1] + dx / 2.0);
    let (y0, y1) = (ys[0] - dy / 2.0, ys[ny - 1] + dy / 2.0);
    let panel_w = 560u32;
    let panel_h = (((y1 - y0) / (x1 - x0) * 480.0) as u32).clamp(240, 900) + 90;
    let bar_w = 110u32;
    let width = panel_w * nz as u32 + bar_w;
    let err = |e: &dyn std::fmt::Display| anyhow!("cannot draw {}: {e}", path.display());

    let root = BitMapBackend::new(path, (width, panel_h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (panels, bar) = root.split_horizontally(panel_w * nz as u32);
    let title = format!(
        "{} SM, sigma_p {} m, sigma_l {} m",
        input.params.method, input.params.noise.sigma_p_m, input.params.noise.sigma_l_m
    );
    for (k, panel) in panels.split_evenly((1, nz)).iter().enumerate() {
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("{title}, z = {} m", grid.z_m[k]), ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(46)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| err(&e))?;
        let slice = &map.sm[k * nx * ny..(k + 1) * nx * ny];
        chart
            .draw_series(slice.iter().enumerate().map(|(i, &v)| {
                let (x, y) = (xs[i % nx], ys[i / nx]);
                Rectangle::new(
                    [(x - dx / 2.0, y - dy / 2.0), (x + dx / 2.0, y + dy / 2.0)],
                    ViridisRGB::get_color(v).filled(),
                )
            }))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(input.stations.iter().enumerate().map(|(i, s)| {
                EmptyElement::at((s.x, s.y))
                    + Circle::new((0, 0), 5, RED.filled())
                    + Circle::new((0, 0), 5, WHITE.stroke_width(1))
                    + Text::new(
                        format!("{}", i + 1),
                        (7, -16),
                        ("sans-serif", 14).into_font().color(&RED),
                    )
            }))
            .map_err(|e| err(&e))?;
    }
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(40)
        .margin_bottom(48)
        .margin_right(40)
        .y_label_area_size(40)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)
        .map_err(|e| err(&e))?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("SM")
        .y_labels(6)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| err(&e))?;
    let steps = 200;
    cb.draw_series((0..steps).map(|i| {
        let (a, b) = (i as f64 / steps as f64, (i + 1) as f64 / steps as f64);
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            ViridisRGB::get_color(0.5 * (a + b)).filled(),
        )
    }))
    .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
