//! [`Sweep`]: a sweep file, the description of a Monte Carlo study: one world, a grid of key
//! values (the product of its `[[axis]]` tables), the seeds every grid point runs, and the
//! `[[claim]]`s checked per grid point over its seeds, and the `[[compare]]`s (paired
//! differences of two metrics over the same seeds) tested per grid point. Errors are one line
//! `FILE:LINE:COLUMN: field.path: message`, as for world files.
//!
//! An axis value of a type the key does not take, or a key the format does not have, is an
//! error of the sweep file (refused before any run); a value of the right type outside its
//! valid range is not: that grid point's runs fail with the world's message, as a study that
//! walks a parameter to the end of its range expects.

use std::ops::Range;
use std::path::{Path, PathBuf};

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::document::{location, path_at};
use crate::error::{Location, WorldError};
use crate::field_path::FieldPath;
use crate::overrides::Override;
use crate::world::World;

/// Most runs one sweep may have (grid points times seeds).
pub const MAX_SWEEP_RUNS: u64 = 100_000_000;

/// A value of an axis, a `set` key or a claim's `where`, as written.
#[derive(Debug, Clone, PartialEq)]
pub enum SweepValue {
    /// A TOML integer.
    Integer(i64),
    /// A TOML float.
    Float(f64),
    /// A TOML boolean.
    Boolean(bool),
    /// A TOML string.
    String(String),
    /// Any other TOML value (array, inline table, date), as TOML text.
    Other(String),
}

impl SweepValue {
    fn from_toml(value: &toml::Value) -> Self {
        match value {
            toml::Value::Integer(i) => Self::Integer(*i),
            toml::Value::Float(f) => Self::Float(*f),
            toml::Value::Boolean(b) => Self::Boolean(*b),
            toml::Value::String(s) => Self::String(s.clone()),
            other => Self::Other(other.to_string()),
        }
    }

    /// The value of TOML value text (an [`Override::value`]), `None` when it is not one.
    pub fn from_toml_text(text: &str) -> Option<Self> {
        let mut table = toml::from_str::<toml::Table>(&format!("v = {text}")).ok()?;
        table.remove("v").map(|v| Self::from_toml(&v))
    }

    /// The value as TOML text (what `--set KEY=...` takes).
    pub fn toml_text(&self) -> String {
        match self {
            Self::Integer(i) => i.to_string(),
            Self::Float(f) => toml::Value::Float(*f).to_string(),
            Self::Boolean(b) => b.to_string(),
            Self::String(s) => toml::Value::String(s.clone()).to_string(),
            Self::Other(text) => text.clone(),
        }
    }

    /// Whether two values are the same; an integer and a float of the same number are.
    pub fn same_as(&self, other: &SweepValue) -> bool {
        match (self.as_f64(), other.as_f64()) {
            (Some(a), Some(b)) => a == b,
            _ => self == other,
        }
    }

    /// The value as a number, when it is one.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Self::Integer(i) => Some(*i as f64),
            Self::Float(f) => Some(*f),
            _ => None,
        }
    }
}

/// One `[[axis]]`: a world key and the values it takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The key, as errors print it.
    pub key: String,
    /// Its values, in file order.
    pub values: Vec<SweepValue>,
    /// One override per value (same order).
    pub overrides: Vec<Override>,
}

/// Which side a claim bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// The metric must be at most this.
    AtMost(f64),
    /// The metric must be at least this.
    AtLeast(f64),
}

impl Bound {
    /// Whether `value` is within the bound.
    pub fn holds(&self, value: f64) -> bool {
        match self {
            Self::AtMost(b) => value <= *b,
            Self::AtLeast(b) => value >= *b,
        }
    }
}

