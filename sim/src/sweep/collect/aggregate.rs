//! Per grid point and metric statistics ([`describe`]) and `aggregate.csv`.

use std::path::Path;

use statrs::distribution::{ContinuousCDF, StudentsT};

use super::csv;
use super::error::CollectError;
use super::table::Cell;

/// The statistics of one metric's values at one grid point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// Values (non-null values of ok runs).
    pub n: usize,
    /// Mean; `None` when `n` is 0.
    pub mean: Option<f64>,
    /// Sample standard deviation (divisor `n - 1`); `None` when `n < 2`.
    pub std: Option<f64>,
    /// `mean ∓ t_{0.975, n-1} std / sqrt(n)`; `None` when `n < 2`.
    pub ci95: Option<(f64, f64)>,
    /// Median ([`quantile_sorted`] at 0.5).
    pub median: Option<f64>,
    /// 5th percentile.
    pub p05: Option<f64>,
    /// 95th percentile.
    pub p95: Option<f64>,
}

/// The `p`-quantile of sorted values by linear interpolation between the order statistics
/// at `h = (n - 1) p` (numpy's default, Hyndman and Fan's type 7); `None` when empty.
pub fn quantile_sorted(sorted: &[f64], p: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let h = last as f64 * p;
    let lo = (h.floor() as usize).min(last);
    let hi = (lo + 1).min(last);
    let frac = h - lo as f64;
    Some(sorted[lo] + frac * (sorted[hi] - sorted[lo]))
}

/// Two-sided 95 % Student's t quantiles `t_{0.975, n-1}`, computed once per `n`.
#[derive(Debug, Default)]
pub struct TQuantiles {
    by_n: Vec<Option<f64>>,
}

impl TQuantiles {
    /// `t_{0.975, n-1}` for `n >= 2`.
    pub fn get(&mut self, n: usize) -> Result<f64, CollectError> {
        if self.by_n.len() <= n {
            self.by_n.resize(n + 1, None);
        }
        if let Some(t) = self.by_n[n] {
            return Ok(t);
        }
        let freedom = n.saturating_sub(1) as f64;
        let t = StudentsT::new(0.0, 1.0, freedom)
            .map_err(|e| CollectError::StudentsT {
                freedom,
                reason: e.to_string(),
            })?
            .inverse_cdf(0.975);
        self.by_n[n] = Some(t);
        Ok(t)
    }
}

/// The statistics of `values` (sorted in place).
pub fn describe(values: &mut [f64], t: &mut TQuantiles) -> Result<Stats, CollectError> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    let mean = (n > 0).then(|| values.iter().sum::<f64>() / n as f64);
    let (std, ci95) = match mean {
        Some(mean) if n >= 2 => {
            let ss: f64 = values.iter().map(|v| (v - mean) * (v - mean)).sum();
            let std = (ss / (n - 1) as f64).sqrt();
            let half = t.get(n)? * std / (n as f64).sqrt();
            (Some(std), Some((mean - half, mean + half)))
        }
        _ => (None, None),
    };
    Ok(Stats {
        n,
        mean,
        std,
        ci95,
        median: quantile_sorted(values, 0.5),
        p05: quantile_sorted(values, 0.05),
        p95: quantile_sorted(values, 0.95),
    })
}

/// Writes `aggregate.csv`: `point`, the axis values, `metric`, `n`, `mean`, `std`,
/// `ci95_low`, `ci95_high`, `median`, `p05`, `p95`; empty fields where a statistic is
/// undefined.
pub struct AggregateWriter {
    file: csv::CsvFile,
}

impl AggregateWriter {
    /// Creates the file and writes its header.
    pub fn create(path: &Path, axis_keys: &[&str]) -> Result<Self, CollectError> {
        let names = std::iter::once("point").chain(axis_keys.iter().copied()).chain([
            "metric",
            "n",
            "mean",
            "std",
            "ci95_low",
            "ci95_high",
            "median",
            "p05",
            "p95",
        ]);
        let file = csv::CsvFile::create(path, names)?;
        Ok(Self { file })
    }

    /// Writes one row.
    pub fn write_row(
        &mut self,
        point: u64,
        axis_values: &[Cell<'_>],
        metric: &str,
        stats: &Stats,
    ) -> Result<(), CollectError> {
        let line = self.file.line();
        csv::push_u64(line, point);
        for cell in axis_values {
            line.push(',');
            cell.push_csv(line);
        }
        line.push(',');
        csv::push_str(line, metric);
        line.push(',');
        csv::push_u64(line, stats.n as u64);
        let (low, high) = stats.ci95.unzip();
        for x in [
            stats.mean,
            stats.std,
            low,
            high,
            stats.median,
            stats.p05,
            stats.p95,
        ] {
            line.push(',');
            csv::push_opt_f64(line, x);
        }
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
    fn percentiles_interpolate_linearly_like_numpy() {
        // numpy.percentile([1, 2, 3, 4, 10], [5, 50, 95]) = [1.2, 3.0, 8.8]
        let v = [1.0, 2.0, 3.0, 4.0, 10.0];
        assert!((quantile_sorted(&v, 0.05).unwrap() - 1.2).abs() < 1e-12);
        assert_eq!(quantile_sorted(&v, 0.5), Some(3.0));
        assert!((quantile_sorted(&v, 0.95).unwrap() - 8.8).abs() < 1e-12);
        assert_eq!(quantile_sorted(&[7.0], 0.95), Some(7.0));
        assert_eq!(quantile_sorted(&[], 0.5), None);
    }

    #[test]
    fn students_t_quantile_matches_tables() {
        // t_{0.975, df} for df = 1, 2 (closed forms tan(0.475 pi), sqrt(1.805 / 0.0975)), 9, 29
        // (Simpson integration of the density, bisection)
        let mut t = TQuantiles::default();
        for (n, expected) in [
            (2, 12.706204736174707),
            (3, 4.302652729749464),
            (10, 2.262157162798),
            (30, 2.045229642133),
        ] {
            let got = t.get(n).unwrap();
            assert!(
                (got - expected).abs() < 1e-6 * expected,
                "t_0.975,{}: {got} against {expected}",
                n - 1
            );
        }
    }

    #[test]
    fn describe_gives_sample_std_and_t_interval() {
        let mut v = vec![4.0, 2.0, 6.0];
        let s = describe(&mut v, &mut TQuantiles::default()).unwrap();
        assert_eq!(s.n, 3);
        assert_eq!(s.mean, Some(4.0));
        assert_eq!(s.std, Some(2.0));
        let half = 4.302652729749464 * 2.0 / 3f64.sqrt();
        let (lo, hi) = s.ci95.unwrap();
        assert!((lo - (4.0 - half)).abs() < 1e-6 && (hi - (4.0 + half)).abs() < 1e-6);
        assert_eq!(s.median, Some(4.0));
    }

    #[test]
    fn one_value_has_a_mean_but_no_spread() {
        let s = describe(&mut [5.0], &mut TQuantiles::default()).unwrap();
        assert_eq!((s.mean, s.std, s.ci95, s.p95), (Some(5.0), None, None, Some(5.0)));
    }
}
