//! The thesis' claims checked through the sweep machinery of `mrl sweep`: a shipped claims
//! sweep (`worlds/sweeps/claims_*.toml`), on its own seeds or fewer and for its world's
//! duration or a shorter one where the claim allows, run in-process on [`JOBS`] workers
//! ([`run_claims`]), its records collected, and each claim's outcome at each grid point
//! judged against what was measured ([`Expected`], [`check_claims`]).

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicUsize;

use serde_json::Value;
use sim::sweep::collect::{ClaimAtPoint, ClaimOutcome, CollectOutcome, collect};
use sim::sweep::local::{LocalOptions, check_plan, run_local};
use sim::sweep::plan::{load_sweep, sweep_plan};
use worlds::{Override, Sweep};

use crate::HarnessError;

/// Workers of a claims sweep (runs at once), as CI's two cores.
pub const JOBS: usize = 2;

/// z of a two-sided 95 % interval.
const Z_95: f64 = 1.959_963_984_540_054;

/// A finished claims sweep.
#[derive(Debug)]
pub struct ClaimsRun {
    /// The sweep as run (after the test's edits).
    pub sweep: Sweep,
    /// Its output folder (run records, results, report.md).
    pub dir: PathBuf,
    /// What collect found.
    pub outcome: CollectOutcome,
}

/// How a test edits a shipped claims sweep before running it.
#[derive(Debug, Clone, Default)]
pub struct Edit {
    /// Run only the first this many of the file's seeds.
    pub first_seeds: Option<usize>,
    /// Simulate this long instead of the world's duration (s).
    pub duration_s: Option<f64>,
    /// Run only the first this many values of each axis (e.g. the fitted sigma_R column).
    pub first_axis_values: Option<usize>,
}

/// Runs the shipped claims sweep `file_name` (in `worlds/sweeps/`) with `edit` applied, in a
/// fresh folder under the temporary directory, and collects it.
pub fn run_claims(file_name: &str, edit: &Edit) -> Result<ClaimsRun, HarnessError> {
    let path = worlds::shipped_world_path(&format!("sweeps/{file_name}"));
    let shown = path.display().to_string();
    let mut sweep = load_sweep(&path).map_err(|e| HarnessError::Sweep(format!("{shown}: {e:#}")))?;
    if let Some(n) = edit.first_seeds {
        sweep.seeds.truncate(n);
    }
    if let Some(n) = edit.first_axis_values {
        for axis in &mut sweep.axes {
            axis.values.truncate(n);
            axis.overrides.truncate(n);
        }
    }
    if let Some(duration_s) = edit.duration_s {
        let value = format!("{duration_s:?}");
        let shortened = Override::new("world.duration_s", &value, format!("{file_name} (test edit)"))?;
        sweep.set.push(shortened);
    }
    let dir = std::env::temp_dir().join(format!("mrl-claims-{}-{}", std::process::id(), sweep.name));
    let _ = std::fs::remove_dir_all(&dir);
    let plan = serde_json::to_string_pretty(&sweep_plan(&sweep, &path))
        .map_err(|e| HarnessError::Sweep(format!("{}: plan: {e}", path.display())))?
        + "\n";
    check_plan(&dir, &plan).map_err(|e| HarnessError::Sweep(format!("{shown}: {e:#}")))?;
    let options = LocalOptions {
        out_dir: dir.clone(),
        jobs: JOBS,
        shard: (0, 1),
        resume: false,
        record: false,
        progress: false,
    };
    let local = run_local(&sweep, &options, &AtomicUsize::new(0))
        .map_err(|e| HarnessError::Sweep(format!("{shown}: {e:#}")))?;
    if local.failed > 0 {
        return Err(HarnessError::Sweep(format!(
            "{}: {} of {} runs failed (see {})",
            path.display(),
            local.failed,
            local.runs,
            dir.join("runs").display()
        )));
    }
    let outcome = collect(&dir).map_err(|e| HarnessError::Sweep(format!("{}: {e}", dir.display())))?;
    Ok(ClaimsRun { sweep, dir, outcome })
}

/// The 95 % Wilson score interval of a fraction `k / n` (Wilson 1927), `(0, 1)` for `n = 0`.
pub fn wilson_interval(k: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = Z_95 * Z_95;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z_95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / (1.0 + z2 / n);
    // At k = 0 and k = n the bounds are 0 and 1 exactly (rounding leaves ~1e-17).
    let low = if k == 0.0 { 0.0 } else { (centre - half).max(0.0) };
    let high = if k == n { 1.0 } else { (centre + half).min(1.0) };
    (low, high)
}

/// What a test expects of one claim at one grid point, from the measurement on the same seeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Expected {
    /// The claim holds (its fraction reaches its `in_fraction`).
    Holds,
    /// The claim does not hold, and its fraction lies in `[low, high]` (a measured band: the
    /// fraction of the seeds run, with room for a change of a few runs).
    FractionIn {
        /// Lowest fraction accepted.
        low: f64,
        /// Highest fraction accepted.
        high: f64,
    },
}

