//! The resolved plan of a sweep (`DIR/sweep.json`, format [`PLAN_FORMAT`]) and its grid
//! arithmetic: which grid point and seed a run index stands for, and which points a claim or
//! a comparison covers.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::error::CollectError;
use super::table::ColumnType;

/// The plan format this code reads.
pub const PLAN_FORMAT: &str = "mrl-sweep-1";

/// The plan file's name inside a sweep folder.
pub const PLAN_FILE: &str = "sweep.json";

/// The resolved plan a sweep writes before its first run.
///
/// Run `r` is grid point `r / seeds.len()` with seed `seeds[r % seeds.len()]`; grid points
/// are row-major over the axes (the first axis varies slowest). Without axes there is one
/// point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPlan {
    /// Always [`PLAN_FORMAT`].
    pub format: String,
    /// The sweep's name.
    pub name: String,
    /// The sweep file the plan was resolved from.
    #[serde(default)]
    pub sweep_file: Option<String>,
    /// The world file every run starts from.
    pub world: String,
    /// Settings applied to every run.
    #[serde(default)]
    pub set: Vec<Setting>,
    /// The grid's axes.
    #[serde(default)]
    pub axes: Vec<Axis>,
    /// The seeds run at every grid point.
    pub seeds: Vec<u64>,
    /// Grid points times seeds.
    pub runs: u64,
    /// What the sweep must show.
    #[serde(default)]
    pub claims: Vec<Claim>,
    /// Paired comparisons the sweep must show (left out of the JSON when there are none, so a
    /// plan without them reads as before they existed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub compares: Vec<Compare>,
}

/// One `key = value` world setting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Setting {
    /// Dotted world key (`sensors.camera.range_sigma_m`).
    pub key: String,
    /// Its JSON value.
    pub value: Value,
}

/// One axis of the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// Dotted world key.
    pub key: String,
    /// The values, in grid order.
    pub values: Vec<Value>,
}

/// A claim: at the grid points its `where` selects, at least `in_fraction` of the planned
/// runs must be ok with the metric within the bound.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Claim {
    /// The claim's name.
    pub name: String,
    /// A flattened summary key ([`super::flatten_summary`]).
    pub metric: String,
    /// Upper bound on the metric, if this is an upper-bound claim.
    #[serde(default)]
    pub at_most: Option<f64>,
    /// Lower bound on the metric, if this is a lower-bound claim.
    #[serde(default)]
    pub at_least: Option<f64>,
    /// Required share of the point's planned runs, in [0, 1].
    pub in_fraction: f64,
    /// Axis (or `set`) values the claim is restricted to; empty: every point.
    #[serde(rename = "where", default)]
    pub restrict_to: Vec<Setting>,
}

/// A paired comparison: at the grid points its `where` selects, the mean of `d = a - b` over
/// the ok runs where both are non-null, its confidence interval tested against `expect`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Compare {
    /// The comparison's name.
    pub name: String,
    /// A flattened summary key.
    pub a: String,
    /// Another flattened summary key, or a number.
    pub b: Operand,
    /// What the interval of the mean difference should show.
    pub expect: Expect,
    /// The equivalence margin of [`Expect::Equal`] (> 0); `None` for the others.
    #[serde(default)]
    pub within: Option<f64>,
    /// Two-sided confidence of the interval, in (0, 1).
    pub confidence: f64,
    /// Axis (or `set`) values the comparison is restricted to; empty: every point.
    #[serde(rename = "where", default)]
    pub restrict_to: Vec<Setting>,
}

/// The `b` side of a [`Compare`]: a summary key (a JSON string) or a number.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Operand {
    /// A flattened summary key.
    Metric(String),
    /// A constant.
    Value(f64),
}

impl std::fmt::Display for Operand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Metric(key) => write!(f, "{key}"),
            Self::Value(x) => write!(f, "{x}"),
        }
    }
}

/// What a [`Compare`] expects of the mean of `d = a - b`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Expect {
    /// The interval lies below 0.
    #[serde(rename = "a < b")]
    Less,
    /// The interval lies above 0.
    #[serde(rename = "a > b")]
    Greater,
    /// The interval lies inside `[-within, within]`.
    #[serde(rename = "equal")]
    Equal,
}