/// One `[[claim]]`: a bound on a summary metric that must hold in a fraction of each grid
/// point's runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// Its name in reports.
    pub name: String,
    /// A numeric field of summary.json, `.`-joined (`estimators.ekf.rmse_m.xyz`).
    pub metric: String,
    /// Where the metric is written (for the caller's check of the name).
    pub metric_at: Location,
    /// The bound.
    pub bound: Bound,
    /// Share of the point's runs that must satisfy the bound, in (0, 1]. Default 1.
    pub in_fraction: f64,
    /// Only the grid points whose axis values are these (axis key, value); empty: every point.
    pub only_where: Vec<(String, SweepValue)>,
}

impl Claim {
    /// Whether the claim is checked at a grid point with these axis values (in axis order).
    pub fn applies_to(&self, axes: &[Axis], point_values: &[SweepValue]) -> bool {
        where_matches(&self.only_where, axes, point_values)
    }
}

/// Whether every (axis key, value) of a `where` is the point's value of that axis.
fn where_matches(only_where: &[(String, SweepValue)], axes: &[Axis], point_values: &[SweepValue]) -> bool {
    only_where.iter().all(|(key, value)| {
        axes.iter()
            .position(|a| a.key == *key)
            .and_then(|i| point_values.get(i))
            .is_some_and(|v| v.same_as(value))
    })
}

/// What a [`Compare`] expects of the paired difference `d = a - b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Expectation {
    /// `"a < b"`: the mean difference is negative.
    Less,
    /// `"a > b"`: the mean difference is positive.
    Greater,
    /// `"equal"`: the mean difference lies within `±within` (an equivalence margin, > 0).
    Equal {
        /// The margin, in the metrics' unit.
        within: f64,
    },
}

impl Expectation {
    /// The `expect` text: `"a < b"`, `"a > b"` or `"equal"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Less => "a < b",
            Self::Greater => "a > b",
            Self::Equal { .. } => "equal",
        }
    }
}

/// The `b` side of a [`Compare`]: a second metric of the same run, or a number.
#[derive(Debug, Clone, PartialEq)]
pub enum Operand {
    /// A numeric summary field, `.`-joined.
    Metric {
        /// Its name.
        name: String,
        /// Where it is written (for the caller's check of the name).
        at: Location,
    },
    /// A constant (then the comparison is a one-sample test of `a` against it).
    Value(f64),
}

/// The default confidence of a [`Compare`]'s interval.
pub const DEFAULT_CONFIDENCE: f64 = 0.95;

/// One `[[compare]]`: the paired difference `d = a - b` of two metrics over the runs of a grid
/// point (the same seeds), and what its confidence interval is expected to show.
#[derive(Debug, Clone, PartialEq)]
pub struct Compare {
    /// Its name in reports.
    pub name: String,
    /// A numeric summary field, `.`-joined.
    pub a: String,
    /// Where `a` is written.
    pub a_at: Location,
    /// The other metric, or a number.
    pub b: Operand,
    /// What the difference should show.
    pub expect: Expectation,
    /// Two-sided confidence of the interval of the mean difference, in (0, 1). Default 0.95.
    pub confidence: f64,
    /// Only the grid points whose axis values are these (axis key, value); empty: every point.
    pub only_where: Vec<(String, SweepValue)>,
}

impl Compare {
    /// Whether the comparison is made at a grid point with these axis values (in axis order).
    pub fn applies_to(&self, axes: &[Axis], point_values: &[SweepValue]) -> bool {
        where_matches(&self.only_where, axes, point_values)
    }
}

/// A validated sweep file. Build it with [`Sweep::from_file`] or [`Sweep::from_str`].
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// `[sweep] name`: names the output folder (letters, digits, `_`, `-`, `.`).
    pub name: String,
    /// The world file, resolved against the sweep file's folder.
    pub world: PathBuf,
    /// The world as written in the sweep file.
    pub world_as_written: String,
    /// The seeds each grid point runs, in order.
    pub seeds: Vec<u64>,
    /// `[sweep] set`: overrides of every run, applied before the axes' values.
    pub set: Vec<Override>,
    /// The axes; the grid is their product, the first axis varying slowest.
    pub axes: Vec<Axis>,
    /// The claims.
    pub claims: Vec<Claim>,
    /// The paired comparisons.
    pub compares: Vec<Compare>,
}

