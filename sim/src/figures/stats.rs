//! The statistics figure: for one claim of each world's claims sweep
//! (`worlds/sweeps/claims_*.toml`), the claim's metric over the sweep's first `--seeds`
//! held-out seeds as a box with the runs' dots, and the claim's bound drawn across.

use std::fmt::Write as _;

use plotters::prelude::*;
use rayon::prelude::*;
use worlds::{Bound, Sweep, World};

use super::error::{FiguresError, draw_error, write_file};
use super::figure::{Section, Settings};
use super::plot::{canvas, draw_legend, finish, padded_range};
use super::style::{LABEL_PX, TITLE_PX, csv_number, line_colour};
use super::trace::trace;

/// (claims sweep, claim name): the headline claim of each shipped world.
pub const CLAIMS: [(&str, &str); 6] = [
    ("claims_linear_five.toml", "EKF 3D RMSE <= 0.10 m"),
    ("claims_circle_moving.toml", "EKF within 0.5 m all run"),
    (
        "claims_corridor_turn.toml",
        "with formation control >= 95 % of steps solvable",
    ),
    ("claims_rt_circle.toml", "EKF 3D RMSE <= 0.15 m"),
    ("claims_rt_square.toml", "EKF lost, not before 60 s"),
    ("claims_rt_square_lrf.toml", "EKF within 0.5 m all run"),
];

/// One claim's values over the seeds.
#[derive(Debug, Clone)]
struct ClaimRuns {
    world: String,
    claim: String,
    metric: String,
    bound: Bound,
    in_fraction: f64,
    /// (seed, value).
    values: Vec<(u64, f64)>,
}

/// The `.`-separated field `metric` of a summary as JSON; a null `lost_at_s` (never lost)
/// reads as the run's end.
fn metric_value(summary: &crate::metrics::Summary, metric: &str) -> Option<f64> {
    let json = serde_json::to_value(summary).ok()?;
    let mut v = &json;
    for part in metric.split('.') {
        v = v.get(part)?;
    }
    match v {
        serde_json::Value::Null if metric.ends_with("lost_at_s") => Some(summary.sim_time_s),
        other => other.as_f64(),
    }
}

/// Quartiles by linear interpolation of sorted `v` (non-empty).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (pos - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Runs the first `settings.seeds` seeds of each claim's sweep and draws them.
pub fn make(settings: &Settings) -> Result<Section, FiguresError> {
    let dir = worlds::worlds_dir().join("sweeps");
    let mut jobs = Vec::new();
    let mut claims = Vec::new();
    for (file, name) in CLAIMS {
        let sweep = Sweep::from_file(dir.join(file))?;
        let claim = sweep
            .claims
            .iter()
            .find(|c| c.name == name)
            .cloned()
            .ok_or_else(|| FiguresError::NoMrl(format!("{file} has no claim '{name}'")))?;
        let world = World::from_file_with(&sweep.world, &sweep.set)?;
        for &seed in sweep.seeds.iter().take(settings.seeds as usize) {
            jobs.push((claims.len(), seed));
        }
        claims.push((world, claim));
    }
    let values: Vec<(usize, u64, f64)> = jobs
        .par_iter()
        .map(|&(c, seed)| {
            let (world, claim) = &claims[c];
            let mut w = world.clone();
            w.settings.seed = seed;
            let t = trace(&w, 1)?;
            Ok((
                c,
                seed,
                metric_value(&t.summary, &claim.metric).unwrap_or(f64::NAN),
            ))
        })
        .collect::<Result<_, FiguresError>>()?;
    let runs: Vec<ClaimRuns> = claims
        .iter()
        .enumerate()
        .map(|(c, (world, claim))| ClaimRuns {
            world: world.settings.name.clone(),
            claim: claim.name.clone(),
            metric: claim.metric.clone(),
            bound: claim.bound,
            in_fraction: claim.in_fraction,
            values: values.iter().filter(|v| v.0 == c).map(|v| (v.1, v.2)).collect(),
        })
        .collect();
    let name = "statistics";
    let mut csv = String::from("world,claim,metric,seed,value,holds\n");
    for r in &runs {
        for (seed, v) in &r.values {
            let _ = writeln!(
                csv,
                "{},\"{}\",{},{seed},{},{}",
                r.world,
                r.claim,
                r.metric,
                csv_number(*v),
                u8::from(r.bound.holds(*v))
            );
        }
    }
    write_file(&settings.path(&format!("{name}.csv")), &csv)?;
    draw(settings, name, &runs)?;
    let mut body = format!(
        "The claims as the sweeps state them (`worlds/sweeps/claims_*.toml`, each claim's \
         bound and the share of runs that must meet it), over the first {} held-out seeds of \
         each sweep (`--seeds`; the sweeps run 20-50): a quick look, not the sweeps' verdict \
         (`mrl sweep FILE` gives that with its confidence interval).\n\n\
         ![Statistics]({name}.png)\n\nData: [{name}.csv]({name}.csv).\n\n\
         | world | claim | median | min | max | runs within the bound | required share | verdict on these seeds |\n\
         |---|---|---:|---:|---:|---:|---:|---|\n",
        settings.seeds
    );
    for r in &runs {
        let mut v: Vec<f64> = r.values.iter().map(|x| x.1).filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            continue;
        }
        let holds = r.values.iter().filter(|x| r.bound.holds(x.1)).count();
        let share = holds as f64 / r.values.len().max(1) as f64;
        let _ = writeln!(
            body,
            "| {} | {} | {:.3} | {:.3} | {:.3} | {holds}/{} | {} | {} |",
            r.world,
            r.claim,
            quantile(&v, 0.5),
            v[0],
            v[v.len() - 1],
            r.values.len(),
            r.in_fraction,
            if share >= r.in_fraction {
                "holds"
            } else {
                "does not hold"
            }
        );
    }
    Ok(Section {
        heading: "Statistics: each world's headline claim over seeds, with its bound".into(),
        body,
    })
}