impl Expect {
    /// As written in sweep files: `a < b`, `a > b`, `equal`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Less => "a < b",
            Self::Greater => "a > b",
            Self::Equal => "equal",
        }
    }
}

/// A claim's bound on its metric.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// `value <= limit`.
    AtMost(f64),
    /// `value >= limit`.
    AtLeast(f64),
}

impl Bound {
    /// Whether `value` is within the bound.
    pub fn admits(self, value: f64) -> bool {
        match self {
            Self::AtMost(limit) => value <= limit,
            Self::AtLeast(limit) => value >= limit,
        }
    }
}

impl std::fmt::Display for Bound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::AtMost(limit) => write!(f, "<= {limit}"),
            Self::AtLeast(limit) => write!(f, ">= {limit}"),
        }
    }
}

impl Claim {
    /// The claim's one bound; `None` when it has both or neither.
    pub fn bound(&self) -> Option<Bound> {
        match (self.at_most, self.at_least) {
            (Some(limit), None) => Some(Bound::AtMost(limit)),
            (None, Some(limit)) => Some(Bound::AtLeast(limit)),
            _ => None,
        }
    }
}

impl SweepPlan {
    /// Reads and checks `dir/sweep.json`.
    pub fn load(dir: &Path) -> Result<Self, CollectError> {
        let path = dir.join(PLAN_FILE);
        let text = std::fs::read(&path).map_err(CollectError::io(&path))?;
        let plan: Self = serde_json::from_slice(&text).map_err(|source| CollectError::PlanJson {
            path: path.clone(),
            source,
        })?;
        if plan.format != PLAN_FORMAT {
            return Err(CollectError::PlanFormat {
                path,
                found: plan.format,
                expected: PLAN_FORMAT,
            });
        }
        plan.validate()?;
        Ok(plan)
    }

    /// Checks the plan's consistency: seeds, axes, run count, claims.
    pub fn validate(&self) -> Result<(), CollectError> {
        if self.seeds.is_empty() {
            return Err(CollectError::NoSeeds);
        }
        for (i, axis) in self.axes.iter().enumerate() {
            if axis.values.is_empty() {
                return Err(CollectError::EmptyAxis {
                    key: axis.key.clone(),
                });
            }
            if self.axes[..i].iter().any(|a| a.key == axis.key) {
                return Err(CollectError::DuplicateAxis {
                    key: axis.key.clone(),
                });
            }
        }
        let points = self.points();
        let expected = points.saturating_mul(self.seeds.len() as u64);
        if self.runs != expected {
            return Err(CollectError::RunCount {
                runs: self.runs,
                points,
                seeds: self.seeds.len(),
                expected,
            });
        }
        for claim in &self.claims {
            if claim.bound().is_none() {
                return Err(CollectError::ClaimBound {
                    claim: claim.name.clone(),
                });
            }
            if !(0.0..=1.0).contains(&claim.in_fraction) {
                return Err(CollectError::ClaimFraction {
                    claim: claim.name.clone(),
                    in_fraction: claim.in_fraction,
                });
            }
            if let Some(key) = self.unknown_where_key(&claim.restrict_to) {
                return Err(CollectError::UnknownWhereKey {
                    claim: claim.name.clone(),
                    key: key.to_owned(),
                });
            }
        }
        for compare in &self.compares {
            let margin_ok = match (compare.expect, compare.within) {
                (Expect::Equal, Some(w)) => w > 0.0 && w.is_finite(),
                (Expect::Equal, None) => false,
                (Expect::Less | Expect::Greater, within) => within.is_none(),
            };
            if !margin_ok {
                return Err(CollectError::CompareMargin {
                    compare: compare.name.clone(),
                    expect: compare.expect.as_str(),
                    within: compare.within,
                });
            }
            if !(compare.confidence > 0.0 && compare.confidence < 1.0) {
                return Err(CollectError::CompareConfidence {
                    compare: compare.name.clone(),
                    confidence: compare.confidence,
                });
            }
            if let Some(key) = self.unknown_where_key(&compare.restrict_to) {
                return Err(CollectError::UnknownCompareWhereKey {
                    compare: compare.name.clone(),
                    key: key.to_owned(),
                });
            }
        }
        Ok(())
    }

