//! The run figures of Sec. 9.1, 9.2 and Ch. 10: a shipped world run in-process, drawn as
//! its path from above coloured by triad, the triad timeline, the solvability at the
//! truth, and each estimator's error per axis over time (the loss of tracking marked).

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;

use super::error::{FiguresError, write_file};
use super::figure::{Section, Settings};
use super::maps::SM_THRES;
use super::plot::{
    Label, LineChart, Mark, PointGroup, Polyline, Series, TopView, canvas, draw_lines, draw_top_view, finish,
    padded_range,
};
use super::style::map_colour;
use super::trace::{Trace, shipped, trace};

/// Samples kept per run (evenly spaced in time).
pub const SAMPLES_PER_RUN: usize = 3000;

/// Errors beyond this are drawn at it (m), so that a lost estimator does not flatten the
/// others.
const ERROR_CLIP_M: f64 = 1.0;

/// Runs the shipped world `file` (with `overrides`) and writes `stem.csv`.
pub fn run_world(
    settings: &Settings,
    file: &str,
    overrides: &[(&str, &str)],
    stem: &str,
) -> Result<Trace, FiguresError> {
    let world = shipped(file, overrides)?;
    let t = trace(&world, SAMPLES_PER_RUN)?;
    write_file(&settings.path(&format!("{stem}.csv")), &t.csv())?;
    Ok(t)
}

/// The truth path from above as one point group per triad (shaded by the triad's rank
/// among those used), robots' paths and start labels, and the walls.
pub fn top_view_parts(t: &Trace) -> (Vec<PointGroup>, Vec<Polyline>, Vec<Label>) {
    let mut used: Vec<usize> = t.samples.iter().filter_map(|p| p.triad).collect();
    used.sort_unstable();
    used.dedup();
    let denom = used.len().max(2) - 1;
    let mut groups: Vec<PointGroup> = used
        .iter()
        .enumerate()
        .map(|(rank, &n)| PointGroup {
            label: format!("triad {n}"),
            points: t
                .samples
                .iter()
                .filter(|p| p.triad == Some(n))
                .map(|p| (p.truth_m.x, p.truth_m.y))
                .collect(),
            colour: map_colour(rank as f64 / denom as f64),
            radius: 2,
        })
        .collect();
    let none: Vec<(f64, f64)> = t
        .samples
        .iter()
        .filter(|p| p.triad.is_none())
        .map(|p| (p.truth_m.x, p.truth_m.y))
        .collect();
    if !none.is_empty() {
        groups.push(PointGroup {
            label: "no triad".into(),
            points: none,
            colour: RGBColor(200, 0, 0),
            radius: 2,
        });
    }
    let mut lines = wall_lines(t);
    for r in 0..t.robot_ids.len() {
        lines.push((
            t.samples.iter().map(|p| p.robots_m[r]).collect(),
            RGBColor(150, 150, 150),
        ));
    }
    let labels = t
        .samples
        .first()
        .map(|p| {
            p.robots_m
                .iter()
                .zip(&t.robot_ids)
                .map(|(&xy, id)| (xy, format!("{id}")))
                .collect()
        })
        .unwrap_or_default();
    (groups, lines, labels)
}

/// The walls' centrelines as black polylines.
pub fn wall_lines(t: &Trace) -> Vec<Polyline> {
    t.walls
        .iter()
        .map(|w| {
            (
                vec![(w.start_m[0], w.start_m[1]), (w.end_m[0], w.end_m[1])],
                RGBColor(0, 0, 0),
            )
        })
        .collect()
}

/// Where each estimator was lost, as marks; losses within 1 % of the run of each other
/// share one mark, so that their labels do not overlap.
fn loss_marks(t: &Trace) -> Vec<Mark> {
    let near_s = 0.01 * t.summary.sim_time_s;
    let mut lost: Vec<(f64, &str)> = t
        .summary
        .estimators
        .iter()
        .filter_map(|(name, e)| e.lost_at_s.map(|x| (x, name.as_str())))
        .collect();
    lost.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut marks: Vec<(f64, Vec<&str>)> = Vec::new();
    for (x, name) in lost {
        match marks.last_mut() {
            Some((x0, names)) if x - *x0 < near_s => names.push(name),
            _ => marks.push((x, vec![name])),
        }
    }
    marks
        .into_iter()
        .map(|(x, names)| Mark {
            x,
            label: format!("{} lost", names.join(", ")),
        })
        .collect()
}

