//! `mrl sweep collect`: the merge of a sweep's run records (`DIR/runs/*.jsonl`, any order,
//! any split, resumed runs recorded twice, a last line cut off) into result files that are a
//! pure function of the records: `results.parquet`, `results.csv`, `aggregate.csv`,
//! `comparisons.csv`, `timings.csv`, `report.md` and `plots/*.png` ([`collect`]).
//!
//! The plan (`DIR/sweep.json`) is in [`plan`]; a summary's columns come from
//! [`flatten_summary`], which the sweep runner also uses to check claim metric names.

mod aggregate;
mod claims;
mod comparisons;
mod csv;
mod error;
pub mod flatten;
mod index;
mod pipeline;
pub mod plan;
pub mod plots;
mod record;
mod report;
mod table;
mod timings;

pub use claims::{ClaimAtPoint, ClaimOutcome};
pub use comparisons::{ComparisonAtPoint, ComparisonOutcome, PairedStats, Verdict, verdict};
pub use error::CollectError;
pub use flatten::{Leaf, LeafValue, flatten_summary};
pub use pipeline::{
    AGGREGATE_CSV, COMPARISONS_CSV, CollectOutcome, REPORT_MD, RESULTS_CSV, RESULTS_PARQUET, TIMINGS_CSV,
    collect,
};
pub use plan::{Axis as PlanAxis, Claim as PlanClaim, Compare as PlanCompare, Expect, Operand, Setting};
pub use plan::{Bound, SweepPlan};
pub use record::{RunRecord, RunStatus};
pub use table::ColumnType;