impl Sweep {
    /// Reads and validates a sweep file (and the world it names, with every axis value).
    pub fn from_file(path: impl AsRef<Path>) -> Result<Sweep, WorldError> {
        let path = path.as_ref();
        let text = crate::read_file(path)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::from_str(&text, &path.display().to_string(), dir)
    }

    /// Parses and validates sweep-file text named `file`; the world path is resolved against
    /// `dir`.
    pub fn from_str(text: &str, file: &str, dir: &Path) -> Result<Sweep, WorldError> {
        let root = match DeTable::parse(text) {
            Ok(t) => t.into_inner(),
            Err(e) => {
                let span = e.span().unwrap_or(0..0);
                return Err(WorldError::Syntax {
                    at: location(text, file, span.start),
                    field: path_at(DeTable::parse_recoverable(text).0.get_ref(), &span).to_string(),
                    message: e.message().to_owned(),
                });
            }
        };
        Reader { text, file }.sweep(&root, dir)
    }

    /// Whether a file's text is a sweep file (it has a `[sweep]` table) rather than a world.
    pub fn is_sweep_text(text: &str) -> bool {
        DeTable::parse(text).is_ok_and(|t| t.get_ref().contains_key("sweep"))
    }

    /// Number of grid points (1 without axes).
    pub fn points(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// Number of runs: grid points times seeds.
    pub fn runs(&self) -> usize {
        self.points() * self.seeds.len()
    }

    /// The index of each axis's value at grid point `point` (row-major: the last axis varies
    /// fastest).
    pub fn point_indices(&self, point: usize) -> Vec<usize> {
        let mut rest = point;
        let mut out = vec![0; self.axes.len()];
        for (i, axis) in self.axes.iter().enumerate().rev() {
            out[i] = rest % axis.values.len();
            rest /= axis.values.len();
        }
        out
    }

    /// The axis values at grid point `point`.
    pub fn point_values(&self, point: usize) -> Vec<SweepValue> {
        self.point_indices(point)
            .iter()
            .zip(&self.axes)
            .map(|(&i, a)| a.values[i].clone())
            .collect()
    }

    /// Every override of grid point `point`: the `set` ones, then one per axis.
    pub fn point_overrides(&self, point: usize) -> Vec<Override> {
        let mut out = self.set.clone();
        for (&i, axis) in self.point_indices(point).iter().zip(&self.axes) {
            out.push(axis.overrides[i].clone());
        }
        out
    }

    /// Grid point and seed of run `run` (`run = point * seeds + seed index`).
    pub fn run(&self, run: usize) -> (usize, u64) {
        let n = self.seeds.len();
        (run / n, self.seeds[run % n])
    }
}

/// Reads the parsed table, turning each problem into a located [`WorldError`].
struct Reader<'t> {
    text: &'t str,
    file: &'t str,
}

type Item<'a> = Spanned<DeValue<'a>>;

