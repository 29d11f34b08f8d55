//! The paired comparisons of a plan tested at the grid points they cover, and
//! `comparisons.csv`.
//!
//! At a grid point, a comparison takes `d = a - b` in every ok run where both are non-null (the
//! runs share their seeds, so the difference pairs them) and tests the Student's t interval of
//! the mean of `d` at the comparison's confidence against its expectation ([`verdict`]).

use std::path::Path;

use statrs::distribution::{ContinuousCDF, StudentsT};

use super::csv;
use super::error::CollectError;
use super::flatten::LeafValue;
use super::plan::{Compare, Expect, Operand, SweepPlan};
use super::table::Cell;

/// What the interval of the mean difference shows about a comparison's expectation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The interval lies where the expectation puts it: below 0 (`a < b`), above 0 (`a > b`),
    /// inside `[-within, within]` (`equal`).
    Shown,
    /// The interval lies on the other side: above 0 (`a < b`), below 0 (`a > b`), wholly
    /// outside `[-within, within]` (`equal`).
    Contradicted,
    /// Neither (the interval straddles 0, or a margin's end), or fewer than 2 pairs.
    NotShown,
}

impl Verdict {
    /// `shown`, `contradicted`, `not shown`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Shown => "shown",
            Self::Contradicted => "contradicted",
            Self::NotShown => "not shown",
        }
    }
}

/// The verdict on `expect` (with margin `within` for [`Expect::Equal`]) of the interval `ci`
/// of the mean difference; `None` (fewer than 2 pairs) is not shown.
pub fn verdict(expect: Expect, within: Option<f64>, ci: Option<(f64, f64)>) -> Verdict {
    let Some((low, high)) = ci else {
        return Verdict::NotShown;
    };
    let w = within.unwrap_or(0.0);
    match expect {
        Expect::Less if high < 0.0 => Verdict::Shown,
        Expect::Less if low > 0.0 => Verdict::Contradicted,
        Expect::Greater if low > 0.0 => Verdict::Shown,
        Expect::Greater if high < 0.0 => Verdict::Contradicted,
        Expect::Equal if -w <= low && high <= w => Verdict::Shown,
        Expect::Equal if low > w || high < -w => Verdict::Contradicted,
        _ => Verdict::NotShown,
    }
}

/// The statistics of the paired differences at one grid point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairedStats {
    /// Pairs: ok runs with both metrics non-null.
    pub n: u64,
    /// Mean of `d`; `None` without pairs.
    pub mean: Option<f64>,
    /// Sample standard deviation of `d` (divisor `n - 1`); `None` when `n < 2`.
    pub sd: Option<f64>,
    /// `mean ∓ t_{(1 + confidence) / 2, n - 1} sd / sqrt(n)`; `None` when `n < 2`.
    pub ci: Option<(f64, f64)>,
    /// Share of the pairs with `a < b` (`d < 0`); `None` without pairs.
    pub share_a_less: Option<f64>,
}

impl PairedStats {
    /// The statistics of the differences `d` with a two-sided interval at `confidence`.
    pub fn of(d: &[f64], confidence: f64) -> Result<Self, CollectError> {
        let n = d.len();
        let mean = (n > 0).then(|| d.iter().sum::<f64>() / n as f64);
        let share_a_less = (n > 0).then(|| d.iter().filter(|&&x| x < 0.0).count() as f64 / n as f64);
        let (sd, ci) = match mean {
            Some(mean) if n >= 2 => {
                let ss: f64 = d.iter().map(|x| (x - mean) * (x - mean)).sum();
                let sd = (ss / (n - 1) as f64).sqrt();
                let freedom = (n - 1) as f64;
                let t = StudentsT::new(0.0, 1.0, freedom)
                    .map_err(|e| CollectError::StudentsT {
                        freedom,
                        reason: e.to_string(),
                    })?
                    .inverse_cdf(0.5 + confidence / 2.0);
                let half = t * sd / (n as f64).sqrt();
                (Some(sd), Some((mean - half, mean + half)))
            }
            _ => (None, None),
        };
        Ok(Self {
            n: n as u64,
            mean,
            sd,
            ci,
            share_a_less,
        })
    }
}

