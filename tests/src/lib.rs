//! Helpers of the closed-loop regression tests in `tests/tests/`: load a
//! shipped world, run it to its end while watching every MRL step, and read
//! the run's [`Summary`].
//!
//! What "an estimator tracks the whole run" means in these tests
//! ([`Tracking::whole_run`]): the estimators are initialised by the first
//! trilateration fix within [`INITIALISED_WITHIN_S`] of the start, and from
//! then on the 3D error of the estimator is at most
//! [`sim::metrics::TRACKED_THRESHOLD_M`] (0.5 m) at every MRL step; so its
//! `lost_at_s` is null and its `max_error_m` (taken over the steps with an
//! estimate) is at most 0.5 m. The steps before the first fix have no
//! estimate and count as untracked in `tracked_fraction`, which is why that
//! fraction is a little below 1 even for a run tracked throughout.

use std::collections::BTreeMap;
use std::fmt;
use std::sync::OnceLock;
use std::time::Instant;

use sim::Simulation;
use sim::metrics::{EstimatorSummary, Summary, TRACKED_THRESHOLD_M, TriadSwitch};
use worlds::World;

pub mod claims;

/// The estimators must be initialised this soon after the start (s): the
/// first fix needs one range from each of three cameras (5-7 Hz, a random
/// first phase of up to 0.2 s), so it comes within about 0.2 s.
pub const INITIALISED_WITHIN_S: f64 = 1.0;

/// Why a helper failed.
#[derive(Debug)]
pub enum HarnessError {
    /// The world file did not load.
    World(worlds::WorldError),
    /// The simulation refused to build or to step.
    Sim(sim::SimError),
    /// The world does not run the MRL, so there is no summary.
    NoSummary(String),
    /// A claims sweep did not load, run or collect.
    Sweep(String),
}

impl fmt::Display for HarnessError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::World(e) => write!(f, "{e}"),
            Self::Sim(e) => write!(f, "simulation: {e}"),
            Self::NoSummary(name) => write!(f, "world {name} does not run the MRL: no summary"),
            Self::Sweep(message) => write!(f, "claims sweep: {message}"),
        }
    }
}

impl std::error::Error for HarnessError {}

impl From<worlds::WorldError> for HarnessError {
    fn from(e: worlds::WorldError) -> Self {
        Self::World(e)
    }
}

impl From<sim::SimError> for HarnessError {
    fn from(e: sim::SimError) -> Self {
        Self::Sim(e)
    }
}

/// Loads a shipped world by file name, e.g. `shipped("rt_circle.toml")`.
pub fn shipped(file_name: &str) -> Result<World, HarnessError> {
    Ok(World::from_file(worlds::shipped_world_path(file_name))?)
}

/// A finished run (plain data, so a test file can share one run between its
/// tests through a `static OnceLock<Run>`).
#[derive(Debug, Clone)]
pub struct Run {
    /// Its summary (`summary.json`).
    pub summary: Summary,
    /// Time of the first MRL step with an estimate (s), if any.
    pub initialised_at_s: Option<f64>,
}

/// Runs `world` for its `duration_s` (the physics steps `mrl run` takes),
/// calling `observe` after every step in which the MRL node stepped.
pub fn run_observed(world: &World, mut observe: impl FnMut(&Simulation)) -> Result<Run, HarnessError> {
    let mut sim = Simulation::new(world)?;
    let steps = (world.settings.duration_s / sim.dt_s()).round() as u64;
    let started = Instant::now();
    let mut initialised_at_s = None;
    for _ in 0..steps {
        sim.step()?;
        if sim.mrl_stepped {
            if initialised_at_s.is_none() && sim.mrl.as_ref().is_some_and(|m| m.is_initialised()) {
                initialised_at_s = Some(sim.now_s());
            }
            observe(&sim);
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    let summary = sim
        .summary(wall_s)
        .ok_or_else(|| HarnessError::NoSummary(world.settings.name.clone()))?;
    Ok(Run {
        summary,
        initialised_at_s,
    })
}

/// Runs `world` for its duration.
pub fn run(world: &World) -> Result<Run, HarnessError> {
    run_observed(world, |_| {})
}

/// Runs the shipped world `file_name` once per test binary (the first caller runs it, the
/// others share the result) and prints its table to stderr. Panics with the harness error:
/// a closed-loop test cannot go on without its run.
pub fn shipped_run(cell: &'static OnceLock<Run>, file_name: &str) -> &'static Run {
    cell.get_or_init(|| {
        let world = shipped(file_name).unwrap_or_else(|e| panic!("{file_name}: {e}"));
        let run = run(&world).unwrap_or_else(|e| panic!("{file_name}: {e}"));
        eprintln!("{}:\n{}", world.settings.name, run.summary.table());
        run
    })
}

/// One estimator's tracking over a run, as the tests judge it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracking {
    /// When the estimators were initialised (s).
    pub initialised_at_s: Option<f64>,
    /// The estimator's largest 3D error after initialisation (m).
    pub max_error_m: f64,
    /// Its `lost_at_s`.
    pub lost_at_s: Option<f64>,
    /// Its `tracked_fraction`.
    pub tracked_fraction: f64,
}

impl Tracking {
    /// The tracking of `estimator` in `run`.
    pub fn of(run: &Run, estimator: &EstimatorSummary) -> Self {
        Self {
            initialised_at_s: run.initialised_at_s,
            max_error_m: estimator.max_error_m,
            lost_at_s: estimator.lost_at_s,
            tracked_fraction: estimator.tracked_fraction,
        }
    }

    /// Initialised within [`INITIALISED_WITHIN_S`], never lost, and every
    /// error after initialisation at most [`TRACKED_THRESHOLD_M`].
    pub fn whole_run(&self) -> bool {
        self.initialised_at_s.is_some_and(|t| t <= INITIALISED_WITHIN_S)
            && self.lost_at_s.is_none()
            && self.max_error_m <= TRACKED_THRESHOLD_M
    }
}

impl std::fmt::Display for Tracking {
    /// What [`Self::whole_run`] judged, for a failing assertion's message.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "initialised at {:?} s, max error {:.3} m (at most {TRACKED_THRESHOLD_M} m wanted), lost at \
             {:?} s, tracked {:.4}",
            self.initialised_at_s, self.max_error_m, self.lost_at_s, self.tracked_fraction
        )
    }
}

