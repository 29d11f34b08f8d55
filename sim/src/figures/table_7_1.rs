//! Table 7.1: the mean time per receiver position of Monte Carlo with 50 and 1000 draws and
//! of the closed form over the thesis' 51 x 51 grid, five runs each, measured in this
//! process on one thread; for the thesis' criterion (`pairwise-mc` / `pairwise`) and the
//! exact one (`exact-mc` / `exact`).

use std::fmt::Write as _;
use std::hint::black_box;
use std::time::Instant;

use localization::solvability::{Method, NoiseParams, TriadUncertainty, solvability};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;

use super::ch7::{area_grid, equilateral_triad};
use super::error::{FiguresError, write_file};
use super::figure::{Section, Settings};

/// Runs per method, as in the thesis.
pub const RUNS: usize = 5;

/// The thesis' means (Table 7.1, line 1425): MC 50, MC 1000, closed form, s per point.
pub const THESIS_MEAN_S: [f64; 3] = [0.00116, 0.02528, 2.25144e-5];

/// The timed methods: (method, draws, column name). Draws are 0 for the closed forms.
pub const METHODS: [(Method, usize, &str); 6] = [
    (Method::PairwiseMc, 50, "pairwise-mc 50"),
    (Method::PairwiseMc, 1000, "pairwise-mc 1000"),
    (Method::Pairwise, 0, "pairwise"),
    (Method::ExactMc, 50, "exact-mc 50"),
    (Method::ExactMc, 1000, "exact-mc 1000"),
    (Method::Exact, 0, "exact"),
];

/// A time as the CSV holds it (six significant digits), so that the ratios below are
/// exactly what a reader of the CSV computes.
fn as_in_csv(v: f64) -> f64 {
    format!("{v:.5e}").parse().unwrap_or(v)
}

