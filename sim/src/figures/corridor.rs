//! Sec. 9.3 (Figs 9.11-9.17): corridor_turn with and without formation control, from above
//! (the corridor, the formation's triangle along the way, where the UAV was unsolvable) and
//! the solvability at the UAV over time.

use std::fmt::Write as _;

use plotters::prelude::*;

use super::error::FiguresError;
use super::figure::{Section, Settings};
use super::maps::SM_THRES;
use super::plot::{
    LineChart, PointGroup, Polyline, Series, TopView, canvas, draw_lines, draw_top_view, finish,
};
use super::runs::{estimator_table, run_world, wall_lines};
use super::trace::Trace;

/// The formation's triangle is drawn every this many seconds.
const TRIANGLE_EVERY_S: f64 = 10.0;

/// Robot triangles every [`TRIANGLE_EVERY_S`], the walls, and the UAV path split into
/// solvable and unsolvable samples.
fn view_parts(t: &Trace) -> (Vec<PointGroup>, Vec<Polyline>) {
    let solvable = |want: bool| -> Vec<(f64, f64)> {
        t.samples
            .iter()
            .filter(|p| (p.sm >= SM_THRES) == want)
            .map(|p| (p.truth_m.x, p.truth_m.y))
            .collect()
    };
    let groups = vec![
        PointGroup {
            label: "UAV, SM >= 0.97".into(),
            points: solvable(true),
            colour: RGBColor(0, 90, 181),
            radius: 2,
        },
        PointGroup {
            label: "UAV, SM < 0.97 (unsolvable)".into(),
            points: solvable(false),
            colour: RGBColor(230, 159, 0),
            radius: 3,
        },
    ];
    let mut lines = wall_lines(t);
    let mut next_s = 0.0;
    for p in &t.samples {
        if p.t_s >= next_s {
            let mut tri = p.robots_m.clone();
            if let Some(&first) = tri.first() {
                tri.push(first);
            }
            lines.push((tri, RGBColor(120, 120, 120)));
            next_s += TRIANGLE_EVERY_S;
        }
    }
    (groups, lines)
}

/// Robot 1 -> robot 2 direction at the first and last sample (deg): the formation heading.
fn headings_deg(t: &Trace) -> (f64, f64) {
    let h = |p: &super::trace::Sample| {
        let (a, b) = (p.robots_m[0], p.robots_m[1]);
        (b.1 - a.1).atan2(b.0 - a.0).to_degrees()
    };
    match (t.samples.first(), t.samples.last()) {
        (Some(a), Some(b)) if a.robots_m.len() >= 2 => (h(a), h(b)),
        _ => (f64::NAN, f64::NAN),
    }
}

/// Share of samples with SM >= 0.97 and the first time below it after 1 s.
fn solvable_stats(t: &Trace) -> (f64, Option<f64>) {
    let n = t.samples.len().max(1) as f64;
    let share = t.samples.iter().filter(|p| p.sm >= SM_THRES).count() as f64 / n;
    let first = t
        .samples
        .iter()
        .find(|p| p.t_s > 1.0 && (p.sm < SM_THRES || p.sm.is_nan()))
        .map(|p| p.t_s);
    (share, first)
}

