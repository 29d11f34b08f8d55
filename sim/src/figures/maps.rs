//! Figs 7.9-7.11 (one map by Monte Carlo with 50 and 1000 draws and by the closed form),
//! Figs 7.15-7.16 (map addition over triads, Eq. 7.20) and Figs 7.17-7.19 (thresholded
//! planes at 1.25 m and 3 m, and their stack from 0 to 5 m).

use std::fmt::Write as _;
use std::path::Path;

use localization::solvability::{MapGrid, MapParams, Method, NoiseParams, SolvabilityMapper};
use nalgebra::Vector3;
use plotters::prelude::*;

use super::ch7::{
    area_grid, axes, equilateral, equilateral_triad, maps_csv, mean, per_point_map, planar, share_at_least,
};
use super::error::{FiguresError, draw_error, write_file};
use super::figure::{Section, Settings};
use super::plot::{Heatmap, canvas, draw_colour_bar, draw_heatmap, finish};
use super::style::{LABEL_PX, TITLE_PX, map_colour};

/// SM_thres of Figs 7.17-7.19 (line 1453).
pub const SM_THRES: f64 = 0.97;

/// Map panels (px).
const PANEL_PX: (u32, u32) = (520, 520);

/// Draws `panels` in a grid of `cols` columns with a colour bar and `footer`.
fn draw_maps(path: &Path, cols: usize, panels: &[Heatmap<'_>], footer: &str) -> Result<(), FiguresError> {
    let rows = panels.len().div_ceil(cols);
    let bar_px = 110;
    let size = (PANEL_PX.0 * cols as u32 + bar_px, PANEL_PX.1 * rows as u32 + 40);
    let root = canvas(path, size)?;
    let (body, foot) = root.split_vertically(size.1 - 40);
    let (maps, bar) = body.split_horizontally(size.0 - bar_px);
    for (panel, area) in panels.iter().zip(maps.split_evenly((rows, cols)).iter()) {
        draw_heatmap(area, panel, path)?;
    }
    draw_colour_bar(&bar, "SM", path)?;
    finish(&root, &foot, footer, path)
}

/// Panels of titled maps over the same grid and stations.
fn heatmaps<'a>(
    data: &'a [(String, Vec<f64>)],
    xs: &'a [f64],
    ys: &'a [f64],
    stations: &'a [(f64, f64)],
) -> Vec<Heatmap<'a>> {
    data.iter()
        .map(|(title, values)| Heatmap {
            title: title.clone(),
            xs,
            ys,
            values,
            stations,
        })
        .collect()
}