/// The six panels of a run: from above, triad timeline, SM at the truth, error x, y, z.
pub fn draw_run(path: &Path, t: &Trace, figs: &str) -> Result<(), FiguresError> {
    let size = (1800, 1040);
    let root = canvas(path, size)?;
    let (body, foot) = root.split_vertically(size.1 - 40);
    let panels = body.split_evenly((2, 3));
    let who = format!("{} seed {}", t.world, t.seed);
    let (groups, lines, labels) = top_view_parts(t);
    draw_top_view(
        &panels[0],
        &TopView {
            title: format!("{who}: path from above by triad"),
            groups: &groups,
            lines: &lines,
            labels: &labels,
        },
        path,
    )?;
    let t_end = t.summary.sim_time_s;
    let triads = [Series {
        label: "triad in use".into(),
        points: t
            .samples
            .iter()
            .map(|p| (p.t_s, p.triad.map_or(f64::NAN, |n| n as f64)))
            .collect(),
        colour: 0,
    }];
    draw_lines(
        &panels[1],
        &LineChart {
            title: format!("{who}: triad timeline"),
            x_desc: "t [s]",
            y_desc: "triad (Table 9.1 number)",
            series: &triads,
            x_range: (0.0, t_end),
            y_range: (0.0, 11.0),
            marks: &[],
            dots: true,
        },
        path,
    )?;
    let sm = [
        Series {
            label: "SM of the triad at the truth (exact)".into(),
            points: t.samples.iter().map(|p| (p.t_s, p.sm)).collect(),
            colour: 1,
        },
        Series {
            label: "SM_thres 0.97".into(),
            points: vec![(0.0, SM_THRES), (t_end, SM_THRES)],
            colour: 5,
        },
    ];
    draw_lines(
        &panels[2],
        &LineChart {
            title: format!("{who}: solvability at the UAV"),
            x_desc: "t [s]",
            y_desc: "SM",
            series: &sm,
            x_range: (0.0, t_end),
            y_range: (0.0, 1.05),
            marks: &[],
            dots: false,
        },
        path,
    )?;
    let marks = loss_marks(t);
    for (a, axis) in ["x", "y", "z"].iter().enumerate() {
        let series: Vec<Series> = t
            .estimators
            .iter()
            .enumerate()
            .map(|(k, name)| Series {
                label: name.clone(),
                points: t
                    .samples
                    .iter()
                    .map(|p| (p.t_s, p.errors_m[k][a].clamp(-ERROR_CLIP_M, ERROR_CLIP_M)))
                    .collect(),
                colour: k,
            })
            .collect();
        let (lo, hi) = padded_range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
        let y_desc = format!("error {axis} [m] (clipped at +-{ERROR_CLIP_M} m)");
        draw_lines(
            &panels[3 + a],
            &LineChart {
                title: format!("{who}: estimate - truth, {axis}"),
                x_desc: "t [s]",
                y_desc: &y_desc,
                series: &series,
                x_range: (0.0, t_end),
                y_range: (lo, hi),
                marks: &marks,
                dots: false,
            },
            path,
        )?;
    }
    finish(
        &root,
        &foot,
        &format!(
            "{figs}: {who}, in-process run, recording off; triads by Table 9.1 number, path shaded by triad rank (viridis)"
        ),
        path,
    )
}

/// The per-estimator table of a run.
pub fn estimator_table(t: &Trace) -> String {
    let mut s = String::from(
        "| estimator | RMSE x [m] | RMSE y [m] | RMSE z [m] | RMSE 3D [m] | max 3D [m] | lost at [s] | mean abs step change of the 3D error [m] |\n|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for (k, name) in t.estimators.iter().enumerate() {
        if let Some(e) = t.summary.estimators.get(name) {
            let _ = writeln!(
                s,
                "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {:.4} |",
                e.rmse_m.x,
                e.rmse_m.y,
                e.rmse_m.z,
                e.rmse_m.xyz,
                e.max_error_m,
                e.lost_at_s.map_or("never".into(), |l| format!("{l:.1}")),
                t.roughness_m(k)
            );
        }
    }
    s
}