impl Reader<'_> {
    fn at(&self, span: &Range<usize>) -> Location {
        location(self.text, self.file, span.start)
    }

    fn wrong_type(&self, item: &Item<'_>, field: &FieldPath, expected: &str) -> WorldError {
        WorldError::WrongType {
            at: self.at(&item.span()),
            field: field.to_string(),
            message: format!("expected {expected}, got {}", item.get_ref().type_str()),
        }
    }

    fn out_of_range(&self, span: &Range<usize>, field: &FieldPath, message: String) -> WorldError {
        WorldError::OutOfRange {
            at: self.at(span),
            field: field.to_string(),
            message,
        }
    }

    fn inconsistent(&self, span: &Range<usize>, field: &FieldPath, message: String) -> WorldError {
        WorldError::Inconsistent {
            at: self.at(span),
            field: field.to_string(),
            message,
        }
    }

    fn table<'r, 'a>(&self, item: &'r Item<'a>, field: &FieldPath) -> Result<&'r DeTable<'a>, WorldError> {
        match item.get_ref() {
            DeValue::Table(t) => Ok(t),
            _ => Err(self.wrong_type(item, field, "a table")),
        }
    }

    fn only_keys(&self, table: &DeTable<'_>, field: &FieldPath, allowed: &[&str]) -> Result<(), WorldError> {
        for (key, _) in table.iter() {
            let name: &str = key.get_ref();
            if !allowed.contains(&name) {
                return Err(WorldError::UnknownField {
                    at: self.at(&key.span()),
                    field: field.key(name).to_string(),
                    message: format!(
                        "unknown field `{name}`, expected one of {}",
                        allowed
                            .iter()
                            .map(|k| format!("`{k}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                });
            }
        }
        Ok(())
    }

    fn required<'r, 'a>(
        &self,
        table: &'r DeTable<'a>,
        span: &Range<usize>,
        field: &FieldPath,
        key: &str,
    ) -> Result<&'r Item<'a>, WorldError> {
        table.get(key).ok_or_else(|| WorldError::MissingField {
            at: self.at(span),
            field: field.to_string(),
            message: format!("missing field `{key}`"),
        })
    }

    fn string(&self, item: &Item<'_>, field: &FieldPath) -> Result<String, WorldError> {
        match item.get_ref() {
            DeValue::String(s) => Ok(s.to_string()),
            _ => Err(self.wrong_type(item, field, "a string")),
        }
    }

    fn number(&self, item: &Item<'_>, field: &FieldPath) -> Result<f64, WorldError> {
        match self.value(item, field)? {
            SweepValue::Integer(i) => Ok(i as f64),
            SweepValue::Float(f) if f.is_finite() => Ok(f),
            SweepValue::Float(f) => {
                Err(self.out_of_range(&item.span(), field, format!("must be finite, got {f}")))
            }
            _ => Err(self.wrong_type(item, field, "a number")),
        }
    }

    fn seed(&self, item: &Item<'_>, field: &FieldPath) -> Result<u64, WorldError> {
        match self.value(item, field)? {
            SweepValue::Integer(i) if i >= 0 => Ok(i as u64),
            SweepValue::Integer(i) => {
                Err(self.out_of_range(&item.span(), field, format!("must be ≥ 0, got {i}")))
            }
            _ => Err(self.wrong_type(item, field, "an integer")),
        }
    }

    /// The item as a [`SweepValue`] (through `toml::Value`, so strings are unescaped and
    /// numbers parsed as TOML does).
    fn value(&self, item: &Item<'_>, field: &FieldPath) -> Result<SweepValue, WorldError> {
        let text = &self.text[item.span()];
        let parsed: Result<toml::Value, _> = toml::from_str::<toml::Table>(&format!("v = {text}"))
            .map_err(|e| e.message().to_owned())
            .and_then(|mut t| t.remove("v").ok_or_else(|| "no value".to_owned()));
        match parsed {
            Ok(v) => Ok(SweepValue::from_toml(&v)),
            Err(message) => Err(WorldError::WrongType {
                at: self.at(&item.span()),
                field: field.to_string(),
                message,
            }),
        }
    }

    fn sweep(&self, root: &DeTable<'_>, dir: &Path) -> Result<Sweep, WorldError> {
        let top = FieldPath::root();
        self.only_keys(root, &top, &["sweep", "axis", "claim", "compare"])?;
        let Some(header_item) = root.get("sweep") else {
            return Err(WorldError::MissingField {
                at: location(self.text, self.file, 0),
                field: top.to_string(),
                message: "missing table `[sweep]` (name, world, seeds)".to_owned(),
            });
        };
        let hp = top.key("sweep");
        let header = self.table(header_item, &hp)?;
        self.only_keys(header, &hp, &["name", "world", "seeds", "set"])?;
        let hs = header_item.span();

        let name_item = self.required(header, &hs, &hp, "name")?;
        let name = self.string(name_item, &hp.key("name"))?;
        let name_ok = !name.is_empty()
            && !name.starts_with('.')
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c));
        if !name_ok {
            return Err(self.out_of_range(
                &name_item.span(),
                &hp.key("name"),
                format!("{name:?}: must be letters, digits, `_`, `-` or `.`, not starting with `.` (it names a folder)"),
            ));
        }

        let world_item = self.required(header, &hs, &hp, "world")?;
        let world_as_written = self.string(world_item, &hp.key("world"))?;
        let world = dir.join(&world_as_written);
        let world_text = crate::read_file(&world).map_err(|e| {
            let message = match e {
                WorldError::Io { file, reason } => format!("cannot read world file {file}: {reason}"),
                other => format!("world file {other}"),
            };
            self.out_of_range(&world_item.span(), &hp.key("world"), message)
        })?;
        let world_file = world.display().to_string();

        let seeds = self.seeds(self.required(header, &hs, &hp, "seeds")?, &hp.key("seeds"))?;

        let mut set = Vec::new();
        if let Some(set_item) = header.get("set") {
            let sp = hp.key("set");
            for (key, value) in self.table(set_item, &sp)?.iter() {
                let name: &str = key.get_ref();
                set.push(self.override_of(name, value, &sp.key(name))?);
            }
        }
        let base = World::from_str_with(&world_text, &world_file, &set)?;
        drop(base);

        let axes = self.axes(root.get("axis"), &set, &world_text, &world_file)?;
        let runs = axes.iter().map(|a| a.values.len() as u64).product::<u64>() * seeds.len() as u64;
        if runs > MAX_SWEEP_RUNS {
            return Err(self.out_of_range(
                &header_item.span(),
                &hp,
                format!("{runs} runs (grid points × seeds); at most {MAX_SWEEP_RUNS}"),
            ));
        }
        let claims = self.claims(root.get("claim"), &axes)?;
        let compares = self.compares(root.get("compare"), &axes)?;
        Ok(Sweep {
            name,
            world,
            world_as_written,
            seeds,
            set,
            axes,
            claims,
            compares,
        })
    }

    fn seeds(&self, item: &Item<'_>, field: &FieldPath) -> Result<Vec<u64>, WorldError> {
        let seeds = match item.get_ref() {
            DeValue::Array(list) => list
                .iter()
                .enumerate()
                .map(|(i, s)| self.seed(s, &field.index(i)))
                .collect::<Result<Vec<_>, _>>()?,
            DeValue::Table(t) => {
                self.only_keys(t, field, &["first", "count"])?;
                let first = self.seed(
                    self.required(t, &item.span(), field, "first")?,
                    &field.key("first"),
                )?;
                let count_item = self.required(t, &item.span(), field, "count")?;
                let count = self.seed(count_item, &field.key("count"))?;
                if count > MAX_SWEEP_RUNS {
                    return Err(self.out_of_range(
                        &count_item.span(),
                        &field.key("count"),
                        format!("at most {MAX_SWEEP_RUNS}, got {count}"),
                    ));
                }
                if first
                    .checked_add(count)
                    .is_none_or(|end| end > i64::MAX as u64 + 1)
                {
                    return Err(self.out_of_range(
                        &item.span(),
                        field,
                        format!("seeds {first} .. {first} + {count} pass 2^63 − 1, the largest world seed"),
                    ));
                }
                (first..first + count).collect()
            }
            _ => return Err(self.wrong_type(item, field, "a list of seeds or { first, count }")),
        };
        if seeds.is_empty() {
            return Err(self.out_of_range(
                &item.span(),
                field,
                "no seeds: a sweep needs at least one".to_owned(),
            ));
        }
        let mut sorted = seeds.clone();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(self.inconsistent(&item.span(), field, format!("seed {} is listed twice", w[0])));
        }
        Ok(seeds)
    }

    /// The override of world key `key` by `item`, whose errors point at `item` in this file.
    fn override_of(&self, key: &str, item: &Item<'_>, field: &FieldPath) -> Result<Override, WorldError> {
        let at = self.at(&item.span());
        let origin = format!("{at} ({field})");
        Override::new(key, &self.text[item.span()], origin).map_err(|e| match e {
            WorldError::Override { message, .. } => WorldError::WrongType {
                at,
                field: field.to_string(),
                message,
            },
            other => other,
        })
    }

    fn axes(
        &self,
        item: Option<&Item<'_>>,
        set: &[Override],
        world_text: &str,
        world_file: &str,
    ) -> Result<Vec<Axis>, WorldError> {
        let Some(item) = item else {
            return Ok(Vec::new());
        };
        let field = FieldPath::root().key("axis");
        let DeValue::Array(list) = item.get_ref() else {
            return Err(self.wrong_type(item, &field, "[[axis]] tables"));
        };
        let mut axes: Vec<Axis> = Vec::new();
        for (i, axis_item) in list.iter().enumerate() {
            let ap = field.index(i);
            let t = self.table(axis_item, &ap)?;
            self.only_keys(t, &ap, &["key", "values"])?;
            let key_item = self.required(t, &axis_item.span(), &ap, "key")?;
            let key = self.string(key_item, &ap.key("key"))?;
            let values_item = self.required(t, &axis_item.span(), &ap, "values")?;
            let vp = ap.key("values");
            let DeValue::Array(values) = values_item.get_ref() else {
                return Err(self.wrong_type(values_item, &vp, "an array of values"));
            };
            if values.is_empty() {
                return Err(self.out_of_range(
                    &values_item.span(),
                    &vp,
                    "no values: an axis needs at least one".to_owned(),
                ));
            }
            let mut axis = Axis {
                key: String::new(),
                values: Vec::new(),
                overrides: Vec::new(),
            };
            for (j, v) in values.iter().enumerate() {
                let o = self.override_of(&key, v, &vp.index(j))?;
                let value = self.value(v, &vp.index(j))?;
                if let Some(k) = axis.values.iter().position(|w| w.same_as(&value)) {
                    return Err(self.inconsistent(
                        &v.span(),
                        &vp.index(j),
                        format!("the same value as {}", vp.index(k)),
                    ));
                }
                // A key or type the format refuses is the sweep file's error; a value out of its
                // range (or inconsistent with the rest of the world) is that grid point's result.
                let mut with = set.to_vec();
                with.push(o.clone());
                match World::from_str_with(world_text, world_file, &with) {
                    Ok(_) | Err(WorldError::OutOfRange { .. } | WorldError::Inconsistent { .. }) => {}
                    Err(e) => return Err(e),
                }
                axis.values.push(value);
                axis.overrides.push(o);
            }
            axis.key = axis.overrides[0].key().to_owned();
            if let Some(k) = set.iter().position(|s| s.key() == axis.key) {
                return Err(self.inconsistent(
                    &key_item.span(),
                    &ap.key("key"),
                    format!("`{}` is also in [sweep] set ({})", axis.key, set[k].origin()),
                ));
            }
            if let Some(k) = axes.iter().position(|a| a.key == axis.key) {
                return Err(self.inconsistent(
                    &key_item.span(),
                    &ap.key("key"),
                    format!("the same key as {}", field.index(k)),
                ));
            }
            axes.push(axis);
        }
        Ok(axes)
    }

    fn claims(&self, item: Option<&Item<'_>>, axes: &[Axis]) -> Result<Vec<Claim>, WorldError> {
        let Some(item) = item else {
            return Ok(Vec::new());
        };
        let field = FieldPath::root().key("claim");
        let DeValue::Array(list) = item.get_ref() else {
            return Err(self.wrong_type(item, &field, "[[claim]] tables"));
        };
        let mut claims = Vec::new();
        for (i, claim_item) in list.iter().enumerate() {
            let cp = field.index(i);
            let span = claim_item.span();
            let t = self.table(claim_item, &cp)?;
            self.only_keys(
                t,
                &cp,
                &["name", "metric", "at_most", "at_least", "in_fraction", "where"],
            )?;
            let name = self.string(self.required(t, &span, &cp, "name")?, &cp.key("name"))?;
            let metric_item = self.required(t, &span, &cp, "metric")?;
            let metric = self.string(metric_item, &cp.key("metric"))?;
            let bound = match (t.get("at_most"), t.get("at_least")) {
                (Some(v), None) => Bound::AtMost(self.number(v, &cp.key("at_most"))?),
                (None, Some(v)) => Bound::AtLeast(self.number(v, &cp.key("at_least"))?),
                (Some(_), Some(v)) => {
                    return Err(self.inconsistent(
                        &v.span(),
                        &cp.key("at_least"),
                        "give `at_most` or `at_least`, not both".to_owned(),
                    ));
                }
                (None, None) => {
                    return Err(WorldError::MissingField {
                        at: self.at(&span),
                        field: cp.to_string(),
                        message: "missing field `at_most` or `at_least`".to_owned(),
                    });
                }
            };
            let in_fraction = match t.get("in_fraction") {
                None => 1.0,
                Some(v) => {
                    let f = self.number(v, &cp.key("in_fraction"))?;
                    if !(f > 0.0 && f <= 1.0) {
                        return Err(self.out_of_range(
                            &v.span(),
                            &cp.key("in_fraction"),
                            format!("must be in (0, 1], got {f}"),
                        ));
                    }
                    f
                }
            };
            let only_where = match t.get("where") {
                Some(w) => self.only_where(w, &cp.key("where"), axes, "claim")?,
                None => Vec::new(),
            };
            claims.push(Claim {
                name,
                metric,
                metric_at: self.at(&metric_item.span()),
                bound,
                in_fraction,
                only_where,
            });
        }
        Ok(claims)
    }

    /// A claim's or comparison's `where`: (axis key, value) pairs, each key an axis of the
    /// sweep and each value one of its values.
    fn only_where(
        &self,
        item: &Item<'_>,
        wp: &FieldPath,
        axes: &[Axis],
        what: &str,
    ) -> Result<Vec<(String, SweepValue)>, WorldError> {
        let mut only_where = Vec::new();
        for (key, value) in self.table(item, wp)?.iter() {
            let name: &str = key.get_ref();
            let kp = wp.key(name);
            let canonical = FieldPath::parse(name)
                .map(|p| p.to_string())
                .unwrap_or_else(|_| name.to_owned());
            let Some(axis) = axes.iter().find(|a| a.key == canonical) else {
                return Err(self.inconsistent(
                    &key.span(),
                    &kp,
                    format!(
                        "`{name}` is not an axis of this sweep (axes: {})",
                        axes.iter()
                            .map(|a| format!("`{}`", a.key))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            };
            let v = self.value(value, &kp)?;
            if !axis.values.iter().any(|a| a.same_as(&v)) {
                return Err(self.inconsistent(
                    &value.span(),
                    &kp,
                    format!(
                        "{} is not one of the axis' values, so the {what} would never be checked",
                        v.toml_text()
                    ),
                ));
            }
            only_where.push((canonical, v));
        }
        Ok(only_where)
    }

    fn compares(&self, item: Option<&Item<'_>>, axes: &[Axis]) -> Result<Vec<Compare>, WorldError> {
        let Some(item) = item else {
            return Ok(Vec::new());
        };
        let field = FieldPath::root().key("compare");
        let DeValue::Array(list) = item.get_ref() else {
            return Err(self.wrong_type(item, &field, "[[compare]] tables"));
        };
        let mut compares = Vec::new();
        for (i, compare_item) in list.iter().enumerate() {
            let cp = field.index(i);
            let span = compare_item.span();
            let t = self.table(compare_item, &cp)?;
            self.only_keys(
                t,
                &cp,
                &["name", "a", "b", "expect", "within", "confidence", "where"],
            )?;
            let name = self.string(self.required(t, &span, &cp, "name")?, &cp.key("name"))?;
            let a_item = self.required(t, &span, &cp, "a")?;
            let a = self.string(a_item, &cp.key("a"))?;
            let b_item = self.required(t, &span, &cp, "b")?;
            let bp = cp.key("b");
            let b = match b_item.get_ref() {
                DeValue::String(s) => Operand::Metric {
                    name: s.to_string(),
                    at: self.at(&b_item.span()),
                },
                DeValue::Integer(_) | DeValue::Float(_) => Operand::Value(self.number(b_item, &bp)?),
                _ => return Err(self.wrong_type(b_item, &bp, "a metric name (string) or a number")),
            };
            if let Operand::Metric { name: b_name, .. } = &b
                && *b_name == a
            {
                return Err(self.inconsistent(
                    &b_item.span(),
                    &bp,
                    format!("`{a}` is also `a`: its paired difference is 0 in every run"),
                ));
            }
            let expect_item = self.required(t, &span, &cp, "expect")?;
            let ep = cp.key("expect");
            let expect_text = self.string(expect_item, &ep)?;
            let within = match t.get("within") {
                None => None,
                Some(v) => {
                    let w = self.number(v, &cp.key("within"))?;
                    if w <= 0.0 {
                        return Err(self.out_of_range(
                            &v.span(),
                            &cp.key("within"),
                            format!("the equivalence margin must be > 0, got {w}"),
                        ));
                    }
                    Some((w, v.span()))
                }
            };
            let expect = match (expect_text.as_str(), within) {
                ("equal", Some((within, _))) => Expectation::Equal { within },
                ("equal", None) => {
                    return Err(WorldError::MissingField {
                        at: self.at(&span),
                        field: cp.to_string(),
                        message: "missing field `within` (the equivalence margin of `expect = \"equal\"`)"
                            .to_owned(),
                    });
                }
                ("a < b" | "a > b", Some((_, within_span))) => {
                    return Err(self.inconsistent(
                        &within_span,
                        &cp.key("within"),
                        format!("`within` is the margin of `expect = \"equal\"`, not of {expect_text:?}"),
                    ));
                }
                ("a < b", None) => Expectation::Less,
                ("a > b", None) => Expectation::Greater,
                _ => {
                    return Err(self.out_of_range(
                        &expect_item.span(),
                        &ep,
                        format!("{expect_text:?}: expected \"a < b\", \"a > b\" or \"equal\""),
                    ));
                }
            };
            let confidence = match t.get("confidence") {
                None => DEFAULT_CONFIDENCE,
                Some(v) => {
                    let c = self.number(v, &cp.key("confidence"))?;
                    if !(c > 0.0 && c < 1.0) {
                        return Err(self.out_of_range(
                            &v.span(),
                            &cp.key("confidence"),
                            format!("must be in (0, 1), got {c}"),
                        ));
                    }
                    c
                }
            };
            let only_where = match t.get("where") {
                Some(w) => self.only_where(w, &cp.key("where"), axes, "comparison")?,
                None => Vec::new(),
            };
            compares.push(Compare {
                name,
                a,
                a_at: self.at(&a_item.span()),
                b,
                expect,
                confidence,
                only_where,
            });
        }
        Ok(compares)
    }
}