/// A comparison at one grid point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComparisonAtPoint {
    /// The grid point.
    pub point: u64,
    /// The point's planned runs (the pairs are at most these).
    pub planned_runs: u64,
    /// The paired statistics.
    pub stats: PairedStats,
    /// What the interval shows.
    pub verdict: Verdict,
}

/// Which way the mean difference leans: `a < b`, `a > b`, `a = b`; `None` without pairs.
pub fn leans(mean: Option<f64>) -> Option<&'static str> {
    mean.map(|m| {
        if m < 0.0 {
            "a < b"
        } else if m > 0.0 {
            "a > b"
        } else {
            "a = b"
        }
    })
}

/// A comparison tested at every grid point it covers.
#[derive(Debug, Clone, PartialEq)]
pub struct ComparisonOutcome {
    /// The comparison's name.
    pub name: String,
    /// Its `a` metric.
    pub a: String,
    /// Its `b` metric or number.
    pub b: Operand,
    /// Its expectation.
    pub expect: Expect,
    /// Its margin (for `equal`).
    pub within: Option<f64>,
    /// Its confidence.
    pub confidence: f64,
    /// The points it covers, in point order.
    pub points: Vec<ComparisonAtPoint>,
}

impl ComparisonOutcome {
    /// Whether the comparison holds: it covers at least one point and is shown at each.
    pub fn holds(&self) -> bool {
        !self.points.is_empty() && self.points.iter().all(|p| p.verdict == Verdict::Shown)
    }

    /// The expectation as text: `a < b`, `a > b`, `|a - b| <= 0.003`.
    pub fn expectation_text(&self) -> String {
        match (self.expect, self.within) {
            (Expect::Equal, Some(w)) => format!("|a - b| <= {w}"),
            (expect, _) => expect.as_str().to_owned(),
        }
    }

    /// The verdict at a point with the direction the data lean when it is not shown, e.g.
    /// `not shown (leans a > b)`, `contradicted (a > b)`, `not shown (fewer than 2 pairs)`.
    pub fn verdict_text(&self, at: &ComparisonAtPoint) -> String {
        let lean = leans(at.stats.mean).unwrap_or("no pairs");
        match at.verdict {
            Verdict::Shown => "shown".to_owned(),
            Verdict::Contradicted => match self.expect {
                Expect::Equal => format!("contradicted (|a - b| > {})", self.within.unwrap_or(0.0)),
                _ => format!("contradicted ({lean})"),
            },
            Verdict::NotShown if at.stats.ci.is_none() => "not shown (fewer than 2 pairs)".to_owned(),
            Verdict::NotShown => format!("not shown (leans {lean})"),
        }
    }
}

/// Where a comparison finds its operands among the summary columns.
#[derive(Debug, Clone, Copy)]
enum Side {
    /// The summary column with this index.
    Column(usize),
    /// A constant.
    Value(f64),
    /// A metric no record has: never non-null.
    Absent,
}

impl Side {
    fn value(self, run_values: &[LeafValue]) -> Option<f64> {
        match self {
            Self::Column(i) => run_values.get(i).and_then(|v| v.as_f64()),
            Self::Value(x) => Some(x),
            Self::Absent => None,
        }
    }
}

/// Collects the pairs of each comparison point by point as the collect reaches the runs.
#[derive(Debug, Clone)]
pub struct ComparisonChecker {
    compares: Vec<Compare>,
    sides: Vec<(Side, Side)>,
    covering: Vec<bool>,
    pairs: Vec<Vec<f64>>,
    outcomes: Vec<ComparisonOutcome>,
}