/// "reproduced" when `better` is below `worse` by more than 5 %, "differs" (about equal)
/// within 5 %, "contradicted" otherwise: the verdict on "a is better (smaller) than b".
pub fn smaller_verdict(better: f64, worse: f64) -> &'static str {
    if better < 0.95 * worse {
        "reproduced"
    } else if better <= 1.05 * worse {
        "differs (about equal)"
    } else {
        "contradicted"
    }
}

/// Summary numbers of estimator `name`.
fn est<'a>(t: &'a Trace, name: &str) -> Option<&'a crate::metrics::EstimatorSummary> {
    t.summary.estimators.get(name)
}

/// The triad switches of a run as a list.
fn switches(t: &Trace) -> Vec<usize> {
    t.summary.triads.iter().map(|s| s.number).collect()
}

/// Whether `seq` visits the entries of `order` only forwards (each switch to a later entry).
fn follows_order(seq: &[usize], order: &[usize]) -> bool {
    let pos: Vec<Option<usize>> = seq.iter().map(|n| order.iter().position(|o| o == n)).collect();
    pos.iter().all(Option::is_some) && pos.windows(2).all(|w| w[0] < w[1])
}

/// Sec. 9.1 (Figs 9.2-9.5): linear_five.
pub fn make_linear_five(settings: &Settings) -> Result<Section, FiguresError> {
    let name = "sec_9_1_linear_five";
    let t = run_world(settings, "linear_five.toml", &[], name)?;
    draw_run(
        &settings.path(&format!("{name}.png")),
        &t,
        "Sec. 9.1, Figs 9.2-9.5",
    )?;
    let order = [1, 7, 10, 2, 4, 3, 8, 9, 6, 5];
    let seq = switches(&t);
    let forward = follows_order(&seq, &order);
    let mut body = format!(
        "Thesis: line 1634, the triads listed as {{1, 7, 10, 2, 4, 3, 8, 9, 6, 5}} and \"the \
         selection selected is correct according to the path taken by the UAV\" (Fig. 9.4, \
         line 1641); Fig. 9.5 (line 1644) \"the EKF estimator has a smoother response than \
         the PF estimator. The errors in the EKF are within 0.1 m\".\n\n\
         ![Sec. 9.1]({name}.png)\n\nData: [{name}.csv]({name}.csv) ({} samples of {:.0} s).\n\n{}\n\
         Triad switches (Table 9.1 numbers): {:?}.\n\n",
        t.samples.len(),
        t.summary.sim_time_s,
        estimator_table(&t),
        seq
    );
    let (Some(ekf), Some(pf)) = (est(&t, "ekf"), est(&t, "pf")) else {
        return Err(FiguresError::NoMrl(t.world));
    };
    let (k_ekf, k_pf) = (t.estimator("ekf").unwrap_or(0), t.estimator("pf").unwrap_or(1));
    let (r_ekf, r_pf) = (t.roughness_m(k_ekf), t.roughness_m(k_pf));
    let _ = writeln!(
        body,
        "**Verdicts.** Triad order: **{}** (the switches {} the listed order forwards). EKF \
         within 0.1 m: **{}** (its largest 3D error {:.3} m, RMSE {:.3} m). EKF smoother than \
         PF: **{}** (mean step change of the 3D error {r_ekf:.5} m against {r_pf:.5} m).",
        if forward { "reproduced" } else { "differs" },
        if forward { "visit" } else { "do not visit" },
        if ekf.max_error_m <= 0.1 {
            "reproduced"
        } else {
            "differs"
        },
        ekf.max_error_m,
        ekf.rmse_m.xyz,
        smaller_verdict(r_ekf, r_pf),
    );
    let _ = pf;
    Ok(Section {
        heading: "Sec. 9.1, Figs 9.2-9.5: linear path past five static robots".into(),
        body,
    })
}

