//! [`collect`]: the two passes over a sweep's run files and the files they write.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use serde_json::Value;

use super::aggregate::{AggregateWriter, TQuantiles, describe};
use super::claims::{ClaimChecker, ClaimOutcome};
use super::comparisons::{ComparisonChecker, ComparisonOutcome, ComparisonsWriter};
use super::error::CollectError;
use super::flatten::{LeafValue, flatten_summary};
use super::index::{RecordIndex, RecordReader};
use super::plan::{AxisType, SweepPlan};
use super::plots::{PlotData, draw_plots};
use super::record::RunStatus;
use super::report::write_report;
use super::table::{Cell, Column, ColumnType, ResultsWriter};
use super::timings::TimingsWriter;

/// The results table as Parquet.
pub const RESULTS_PARQUET: &str = "results.parquet";
/// The results table as CSV.
pub const RESULTS_CSV: &str = "results.csv";
/// Wall-clock figures per run.
pub const TIMINGS_CSV: &str = "timings.csv";
/// Statistics per grid point and metric.
pub const AGGREGATE_CSV: &str = "aggregate.csv";
/// Each comparison per grid point.
pub const COMPARISONS_CSV: &str = "comparisons.csv";
/// The human-readable report.
pub const REPORT_MD: &str = "report.md";

/// The columns before the axis columns.
const LEADING_COLUMNS: [&str; 2] = ["run", "point"];
/// The columns between the axis columns and the summary columns.
const MIDDLE_COLUMNS: [&str; 3] = ["seed", "status", "error"];

/// What a collect found.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectOutcome {
    /// Runs in the plan.
    pub runs_planned: u64,
    /// Planned runs with a record.
    pub runs_recorded: u64,
    /// Recorded runs with status ok.
    pub runs_ok: u64,
    /// Recorded runs with status failed.
    pub runs_failed: u64,
    /// Planned runs without a record.
    pub runs_missing: u64,
    /// Records dropped because an earlier one had the same run index.
    pub duplicate_records: u64,
    /// Cut-off last lines of run files that were ignored.
    pub torn_lines: u64,
    /// Claims in the plan.
    pub claims_checked: usize,
    /// Claims that do not hold.
    pub claims_failed: usize,
    /// Each claim per grid point, in plan order.
    pub claims: Vec<ClaimOutcome>,
    /// Comparisons in the plan.
    pub comparisons_checked: usize,
    /// Comparisons that do not hold (not shown at some point they cover).
    pub comparisons_failed: usize,
    /// Each comparison per grid point, in plan order.
    pub comparisons: Vec<ComparisonOutcome>,
    /// The results' column names, in order.
    pub columns: Vec<String>,
    /// The plots written.
    pub plots: Vec<PathBuf>,
}

impl CollectOutcome {
    /// Whether the sweep passed: every planned run recorded and ok, every claim holding, every
    /// comparison shown.
    pub fn all_passed(&self) -> bool {
        self.runs_failed == 0
            && self.runs_missing == 0
            && self.claims_failed == 0
            && self.comparisons_failed == 0
    }

    /// `N runs: N ok, N failed, N missing; claims: N of N hold` and, when the plan has
    /// comparisons, `; comparisons: N of N shown`.
    pub fn one_line(&self) -> String {
        let mut line = format!(
            "{} runs planned: {} ok, {} failed, {} missing; claims: {} of {} hold",
            self.runs_planned,
            self.runs_ok,
            self.runs_failed,
            self.runs_missing,
            self.claims_checked - self.claims_failed,
            self.claims_checked
        );
        if self.comparisons_checked > 0 {
            line.push_str(&format!(
                "; comparisons: {} of {} shown",
                self.comparisons_checked - self.comparisons_failed,
                self.comparisons_checked
            ));
        }
        line
    }