    /// The first key of `restrict_to` that is neither an axis nor a `set` key.
    fn unknown_where_key<'r>(&self, restrict_to: &'r [Setting]) -> Option<&'r str> {
        restrict_to
            .iter()
            .find(|r| !(self.axes.iter().any(|a| a.key == r.key) || self.set.iter().any(|s| s.key == r.key)))
            .map(|r| r.key.as_str())
    }

    /// Grid points: the product of the axis lengths (1 without axes; `u64::MAX` on overflow).
    pub fn points(&self) -> u64 {
        self.axes
            .iter()
            .try_fold(1u64, |n, a| n.checked_mul(a.values.len() as u64))
            .unwrap_or(u64::MAX)
    }

    /// Runs per grid point: the seed count.
    pub fn runs_per_point(&self) -> u64 {
        self.seeds.len() as u64
    }

    /// The grid point of run `run`.
    pub fn point_of(&self, run: u64) -> u64 {
        run / self.runs_per_point()
    }

    /// The seed of run `run`.
    pub fn seed_of(&self, run: u64) -> u64 {
        self.seeds[(run % self.runs_per_point()) as usize]
    }

    /// The index into each axis's values of grid point `point` (row-major, the last axis
    /// fastest).
    pub fn point_indices(&self, point: u64) -> Vec<usize> {
        let mut rest = point;
        let mut indices = vec![0; self.axes.len()];
        for (i, axis) in self.axes.iter().enumerate().rev() {
            let len = axis.values.len() as u64;
            indices[i] = (rest % len) as usize;
            rest /= len;
        }
        indices
    }

    /// Each axis's value at grid point `point`.
    pub fn point_values(&self, point: u64) -> Vec<&Value> {
        self.point_indices(point)
            .into_iter()
            .zip(&self.axes)
            .map(|(i, axis)| &axis.values[i])
            .collect()
    }

    /// Whether `claim` covers grid point `point`: each of its `where` entries equals the
    /// point's axis value, or the `set` value for a key that is not an axis.
    pub fn claim_covers(&self, claim: &Claim, point: u64) -> bool {
        self.covers(&claim.restrict_to, point)
    }

    /// Whether `compare` covers grid point `point` (its `where` as a claim's).
    pub fn compare_covers(&self, compare: &Compare, point: u64) -> bool {
        self.covers(&compare.restrict_to, point)
    }

    /// Whether every entry of a `where` matches grid point `point`.
    fn covers(&self, restrict_to: &[Setting], point: u64) -> bool {
        let values = self.point_values(point);
        restrict_to.iter().all(|r| {
            if let Some(i) = self.axes.iter().position(|a| a.key == r.key) {
                json_equal(values[i], &r.value)
            } else {
                self.set
                    .iter()
                    .any(|s| s.key == r.key && json_equal(&s.value, &r.value))
            }
        })
    }
}

/// JSON equality with numbers compared by value (`250` equals `250.0`).
pub fn json_equal(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_i64(), y.as_i64()) {
            (Some(i), Some(j)) => i == j,
            _ => match (x.as_u64(), y.as_u64()) {
                (Some(i), Some(j)) => i == j,
                _ => x.as_f64() == y.as_f64(),
            },
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| json_equal(a, b))
        }
        _ => a == b,
    }
}

/// A JSON value as text: strings without quotes, everything else as JSON.
pub fn display_json(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The column type of an axis: Int64 when every value is an integer that fits i64, Float64
/// when every value is a number, Boolean when every value is a boolean, Utf8 when every
/// value is a string, and otherwise Utf8 of each value's JSON text ([`AxisType::JsonText`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisType {
    /// Every value is an i64.
    Int,
    /// Every value is a number.
    Float,
    /// Every value is a boolean.
    Bool,
    /// Every value is a string.
    Str,
    /// Mixed or composite values, written as JSON text.
    JsonText,
}