/// Sec. 9.2 (Figs 9.8-9.10): circle_moving, the triad sequence per 25 s lap.
pub fn make_circle_moving(settings: &Settings) -> Result<Section, FiguresError> {
    let name = "sec_9_2_circle_moving";
    let t = run_world(settings, "circle_moving.toml", &[], name)?;
    draw_run(
        &settings.path(&format!("{name}.png")),
        &t,
        "Sec. 9.2, Figs 9.8-9.10",
    )?;
    let laps: Vec<Vec<usize>> = (0..3)
        .map(|k| t.triad_sequence(25.0 * k as f64, 25.0 * (k + 1) as f64))
        .collect();
    let mut body = format!(
        "Thesis: line 1658, the triads listed as {{4, 6, 3, 1}}; Fig. 9.9 (line 1668) \"the \
         formation selected is repeated each time the UAV makes a turn\"; Fig. 9.10 (line \
         1671) \"the EKF performs better than the particle filter\".\n\n\
         ![Sec. 9.2]({name}.png)\n\nData: [{name}.csv]({name}.csv).\n\n{}\n\
         | lap | time [s] | triads in use, in order |\n|---|---|---|\n",
        estimator_table(&t)
    );
    for (k, lap) in laps.iter().enumerate() {
        let _ = writeln!(body, "| {} | {}-{} | {:?} |", k + 1, 25 * k, 25 * (k + 1), lap);
    }
    // Laps 2 and 3 start where lap 1 ended; lap 1 also holds the start-up.
    let repeated = laps[1] == laps[2];
    let (Some(ekf), Some(pf)) = (est(&t, "ekf"), est(&t, "pf")) else {
        return Err(FiguresError::NoMrl(t.world));
    };
    let _ = writeln!(
        body,
        "\n**Verdicts.** Repeated each lap: **{}** (laps 2 and 3 {}). EKF better than PF: \
         **{}** (RMSE 3D {:.3} m against {:.3} m).",
        if repeated { "reproduced" } else { "differs" },
        if repeated {
            "use the same sequence"
        } else {
            "use different sequences"
        },
        smaller_verdict(ekf.rmse_m.xyz, pf.rmse_m.xyz),
        ekf.rmse_m.xyz,
        pf.rmse_m.xyz
    );
    Ok(Section {
        heading: "Sec. 9.2, Figs 9.8-9.10: circle around a moving formation".into(),
        body,
    })
}

/// Ch. 10 (Figs 10.5-10.7): rt_circle.
pub fn make_rt_circle(settings: &Settings) -> Result<Section, FiguresError> {
    let name = "ch10_rt_circle";
    let t = run_world(settings, "rt_circle.toml", &[], name)?;
    draw_run(
        &settings.path(&format!("{name}.png")),
        &t,
        "Sec. 10.2, Figs 10.5-10.7",
    )?;
    let mut body = format!(
        "Thesis: Fig. 10.7 (line 1783) \"as expected the errors are bigger in the z \
         direction\"; line 1780 \"in the z direction the PF outperforms the EKF\".\n\n\
         ![Ch. 10 circle]({name}.png)\n\nData: [{name}.csv]({name}.csv).\n\n{}\n",
        estimator_table(&t)
    );
    let mut z_biggest = Vec::new();
    for name in &t.estimators {
        if let Some(e) = est(&t, name) {
            z_biggest.push((name.clone(), e.rmse_m.z > e.rmse_m.x.max(e.rmse_m.y)));
        }
    }
    let all_z = z_biggest.iter().all(|(_, b)| *b);
    let (Some(ekf), Some(pf)) = (est(&t, "ekf"), est(&t, "pf")) else {
        return Err(FiguresError::NoMrl(t.world));
    };
    let _ = writeln!(
        body,
        "**Verdicts.** Errors bigger in z: **{}** (z has the largest RMSE for {} of {} \
         estimators). PF better than EKF in z: **{}** (RMSE z {:.3} m against {:.3} m).",
        if all_z {
            "reproduced"
        } else if z_biggest.iter().any(|(_, b)| *b) {
            "differs"
        } else {
            "contradicted"
        },
        z_biggest.iter().filter(|(_, b)| *b).count(),
        z_biggest.len(),
        smaller_verdict(pf.rmse_m.z, ekf.rmse_m.z),
        pf.rmse_m.z,
        ekf.rmse_m.z
    );
    Ok(Section {
        heading: "Sec. 10.2, Figs 10.5-10.7: real-time circular path (rt_circle)".into(),
        body,
    })
}

