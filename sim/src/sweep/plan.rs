//! The plan of a sweep: its file loaded and checked against what runs produce
//! ([`load_sweep`]), `DIR/sweep.json` ([`SweepPlan`]) and the command that reproduces one run.

use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use worlds::{Bound, Sweep, SweepValue, World};

use crate::Simulation;
use crate::sweep::slurm::shell_quote;

/// Format tag of `sweep.json`.
pub const PLAN_FORMAT: &str = "mrl-sweep-1";

/// A key and its value, as `sweep.json` lists them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// The world key.
    pub key: String,
    /// Its value.
    pub value: Value,
}

/// One axis in `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanAxis {
    /// The world key.
    pub key: String,
    /// Its values.
    pub values: Vec<Value>,
}

/// One claim in `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanClaim {
    /// Its name.
    pub name: String,
    /// The summary metric, `.`-joined.
    pub metric: String,
    /// Upper bound, if it is one.
    pub at_most: Option<f64>,
    /// Lower bound, if it is one.
    pub at_least: Option<f64>,
    /// Share of a point's runs that must satisfy it.
    pub in_fraction: f64,
    /// The grid points it is checked at (empty: all).
    #[serde(rename = "where")]
    pub only_where: Vec<KeyValue>,
}

/// `DIR/sweep.json`: the resolved sweep, what [`crate::sweep::collect`] and every shard read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPlan {
    /// [`PLAN_FORMAT`].
    pub format: String,
    /// The sweep's name.
    pub name: String,
    /// The sweep file as given.
    pub sweep_file: String,
    /// The world file, resolved against the sweep file's folder.
    pub world: String,
    /// Overrides of every run.
    pub set: Vec<KeyValue>,
    /// The axes.
    pub axes: Vec<PlanAxis>,
    /// The seeds of every grid point.
    pub seeds: Vec<u64>,
    /// Number of runs.
    pub runs: usize,
    /// The claims.
    pub claims: Vec<PlanClaim>,
}

/// A sweep value as JSON: numbers, booleans and strings as themselves; a non-finite float and
/// any other TOML value (array, table) as its TOML text.
pub fn json_value(value: &SweepValue) -> Value {
    match value {
        SweepValue::Integer(i) => Value::from(*i),
        SweepValue::Float(f) => serde_json::Number::from_f64(*f).map_or_else(|| Value::from(value.toml_text()), Value::Number),
        SweepValue::Boolean(b) => Value::from(*b),
        SweepValue::String(s) => Value::from(s.clone()),
        SweepValue::Other(text) => Value::from(text.clone()),
    }
}

impl SweepPlan {
    /// The plan of `sweep`, read from `sweep_file`.
    pub fn new(sweep: &Sweep, sweep_file: &Path) -> Self {
        Self {
            format: PLAN_FORMAT.to_owned(),
            name: sweep.name.clone(),
            sweep_file: sweep_file.display().to_string(),
            world: sweep.world.display().to_string(),
            set: sweep
                .set
                .iter()
                .map(|o| KeyValue {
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
            runs: sweep.runs(),
            claims: sweep
                .claims
                .iter()
                .map(|c| PlanClaim {
                    name: c.name.clone(),
                    metric: c.metric.clone(),
                    at_most: match c.bound {
                        Bound::AtMost(b) => Some(b),
                        Bound::AtLeast(_) => None,
                    },
                    at_least: match c.bound {
                        Bound::AtLeast(b) => Some(b),
                        Bound::AtMost(_) => None,
                    },
                    in_fraction: c.in_fraction,
                    only_where: c
                        .only_where
                        .iter()
                        .map(|(k, v)| KeyValue {
                            key: k.clone(),
                            value: json_value(v),
                        })
                        .collect(),
                })
                .collect(),
        }
    }
}

/// A TOML value's text as JSON (through [`SweepValue`]).
fn toml_json(text: &str) -> Value {
    match toml::from_str::<toml::Table>(&format!("v = {text}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
    {
        Some(toml::Value::Integer(i)) => json_value(&SweepValue::Integer(i)),
        Some(toml::Value::Float(f)) => json_value(&SweepValue::Float(f)),
        Some(toml::Value::Boolean(b)) => Value::from(b),
        Some(toml::Value::String(s)) => Value::from(s),
        _ => Value::from(text.to_owned()),
    }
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

/// Reads and checks a sweep file: [`Sweep::from_file`], then every claim's metric against the
/// numeric fields that a run of the sweep's world writes to summary.json.
pub fn load_sweep(path: &Path) -> anyhow::Result<Sweep> {
    let sweep = Sweep::from_file(path)?;
    if sweep.claims.is_empty() {
        return Ok(sweep);
    }
    let world = World::from_file_with(&sweep.world, &sweep.set)?;
    let names = metric_names(&world).with_context(|| format!("building {}", sweep.world.display()))?;
    for (i, claim) in sweep.claims.iter().enumerate() {
        let Some(names) = &names else {
            anyhow::bail!(
                "{}: claim[{}].metric: the world {} writes no summary (it has no [localization]), so no claim can be checked",
                claim.metric_at,
                i + 1,
                sweep.world.display()
            );
        };
        if !names.iter().any(|n| *n == claim.metric) {
            let near: Vec<&str> = names
                .iter()
                .filter(|n| {
                    let last = claim.metric.rsplit('.').next().unwrap_or("");
                    n.ends_with(last) || n.starts_with(claim.metric.split('.').next().unwrap_or(""))
                })
                .map(String::as_str)
                .take(12)
                .collect();
            anyhow::bail!(
                "{}: claim[{}].metric: summary.json has no numeric field `{}`{}",
                claim.metric_at,
                i + 1,
                claim.metric,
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

/// The numeric fields of the summary a run of `world` writes, or `None` when it writes none.
fn metric_names(world: &World) -> anyhow::Result<Option<Vec<String>>> {
    let sim = Simulation::new(world)?;
    let Some(summary) = sim.summary(1.0) else {
        return Ok(None);
    };
    let value = serde_json::to_value(&summary)?;
    Ok(Some(
        crate::sweep::collect::flatten_summary(&value)
            .into_iter()
            .map(|c| c.0)
            .collect(),
    ))
}