impl ComparisonChecker {
    /// A checker of the plan's comparisons; `column(metric)` gives a summary key's column index.
    pub fn new(plan: &SweepPlan, column: impl Fn(&str) -> Option<usize>) -> Self {
        let side = |key: &str| column(key).map_or(Side::Absent, Side::Column);
        let sides = plan
            .compares
            .iter()
            .map(|c| {
                let b = match &c.b {
                    Operand::Metric(key) => side(key),
                    Operand::Value(x) => Side::Value(*x),
                };
                (side(&c.a), b)
            })
            .collect();
        let outcomes = plan
            .compares
            .iter()
            .map(|c| ComparisonOutcome {
                name: c.name.clone(),
                a: c.a.clone(),
                b: c.b.clone(),
                expect: c.expect,
                within: c.within,
                confidence: c.confidence,
                points: Vec::new(),
            })
            .collect();
        Self {
            compares: plan.compares.clone(),
            sides,
            covering: vec![false; plan.compares.len()],
            pairs: vec![Vec::new(); plan.compares.len()],
            outcomes,
        }
    }

    /// Starts grid point `point`.
    pub fn start_point(&mut self, plan: &SweepPlan, point: u64) {
        for (covering, compare) in self.covering.iter_mut().zip(&self.compares) {
            *covering = plan.compare_covers(compare, point);
        }
        for pairs in &mut self.pairs {
            pairs.clear();
        }
    }

    /// One ok run of the current point, its summary values in column order.
    pub fn observe_run(&mut self, run_values: &[LeafValue]) {
        for ((&covering, &(a, b)), pairs) in self.covering.iter().zip(&self.sides).zip(&mut self.pairs) {
            if let (true, Some(a), Some(b)) = (covering, a.value(run_values), b.value(run_values)) {
                pairs.push(a - b);
            }
        }
    }

    /// Tests every comparison covering `point` (the point [`Self::start_point`] started) and
    /// returns the indices of those it tested.
    pub fn finish_point(&mut self, plan: &SweepPlan, point: u64) -> Result<Vec<usize>, CollectError> {
        let mut tested = Vec::new();
        for (i, outcome) in self.outcomes.iter_mut().enumerate() {
            if !self.covering[i] {
                continue;
            }
            let stats = PairedStats::of(&self.pairs[i], outcome.confidence)?;
            outcome.points.push(ComparisonAtPoint {
                point,
                planned_runs: plan.runs_per_point(),
                stats,
                verdict: verdict(outcome.expect, outcome.within, stats.ci),
            });
            tested.push(i);
        }
        Ok(tested)
    }

    /// The outcome of comparison `i` so far.
    pub fn outcome(&self, i: usize) -> &ComparisonOutcome {
        &self.outcomes[i]
    }

    /// The outcomes, in plan order.
    pub fn finish(self) -> Vec<ComparisonOutcome> {
        self.outcomes
    }
}

/// Writes `comparisons.csv`: `comparison`, `point`, the axis values, `a`, `b`, `expect`,
/// `within`, `confidence`, `n`, `planned_runs`, `mean`, `sd`, `ci_low`, `ci_high`,
/// `share_a_less`, `verdict`, `leans`; empty fields where a statistic is undefined.
pub struct ComparisonsWriter {
    file: csv::CsvFile,
}

impl ComparisonsWriter {
    /// Creates the file and writes its header.
    pub fn create(path: &Path, axis_keys: &[&str]) -> Result<Self, CollectError> {
        let names = ["comparison", "point"]
            .into_iter()
            .chain(axis_keys.iter().copied())
            .chain([
                "a",
                "b",
                "expect",
                "within",
                "confidence",
                "n",
                "planned_runs",
                "mean",
                "sd",
                "ci_low",
                "ci_high",
                "share_a_less",
                "verdict",
                "leans",
            ]);
        let file = csv::CsvFile::create(path, names)?;
        Ok(Self { file })
    }

