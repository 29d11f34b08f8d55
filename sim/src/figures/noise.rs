//! Figs 7.20-7.22: the solvable share of the 1.25 m plane as sigma_p and sigma_l each sweep
//! 0.01-0.3 m (the other fixed at 0.1 m), for the thesis' `pairwise` criterion and the
//! `exact` one, and the maps at sigma_l = 0.01 m and 0.3 m.

use std::fmt::Write as _;

use localization::solvability::{Method, NoiseParams};

use super::ch7::{
    area_grid, axes, equilateral, equilateral_triad, maps_csv, per_point_map, planar, share_at_least,
};
use super::error::{FiguresError, write_file};
use super::figure::{Section, Settings};
use super::maps::SM_THRES;
use super::plot::{Heatmap, LineChart, Series, canvas, draw_colour_bar, draw_heatmap, draw_lines, finish};
use super::style::csv_number;

/// The swept sigmas (m): 0.01 to 0.30 every 0.01.
pub fn sigmas_m() -> Vec<f64> {
    (1..=30).map(|i| f64::from(i) / 100.0).collect()
}

/// The fixed value of the other sigma (m), the thesis' 0.1 m.
pub const FIXED_SIGMA_M: f64 = 0.1;

/// The two methods compared.
const METHODS: [Method; 2] = [Method::Pairwise, Method::Exact];

/// One sweep: which sigma moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Swept {
    /// sigma_p, the station position noise (x, y).
    P,
    /// sigma_l, the range noise.
    L,
}

fn noise(swept: Swept, sigma_m: f64) -> NoiseParams {
    match swept {
        Swept::P => NoiseParams {
            sigma_p_m: sigma_m,
            sigma_pz_m: 0.0,
            sigma_l_m: FIXED_SIGMA_M,
        },
        Swept::L => NoiseParams {
            sigma_p_m: FIXED_SIGMA_M,
            sigma_pz_m: 0.0,
            sigma_l_m: sigma_m,
        },
    }
}

/// Computes the sweeps and maps, writes the PNG and CSVs, returns the section.
pub fn make(settings: &Settings) -> Result<Section, FiguresError> {
    let name = "fig_7_20_to_7_22";
    let grid = area_grid(51, &[1.25]);
    let points = grid.points()?;
    let sigmas = sigmas_m();
    // shares[method][swept][sigma]
    let mut shares = [[vec![], vec![]], [vec![], vec![]]];
    for (m, &method) in METHODS.iter().enumerate() {
        for (w, swept) in [Swept::P, Swept::L].into_iter().enumerate() {
            for &s in &sigmas {
                let triad = equilateral_triad(&noise(swept, s))?;
                shares[m][w].push(share_at_least(
                    &per_point_map(&triad, &points, method, 0, 0)?,
                    SM_THRES,
                ));
            }
        }
    }
    let mut csv =
        String::from("sigma_m,pairwise_vs_sigma_p,pairwise_vs_sigma_l,exact_vs_sigma_p,exact_vs_sigma_l\n");
    for (i, s) in sigmas.iter().enumerate() {
        let _ = writeln!(
            csv,
            "{},{},{},{},{}",
            csv_number(*s),
            csv_number(shares[0][0][i]),
            csv_number(shares[0][1][i]),
            csv_number(shares[1][0][i]),
            csv_number(shares[1][1][i])
        );
    }
    write_file(&settings.path(&format!("{name}_shares.csv")), &csv)?;

    // The maps at sigma_l = 0.01 m and 0.3 m (Figs 7.21, 7.22), 101 x 101.
    let mgrid = area_grid(101, &[1.25]);
    let mpoints = mgrid.points()?;
    let mut maps = Vec::new();
    let mut titles = Vec::new();
    for method in METHODS {
        for (fig, s) in [("7.21", 0.01), ("7.22", 0.3)] {
            let triad = equilateral_triad(&noise(Swept::L, s))?;
            maps.push(per_point_map(&triad, &mpoints, method, 0, 0)?);
            titles.push(format!("Fig. {fig}: {method}, sigma_l = {s} m"));
        }
    }
    let refs: Vec<&[f64]> = maps.iter().map(Vec::as_slice).collect();
    write_file(
        &settings.path(&format!("{name}_maps.csv")),
        &maps_csv(
            &mpoints,
            &[
                "pairwise_sigma_l_0.01",
                "pairwise_sigma_l_0.3",
                "exact_sigma_l_0.01",
                "exact_sigma_l_0.3",
            ],
            &refs,
        ),
    )?;
    draw(settings, name, &sigmas, &shares, &mgrid, &maps, &titles)?;
    Ok(Section {
        heading: "Figs 7.20-7.22: solvability against the station noise sigma_p and the range noise sigma_l"
            .into(),
        body: body(name, &sigmas, &shares),
    })
}