impl AxisType {
    /// The type of `axis`'s values.
    pub fn of(axis: &Axis) -> Self {
        let all = |f: fn(&Value) -> bool| axis.values.iter().all(f);
        if all(Value::is_i64) {
            Self::Int
        } else if all(Value::is_number) {
            Self::Float
        } else if all(Value::is_boolean) {
            Self::Bool
        } else if all(Value::is_string) {
            Self::Str
        } else {
            Self::JsonText
        }
    }

    /// The results column type.
    pub fn column_type(self) -> ColumnType {
        match self {
            Self::Int => ColumnType::Int64,
            Self::Float => ColumnType::Float64,
            Self::Bool => ColumnType::Boolean,
            Self::Str | Self::JsonText => ColumnType::Utf8,
        }
    }

    /// Whether the axis can be an x axis of a plot.
    pub fn is_numeric(self) -> bool {
        matches!(self, Self::Int | Self::Float)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use serde_json::json;

    fn plan(axes: Value, seeds: Value, runs: u64) -> SweepPlan {
        serde_json::from_value(json!({
            "format": PLAN_FORMAT, "name": "t", "world": "w.toml",
            "axes": axes, "seeds": seeds, "runs": runs, "claims": []
        }))
        .unwrap()
    }

    #[test]
    fn last_axis_varies_fastest() {
        let p = plan(
            json!([{"key":"a","values":[1,2]},{"key":"b","values":["x","y","z"]}]),
            json!([7]),
            6,
        );
        p.validate().unwrap();
        assert_eq!(p.point_indices(0), vec![0, 0]);
        assert_eq!(p.point_indices(1), vec![0, 1]);
        assert_eq!(p.point_indices(3), vec![1, 0]);
        assert_eq!(p.point_indices(5), vec![1, 2]);
    }

    #[test]
    fn run_index_is_point_times_seeds_plus_seed_index() {
        let p = plan(json!([{"key":"a","values":[1,2]}]), json!([10, 11, 12]), 6);
        assert_eq!((p.point_of(4), p.seed_of(4)), (1, 11));
        assert_eq!((p.point_of(2), p.seed_of(2)), (0, 12));
    }

    #[test]
    fn rejects_a_run_count_that_is_not_points_times_seeds() {
        let p = plan(json!([{"key":"a","values":[1,2]}]), json!([1, 2]), 5);
        assert!(matches!(
            p.validate(),
            Err(CollectError::RunCount { expected: 4, .. })
        ));
    }

    #[test]
    fn axis_types_follow_their_values() {
        let axis = |v: Value| Axis {
            key: "k".into(),
            values: serde_json::from_value(v).unwrap(),
        };
        assert_eq!(AxisType::of(&axis(json!([1, 2]))), AxisType::Int);
        assert_eq!(AxisType::of(&axis(json!([1, 2.5]))), AxisType::Float);
        assert_eq!(AxisType::of(&axis(json!([true]))), AxisType::Bool);
        assert_eq!(AxisType::of(&axis(json!(["a"]))), AxisType::Str);
        assert_eq!(AxisType::of(&axis(json!(["a", 1]))), AxisType::JsonText);
        assert_eq!(AxisType::of(&axis(json!([[1, 2]]))), AxisType::JsonText);
    }

    #[test]
    fn a_plan_without_comparisons_writes_no_compares_key() {
        let p = plan(json!([{"key":"a","values":[1,2]}]), json!([7]), 2);
        let text = serde_json::to_string(&p).unwrap();
        assert!(!text.contains("compares"), "{text}");
        let back: SweepPlan = serde_json::from_str(&text).unwrap();
        assert_eq!(back, p);
    }

    #[test]
    fn numbers_equal_by_value_in_where_matching() {
        assert!(json_equal(&json!(250), &json!(250.0)));
        assert!(!json_equal(&json!(0.05), &json!(0.050000001)));
        assert!(json_equal(&json!([1, "a"]), &json!([1.0, "a"])));
    }
}