/// Every estimator of `run` with its tracking, by name.
pub fn trackings(run: &Run) -> BTreeMap<String, Tracking> {
    run.summary
        .estimators
        .iter()
        .map(|(name, e)| (name.clone(), Tracking::of(run, e)))
        .collect()
}

/// The summary as JSON without the two wall-clock fields (`wall_time_s`,
/// `real_time_factor`), which differ between identical runs.
pub fn summary_json_without_wall_clock(summary: &Summary) -> Result<String, serde_json::Error> {
    let mut value = serde_json::to_value(summary)?;
    if let Some(map) = value.as_object_mut() {
        map.remove("wall_time_s");
        map.remove("real_time_factor");
    }
    serde_json::to_string_pretty(&value)
}

/// The triad numbers of a run's switches, in order.
pub fn triad_numbers(summary: &Summary) -> Vec<usize> {
    summary.triads.iter().map(|s| s.number).collect()
}

/// True if `wanted` occurs in `sequence` in order (not necessarily adjacent).
pub fn passes_in_order(sequence: &[usize], wanted: &[usize]) -> bool {
    let mut it = sequence.iter();
    wanted.iter().all(|w| it.any(|s| s == w))
}

/// The triads in effect during `[start_s, end_s)`, in order: the one chosen
/// last at or before `start_s` (if any), then every switch inside the
/// interval. Consecutive repeats cannot occur (a switch changes the number).
pub fn triads_during(switches: &[TriadSwitch], start_s: f64, end_s: f64) -> Vec<usize> {
    let mut seq: Vec<usize> = switches
        .iter()
        .rev()
        .find(|s| s.t_s <= start_s)
        .map(|s| s.number)
        .into_iter()
        .collect();
    seq.extend(
        switches
            .iter()
            .filter(|s| s.t_s > start_s && s.t_s < end_s)
            .map(|s| s.number),
    );
    seq
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn triads_during_starts_with_the_triad_in_effect() {
        let sw = |t_s: f64, number: usize| TriadSwitch {
            t_s,
            number,
            robots: [1, 2, 3],
        };
        let switches = [sw(0.1, 4), sw(3.0, 6), sw(10.0, 3), sw(26.0, 6), sw(30.0, 3)];
        assert_eq!(triads_during(&switches, 0.0, 25.0), vec![4, 6, 3]);
        assert_eq!(triads_during(&switches, 25.0, 50.0), vec![3, 6, 3]);
        assert_eq!(triads_during(&switches, 3.0, 10.0), vec![6]);
        assert_eq!(triads_during(&switches, 50.0, 75.0), vec![3]);
    }

    #[test]
    fn passes_in_order_needs_the_order_not_adjacency() {
        assert!(passes_in_order(&[2, 1, 4, 7, 10], &[1, 7, 10]));
        assert!(!passes_in_order(&[2, 7, 10], &[1, 7, 10]));
        assert!(!passes_in_order(&[1, 10, 7], &[1, 7, 10]));
        assert!(passes_in_order(&[1, 7, 10], &[]));
    }

    #[test]
    fn tracking_needs_initialisation_no_loss_and_small_errors() {
        let ok = Tracking {
            initialised_at_s: Some(0.2),
            max_error_m: 0.3,
            lost_at_s: None,
            tracked_fraction: 0.997,
        };
        assert!(ok.whole_run());
        assert!(
            !Tracking {
                max_error_m: 0.51,
                ..ok
            }
            .whole_run()
        );
        assert!(
            !Tracking {
                lost_at_s: Some(5.0),
                ..ok
            }
            .whole_run()
        );
        assert!(
            !Tracking {
                initialised_at_s: None,
                ..ok
            }
            .whole_run()
        );
        assert!(
            !Tracking {
                initialised_at_s: Some(1.5),
                ..ok
            }
            .whole_run()
        );
    }
}