#[allow(clippy::too_many_arguments)]
fn draw(
    settings: &Settings,
    name: &str,
    sigmas: &[f64],
    shares: &[[Vec<f64>; 2]; 2],
    grid: &localization::solvability::MapGrid,
    maps: &[Vec<f64>],
    titles: &[String],
) -> Result<(), FiguresError> {
    let path = settings.path(&format!("{name}.png"));
    let size = (2200, 1000);
    let root = canvas(&path, size)?;
    let (body, foot) = root.split_vertically(size.1 - 40);
    let (left, right) = body.split_horizontally(900);
    let mut series = Vec::new();
    for (m, method) in METHODS.iter().enumerate() {
        for (w, what) in ["sigma_p", "sigma_l"].iter().enumerate() {
            series.push(Series {
                label: format!("{method}, {what} swept"),
                points: sigmas.iter().copied().zip(shares[m][w].iter().copied()).collect(),
                colour: 2 * m + w,
            });
        }
    }
    draw_lines(
        &left,
        &LineChart {
            title: "Fig. 7.20-7.22: solvable share at z = 1.25 m (other sigma 0.1 m)".into(),
            x_desc: "swept sigma [m]",
            y_desc: "share of the 20 x 20 m plane with SM >= 0.97",
            series: &series,
            x_range: (0.0, 0.31),
            y_range: (0.0, 1.0),
            marks: &[],
            dots: true,
        },
        &path,
    )?;
    let (maps_area, bar) = right.split_horizontally(1300 - 110);
    let (xs, ys) = axes(grid)?;
    let st = planar(&equilateral());
    for ((v, title), area) in maps.iter().zip(titles).zip(maps_area.split_evenly((2, 2)).iter()) {
        draw_heatmap(
            area,
            &Heatmap {
                title: title.clone(),
                xs: &xs,
                ys: &ys,
                values: v,
                stations: &st,
            },
            &path,
        )?;
    }
    draw_colour_bar(&bar, "SM", &path)?;
    finish(
        &root,
        &foot,
        "Figs 7.20-7.22: equilateral triad (side 3.0 m), z = 1.25 m, 20 x 20 m; left the share against each sigma, right the maps at sigma_l 0.01 and 0.3 m (sigma_p 0.1 m)",
        &path,
    )
}

/// Largest minus smallest of `v`.
fn span(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NEG_INFINITY, f64::max) - v.iter().copied().fold(f64::INFINITY, f64::min)
}

fn body(name: &str, sigmas: &[f64], shares: &[[Vec<f64>; 2]; 2]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Thesis: Fig. 7.20 (line 1470) \"the errors in positions do not affect the solvability\"; \
         line 1472 \"if the errors in distance measurements change, then the solvability is \
         greatly affected\"; Fig. 7.21 (line 1482) sigma_l = 0.01: \"the solvability is greatly \
         increased\"; Fig. 7.22 (line 1486) sigma_l = 0.3: \"only a small region can be \
         calculated\".\n\n![Figs 7.20-7.22]({name}.png)\n\n\
         Data: [{name}_shares.csv]({name}_shares.csv) (51 x 51 points per sigma, 0.4 m apart), \
         [{name}_maps.csv]({name}_maps.csv) (101 x 101).\n\n\
         | share SM >= 0.97 | sigma = {} m | 0.1 m | {} m | span over 0.01-0.3 m |\n|---|---:|---:|---:|---:|",
        sigmas[0],
        sigmas[sigmas.len() - 1]
    );
    let at = |v: &[f64], sigma: f64| {
        sigmas
            .iter()
            .position(|&x| (x - sigma).abs() < 1e-9)
            .map_or(f64::NAN, |i| v[i])
    };
    let mut verdicts = Vec::new();
    for (m, method) in METHODS.iter().enumerate() {
        for (w, what) in ["sigma_p", "sigma_l"].iter().enumerate() {
            let v = &shares[m][w];
            let _ = writeln!(
                s,
                "| {method}, {what} swept | {:.4} | {:.4} | {:.4} | {:.4} |",
                v[0],
                at(v, 0.1),
                v[v.len() - 1],
                span(v)
            );
        }
        let (sp, sl) = (span(&shares[m][0]), span(&shares[m][1]));
        verdicts.push((method, sp, sl));
    }
    s.push('\n');
    for (m, (method, sp, sl)) in verdicts.iter().enumerate() {
        let ratio = sp / sl.max(1e-12);
        let verdict = if ratio < 0.25 && *sl > 0.1 {
            "reproduced"
        } else if ratio > 0.75 {
            "contradicted"
        } else {
            "differs"
        };
        let gap = shares[m][0]
            .iter()
            .zip(&shares[m][1])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let _ = writeln!(
            s,
            "**Verdict ({method}): {verdict}.** Over 0.01-0.3 m the solvable share moves by \
             {sp:.4} as sigma_p sweeps and by {sl:.4} as sigma_l sweeps (ratio {ratio:.2}); at \
             equal sigma the two curves differ by at most {gap:.4}.\n"
        );
    }
    let _ = writeln!(
        s,
        "What the numbers say about \"sigma_p does not affect, sigma_l greatly does\": on this \
         formation station noise and range noise weigh the same. In the pairwise model \
         (Eq. 7.10-7.12) station noise reaches a pair of spheres only through their centre \
         distance d, whose variance is 2 sigma_p^2 along a horizontal baseline, and range noise \
         through r and R, sigma_l^2 each; the failure terms r + R - d, d - r + R, d + r - R all \
         have variance 2 sigma_l^2 + 2 sigma_p^2, symmetric in the two sigmas. The exact \
         criterion adds the height condition, in which station noise acts nearly the same way. \
         The thesis' Fig. 7.20 statement does not follow from its own model; a larger sigma_p \
         shrinks the solvable region as much as a larger sigma_l."
    );
    s
}
