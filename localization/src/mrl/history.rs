//! Fixed-capacity, time-stamped ring buffers, read by linear interpolation at
//! an arbitrary time: the robots' pose history and the quadrotor's commanded
//! displacement that the MRL node looks up at each camera range's time.

use nalgebra::{Matrix3, Vector3};

/// A value that can be interpolated linearly between two samples.
pub trait Lerp: Copy {
    /// `self + (other - self) * w`, `w` in `[0, 1]`.
    fn lerp(&self, other: &Self, w: f64) -> Self;
}

impl Lerp for Vector3<f64> {
    fn lerp(&self, other: &Self, w: f64) -> Self {
        self + (other - self) * w
    }
}

/// A station pose sample: the camera centre `p_i` and its covariance `Σ_pi`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StationSample {
    /// Camera centre `p_i` (world frame), m.
    pub position: Vector3<f64>,
    /// Its covariance `Σ_pi`, m² (symmetric positive semi-definite).
    pub covariance: Matrix3<f64>,
}

impl Lerp for StationSample {
    /// Position and covariance interpolated with the same weight (a convex
    /// combination of two positive semi-definite matrices stays one).
    fn lerp(&self, other: &Self, w: f64) -> Self {
        Self {
            position: self.position + (other.position - self.position) * w,
            covariance: self.covariance + (other.covariance - self.covariance) * w,
        }
    }
}

/// Why [`TimeRing::push`] refused a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PushError {
    /// The sample is older than the newest one already stored.
    OutOfOrder {
        /// The newest stored time, ns.
        newest_ns: i64,
        /// The rejected time, ns.
        t_ns: i64,
    },
}

/// A ring buffer of `(t_ns, value)` samples in increasing time order, with a
/// capacity fixed at construction (pushing never allocates; the oldest sample
/// is overwritten when full).
#[derive(Debug, Clone, PartialEq)]
pub struct TimeRing<T> {
    times_ns: Vec<i64>,
    values: Vec<T>,
    /// Index of the oldest sample.
    start: usize,
    len: usize,
}

impl<T: Lerp> TimeRing<T> {
    /// An empty ring holding at most `capacity` samples (at least 2).
    pub fn new(capacity: usize, fill: T) -> Self {
        let capacity = capacity.max(2);
        Self {
            times_ns: vec![0; capacity],
            values: vec![fill; capacity],
            start: 0,
            len: 0,
        }
    }

    /// Number of stored samples.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.start = 0;
        self.len = 0;
    }

    fn slot(&self, k: usize) -> usize {
        (self.start + k) % self.times_ns.len()
    }

    /// The `k`-th oldest sample.
    fn get(&self, k: usize) -> (i64, T) {
        let s = self.slot(k);
        (self.times_ns[s], self.values[s])
    }

    /// The newest sample.
    pub fn latest(&self) -> Option<(i64, T)> {
        (self.len > 0).then(|| self.get(self.len - 1))
    }

    /// The oldest sample.
    pub fn oldest(&self) -> Option<(i64, T)> {
        (self.len > 0).then(|| self.get(0))
    }

    /// Appends a sample. A sample at the newest stored time replaces it; an
    /// older one is refused (the ring stays unchanged).
    pub fn push(&mut self, t_ns: i64, value: T) -> Result<(), PushError> {
        if let Some((newest_ns, _)) = self.latest() {
            if t_ns < newest_ns {
                return Err(PushError::OutOfOrder { newest_ns, t_ns });
            }
            if t_ns == newest_ns {
                let s = self.slot(self.len - 1);
                self.values[s] = value;
                return Ok(());
            }
        }
        let capacity = self.times_ns.len();
        let s = if self.len < capacity {
            self.len += 1;
            self.slot(self.len - 1)
        } else {
            let s = self.start;
            self.start = (self.start + 1) % capacity;
            s
        };
        self.times_ns[s] = t_ns;
        self.values[s] = value;
        Ok(())
    }

    /// The value at `t_ns`: linear interpolation between the two samples that
    /// bracket it, the oldest sample before the stored span and the newest
    /// after it (no extrapolation). `None` when empty. Searches from the newest
    /// sample, so looking up a recent time is a few comparisons.
    pub fn at(&self, t_ns: i64) -> Option<T> {
        let (newest_ns, newest) = self.latest()?;
        if t_ns >= newest_ns {
            return Some(newest);
        }
        // Walk back over the times alone (no modulo, no copies of the
        // values) to the newest sample at or before t_ns; `later` is the
        // slot after it.
        let capacity = self.times_ns.len();
        let mut later = self.slot(self.len - 1);
        for _ in 0..self.len - 1 {
            let earlier = if later == 0 { capacity - 1 } else { later - 1 };
            let t_k = self.times_ns[earlier];
            if t_k <= t_ns {
                let t_l = self.times_ns[later];
                let w = (t_ns - t_k) as f64 / (t_l - t_k) as f64;
                return Some(self.values[earlier].lerp(&self.values[later], w));
            }
            later = earlier;
        }
        Some(self.values[later])
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn v(x: f64) -> Vector3<f64> {
        Vector3::new(x, 2.0 * x, 0.0)
    }

    #[test]
    fn interpolates_between_bracketing_samples_and_clamps_outside() {
        let mut ring = TimeRing::new(4, Vector3::zeros());
        ring.push(10, v(1.0)).unwrap();
        ring.push(20, v(2.0)).unwrap();
        ring.push(40, v(4.0)).unwrap();
        assert_eq!(ring.at(15).unwrap(), v(1.5));
        assert_eq!(ring.at(30).unwrap(), v(3.0));
        assert_eq!(ring.at(20).unwrap(), v(2.0));
        assert_eq!(ring.at(5).unwrap(), v(1.0), "before the span: oldest");
        assert_eq!(ring.at(50).unwrap(), v(4.0), "after the span: newest");
    }

    #[test]
    fn overwrites_oldest_when_full_and_refuses_out_of_order() {
        let mut ring = TimeRing::new(3, Vector3::zeros());
        for k in 1..=5 {
            ring.push(k * 10, v(k as f64)).unwrap();
        }
        assert_eq!(ring.len(), 3);
        assert_eq!(ring.oldest().unwrap(), (30, v(3.0)));
        assert_eq!(ring.at(35).unwrap(), v(3.5));
        assert_eq!(
            ring.push(45, v(0.0)),
            Err(PushError::OutOfOrder {
                newest_ns: 50,
                t_ns: 45
            })
        );
        ring.push(50, v(9.0)).unwrap();
        assert_eq!(ring.latest().unwrap(), (50, v(9.0)), "same time replaces");
        assert_eq!(ring.len(), 3);
    }
}