/// Figs 7.9-7.11: `pairwise-mc` with 50 and 1000 fresh draws per point and the closed form
/// `pairwise` over the 20 x 20 m area at 1.25 m, 101 x 101 points.
pub fn make_methods(settings: &Settings) -> Result<Section, FiguresError> {
    let grid = area_grid(101, &[1.25]);
    let points = grid.points()?;
    let triad = equilateral_triad(&NoiseParams::default())?;
    let mc50 = per_point_map(&triad, &points, Method::PairwiseMc, 50, 9_000_000)?;
    let mc1000 = per_point_map(&triad, &points, Method::PairwiseMc, 1000, 10_000_000)?;
    let closed = per_point_map(&triad, &points, Method::Pairwise, 0, 0)?;
    let name = "fig_7_9_to_7_11";
    write_file(
        &settings.path(&format!("{name}.csv")),
        &maps_csv(
            &points,
            &["sm_mc50", "sm_mc1000", "sm_closed"],
            &[&mc50, &mc1000, &closed],
        ),
    )?;
    let (xs, ys) = axes(&grid)?;
    let stations = planar(&equilateral());
    let data = [
        ("Fig. 7.9: pairwise-mc, 50 draws".to_string(), mc50.clone()),
        ("Fig. 7.10: pairwise-mc, 1000 draws".to_string(), mc1000.clone()),
        ("Fig. 7.11: pairwise closed form".to_string(), closed.clone()),
    ];
    let panels = heatmaps(&data, &xs, &ys, &stations);
    draw_maps(
        &settings.path(&format!("{name}.png")),
        3,
        &panels,
        "Figs 7.9-7.11: SM of the equilateral triad (side 3.0 m) at z = 1.25 m, sigma_p = sigma_l = 0.1 m, 20 x 20 m",
    )?;
    let err = |v: &[f64]| {
        mean(
            &v.iter()
                .zip(&closed)
                .map(|(a, b)| (a - b).abs())
                .collect::<Vec<_>>(),
        )
    };
    let (e50, e1000) = (err(&mc50), err(&mc1000));
    let worst = |v: &[f64]| {
        v.iter()
            .zip(&closed)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let mut body = String::new();
    let _ = writeln!(
        body,
        "Thesis: Fig. 7.9 (line 1397) \"50 iterations are not enough to get a good result for the \
         solvability\"; Fig. 7.10 (line 1404) 1000 iterations a good approximation; Fig. 7.11 \
         (line 1407) \"the closed form formula gives an exact result\". The thesis' Monte Carlo \
         is Eq. 7.2 (every pair of spheres meets) and its closed form Eq. 7.19: here \
         `pairwise-mc` with fresh draws at every point and `pairwise`.\n\n\
         ![Figs 7.9-7.11]({name}.png)\n\n\
         Data: [{name}.csv]({name}.csv) (101 x 101 points, 0.2 m apart).\n\n\
         | map | mean SM | share SM >= 0.97 | mean abs(SM - closed form) | worst |\n|---|---:|---:|---:|---:|\n\
         | MC 50 | {:.4} | {:.4} | {e50:.4} | {:.4} |\n\
         | MC 1000 | {:.4} | {:.4} | {e1000:.4} | {:.4} |\n\
         | closed form | {:.4} | {:.4} | 0 | 0 |\n",
        mean(&mc50),
        share_at_least(&mc50, SM_THRES),
        worst(&mc50),
        mean(&mc1000),
        share_at_least(&mc1000, SM_THRES),
        worst(&mc1000),
        mean(&closed),
        share_at_least(&closed, SM_THRES),
    );
    let verdict = if e50 > 2.0 * e1000 {
        "reproduced"
    } else {
        "differs"
    };
    let _ = writeln!(
        body,
        "**Verdict: {verdict}.** With 50 draws the map is off the closed form by {e50:.4} on \
         average ({:.1}x the error with 1000 draws, {e1000:.4}; Monte Carlo's standard error \
         shrinks as 1/sqrt(draws), sqrt(20) = 4.5). The closed form agrees with MC 1000 \
         within its noise; it is exact for the pairwise criterion only (the tests in \
         localization/tests/solvability_methods.rs bound the difference), and the pairwise \
         criterion itself is necessary but not sufficient (see Figs 7.20-7.22's `exact`).",
        e50 / e1000.max(1e-12)
    );
    Ok(Section {
        heading: "Figs 7.9-7.11: the same map by Monte Carlo (50, 1000 draws) and the closed form".into(),
        body,
    })
}

/// Five robots on a triangular lattice, 3.0 m apart: triads f123 and f134 mirror each other
/// about the x axis, f235 adjoins f123. The thesis' Figs 7.15-7.16 add SM_123, SM_134 and
/// SM_235 (line 1443, 1448) without giving positions; these are chosen to match "two
/// mirrored formations".
pub const LATTICE_M: [[f64; 3]; 5] = [
    [-1.5, 0.0, 0.0],
    [0.0, 2.598, 0.0],
    [1.5, 0.0, 0.0],
    [0.0, -2.598, 0.0],
    [3.0, 2.598, 0.0],
];

/// Figs 7.15-7.16: the closed-form SM of f123, of f134, their addition (Eq. 7.20, the
/// maximum) and the addition of f235 as well, at 1.25 m.
pub fn make_addition(settings: &Settings) -> Result<Section, FiguresError> {
    let stations: Vec<Vector3<f64>> = LATTICE_M.iter().map(|p| Vector3::new(p[0], p[1], p[2])).collect();
    let grid = area_grid(101, &[1.25]);
    let points = grid.points()?;
    let sets: [(&str, Vec<[usize; 3]>); 4] = [
        ("SM_123", vec![[1, 2, 3]]),
        ("SM_134", vec![[1, 3, 4]]),
        ("Fig. 7.15: max(SM_123, SM_134)", vec![[1, 2, 3], [1, 3, 4]]),
        (
            "Fig. 7.16: max(SM_123, SM_134, SM_235)",
            vec![[1, 2, 3], [1, 3, 4], [2, 3, 5]],
        ),
    ];
    let mut maps = Vec::new();
    for (_, triads) in &sets {
        let params = MapParams {
            method: Method::Pairwise,
            triads: Some(triads.clone()),
            ..MapParams::default()
        };
        maps.push(SolvabilityMapper::new(&stations, &params)?.map(&points)?.sm);
    }
    let name = "fig_7_15_7_16";
    let refs: Vec<&[f64]> = maps.iter().map(Vec::as_slice).collect();
    write_file(
        &settings.path(&format!("{name}.csv")),
        &maps_csv(
            &points,
            &["sm_123", "sm_134", "sm_123_134", "sm_123_134_235"],
            &refs,
        ),
    )?;
    let (xs, ys) = axes(&grid)?;
    let st = planar(&stations);
    let data: Vec<(String, Vec<f64>)> = sets
        .iter()
        .zip(&maps)
        .map(|((title, _), v)| ((*title).to_string(), v.clone()))
        .collect();
    let panels = heatmaps(&data, &xs, &ys, &st);
    draw_maps(
        &settings.path(&format!("{name}.png")),
        2,
        &panels,
        "Figs 7.15-7.16: map addition (Eq. 7.20), pairwise closed form, five robots 3.0 m apart, z = 1.25 m, sigma 0.1 m",
    )?;
    let shares: Vec<f64> = maps.iter().map(|m| share_at_least(m, SM_THRES)).collect();
    let means: Vec<f64> = maps.iter().map(|m| mean(m)).collect();
    let mut body = String::new();
    let _ = writeln!(
        body,
        "Thesis: Fig. 7.15 (line 1445) two mirrored formations' maps \"complement each other \
         increasing the solvability\"; Fig. 7.16 (line 1448) \"just by adding a third formation \
         the solvability greatly increases\". Eq. 7.20 takes the maximum over triads at each \
         point.\n\n![Figs 7.15-7.16]({name}.png)\n\nData: [{name}.csv]({name}.csv).\n\n\
         | map | mean SM | share SM >= 0.97 |\n|---|---:|---:|"
    );
    for (((title, _), m), sh) in sets.iter().zip(&means).zip(&shares) {
        let _ = writeln!(body, "| {title} | {m:.4} | {sh:.4} |");
    }
    let gain2 = shares[2] - shares[0].max(shares[1]);
    let gain3 = shares[3] - shares[2];
    let verdict = if gain2 > 0.0 && gain3 > 0.0 {
        "reproduced"
    } else {
        "differs"
    };
    let _ = writeln!(
        body,
        "\n**Verdict: {verdict}.** Adding f134 to f123 raises the solvable share (SM >= 0.97) by \
         {gain2:+.4} over the better of the two alone, adding f235 by {gain3:+.4} more. The \
         maximum of Eq. 7.20 is a lower bound of \"some triad solves\" (see \
         `SolvabilityMapper::best`)."
    );
    Ok(Section {
        heading: "Figs 7.15-7.16: addition of two and three triads' maps (Eq. 7.20)".into(),
        body,
    })
}

/// Heights of the Fig. 7.19 stack (m): 0 to 5 every 0.5.
fn stack_heights() -> Vec<f64> {
    (0..=10).map(|i| 0.5 * i as f64).collect()
}

/// Figs 7.17-7.19: the closed-form map at 1.25 m and 3 m with its SM_thres = 97 % plane,
/// for `pairwise` and `exact`, and the stack of thresholded planes 0-5 m.
pub fn make_threshold(settings: &Settings) -> Result<Section, FiguresError> {
    let triad = equilateral_triad(&NoiseParams::default())?;
    let name = "fig_7_17_to_7_19";
    let plane = area_grid(101, &[1.25, 3.0]);
    let points = plane.points()?;
    let n_slice = points.len() / 2;
    let pairwise = per_point_map(&triad, &points, Method::Pairwise, 0, 0)?;
    let exact = per_point_map(&triad, &points, Method::Exact, 0, 0)?;
    let thres = |v: &[f64]| {
        v.iter()
            .map(|&s| f64::from(u8::from(s >= SM_THRES)))
            .collect::<Vec<f64>>()
    };
    let (tp, te) = (thres(&pairwise), thres(&exact));
    write_file(
        &settings.path(&format!("{name}_planes.csv")),
        &maps_csv(&points, &["sm_pairwise", "sm_exact"], &[&pairwise, &exact]),
    )?;
    let (xs, ys) = axes(&plane)?;
    let st = planar(&equilateral());
    let slice = |v: &[f64], k: usize| v[k * n_slice..(k + 1) * n_slice].to_vec();
    let data: Vec<(String, Vec<f64>)> = vec![
        ("7.17(a) pairwise, z = 1.25 m".into(), slice(&pairwise, 0)),
        ("7.17(b) pairwise >= 97 %, 1.25 m".into(), slice(&tp, 0)),
        ("7.18(a) pairwise, z = 3 m".into(), slice(&pairwise, 1)),
        ("7.18(b) pairwise >= 97 %, 3 m".into(), slice(&tp, 1)),
        ("exact, z = 1.25 m".into(), slice(&exact, 0)),
        ("exact >= 97 %, 1.25 m".into(), slice(&te, 0)),
        ("exact, z = 3 m".into(), slice(&exact, 1)),
        ("exact >= 97 %, 3 m".into(), slice(&te, 1)),
    ];
    let panels = heatmaps(&data, &xs, &ys, &st);
    draw_maps(
        &settings.path(&format!("{name}_planes.png")),
        4,
        &panels,
        "Figs 7.17-7.18: SM and SM plane (SM_thres = 97 %) at 1.25 m and 3 m, equilateral triad, sigma 0.1 m; top pairwise (thesis), bottom exact",
    )?;

    // Fig. 7.19: the stack, 41 x 41 per height.
    let stack = area_grid(41, &stack_heights());
    let spoints = stack.points()?;
    let sp = per_point_map(&triad, &spoints, Method::Pairwise, 0, 0)?;
    let se = per_point_map(&triad, &spoints, Method::Exact, 0, 0)?;
    write_file(
        &settings.path(&format!("{name}_stack.csv")),
        &maps_csv(&spoints, &["sm_pairwise", "sm_exact"], &[&sp, &se]),
    )?;
    draw_stack(
        &settings.path(&format!("{name}_stack.png")),
        &stack,
        &[("pairwise", &sp), ("exact", &se)],
    )?;

    let share = |v: &[f64], k: usize| share_at_least(&v[k * n_slice..(k + 1) * n_slice], SM_THRES);
    let per_slice = stack.x.count()? * stack.y.count()?;
    let heights = stack_heights();
    let mut body = String::new();
    let _ = writeln!(
        body,
        "Thesis: Fig. 7.17 (line 1455) \"the solvability only has two values, 0 and 1\" once \
         thresholded at 97 %; Fig. 7.18 (line 1460) \"at different heights, the same threshold \
         gives a different solvability\"; Fig. 7.19 (line 1465) stacked planes 0-5 m, \"the \
         solvable areas are everywhere above the mountains\".\n\n\
         ![Figs 7.17-7.18]({name}_planes.png)\n\n![Fig. 7.19]({name}_stack.png)\n\n\
         Data: [{name}_planes.csv]({name}_planes.csv) (101 x 101 per height), \
         [{name}_stack.csv]({name}_stack.csv) (41 x 41 per height, coarse so that the stack \
         stays readable).\n\n\
         | solvable share (SM >= 0.97) | 1.25 m | 3 m |\n|---|---:|---:|\n\
         | pairwise | {:.4} | {:.4} |\n| exact | {:.4} | {:.4} |\n",
        share(&pairwise, 0),
        share(&pairwise, 1),
        share(&exact, 0),
        share(&exact, 1)
    );
    body.push_str("\n| z [m] |");
    for z in &heights {
        let _ = write!(body, " {z} |");
    }
    body.push_str("\n|---|");
    body.push_str(&"---:|".repeat(heights.len()));
    let mut monotone = Vec::new();
    for (label, v) in [("pairwise", &sp), ("exact", &se)] {
        let _ = write!(body, "\n| {label} |");
        for k in 0..heights.len() {
            let _ = write!(
                body,
                " {:.3} |",
                share_at_least(&v[k * per_slice..(k + 1) * per_slice], SM_THRES)
            );
        }
        monotone.push(monotone_columns(v, per_slice, heights.len()));
    }
    let differs = (share(&pairwise, 0) - share(&pairwise, 1)).abs() > 0.01;
    let _ = writeln!(
        body,
        "\n\nColumns (x, y) whose solvability, once reached, holds at every greater height: \
         pairwise {:.4}, exact {:.4} of all columns.\n\n\
         **Verdict: {}.** The same threshold gives a solvable share of {:.4} at 1.25 m and {:.4} \
         at 3 m (pairwise), {:.4} and {:.4} (exact). \"Everywhere above the mountains\" holds \
         for {:.1} % of the (x, y) columns with the pairwise criterion and {:.1} % with the \
         exact one over 0-5 m; the exact criterion's solvable region starts higher (share \
         {:.3} at 0.5 m against pairwise {:.3}).",
        monotone[0],
        monotone[1],
        if differs { "reproduced" } else { "differs" },
        share(&pairwise, 0),
        share(&pairwise, 1),
        share(&exact, 0),
        share(&exact, 1),
        100.0 * monotone[0],
        100.0 * monotone[1],
        share_at_least(&se[per_slice..2 * per_slice], SM_THRES),
        share_at_least(&sp[per_slice..2 * per_slice], SM_THRES),
    );
    Ok(Section {
        heading: "Figs 7.17-7.19: thresholded planes at 1.25 m and 3 m, and the stack 0-5 m".into(),
        body,
    })
}

/// Fraction of (x, y) columns of a `[z][y][x]` stack whose thresholded solvability never
/// drops from solvable to unsolvable going up.
fn monotone_columns(sm: &[f64], per_slice: usize, nz: usize) -> f64 {
    let ok = (0..per_slice)
        .filter(|&i| {
            let col: Vec<bool> = (0..nz).map(|k| sm[k * per_slice + i] >= SM_THRES).collect();
            col.windows(2).all(|w| !w[0] || w[1])
        })
        .count();
    ok as f64 / per_slice.max(1) as f64
}

/// Fig. 7.19 as an isometric stack: each height's solvable cells as parallelograms, shaded
/// by height (dark low, light high), one panel per method.
fn draw_stack(path: &Path, grid: &MapGrid, maps: &[(&str, &[f64])]) -> Result<(), FiguresError> {
    let e = draw_error(path);
    let (xs, ys) = axes(grid)?;
    let (nx, ny) = (xs.len(), ys.len());
    let heights = &grid.z_m;
    let half = if nx > 1 { 0.5 * (xs[1] - xs[0]) } else { 0.5 };
    // Screen = (x + 0.5 y, 0.35 y + 4 z): y recedes up and to the right.
    let project = |x: f64, y: f64, z: f64| (x + 0.5 * y, 0.35 * y + 4.0 * z);
    let size = (760 * maps.len() as u32, 820);
    let root = canvas(path, size)?;
    let (body, foot) = root.split_vertically(size.1 - 40);
    for ((label, sm), area) in maps.iter().zip(body.split_evenly((1, maps.len())).iter()) {
        let mut ctx = ChartBuilder::on(area)
            .caption(
                format!("Fig. 7.19: {label}, SM >= 97 %, z = 0-5 m"),
                ("sans-serif", TITLE_PX),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(-16.0..16.0, -5.0..25.0)
            .map_err(&e)?;
        ctx.configure_mesh()
            .disable_mesh()
            .x_desc("x + y/2 [m] (isometric)")
            .y_desc("4 z + 0.35 y [m] (isometric)")
            .label_style(("sans-serif", LABEL_PX))
            .draw()
            .map_err(&e)?;
        for (k, &z) in heights.iter().enumerate() {
            let shade = map_colour(k as f64 / (heights.len().max(2) - 1) as f64);
            let outline = [
                (-10.0, -10.0),
                (10.0, -10.0),
                (10.0, 10.0),
                (-10.0, 10.0),
                (-10.0, -10.0),
            ]
            .map(|(x, y)| project(x, y, z));
            ctx.draw_series(std::iter::once(PathElement::new(
                outline.to_vec(),
                BLACK.mix(0.3),
            )))
            .map_err(&e)?;
            // Back rows first so that nearer cells cover farther ones.
            let cells = (0..ny).rev().flat_map(|iy| (0..nx).map(move |ix| (ix, iy)));
            ctx.draw_series(
                cells
                    .filter(|&(ix, iy)| sm[k * nx * ny + iy * nx + ix] >= SM_THRES)
                    .map(|(ix, iy)| {
                        let (x, y) = (xs[ix], ys[iy]);
                        let corners = [
                            project(x - half, y - half, z),
                            project(x + half, y - half, z),
                            project(x + half, y + half, z),
                            project(x - half, y + half, z),
                        ];
                        Polygon::new(corners.to_vec(), shade.filled())
                    }),
            )
            .map_err(&e)?;
            ctx.draw_series(std::iter::once(Text::new(
                format!("{z} m"),
                project(10.5, -10.0, z),
                ("sans-serif", LABEL_PX).into_font(),
            )))
            .map_err(&e)?;
        }
    }
    finish(
        &root,
        &foot,
        "Fig. 7.19: solvable cells (SM >= 97 %) of the equilateral triad at 0, 0.5, ..., 5 m, shaded by height (viridis), 41 x 41 per height",
        path,
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn a_column_that_loses_solvability_going_up_is_not_monotone() {
        // Two columns, three heights: column 0 solvable from z1 up, column 1 only at z1.
        let sm = [0.0, 0.0, 1.0, 1.0, 1.0, 0.0];
        assert!((monotone_columns(&sm, 2, 3) - 0.5).abs() < 1e-12);
    }
}
