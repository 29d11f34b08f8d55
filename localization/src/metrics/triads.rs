//! The triad switches and how they follow the policy's order.

use serde::Serialize;

/// A change of the chosen triad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TriadSwitch {
    /// Step time, s.
    pub t_s: f64,
    /// Table 9.1 number.
    pub number: usize,
    /// Robot ids (1-based, ascending).
    pub robots: [usize; 3],
}

/// How a run's triad switches follow the DOP-threshold policy's `order` (Sec. 9.1: "the
/// first available formation is f123, the second f234 and so on"; Sec. 9.2: "the formation
/// selected is repeated each time the UAV makes a turn").
///
/// The order is read cyclically, `order[0], order[1], ..., order[n-1], order[0], ...`;
/// `passed` is the length of the longest start of that sequence which the entries of
/// [`Summary::triads`](super::Summary::triads) (the first choice included) contain in
/// sequence, not necessarily adjacent (taken greedily, which finds the longest), and
/// `out_of_order` counts the other entries (a skip, a step back, a triad not in `order`, a
/// brief stray choice). So
/// `passed >= 3` on linear_five says the run went through f123, f234 and f345 in that order;
/// `passed + out_of_order` is the number of entries, and `out_of_order = 0` says it chose
/// nothing else.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct TriadOrderSummary {
    /// Triads of the cyclic order passed in sequence.
    pub passed: u64,
    /// Entries that are not part of that sequence.
    pub out_of_order: u64,
}

impl TriadOrderSummary {
    /// Counts `switches` against `order` (see the type's docs).
    pub fn of(switches: &[TriadSwitch], order: &[usize]) -> Self {
        let mut passed = 0;
        if !order.is_empty() {
            for s in switches {
                if s.number == order[passed as usize % order.len()] {
                    passed += 1;
                }
            }
        }
        Self {
            passed,
            out_of_order: switches.len() as u64 - passed,
        }
    }
}