impl Expected {
    /// A claim that does not hold, measured at `k` of `n` runs on the test's seeds: its
    /// fraction within the 95 % Wilson interval of `k / n`, so that a change of a run or two
    /// passes and a change of the kind that would alter the README's statement does not.
    pub fn measured(k: u64, n: u64) -> Self {
        let (low, high) = wilson_interval(k, n);
        Self::FractionIn { low, high }
    }
}

/// The values of grid point `point` of `sweep`, as `key = value, ...` (empty without axes).
pub fn point_label(sweep: &Sweep, point: u64) -> String {
    sweep
        .axes
        .iter()
        .zip(sweep.point_values(point as usize))
        .map(|(axis, value)| format!("{} = {}", axis.key, value.toml_text()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One line for a claim at a point: k/n, the fraction with its Wilson interval, the required
/// fraction and whether it holds.
pub fn claim_line(sweep: &Sweep, claim: &ClaimOutcome, at: &ClaimAtPoint) -> String {
    let (low, high) = wilson_interval(at.passing_runs, at.planned_runs);
    format!(
        "{} [{}]: {}/{} = {:.3} (95 % Wilson {:.3}-{:.3}), required {}: {}",
        claim.name,
        point_label(sweep, at.point),
        at.passing_runs,
        at.planned_runs,
        at.fraction,
        low,
        high,
        claim.in_fraction,
        if at.holds { "holds" } else { "does not hold" }
    )
}

/// Checks the claim named `name` at every grid point it covers against `expected` (one per
/// point, in point order), printing each point's line to stderr. Returns the failures, as
/// messages that print the measured against the expected.
pub fn check_claim(run: &ClaimsRun, name: &str, expected: &[Expected]) -> Vec<String> {
    let Some(claim) = run.outcome.claims.iter().find(|c| c.name == name) else {
        let names: Vec<&str> = run.outcome.claims.iter().map(|c| c.name.as_str()).collect();
        return vec![format!(
            "{}: no claim named {name:?} (claims: {names:?})",
            run.sweep.name
        )];
    };
    if claim.points.len() != expected.len() {
        return vec![format!(
            "{name}: covers {} grid points, the test expects {}",
            claim.points.len(),
            expected.len()
        )];
    }
    let mut failures = Vec::new();
    for (at, want) in claim.points.iter().zip(expected) {
        let line = claim_line(&run.sweep, claim, at);
        eprintln!("{}: {line}", run.sweep.name);
        let ok = match *want {
            Expected::Holds => at.holds,
            Expected::FractionIn { low, high } => !at.holds && (low..=high).contains(&at.fraction),
        };
        if !ok {
            failures.push(format!("{line}; expected {want:?}"));
        }
    }
    failures
}

/// Checks every `(claim name, expected per point)` and panics with all failures at once, so
/// that one run shows every claim that moved.
pub fn check_claims(run: &ClaimsRun, expected: &[(&str, &[Expected])]) {
    let failures: Vec<String> = expected
        .iter()
        .flat_map(|(name, want)| check_claim(run, name, want))
        .collect();
    assert!(
        failures.is_empty(),
        "{} ({}): {} claim point(s) off their measurement:\n{}",
        run.sweep.name,
        run.dir.display(),
        failures.len(),
        failures.join("\n")
    );
}

/// The ok runs' summaries of a finished sweep as `(point, seed, summary)`, in run order.
pub fn run_summaries(dir: &Path) -> Result<Vec<(u64, u64, Value)>, HarnessError> {
    let runs = dir.join("runs");
    let read_error = |e: std::io::Error| HarnessError::Sweep(format!("{}: {e}", runs.display()));
    let mut out = Vec::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&runs)
        .map_err(read_error)?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "jsonl"))
        .collect();
    files.sort();
    for file in files {
        let text = std::fs::read_to_string(&file).map_err(read_error)?;
        for line in text.lines() {
            let record: Value = serde_json::from_str(line)
                .map_err(|e| HarnessError::Sweep(format!("{}: {e}", file.display())))?;
            if record["status"] == "ok" {
                let (Some(run), Some(point), Some(seed)) = (
                    record["run"].as_u64(),
                    record["point"].as_u64(),
                    record["seed"].as_u64(),
                ) else {
                    continue;
                };
                out.push((run, point, seed, record["summary"].clone()));
            }
        }
    }
    out.sort_by_key(|r| r.0);
    Ok(out
        .into_iter()
        .map(|(_, point, seed, s)| (point, seed, s))
        .collect())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_published_values() {
        // The score method's intervals for the examples of Newcombe (1998), Statistics in
        // Medicine 17, 857-872: 81/263, 15/148, 0/20, 1/29.
        for (k, n, low, high) in [
            (81, 263, 0.2553, 0.3662),
            (15, 148, 0.0624, 0.1605),
            (0, 20, 0.0, 0.1611),
            (1, 29, 0.0061, 0.1718),
        ] {
            let (l, h) = wilson_interval(k, n);
            assert!(
                (l - low).abs() < 5e-5 && (h - high).abs() < 5e-5,
                "{k}/{n}: {l:.4}-{h:.4}, expected {low}-{high}"
            );
        }
        assert_eq!(wilson_interval(0, 0), (0.0, 1.0));
        assert_eq!(wilson_interval(0, 50).0, 0.0);
        assert_eq!(wilson_interval(50, 50).1, 1.0);
    }
}
