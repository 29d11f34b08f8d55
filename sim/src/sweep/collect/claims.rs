//! The claims of a plan checked at the grid points they cover.

use super::error::CollectError;
use super::plan::{Bound, Claim, SweepPlan};

/// A claim at one grid point.
#[derive(Debug, Clone, PartialEq)]
pub struct ClaimAtPoint {
    /// The grid point.
    pub point: u64,
    /// Runs that are ok with a non-null metric within the bound (`k`).
    pub passing_runs: u64,
    /// The point's planned runs (`n`): missing and failed runs count against the claim.
    pub planned_runs: u64,
    /// `k / n`.
    pub fraction: f64,
    /// `k / n >= in_fraction`.
    pub holds: bool,
}

/// A claim checked at every grid point it covers.
#[derive(Debug, Clone, PartialEq)]
pub struct ClaimOutcome {
    /// The claim's name.
    pub name: String,
    /// Its metric (a flattened summary key).
    pub metric: String,
    /// Its bound.
    pub bound: Bound,
    /// Its required fraction.
    pub in_fraction: f64,
    /// The points it covers, in point order.
    pub points: Vec<ClaimAtPoint>,
}

impl ClaimOutcome {
    /// Whether the claim holds: it covers at least one point and holds at each.
    pub fn holds(&self) -> bool {
        !self.points.is_empty() && self.points.iter().all(|p| p.holds)
    }
}

/// Checks claims point by point as the collect reaches them.
#[derive(Debug, Clone)]
pub struct ClaimChecker {
    outcomes: Vec<ClaimOutcome>,
    claims: Vec<Claim>,
}

impl ClaimChecker {
    /// A checker of the plan's claims.
    pub fn new(plan: &SweepPlan) -> Result<Self, CollectError> {
        let outcomes = plan
            .claims
            .iter()
            .map(|c| {
                let bound = c.bound().ok_or_else(|| CollectError::ClaimBound {
                    claim: c.name.clone(),
                })?;
                Ok(ClaimOutcome {
                    name: c.name.clone(),
                    metric: c.metric.clone(),
                    bound,
                    in_fraction: c.in_fraction,
                    points: Vec::new(),
                })
            })
            .collect::<Result<_, CollectError>>()?;
        Ok(Self {
            outcomes,
            claims: plan.claims.clone(),
        })
    }

    /// Checks every claim covering `point`; `values(metric)` gives the metric's non-null
    /// values over the point's ok runs (empty for a metric no record has).
    pub fn check_point<'v>(
        &mut self,
        plan: &SweepPlan,
        point: u64,
        mut values: impl FnMut(&str) -> &'v [f64],
    ) {
        let planned_runs = plan.runs_per_point();
        for (claim, outcome) in self.claims.iter().zip(&mut self.outcomes) {
            if !plan.claim_covers(claim, point) {
                continue;
            }
            let passing_runs = values(&claim.metric)
                .iter()
                .filter(|&&v| outcome.bound.admits(v))
                .count() as u64;
            let fraction = passing_runs as f64 / planned_runs as f64;
            outcome.points.push(ClaimAtPoint {
                point,
                passing_runs,
                planned_runs,
                fraction,
                holds: fraction >= claim.in_fraction,
            });
        }
    }

    /// The outcomes, in plan order.
    pub fn finish(self) -> Vec<ClaimOutcome> {
        self.outcomes
    }
}