    /// Writes the row of `outcome` at `at`.
    pub fn write_row(
        &mut self,
        outcome: &ComparisonOutcome,
        at: &ComparisonAtPoint,
        axis_values: &[Cell<'_>],
    ) -> Result<(), CollectError> {
        let line = self.file.line();
        csv::push_str(line, &outcome.name);
        line.push(',');
        csv::push_u64(line, at.point);
        for cell in axis_values {
            line.push(',');
            cell.push_csv(line);
        }
        line.push(',');
        csv::push_str(line, &outcome.a);
        line.push(',');
        csv::push_str(line, &outcome.b.to_string());
        line.push(',');
        csv::push_str(line, outcome.expect.as_str());
        line.push(',');
        csv::push_opt_f64(line, outcome.within);
        line.push(',');
        csv::push_f64(line, outcome.confidence);
        line.push(',');
        csv::push_u64(line, at.stats.n);
        line.push(',');
        csv::push_u64(line, at.planned_runs);
        let (low, high) = at.stats.ci.unzip();
        for x in [at.stats.mean, at.stats.sd, low, high, at.stats.share_a_less] {
            line.push(',');
            csv::push_opt_f64(line, x);
        }
        line.push(',');
        csv::push_str(line, at.verdict.as_str());
        line.push(',');
        csv::push_str(line, leans(at.stats.mean).unwrap_or(""));
        self.file.end_line()
    }

    /// Flushes the file.
    pub fn finish(self) -> Result<(), CollectError> {
        self.file.finish()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn each_expectation_is_shown_contradicted_or_not_shown_by_where_the_interval_lies() {
        use Verdict::{Contradicted, NotShown, Shown};
        let cases = [
            (Expect::Less, None, (-0.3, -0.1), Shown),
            (Expect::Less, None, (0.1, 0.3), Contradicted),
            (Expect::Less, None, (-0.1, 0.3), NotShown),
            (Expect::Greater, None, (0.1, 0.3), Shown),
            (Expect::Greater, None, (-0.3, -0.1), Contradicted),
            (Expect::Greater, None, (-0.1, 0.3), NotShown),
            (Expect::Equal, Some(0.2), (-0.1, 0.15), Shown),
            (Expect::Equal, Some(0.2), (0.25, 0.4), Contradicted),
            (Expect::Equal, Some(0.2), (-0.4, -0.25), Contradicted),
            (Expect::Equal, Some(0.2), (0.1, 0.3), NotShown),
            (Expect::Equal, Some(0.2), (-0.3, 0.3), NotShown),
        ];
        for (expect, within, ci, expected) in cases {
            let got = verdict(expect, within, Some(ci));
            assert_eq!(got, expected, "{expect:?} within {within:?} with interval {ci:?}");
        }
        assert_eq!(verdict(Expect::Less, None, None), NotShown, "no interval");
    }

    #[test]
    fn paired_stats_match_hand_computed_values() {
        // d = -1, -2, -3, 2: mean -1, sd sqrt(14 / 3), t_{0.975, 3} = 3.182446305284263.
        let s = PairedStats::of(&[-1.0, -2.0, -3.0, 2.0], 0.95).unwrap();
        assert_eq!(s.n, 4);
        assert_eq!(s.mean, Some(-1.0));
        let sd = (14.0f64 / 3.0).sqrt();
        assert!((s.sd.unwrap() - sd).abs() < 1e-12, "sd {:?} against {sd}", s.sd);
        let half = 3.182446305284263 * sd / 2.0;
        let (lo, hi) = s.ci.unwrap();
        assert!(
            (lo - (-1.0 - half)).abs() < 1e-6 && (hi - (-1.0 + half)).abs() < 1e-6,
            "interval ({lo}, {hi}) against -1 ∓ {half}"
        );
        assert_eq!(s.share_a_less, Some(0.75));
        let one = PairedStats::of(&[0.5], 0.95).unwrap();
        assert_eq!((one.n, one.mean, one.sd, one.ci), (1, Some(0.5), None, None));
        let none = PairedStats::of(&[], 0.95).unwrap();
        assert_eq!((none.mean, none.share_a_less), (None, None));
    }
}
