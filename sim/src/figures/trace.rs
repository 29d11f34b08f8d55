//! A shipped world run in-process with recording off, sampled at the MRL steps: the truth,
//! the triad, its solvability at the truth, each estimator's error and sigma per axis, the
//! robots' positions; with the run's summary, and the trace as CSV.

use std::fmt::Write as _;

use nalgebra::Vector3;
use worlds::{Override, WallSegment, World};

use super::error::FiguresError;
use super::style::csv_number;
use crate::Simulation;
use crate::metrics::{SolvabilityCheck, Summary};

/// One sampled MRL step.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Simulated time, s.
    pub t_s: f64,
    /// The quadrotor's true position, m.
    pub truth_m: Vector3<f64>,
    /// The step's triad (Table 9.1 number).
    pub triad: Option<usize>,
    /// `exact` SM of that triad at the truth (NaN without a triad).
    pub sm: f64,
    /// Per estimator (in [`Trace::estimators`] order): estimate minus truth per axis, m
    /// (NaN before initialisation).
    pub errors_m: Vec<[f64; 3]>,
    /// Per estimator: the square roots of the position covariance's diagonal, m.
    pub sigmas_m: Vec<[f64; 3]>,
    /// The robots' true (x, y), m, in robot order.
    pub robots_m: Vec<(f64, f64)>,
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct Trace {
    /// World name.
    pub world: String,
    /// Its seed.
    pub seed: u64,
    /// Robot ids in robot order.
    pub robot_ids: Vec<u32>,
    /// Estimator names in configuration order.
    pub estimators: Vec<String>,
    /// The sampled steps.
    pub samples: Vec<Sample>,
    /// The run's summary.
    pub summary: Summary,
    /// The world's walls (corridors expanded).
    pub walls: Vec<WallSegment>,
}

/// Loads the shipped world `file` with `overrides`.
pub fn shipped(file: &str, overrides: &[(&str, &str)]) -> Result<World, FiguresError> {
    let path = worlds::shipped_world_path(file);
    let text = std::fs::read_to_string(&path).map_err(|source| FiguresError::Io {
        path: path.clone(),
        source,
    })?;
    let overrides = overrides
        .iter()
        .map(|(k, v)| Override::new(k, v, format!("mrl figures: {k}={v}")))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(World::from_str_with(
        &text,
        &path.display().to_string(),
        &overrides,
    )?)
}

/// Runs `world` for its duration (the steps `mrl run` takes) and keeps about `max_samples`
/// MRL steps, evenly spaced in time.
pub fn trace(world: &World, max_samples: usize) -> Result<Trace, FiguresError> {
    let mut sim = Simulation::new(world)?;
    let steps = (world.settings.duration_s / sim.dt_s()).round() as u64;
    let every_s = world.settings.duration_s / max_samples.max(1) as f64;
    let mut next_s = 0.0;
    let mut samples = Vec::with_capacity(max_samples + 1);
    let mut estimators = Vec::new();
    for _ in 0..steps {
        sim.step()?;
        if !sim.mrl_stepped || sim.now_s() < next_s {
            continue;
        }
        let (Some(node), Some(quad)) = (&sim.mrl, &sim.quadrotor) else {
            continue;
        };
        let Some(truth) = sim.physics().body_state(quad.body) else {
            continue;
        };
        while next_s <= sim.now_s() {
            next_s += every_s;
        }
        let out = node.output();
        if estimators.is_empty() {
            estimators = out.estimators.iter().map(|e| e.kind.name().to_string()).collect();
        }
        let truth_m = truth.position_m;
        let nan3 = [f64::NAN; 3];
        samples.push(Sample {
            t_s: sim.now_s(),
            truth_m,
            triad: out.triad.map(|t| t.number),
            sm: SolvabilityCheck::at_step(out, &truth_m)
                .and_then(|c| c.solvability().ok())
                .unwrap_or(f64::NAN),
            errors_m: out
                .estimators
                .iter()
                .map(|e| {
                    e.estimate
                        .as_ref()
                        .map_or(nan3, |est| (est.position - truth_m).into())
                })
                .collect(),
            sigmas_m: out
                .estimators
                .iter()
                .map(|e| {
                    e.estimate.as_ref().map_or(nan3, |est| {
                        let d = est.position_cov.diagonal();
                        [d.x.max(0.0).sqrt(), d.y.max(0.0).sqrt(), d.z.max(0.0).sqrt()]
                    })
                })
                .collect(),
            robots_m: sim
                .robots
                .iter()
                .map(|r| {
                    let p = sim.physics().planar_state(r.body).position_m;
                    (p.x, p.y)
                })
                .collect(),
        });
    }
    let summary = sim
        .summary(0.0)
        .ok_or_else(|| FiguresError::NoMrl(world.settings.name.clone()))?;
    Ok(Trace {
        world: world.settings.name.clone(),
        seed: world.settings.seed,
        robot_ids: sim.robots.iter().map(|r| r.id).collect(),
        estimators,
        samples,
        summary,
        walls: world.wall_segments(),
    })
}