/// Ch. 10 (Figs 10.9-10.11): rt_square with the loss marked, rt_square_lrf beside it.
pub fn make_rt_square(settings: &Settings) -> Result<Section, FiguresError> {
    let (a, b) = rayon::join(
        || run_world(settings, "rt_square.toml", &[], "ch10_rt_square"),
        || run_world(settings, "rt_square_lrf.toml", &[], "ch10_rt_square_lrf"),
    );
    let (a, b) = (a?, b?);
    draw_run(
        &settings.path("ch10_rt_square.png"),
        &a,
        "Sec. 10.3, Figs 10.9-10.11",
    )?;
    draw_run(
        &settings.path("ch10_rt_square_lrf.png"),
        &b,
        "Sec. 10.3 with the LRF (not in the thesis)",
    )?;
    let mut body = String::from(
        "Thesis: line 1802 \"tracking is maintained as long as three minutes without improving \
         the uncertainty in the OWMR\", \"the PF is more robust tracking the sensed signal\"; \
         Fig. 10.11 (line 1805) \"the OWMR lose tracking of the UAV as the errors increment, \
         the PF estimator is more robust to the EKF\". rt_square has no LRF, as in the thesis; \
         rt_square_lrf is the same swipe with the LRF pose fix on every robot.\n\n\
         ![rt_square](ch10_rt_square.png)\n\n![rt_square_lrf](ch10_rt_square_lrf.png)\n\n\
         Data: [ch10_rt_square.csv](ch10_rt_square.csv), [ch10_rt_square_lrf.csv](ch10_rt_square_lrf.csv).\n\n",
    );
    for t in [&a, &b] {
        let _ = writeln!(
            body,
            "{} ({:.0} s):\n\n{}",
            t.world,
            t.summary.sim_time_s,
            estimator_table(t)
        );
    }
    let lost = |t: &Trace, n: &str| est(t, n).and_then(|e| e.lost_at_s);
    let (ekf, pf) = (lost(&a, "ekf"), lost(&a, "pf"));
    let show = |l: Option<f64>| l.map_or("never lost".to_string(), |v| format!("lost at {v:.1} s"));
    let loses = ekf.is_some() || pf.is_some();
    let first = [ekf, pf].into_iter().flatten().fold(f64::INFINITY, f64::min);
    // Robust: lost later (never lost counts as the run's end).
    let end = a.summary.sim_time_s;
    let (ekf_held, pf_held) = (ekf.unwrap_or(end), pf.unwrap_or(end));
    let _ = writeln!(
        body,
        "**Verdicts.** Loses tracking without the LRF: **{}** (EKF {}, PF {}). Tracking held \
         about three minutes: **{}** (first loss at {:.1} s, thesis about 180 s). PF more \
         robust than EKF: **{}** (tracked for {pf_held:.1} s against {ekf_held:.1} s). With \
         the LRF (rt_square_lrf): EKF {}, PF {}.",
        if loses { "reproduced" } else { "contradicted" },
        show(ekf),
        show(pf),
        if loses && (90.0..=360.0).contains(&first) {
            "reproduced"
        } else if loses {
            "differs"
        } else {
            "contradicted"
        },
        if first.is_finite() { first } else { end },
        // PF more robust: the EKF's holding time is the smaller one.
        smaller_verdict(ekf_held, pf_held),
        show(lost(&b, "ekf")),
        show(lost(&b, "pf")),
    );
    Ok(Section {
        heading: "Sec. 10.3, Figs 10.9-10.11: real-time square swipe (rt_square, rt_square_lrf)".into(),
        body,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn follows_order_needs_forward_steps_through_listed_triads() {
        let order = [1, 7, 10, 2, 4];
        assert!(follows_order(&[1, 7, 2], &order));
        assert!(!follows_order(&[1, 2, 7], &order));
        assert!(!follows_order(&[1, 3], &order));
        assert!(follows_order(&[], &order));
    }
}