/// Mean seconds per point of `method` over `points`, one pass, one thread, fresh draws per
/// point.
fn time_pass(
    triad: &TriadUncertainty,
    points: &[Vector3<f64>],
    method: Method,
    samples: usize,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<f64, FiguresError> {
    let start = Instant::now();
    let mut sum = 0.0;
    for p in points {
        sum += solvability(triad, black_box(p), method, samples, rng)?;
    }
    black_box(sum);
    Ok(start.elapsed().as_secs_f64() / points.len() as f64)
}

/// The ratio of the means of two columns.
pub fn ratio(times: &[[f64; RUNS]], numerator: usize, denominator: usize) -> f64 {
    let mean = |c: usize| times[c].iter().sum::<f64>() / RUNS as f64;
    mean(numerator) / mean(denominator)
}

/// Measures, writes `table_7_1.csv` and returns the section.
pub fn make(settings: &Settings) -> Result<Section, FiguresError> {
    let triad = equilateral_triad(&NoiseParams::default())?;
    let points = area_grid(51, &[1.25]).points()?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(71);
    let mut times = [[0.0; RUNS]; METHODS.len()];
    for (c, &(method, samples, _)) in METHODS.iter().enumerate() {
        // One pass unmeasured: caches and branch predictors as in the runs after it.
        time_pass(&triad, &points, method, samples, &mut rng)?;
        for run in 0..RUNS {
            times[c][run] = as_in_csv(time_pass(&triad, &points, method, samples, &mut rng)?);
        }
    }
    let mut csv = String::from("method,draws,run,mean_s_per_point\n");
    for (c, &(method, samples, _)) in METHODS.iter().enumerate() {
        for run in 0..RUNS {
            let _ = writeln!(csv, "{method},{samples},{},{:.5e}", run + 1, times[c][run]);
        }
    }
    write_file(&settings.path("table_7_1.csv"), &csv)?;
    Ok(Section {
        heading: "Table 7.1: solvability execution time, Monte Carlo against the closed form".into(),
        body: body(&times, points.len()),
    })
}

/// The markdown of the table and its ratios.
fn body(times: &[[f64; RUNS]], n_points: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Thesis (line 1414): the times are \"the mean of 2601 positions p_u\" and \"the closed form \
         formula is extremely fast compared to the Montecarlo method\"; its means (line 1425) are \
         1.16 ms (MC 50), 25.28 ms (MC 1000) and 22.5 µs (closed form), ratios **51.5x** and \
         **1,123x** (MATLAB).\n\n\
         Here: the equilateral formation of side 3.0 m, sigma_p = sigma_l = 0.1 m, the mean over \
         the {n_points} points of the thesis' 51 x 51 grid (20 x 20 m at z = 1.25 m), fresh draws \
         at every point as the thesis drew them, one thread, {RUNS} runs after one unmeasured \
         pass, measured each time `mrl figures` runs (so this table is the one output that \
         changes between runs). Data: [table_7_1.csv](table_7_1.csv).\n"
    );
    s.push_str("| run |");
    for (_, _, name) in METHODS {
        let _ = write!(s, " {name} [µs] |");
    }
    s.push_str("\n|---|");
    s.push_str(&"---:|".repeat(METHODS.len()));
    s.push('\n');
    for run in 0..RUNS {
        let _ = write!(s, "| {} |", run + 1);
        for col in times {
            let _ = write!(s, " {:.3} |", col[run] * 1e6);
        }
        s.push('\n');
    }
    s.push_str("| mean |");
    for col in times {
        let _ = write!(s, " {:.3} |", col.iter().sum::<f64>() / RUNS as f64 * 1e6);
    }
    s.push_str("\n\n| ratio | here | thesis |\n|---|---:|---:|\n");
    let thesis = [
        THESIS_MEAN_S[0] / THESIS_MEAN_S[2],
        THESIS_MEAN_S[1] / THESIS_MEAN_S[2],
    ];
    let rows = [
        ("pairwise-mc 50 / pairwise", ratio(times, 0, 2), Some(thesis[0])),
        ("pairwise-mc 1000 / pairwise", ratio(times, 1, 2), Some(thesis[1])),
        ("exact-mc 50 / exact", ratio(times, 3, 5), None),
        ("exact-mc 1000 / exact", ratio(times, 4, 5), None),
    ];
    for (name, here, thesis) in rows {
        let t = thesis.map_or("-".to_string(), |t| format!("{t:.1}x"));
        let _ = writeln!(s, "| {name} | {here:.1}x | {t} |");
    }
    let (r50, r1000) = (rows[0].1, rows[1].1);
    let verdict = if r50 > 1.0 && r1000 > r50 {
        "reproduced in direction, differs in size"
    } else {
        "contradicted"
    };
    let _ = writeln!(
        s,
        "\n**Verdict: {verdict}.** The closed form is {r50:.1}x faster than Monte Carlo with 50 \
         draws and {r1000:.1}x faster than with 1000 (thesis 51.5x and 1,123x). MC 1000 / MC 50 \
         is {:.1} here against the draw ratio 20 (thesis {:.1}): Monte Carlo costs in proportion \
         to its draws in both. The sizes differ: the closed form takes {:.3} µs a point \
         here against the thesis' 22.5 µs (compiled code against MATLAB), a larger speed-up \
         than Monte Carlo's, so the ratios are {:.1}x and {:.1}x the thesis'. The exact criterion's closed form \
         (third-cumulant approximation) costs {:.1}x the pairwise one.",
        r1000 / r50,
        THESIS_MEAN_S[1] / THESIS_MEAN_S[0],
        times[2].iter().sum::<f64>() / RUNS as f64 * 1e6,
        r50 / thesis[0],
        r1000 / thesis[1],
        ratio(times, 5, 2),
    );
    s
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn thesis_ratios_are_51_5_and_1123() {
        let r50 = THESIS_MEAN_S[0] / THESIS_MEAN_S[2];
        let r1000 = THESIS_MEAN_S[1] / THESIS_MEAN_S[2];
        assert!((r50 - 51.5).abs() < 0.05, "{r50}");
        assert!((r1000 - 1122.8).abs() < 0.1, "{r1000}");
    }

    #[test]
    fn ratio_divides_the_column_means() {
        let t = [[2.0; RUNS], [4.0, 4.0, 4.0, 4.0, 9.0], [1.0; RUNS]];
        assert!((ratio(&t, 1, 2) - 5.0).abs() < 1e-12);
        assert!((ratio(&t, 0, 2) - 2.0).abs() < 1e-12);
    }
}