    /// What keeps the sweep from passing, e.g. `2 runs failed, 1 claim failed` (empty when it
    /// passed).
    pub fn problems(&self) -> String {
        let mut out = Vec::new();
        let plural = |n: u64| if n == 1 { "" } else { "s" };
        if self.runs_failed > 0 {
            out.push(format!(
                "{} run{} failed",
                self.runs_failed,
                plural(self.runs_failed)
            ));
        }
        if self.runs_missing > 0 {
            out.push(format!(
                "{} run{} missing",
                self.runs_missing,
                plural(self.runs_missing)
            ));
        }
        if self.claims_failed > 0 {
            let n = self.claims_failed as u64;
            out.push(format!("{n} claim{} failed", plural(n)));
        }
        if self.comparisons_failed > 0 {
            let n = self.comparisons_failed as u64;
            out.push(format!("{n} comparison{} not shown", plural(n)));
        }
        out.join(", ")
    }
}

/// An axis value as stored in its column.
#[derive(Debug, Clone, PartialEq)]
enum AxisValue {
    Int(i64),
    Float(f64),
    Bool(bool),
    Str(String),
}

impl AxisValue {
    fn new(value: &Value, ty: AxisType) -> Self {
        match (ty, value) {
            (AxisType::Int, Value::Number(n)) => n.as_i64().map_or(Self::Str(value.to_string()), Self::Int),
            (AxisType::Float, Value::Number(n)) => Self::Float(n.as_f64().unwrap_or(f64::NAN)),
            (AxisType::Bool, Value::Bool(b)) => Self::Bool(*b),
            (AxisType::Str, Value::String(s)) => Self::Str(s.clone()),
            _ => Self::Str(value.to_string()),
        }
    }

    fn cell(&self) -> Cell<'_> {
        match self {
            Self::Int(i) => Cell::Int(*i),
            Self::Float(x) => Cell::Float(*x),
            Self::Bool(b) => Cell::Bool(*b),
            Self::Str(s) => Cell::Str(s),
        }
    }
}

/// A staged output: written under a `.partial` name, renamed when the collect succeeds, so
/// that a failed collect leaves the previous results in place.
struct Staged {
    partial: PathBuf,
    done: PathBuf,
}

impl Staged {
    fn new(dir: &Path, name: &str) -> Self {
        Self {
            partial: dir.join(format!("{name}.partial")),
            done: dir.join(name),
        }
    }

    fn commit(&self) -> Result<(), CollectError> {
        std::fs::rename(&self.partial, &self.done).map_err(CollectError::io(&self.done))
    }
}

/// The results' columns: `run`, `point`, the axes, `seed`, `status`, `error`, the summary
/// columns.
fn results_columns(plan: &SweepPlan, index: &RecordIndex) -> Result<Vec<Column>, CollectError> {
    let fixed = |name: &str, ty, nullable| Column {
        name: name.to_string(),
        ty,
        nullable,
    };
    let mut columns: Vec<Column> = LEADING_COLUMNS
        .iter()
        .map(|n| fixed(n, ColumnType::Int64, false))
        .collect();
    columns.extend(
        plan.axes
            .iter()
            .map(|a| fixed(&a.key, AxisType::of(a).column_type(), false)),
    );
    columns.push(fixed(MIDDLE_COLUMNS[0], ColumnType::UInt64, false));
    columns.push(fixed(MIDDLE_COLUMNS[1], ColumnType::Utf8, false));
    columns.push(fixed(MIDDLE_COLUMNS[2], ColumnType::Utf8, true));
    columns.extend(index.columns.iter().map(|c| fixed(&c.key, c.ty, true)));
    let mut seen = HashSet::new();
    for c in &columns {
        if !seen.insert(c.name.as_str()) {
            return Err(CollectError::DuplicateColumn { name: c.name.clone() });
        }
    }
    Ok(columns)
}

