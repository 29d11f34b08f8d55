//! Multi-rate scheduler on the integer simulation clock.
//!
//! The physics runs at a fixed step; slower loops (robot control 100 Hz, LRF
//! 10 Hz, MRL 100 Hz, formation control 20 Hz, cameras at 5-7 Hz with jitter)
//! fire when the clock reaches their next tick. Time is integer nanoseconds, so
//! a 100 Hz loop on a 2 ms step fires exactly every fifth step, forever.

use robots::units::ns_from_s;

/// A periodic task on the simulation clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Periodic {
    period_ns: i64,
    next_ns: i64,
}

impl Periodic {
    /// A task firing at `rate_hz`, first at `start_ns`.
    pub fn new(rate_hz: f64, start_ns: i64) -> Self {
        Self {
            period_ns: ns_from_s(1.0 / rate_hz).max(1),
            next_ns: start_ns,
        }
    }

    /// The period (ns).
    pub fn period_ns(&self) -> i64 {
        self.period_ns
    }

    /// True (once) when the clock has reached the next tick; schedules the one after.
    #[inline]
    pub fn due(&mut self, now_ns: i64) -> bool {
        if now_ns >= self.next_ns {
            self.next_ns += self.period_ns;
            true
        } else {
            false
        }
    }

    /// Sets the next tick explicitly (for jittered tasks).
    pub fn set_next(&mut self, next_ns: i64) {
        self.next_ns = next_ns;
    }

    /// The next tick (ns).
    pub fn next_ns(&self) -> i64 {
        self.next_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hundred_hertz_on_two_millisecond_steps_fires_every_fifth_step() {
        let mut task = Periodic::new(100.0, 0);
        let fired: Vec<i64> = (0..50).filter(|k| task.due(k * 2_000_000)).collect();
        assert_eq!(fired, vec![0, 5, 10, 15, 20, 25, 30, 35, 40, 45]);
    }

    #[test]
    fn seven_hertz_fires_seven_times_a_second() {
        let mut task = Periodic::new(7.0, 0);
        let count = (0..500).filter(|k| task.due(k * 2_000_000)).count();
        assert_eq!(count, 7);
    }
}
