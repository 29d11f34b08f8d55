//! A sweep file turned into what runs it: loaded and checked against what runs produce
//! ([`load_sweep`]), its plan `DIR/sweep.json` ([`sweep_plan`]) and the command that
//! reproduces one run ([`run_command`]).

use std::path::Path;

use anyhow::Context;
use serde_json::Value;
use worlds::{Expectation, Location, Operand, Sweep, SweepValue, World};

use crate::Simulation;
use crate::sweep::collect::plan::PLAN_FORMAT;
use crate::sweep::collect::plan::{Compare as PlanCompare, Expect, Operand as PlanOperand};
use crate::sweep::collect::{PlanAxis, PlanClaim, Setting, SweepPlan};
use crate::sweep::slurm::shell_quote;

/// A sweep value as JSON: numbers, booleans and strings as themselves; a non-finite float and
/// any other TOML value (array, table) as its TOML text.
pub fn json_value(value: &SweepValue) -> Value {
    match value {
        SweepValue::Integer(i) => Value::from(*i),
        SweepValue::Float(f) => {
            serde_json::Number::from_f64(*f).map_or_else(|| Value::from(value.toml_text()), Value::Number)
        }
        SweepValue::Boolean(b) => Value::from(*b),
        SweepValue::String(s) => Value::from(s.clone()),
        SweepValue::Other(text) => Value::from(text.clone()),
    }
}

/// The plan `DIR/sweep.json` of `sweep`, read from `sweep_file`.
pub fn sweep_plan(sweep: &Sweep, sweep_file: &Path) -> SweepPlan {
    SweepPlan {
        format: PLAN_FORMAT.to_owned(),
        name: sweep.name.clone(),
        sweep_file: Some(sweep_file.display().to_string()),
        world: sweep.world.display().to_string(),
        set: sweep
            .set
            .iter()
            .map(|o| Setting {
                key: o.key().to_owned(),
                value: toml_json(o.value()),
            })
            .collect(),
        axes: sweep
            .axes
            .iter()
            .map(|a| PlanAxis {
                key: a.key.clone(),
                values: a.values.iter().map(json_value).collect(),
            })
            .collect(),
        seeds: sweep.seeds.clone(),
        runs: sweep.runs() as u64,
        claims: sweep
            .claims
            .iter()
            .map(|c| PlanClaim {
                name: c.name.clone(),
                metric: c.metric.clone(),
                at_most: match c.bound {
                    worlds::Bound::AtMost(b) => Some(b),
                    worlds::Bound::AtLeast(_) => None,
                },
                at_least: match c.bound {
                    worlds::Bound::AtLeast(b) => Some(b),
                    worlds::Bound::AtMost(_) => None,
                },
                in_fraction: c.in_fraction,
                restrict_to: where_settings(&c.only_where),
            })
            .collect(),
        compares: sweep
            .compares
            .iter()
            .map(|c| PlanCompare {
                name: c.name.clone(),
                a: c.a.clone(),
                b: match &c.b {
                    Operand::Metric { name, .. } => PlanOperand::Metric(name.clone()),
                    Operand::Value(x) => PlanOperand::Value(*x),
                },
                expect: match c.expect {
                    Expectation::Less => Expect::Less,
                    Expectation::Greater => Expect::Greater,
                    Expectation::Equal { .. } => Expect::Equal,
                },
                within: match c.expect {
                    Expectation::Equal { within } => Some(within),
                    Expectation::Less | Expectation::Greater => None,
                },
                confidence: c.confidence,
                restrict_to: where_settings(&c.only_where),
            })
            .collect(),
    }
}

/// A `where` as plan settings.
fn where_settings(only_where: &[(String, SweepValue)]) -> Vec<Setting> {
    only_where
        .iter()
        .map(|(k, v)| Setting {
            key: k.clone(),
            value: json_value(v),
        })
        .collect()
}

/// A TOML value's text as JSON (through [`SweepValue`]).
fn toml_json(text: &str) -> Value {
    SweepValue::from_toml_text(text).map_or_else(|| Value::from(text.to_owned()), |v| json_value(&v))
}

/// The `mrl run` command that reproduces run `run` of `sweep` alone (same summary, bit for bit,
/// but the wall-clock fields).
pub fn run_command(sweep: &Sweep, run: usize) -> String {
    let (point, seed) = sweep.run(run);
    let mut words = vec![
        "mrl".to_owned(),
        "run".to_owned(),
        shell_quote(&sweep.world.display().to_string()),
        "--seed".to_owned(),
        seed.to_string(),
    ];
    for o in sweep.point_overrides(point) {
        words.push("--set".to_owned());
        words.push(shell_quote(&o.as_arg()));
    }
    words.join(" ")
}

/// Reads and checks a sweep file: [`Sweep::from_file`], then every claim's metric and every
/// comparison's metrics against the numeric fields that a run of the sweep's world writes to
/// summary.json.
pub fn load_sweep(path: &Path) -> anyhow::Result<Sweep> {
    let sweep = Sweep::from_file(path)?;
    let mut metrics: Vec<(&str, &Location, String)> = Vec::new();
    for (i, claim) in sweep.claims.iter().enumerate() {
        metrics.push((
            &claim.metric,
            &claim.metric_at,
            format!("claim[{}].metric", i + 1),
        ));
    }
    for (i, compare) in sweep.compares.iter().enumerate() {
        metrics.push((&compare.a, &compare.a_at, format!("compare[{}].a", i + 1)));
        if let Operand::Metric { name, at } = &compare.b {
            metrics.push((name, at, format!("compare[{}].b", i + 1)));
        }
    }
    if metrics.is_empty() {
        return Ok(sweep);
    }
    let world = World::from_file_with(&sweep.world, &sweep.set)?;
    let names = metric_names(&world).with_context(|| format!("building {}", sweep.world.display()))?;
    for (metric, at, field) in metrics {
        let Some(names) = &names else {
            anyhow::bail!(
                "{at}: {field}: the world {} writes no summary (it has no [localization]), so no claim or comparison can be checked",
                sweep.world.display()
            );
        };
        if !names.iter().any(|n| n == metric) {
            let near: Vec<&str> = names
                .iter()
                .filter(|n| {
                    let last = metric.rsplit('.').next().unwrap_or("");
                    n.ends_with(last) || n.starts_with(metric.split('.').next().unwrap_or(""))
                })
                .map(String::as_str)
                .take(12)
                .collect();
            anyhow::bail!(
                "{at}: {field}: summary.json has no numeric field `{metric}`{}",
                if near.is_empty() {
                    String::new()
                } else {
                    format!(" (fields like it: {})", near.join(", "))
                }
            );
        }
    }
    Ok(sweep)
}

/// The numeric fields of the summary a run of `world` writes, or `None` when it writes none:
/// those of its first simulated second (the estimators and robots enter the summary at their
/// first MRL step).
fn metric_names(world: &World) -> anyhow::Result<Option<Vec<String>>> {
    let mut sim = Simulation::new(world)?;
    sim.run_until(world.settings.duration_s.min(1.0))?;
    let Some(summary) = sim.summary(1.0) else {
        return Ok(None);
    };
    let value = serde_json::to_value(&summary)?;
    Ok(Some(
        crate::sweep::collect::flatten_summary(&value)
            .into_iter()
            .map(|leaf| leaf.key)
            .collect(),
    ))
}