/// Merges the run records of the sweep in `dir` into result files in `dir`.
///
/// Reads `dir/sweep.json` and every `dir/runs/*.jsonl` (in file-name order; a file's
/// unparsable last line is ignored; of several records of one run the first is kept), then
/// writes, as a pure function of the kept records:
/// * `results.parquet` and `results.csv`: one row per recorded run in run order; columns
///   `run` (Int64), `point` (Int64), one per axis (typed by [`AxisType`]), `seed` (UInt64),
///   `status` (Utf8), `error` (Utf8, null when none), then the summary columns of
///   [`super::flatten_summary`] in first-seen order over the runs in run order (Int64
///   when every value is an integer, else Float64);
/// * `aggregate.csv`: per grid point and summary column, the statistics of the non-null
///   values of the ok runs (mean, sample std, Student's t 95 % interval, median, 5th and
///   95th percentiles as numpy computes them);
/// * `comparisons.csv`: per comparison and grid point it covers, the paired differences'
///   statistics and verdict;
/// * `timings.csv`: wall time, real-time factor, host and shard per recorded run;
/// * `report.md`: the sweep, run counts, each claim and comparison per grid point, the failed
///   runs with their errors and commands;
/// * `plots/*.png`: the main metrics against each numeric axis (see [`super::plots`]).
///
/// No more than one record is held at a time: the first pass keeps each run's place in its
/// file (32 bytes a run) and the column set, the second reads one record at a time in run
/// order and keeps the metric values of one grid point, plus per point the plots' means and
/// intervals and a bounded number of their faint points ([`super::plots::FAINT_POINTS_PER_PLOT`]).
pub fn collect(dir: &Path) -> Result<CollectOutcome, CollectError> {
    let plan = SweepPlan::load(dir)?;
    let index = RecordIndex::build(dir, &plan)?;
    let columns = results_columns(&plan, &index)?;
    let column_names: Vec<String> = columns.iter().map(|c| c.name.clone()).collect();
    let metric_keys: Vec<&str> = index.columns.iter().map(|c| c.key.as_str()).collect();
    let metric_of: HashMap<&str, usize> = metric_keys.iter().enumerate().map(|(i, k)| (*k, i)).collect();
    let axis_types: Vec<AxisType> = plan.axes.iter().map(AxisType::of).collect();
    let axis_keys: Vec<&str> = plan.axes.iter().map(|a| a.key.as_str()).collect();

    let results_parquet = Staged::new(dir, RESULTS_PARQUET);
    let results_csv = Staged::new(dir, RESULTS_CSV);
    let timings_csv = Staged::new(dir, TIMINGS_CSV);
    let aggregate_csv = Staged::new(dir, AGGREGATE_CSV);
    let comparisons_csv = Staged::new(dir, COMPARISONS_CSV);
    let mut results = ResultsWriter::create(&results_parquet.partial, &results_csv.partial, columns)?;
    let mut timings = TimingsWriter::create(&timings_csv.partial)?;
    let mut aggregate = AggregateWriter::create(&aggregate_csv.partial, &axis_keys)?;
    let mut claims = ClaimChecker::new(&plan)?;
    let mut comparisons = ComparisonChecker::new(&plan, |key| metric_of.get(key).copied());
    let mut comparisons_out = ComparisonsWriter::create(&comparisons_csv.partial, &axis_keys)?;
    let mut plots = PlotData::new(&plan, &metric_keys);
    let mut reader = RecordReader::new(&index);
    let mut t_quantiles = TQuantiles::default();

    let mut point_values: Vec<Vec<f64>> = vec![Vec::new(); metric_keys.len()];
    let mut run_values: Vec<LeafValue> = vec![LeafValue::Null; metric_keys.len()];
    let (mut runs_ok, mut runs_failed) = (0u64, 0u64);
    let mut missing_runs = Vec::new();
    let mut failed_runs = Vec::new();
    let per_point = plan.runs_per_point();
    for point in 0..plan.points() {
        let axis_values: Vec<AxisValue> = plan
            .point_values(point)
            .into_iter()
            .zip(&axis_types)
            .map(|(v, &ty)| AxisValue::new(v, ty))
            .collect();
        comparisons.start_point(&plan, point);
        for seed_index in 0..per_point {
            let run = point * per_point + seed_index;
            let Some(place) = index.places[run as usize] else {
                missing_runs.push(run);
                continue;
            };
            let record = reader.read(place)?;
            let ok = record.status == RunStatus::Ok;
            if ok {
                runs_ok += 1;
            } else {
                runs_failed += 1;
                failed_runs.push(place);
            }
            run_values.fill(LeafValue::Null);
            if let Some(summary) = &record.summary {
                for leaf in flatten_summary(summary) {
                    if let Some(&i) = metric_of.get(leaf.key.as_str()) {
                        run_values[i] = leaf.value;
                    }
                }
            }
            if ok {
                for (values, v) in point_values.iter_mut().zip(&run_values) {
                    values.extend(v.as_f64());
                }
                plots.observe_run(point, seed_index as u32, &run_values);
                comparisons.observe_run(&run_values);
            }
            let mut cells: Vec<Cell<'_>> = Vec::with_capacity(column_names.len());
            cells.extend([Cell::Int(run as i64), Cell::Int(point as i64)]);
            cells.extend(axis_values.iter().map(AxisValue::cell));
            cells.push(Cell::UInt(record.seed));
            cells.push(Cell::Str(record.status.as_str()));
            cells.push(record.error.as_deref().map_or(Cell::Null, Cell::Str));
            cells.extend(run_values.iter().map(|v| match *v {
                LeafValue::Int(i) => Cell::Int(i),
                LeafValue::Float(x) => Cell::Float(x),
                LeafValue::Null => Cell::Null,
            }));
            results.push_row(&cells)?;
            timings.write(&record)?;
        }
        claims.check_point(&plan, point, |metric| {
            metric_of
                .get(metric)
                .map_or(&[][..], |&i| point_values[i].as_slice())
        });
        let axis_cells: Vec<Cell<'_>> = axis_values.iter().map(AxisValue::cell).collect();
        for i in comparisons.finish_point(&plan, point)? {
            let outcome = comparisons.outcome(i);
            if let Some(at) = outcome.points.last() {
                comparisons_out.write_row(outcome, at, &axis_cells)?;
            }
        }
        for (metric, values) in point_values.iter_mut().enumerate() {
            let stats = describe(values, &mut t_quantiles)?;
            aggregate.write_row(point, &axis_cells, metric_keys[metric], &stats)?;
            plots.observe_stats(point, metric, &stats);
            values.clear();
        }
    }
    results.finish()?;
    timings.finish()?;
    aggregate.finish()?;
    comparisons_out.finish()?;

    let claims = claims.finish();
    let comparisons = comparisons.finish();
    let mut outcome = CollectOutcome {
        runs_planned: plan.runs,
        runs_recorded: runs_ok + runs_failed,
        runs_ok,
        runs_failed,
        runs_missing: missing_runs.len() as u64,
        duplicate_records: index.duplicates,
        torn_lines: index.torn_lines,
        claims_checked: claims.len(),
        claims_failed: claims.iter().filter(|c| !c.holds()).count(),
        claims,
        comparisons_checked: comparisons.len(),
        comparisons_failed: comparisons.iter().filter(|c| !c.holds()).count(),
        comparisons,
        columns: column_names,
        plots: Vec::new(),
    };
    let report = Staged::new(dir, REPORT_MD);
    write_report(
        &report.partial,
        &plan,
        &outcome,
        &missing_runs,
        &failed_runs,
        |&place| reader.read(place),
    )?;
    for staged in [
        &results_parquet,
        &results_csv,
        &timings_csv,
        &aggregate_csv,
        &comparisons_csv,
        &report,
    ] {
        staged.commit()?;
    }
    outcome.plots = draw_plots(dir, &plan, &plots)?;
    Ok(outcome)
}