fn draw(settings: &Settings, name: &str, runs: &[ClaimRuns]) -> Result<(), FiguresError> {
    let path = settings.path(&format!("{name}.png"));
    let e = draw_error(&path);
    let cols = 3;
    let rows = runs.len().div_ceil(cols);
    let size = (1800, 480 * rows as u32 + 40);
    let root = canvas(&path, size)?;
    let (body, foot) = root.split_vertically(size.1 - 40);
    for (r, area) in runs.iter().zip(body.split_evenly((rows, cols)).iter()) {
        let bound = match r.bound {
            Bound::AtMost(b) | Bound::AtLeast(b) => b,
        };
        let (lo, hi) = padded_range(r.values.iter().map(|v| v.1).chain(std::iter::once(bound)));
        let mut ctx = ChartBuilder::on(area)
            .caption(format!("{}: {}", r.world, r.claim), ("sans-serif", TITLE_PX - 4))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..2.0, lo..hi)
            .map_err(&e)?;
        let unit = if r.metric.ends_with("_m") || r.metric.contains("_m.") {
            " [m]"
        } else if r.metric.ends_with("_s") {
            " [s]"
        } else {
            ""
        };
        ctx.configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .x_desc(format!("seeds {} (held-out set A)", r.values.len()))
            .y_desc(format!("{}{unit}", r.metric))
            .label_style(("sans-serif", LABEL_PX))
            .draw()
            .map_err(&e)?;
        let mut v: Vec<f64> = r.values.iter().map(|x| x.1).filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        if let (Some(&min), Some(&max)) = (v.first(), v.last()) {
            let (q1, q2, q3) = (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75));
            let ink = line_colour(1);
            ctx.draw_series([
                PathElement::new(vec![(1.0, min), (1.0, q1)], ink.stroke_width(2)),
                PathElement::new(vec![(1.0, q3), (1.0, max)], ink.stroke_width(2)),
                PathElement::new(vec![(0.85, min), (1.15, min)], ink.stroke_width(2)),
                PathElement::new(vec![(0.85, max), (1.15, max)], ink.stroke_width(2)),
                PathElement::new(vec![(0.7, q2), (1.3, q2)], ink.stroke_width(3)),
            ])
            .map_err(&e)?;
            ctx.draw_series(std::iter::once(Rectangle::new(
                [(0.7, q1), (1.3, q3)],
                ink.stroke_width(2),
            )))
            .map_err(&e)?;
        }
        ctx.draw_series(
            r.values
                .iter()
                .enumerate()
                .map(|(i, v)| Circle::new((0.5 + 0.05 * (i % 5) as f64, v.1), 4, BLACK.filled())),
        )
        .map_err(&e)?;
        let kind = match r.bound {
            Bound::AtMost(_) => "at most",
            Bound::AtLeast(_) => "at least",
        };
        ctx.draw_series(std::iter::once(PathElement::new(
            vec![(0.0, bound), (2.0, bound)],
            line_colour(2).stroke_width(3),
        )))
        .map_err(&e)?
        .label(format!("bound: {kind} {bound} in {} of runs", r.in_fraction))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], line_colour(2).stroke_width(3)));
        draw_legend(&mut ctx, SeriesLabelPosition::UpperRight, &path)?;
    }
    finish(
        &root,
        &foot,
        "Statistics: each world's headline claim over held-out seeds (box: quartiles, whiskers: min-max, dots: runs), the claim's bound in red",
        &path,
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_sorted_values() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 0.25), 2.0);
        assert!((quantile(&[1.0, 2.0], 0.5) - 1.5).abs() < 1e-12);
    }
}