/// Runs corridor_turn with and without formation control and draws them.
pub fn make(settings: &Settings) -> Result<Section, FiguresError> {
    let name = "sec_9_3_corridor_turn";
    let (with, without) = rayon::join(
        || run_world(settings, "corridor_turn.toml", &[], &format!("{name}_with_fc")),
        || {
            run_world(
                settings,
                "corridor_turn.toml",
                &[("formation_control.enabled", "false")],
                &format!("{name}_without_fc"),
            )
        },
    );
    let (with, without) = (with?, without?);
    let path = settings.path(&format!("{name}.png"));
    let size = (1800, 1040);
    let root = canvas(&path, size)?;
    let (body, foot) = root.split_vertically(size.1 - 40);
    let (top, bottom) = body.split_vertically(620);
    let views = top.split_evenly((1, 2));
    for (t, (area, label)) in [&with, &without].iter().zip(
        views
            .iter()
            .zip(["with formation control", "without formation control"]),
    ) {
        let (groups, lines) = view_parts(t);
        draw_top_view(
            area,
            &TopView {
                title: format!("{} seed {}: {label}", t.world, t.seed),
                groups: &groups,
                lines: &lines,
                labels: &[],
            },
            &path,
        )?;
    }
    let series = [
        Series {
            label: "with formation control".into(),
            points: with.samples.iter().map(|p| (p.t_s, p.sm)).collect(),
            colour: 1,
        },
        Series {
            label: "without".into(),
            points: without.samples.iter().map(|p| (p.t_s, p.sm)).collect(),
            colour: 3,
        },
        Series {
            label: "SM_thres 0.97".into(),
            points: vec![(0.0, SM_THRES), (with.summary.sim_time_s, SM_THRES)],
            colour: 0,
        },
    ];
    draw_lines(
        &bottom,
        &LineChart {
            title: format!(
                "{} seed {}: SM of the triad at the UAV (exact)",
                with.world, with.seed
            ),
            x_desc: "t [s]",
            y_desc: "SM",
            series: &series,
            x_range: (0.0, with.summary.sim_time_s),
            y_range: (0.0, 1.05),
            marks: &[],
            dots: false,
        },
        &path,
    )?;
    finish(
        &root,
        &foot,
        "Sec. 9.3, Figs 9.11-9.17: corridor_turn; grey triangles the formation every 10 s, walls black, the UAV path by solvability",
        &path,
    )?;

    let (share_w, first_w) = solvable_stats(&with);
    let (share_o, first_o) = solvable_stats(&without);
    let (h0_w, h1_w) = headings_deg(&with);
    let (h0_o, h1_o) = headings_deg(&without);
    let turn = |t: &Trace| t.summary.formation_turn.map_or(f64::NAN, |f| f.turned_deg);
    let show = |f: Option<f64>| f.map_or("never".to_string(), |v| format!("{v:.1} s"));
    let mut s = format!(
        "Thesis: Fig. 9.11 (line 1678) \"using an SM a control signal u_C can be used to make \
         the formation turn\"; Fig. 9.14 (line 1697) u_C is applied \"because the UAV enters \
         an area with less solvability ... making the formation to turn, following the UAV \
         motion\".\n\n![Sec. 9.3]({name}.png)\n\n\
         Data: [{name}_with_fc.csv]({name}_with_fc.csv), [{name}_without_fc.csv]({name}_without_fc.csv) \
         (without: `--set formation_control.enabled=false`).\n\n\
         | run | share of samples SM >= 0.97 | summary solvable_fraction | first unsolvable | heading robot 1 -> 2, start / end [deg] | formation turned [deg] |\n|---|---:|---:|---|---|---:|\n\
         | with formation control | {share_w:.4} | {:.4} | {} | {h0_w:.1} / {h1_w:.1} | {:.1} |\n\
         | without | {share_o:.4} | {:.4} | {} | {h0_o:.1} / {h1_o:.1} | {:.1} |\n\n",
        with.summary.solvable_fraction,
        show(first_w),
        turn(&with),
        without.summary.solvable_fraction,
        show(first_o),
        turn(&without),
    );
    let _ = writeln!(s, "With formation control:\n\n{}", estimator_table(&with));
    let _ = writeln!(s, "Without:\n\n{}", estimator_table(&without));
    let turned = turn(&with).abs() >= 45.0 && turn(&without).abs() < 10.0;
    let helps = share_w > share_o + 0.05;
    let _ = writeln!(
        s,
        "**Verdict: {}.** With u_C the formation turns by {:.1} deg at the corner and keeps the \
         UAV solvable in {:.1} % of the samples; without it the formation keeps its heading \
         ({:.1} deg) and the UAV is solvable in {:.1} %.",
        if turned && helps { "reproduced" } else { "differs" },
        turn(&with),
        100.0 * share_w,
        turn(&without),
        100.0 * share_o
    );
    Ok(Section {
        heading: "Sec. 9.3, Figs 9.11-9.17: corridor turn with and without formation control".into(),
        body: s,
    })
}
