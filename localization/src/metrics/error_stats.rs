//! One estimator's error statistics over a run.

use nalgebra::Vector3;
use robots::units::{ns_from_s, s_from_ns};

use super::Axes;

/// Error statistics of one estimator over the MRL steps of a run.
///
/// Definitions (every observed step counts, one sample per step):
/// * `rmse_m`: root mean square of the error `estimate - truth` per axis, and
///   `sqrt(mean |e|²)` in 3D, over the steps with an estimate;
/// * `max_error_m`: largest `|e|` over those steps;
/// * `tracked_fraction`: steps with `|e| <= threshold` over all observed
///   steps (a step without an estimate, before initialisation, is not
///   tracked);
/// * `lost_at_s`: the start of the first stretch of consecutive steps with
///   `|e| > threshold` (or no estimate) that lasts at least `lost_after_s`,
///   i.e. the time `t_0` of its first step, once a step at `t >= t_0 +
///   lost_after_s` is still in the stretch; `None` if no stretch lasts that
///   long. Times are the step times in s (sim clock);
/// * `max_error_before_lost_m`: largest `|e_x|`, `|e_y|`, `|e_z|` and `|e|` over the
///   steps with an estimate before the first lost stretch begins (over all of them when the
///   run is never lost): the errors "in the tracked regions" (Sec. 10.3);
/// * `nees_mean`: mean over the steps with an estimate of
///   `e^T Σ_p^{-1} e` (3 for a consistent estimator); steps whose covariance
///   is not positive definite are left out.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorStats {
    threshold_m: f64,
    lost_after_ns: i64,
    steps: u64,
    estimated: u64,
    sum_sq: Vector3<f64>,
    max_m: f64,
    tracked: u64,
    above_since_ns: Option<i64>,
    lost_at_ns: Option<i64>,
    /// Maxima over the steps before the current stretch above the threshold.
    before_stretch: MaxAbs,
    /// Maxima over the current stretch above the threshold (before the loss).
    in_stretch: MaxAbs,
    nees_sum: f64,
    nees_count: u64,
}

impl ErrorStats {
    /// Empty statistics with a tracked threshold (m) and a lost duration (s).
    pub fn new(tracked_threshold_m: f64, lost_after_s: f64) -> Self {
        Self {
            threshold_m: tracked_threshold_m,
            lost_after_ns: ns_from_s(lost_after_s),
            steps: 0,
            estimated: 0,
            sum_sq: Vector3::zeros(),
            max_m: 0.0,
            tracked: 0,
            above_since_ns: None,
            lost_at_ns: None,
            before_stretch: MaxAbs::EMPTY,
            in_stretch: MaxAbs::EMPTY,
            nees_sum: 0.0,
            nees_count: 0,
        }
    }

    /// One step at `t_ns` (non-decreasing) with the position error (`None`:
    /// no estimate) and its NEES (`None`: not available).
    pub fn observe(&mut self, t_ns: i64, error: Option<Vector3<f64>>, nees: Option<f64>) {
        self.steps += 1;
        let norm = error.map(|e| e.norm());
        if let Some(e) = error {
            self.estimated += 1;
            self.sum_sq += e.component_mul(&e);
            // A non-finite error makes the maximum NaN for good (`f64::max` would skip it, and a
            // NaN estimate would pass a `max_error_m <= bound` check).
            let n = e.norm();
            if !self.max_m.is_nan() && (n.is_nan() || n > self.max_m) {
                self.max_m = n;
            }
        }
        if let Some(n) = nees.filter(|n| n.is_finite()) {
            self.nees_sum += n;
            self.nees_count += 1;
        }
        let tracked = norm.is_some_and(|n| n <= self.threshold_m);
        if tracked {
            self.tracked += 1;
            self.above_since_ns = None;
        } else {
            let since = *self.above_since_ns.get_or_insert(t_ns);
            if self.lost_at_ns.is_none() && t_ns - since >= self.lost_after_ns {
                self.lost_at_ns = Some(since);
            }
        }
        // A stretch above the threshold is before the loss once a tracked step ends it; the
        // stretch that becomes the loss is not.
        if self.lost_at_ns.is_none()
            && let Some(e) = error
        {
            if tracked {
                self.before_stretch = self.before_stretch.merged(self.in_stretch);
                self.in_stretch = MaxAbs::EMPTY;
                self.before_stretch.observe(&e);
            } else {
                self.in_stretch.observe(&e);
            }
        }
    }

    /// Observed steps.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// RMSE per axis and 3D (NaN without an estimate).
    pub fn rmse(&self) -> Axes {
        Axes::rms(&self.sum_sq, self.estimated)
    }

    /// Largest 3D error, m (NaN without an estimate).
    pub fn max_error_m(&self) -> f64 {
        if self.estimated == 0 { f64::NAN } else { self.max_m }
    }

    /// Largest absolute error per axis and largest 3D error before the first lost stretch, m
    /// (NaN without an estimate before it).
    pub fn max_error_before_lost(&self) -> Axes {
        let m = if self.lost_at_ns.is_some() {
            self.before_stretch
        } else {
            self.before_stretch.merged(self.in_stretch)
        };
        m.axes()
    }

    /// Tracked steps over observed steps (NaN without steps).
    pub fn tracked_fraction(&self) -> f64 {
        if self.steps == 0 {
            f64::NAN
        } else {
            self.tracked as f64 / self.steps as f64
        }
    }

    /// Start of the first lost stretch, s.
    pub fn lost_at_s(&self) -> Option<f64> {
        self.lost_at_ns.map(s_from_ns)
    }

    /// Mean NEES.
    pub fn nees_mean(&self) -> Option<f64> {
        (self.nees_count > 0).then(|| self.nees_sum / self.nees_count as f64)
    }
}

/// Running maxima of `|e_x|`, `|e_y|`, `|e_z|` and `|e|`; a NaN makes its maximum NaN for good
/// (as [`ErrorStats::max_error_m`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct MaxAbs {
    /// x, y, z, 3D.
    max_m: [f64; 4],
    /// Whether any error was observed.
    any: bool,
}

impl MaxAbs {
    const EMPTY: Self = Self {
        max_m: [0.0; 4],
        any: false,
    };

    fn observe(&mut self, e: &Vector3<f64>) {
        let values = [e.x.abs(), e.y.abs(), e.z.abs(), e.norm()];
        self.merge_values(values);
        self.any = true;
    }

    fn merge_values(&mut self, values: [f64; 4]) {
        for (m, v) in self.max_m.iter_mut().zip(values) {
            if !m.is_nan() && (v.is_nan() || v > *m) {
                *m = v;
            }
        }
    }

    fn merged(mut self, other: Self) -> Self {
        if other.any {
            self.merge_values(other.max_m);
            self.any = true;
        }
        self
    }

    /// The maxima as [`Axes`] (NaN when nothing was observed).
    fn axes(&self) -> Axes {
        let [x, y, z, xyz] = if self.any { self.max_m } else { [f64::NAN; 4] };
        Axes { x, y, z, xyz }
    }
}