impl Trace {
    /// The trace as CSV: time, truth, triad, SM, each estimator's error and sigma per axis,
    /// each robot's position.
    pub fn csv(&self) -> String {
        let mut s = String::from("t_s,truth_x_m,truth_y_m,truth_z_m,triad,sm");
        for e in &self.estimators {
            for a in ["x", "y", "z"] {
                let _ = write!(s, ",{e}_error_{a}_m");
            }
            for a in ["x", "y", "z"] {
                let _ = write!(s, ",{e}_sigma_{a}_m");
            }
        }
        for id in &self.robot_ids {
            let _ = write!(s, ",robot{id}_x_m,robot{id}_y_m");
        }
        s.push('\n');
        for p in &self.samples {
            let _ = write!(
                s,
                "{},{},{},{},{},{}",
                csv_number(p.t_s),
                csv_number(p.truth_m.x),
                csv_number(p.truth_m.y),
                csv_number(p.truth_m.z),
                p.triad.map_or(String::new(), |n| n.to_string()),
                csv_number(p.sm)
            );
            for (e, sg) in p.errors_m.iter().zip(&p.sigmas_m) {
                for v in e.iter().chain(sg) {
                    s.push(',');
                    s.push_str(&csv_number(*v));
                }
            }
            for (x, y) in &p.robots_m {
                let _ = write!(s, ",{},{}", csv_number(*x), csv_number(*y));
            }
            s.push('\n');
        }
        s
    }

    /// The triad numbers of the samples in `[start_s, end_s)`, consecutive repeats merged.
    pub fn triad_sequence(&self, start_s: f64, end_s: f64) -> Vec<usize> {
        let mut seq: Vec<usize> = Vec::new();
        for n in self
            .samples
            .iter()
            .filter(|p| p.t_s >= start_s && p.t_s < end_s)
            .filter_map(|p| p.triad)
        {
            if seq.last() != Some(&n) {
                seq.push(n);
            }
        }
        seq
    }

    /// Index of estimator `name`.
    pub fn estimator(&self, name: &str) -> Option<usize> {
        self.estimators.iter().position(|e| e == name)
    }

    /// Mean absolute change of estimator `k`'s 3D error between consecutive samples, m: how
    /// smooth its error is (the samples are evenly spaced).
    pub fn roughness_m(&self, k: usize) -> f64 {
        let norms: Vec<f64> = self
            .samples
            .iter()
            .map(|p| {
                let e = p.errors_m[k];
                (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
            })
            .collect();
        let diffs: Vec<f64> = norms
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .filter(|d| d.is_finite())
            .collect();
        if diffs.is_empty() {
            f64::NAN
        } else {
            diffs.iter().sum::<f64>() / diffs.len() as f64
        }
    }
}
