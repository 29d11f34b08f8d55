//! [`Throttle`]: decimation of derived views by simulated time.

/// Lets one message through per period of simulated time (the first always passes).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Throttle {
    period_ns: i64,
    last_ns: Option<i64>,
}

impl Throttle {
    /// A throttle at `rate_hz` (> 0).
    pub(crate) fn new(rate_hz: f64) -> Self {
        Self {
            period_ns: (robots::NS_PER_S as f64 / rate_hz).round() as i64,
            last_ns: None,
        }
    }

    /// Whether a message at `t_ns` is due; a jump back in time restarts the throttle.
    pub(crate) fn due(&mut self, t_ns: i64) -> bool {
        match self.last_ns {
            Some(last) if t_ns >= last && t_ns - last < self.period_ns => false,
            _ => {
                self.last_ns = Some(t_ns);
                true
            }
        }
    }
}
