//! The one error type of the collect step.

use std::path::PathBuf;

use thiserror::Error;

/// What can stop a collect. Missing or failed runs are not errors: they are counted in the
/// [`super::CollectOutcome`] and listed in `report.md`.
#[derive(Debug, Error)]
pub enum CollectError {
    /// A file or folder could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// `sweep.json` is not valid JSON of the plan's shape.
    #[error("{}: not a sweep plan: {source}", path.display())]
    PlanJson {
        /// The plan file.
        path: PathBuf,
        /// The parser's error.
        source: serde_json::Error,
    },
    /// `sweep.json` names a format this code does not read.
    #[error("{}: format {found:?}, expected {expected:?}", path.display())]
    PlanFormat {
        /// The plan file.
        path: PathBuf,
        /// The format it names.
        found: String,
        /// The format read here.
        expected: &'static str,
    },
    /// The plan has no seeds, so no run.
    #[error("the plan has no seeds")]
    NoSeeds,
    /// An axis of the plan has no values.
    #[error("axis {key:?} has no values")]
    EmptyAxis {
        /// The axis key.
        key: String,
    },
    /// Two axes of the plan have the same key.
    #[error("axis {key:?} appears twice")]
    DuplicateAxis {
        /// The axis key.
        key: String,
    },
    /// The plan's run count is not its grid size times its seed count.
    #[error("the plan says {runs} runs, but {points} grid points x {seeds} seeds make {expected}")]
    RunCount {
        /// `runs` in the plan.
        runs: u64,
        /// Grid points (product of the axis lengths).
        points: u64,
        /// Seeds.
        seeds: usize,
        /// `points * seeds`, or `u64::MAX` when that overflows.
        expected: u64,
    },
    /// A claim has both bounds or neither.
    #[error("claim {claim:?}: needs exactly one of at_most / at_least")]
    ClaimBound {
        /// The claim's name.
        claim: String,
    },
    /// A claim's required fraction is outside [0, 1].
    #[error("claim {claim:?}: in_fraction {in_fraction} is outside [0, 1]")]
    ClaimFraction {
        /// The claim's name.
        claim: String,
        /// Its required fraction.
        in_fraction: f64,
    },
    /// A claim's `where` names a key that is neither an axis nor a `set` key.
    #[error("claim {claim:?}: where-key {key:?} is neither an axis nor a set key")]
    UnknownWhereKey {
        /// The claim's name.
        claim: String,
        /// The key.
        key: String,
    },
    /// A comparison's margin does not fit its expectation: `equal` needs a finite `within`
    /// > 0, `a < b` and `a > b` take none.
    #[error(
        "compare {compare:?}: expect {expect:?} with within {within:?}: `equal` needs a margin > 0, the others none"
    )]
    CompareMargin {
        /// The comparison's name.
        compare: String,
        /// Its expectation.
        expect: &'static str,
        /// Its margin.
        within: Option<f64>,
    },
    /// A comparison's confidence is outside (0, 1).
    #[error("compare {compare:?}: confidence {confidence} is outside (0, 1)")]
    CompareConfidence {
        /// The comparison's name.
        compare: String,
        /// Its confidence.
        confidence: f64,
    },
    /// A comparison's `where` names a key that is neither an axis nor a `set` key.
    #[error("compare {compare:?}: where-key {key:?} is neither an axis nor a set key")]
    UnknownCompareWhereKey {
        /// The comparison's name.
        compare: String,
        /// The key.
        key: String,
    },
    /// A line of a run file, other than its last, is not a run record.
    #[error("{}:{line}: not a run record: {source}", path.display())]
    BadRecord {
        /// The run file.
        path: PathBuf,
        /// The 1-based line number.
        line: u64,
        /// The parser's error.
        source: serde_json::Error,
    },
    /// A record's run index is outside the plan.
    #[error("{}:{line}: run {run} is outside the plan's {runs_planned} runs", path.display())]
    RunOutsidePlan {
        /// The run file.
        path: PathBuf,
        /// The 1-based line number.
        line: u64,
        /// The record's run index.
        run: u64,
        /// The plan's run count.
        runs_planned: u64,
    },
    /// A record's grid point or seed is not the one the plan gives its run index.
    #[error("{}:{line}: run {run} has {field} {found}, the plan gives {expected}", path.display())]
    RecordMismatch {
        /// The run file.
        path: PathBuf,
        /// The 1-based line number.
        line: u64,
        /// The record's run index.
        run: u64,
        /// `"point"` or `"seed"`.
        field: &'static str,
        /// The record's value.
        found: u64,
        /// The plan's value.
        expected: u64,
    },
    /// A record read on the first pass no longer parses on the second: its file changed
    /// during the collect.
    #[error("{}: the record at byte {offset} changed during the collect: {source}", path.display())]
    RecordChanged {
        /// The run file.
        path: PathBuf,
        /// The record's byte offset.
        offset: u64,
        /// The parser's error.
        source: serde_json::Error,
    },
    /// Two flattened summary keys, or a summary key and a fixed column, have the same name.
    #[error("column {name:?} appears twice (a summary key equal to a fixed or axis column)")]
    DuplicateColumn {
        /// The column name.
        name: String,
    },
    /// Arrow rejected a batch of the results.
    #[error("results table: {source}")]
    Arrow {
        /// Arrow's error.
        source: arrow_schema::ArrowError,
    },
    /// The Parquet writer failed.
    #[error("{}: {source}", path.display())]
    Parquet {
        /// The Parquet file.
        path: PathBuf,
        /// The writer's error.
        source: parquet::errors::ParquetError,
    },
    /// Student's t distribution rejected its degrees of freedom.
    #[error("Student's t with {freedom} degrees of freedom: {reason}")]
    StudentsT {
        /// Degrees of freedom.
        freedom: f64,
        /// statrs' error.
        reason: String,
    },
    /// A plot could not be drawn or saved.
    #[error("{}: cannot draw: {reason}", path.display())]
    Plot {
        /// The PNG file.
        path: PathBuf,
        /// plotters' error.
        reason: String,
    },
}

impl CollectError {
    /// Wraps an I/O error with the path it concerns.
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Self::Io { path, source }
    }
}
