//! `mrl replay RECORDING.mcap`: re-runs the MRL node offline on a run's recorded input stream
//! (robot poses, camera ranges, steps; no physics, no sensors) with the run's settings or
//! changed ones, and prints the same metrics table as the run.
//!
//! With the run's own settings the replay reproduces every recorded estimate bit for bit
//! (checked at every step against the fingerprints in the recording; a difference is an
//! error). With `--estimator`, `--particles`, `--seed` or `--sigma-r` it shows what those
//! settings would have given on the same measurements.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use localization::particle_filter::on_awake_pool;
use recordings::{Recording, Records};

use super::{CliError, bad_input, failed};
use crate::SimError;
use crate::metrics::{MetricsConfig, RunInfo, SolvabilityCheck};
use crate::mrl::{EstimatorKind, MrlConfig, MrlNode};
use crate::record::{RecordedMetrics, RunSettings, beliefs_fnv1a, recorded_end_s};
use crate::rng::{ids, stream_seed};

/// An estimator on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EstimatorArg {
    /// The EKF on trilateration fixes.
    Ekf,
    /// The particle filter.
    Pf,
    /// The range-level EKF.
    #[value(name = "range_ekf")]
    RangeEkf,
}

impl EstimatorArg {
    fn kind(self) -> EstimatorKind {
        match self {
            Self::Ekf => EstimatorKind::Ekf,
            Self::Pf => EstimatorKind::Pf,
            Self::RangeEkf => EstimatorKind::RangeEkf,
        }
    }
}

/// Arguments of `mrl replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// An MCAP file written by `mrl run`.
    pub recording: PathBuf,
    /// Run only this estimator (and make it the active one).
    #[arg(long, value_enum)]
    pub estimator: Option<EstimatorArg>,
    /// Particles of the particle filter.
    #[arg(long)]
    pub particles: Option<usize>,
    /// World seed the particle filter's stream is derived from (default: the run's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// sigma_R of the process model (Eq. 10.7), all six components.
    #[arg(long, allow_negative_numbers = true)]
    pub sigma_r: Option<f64>,
    /// Write the replay's `summary.json` into this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Read a damaged or cut recording (a killed run) as far as it is intact: skip the chunks
    /// whose CRC fails and say on stderr which, where and which times they held.
    #[arg(long)]
    pub salvage: bool,
}

/// Replays a recording.
pub fn run(args: &ReplayArgs) -> Result<(), CliError> {
    let started = Instant::now();
    let name = args.recording.display();
    let kinds = [Records::Truth, Records::MrlInputs, Records::Events];
    let recording = super::recording::read(&args.recording, &kinds, args.salvage)?;
    let settings =
        RunSettings::from_header(&recording.header).map_err(|e| bad_input(anyhow::anyhow!("{name}: {e}")))?;
    let recorded = settings
        .mrl_config()
        .map_err(|e| bad_input(anyhow::anyhow!("{name}: {e}")))?;
    if recording.mrl_inputs.is_empty() {
        return Err(bad_input(anyhow::anyhow!(
            "{name} holds no MRL input stream (no localisation, or recorded without it): nothing to replay"
        )));
    }
    let mut config = recorded.clone();
    if let Some(e) = args.estimator {
        config.estimators = vec![e.kind()];
        config.active = e.kind();
    }
    if let Some(n) = args.particles {
        config.particles = n;
    }
    if let Some(seed) = args.seed {
        config.pf_seed = stream_seed(seed, ids::PARTICLE_FILTER);
    }
    if let Some(s) = args.sigma_r {
        config.process.sigma_r = [s; 6];
    }
    let same_settings = config == recorded;
    // A salvaged stream with a gap gives the node other inputs than the run's: not compared.
    // The recorder numbers the steps from 0, so the first missing step is the first index
    // whose frame has another number.
    let gap = recording
        .mrl_inputs
        .iter()
        .zip(0u64..)
        .find(|(f, i)| f.step != *i)
        .map(|(_, i)| i);
    let compare = same_settings && gap.is_none();
    let read_s = started.elapsed().as_secs_f64();

    let replay_started = Instant::now();
    let replayed = replay(&recording, &config, compare).map_err(|e| match e {
        ReplayError::Node { step, t_ns, error } => {
            failed(anyhow::anyhow!("{name}: step {step} at t = {t_ns} ns: {error}"))
        }
        ReplayError::Metrics(e) => bad_input(anyhow::anyhow!("{name}: {e}")),
        ReplayError::Config(e) => bad_input(e),
    })?;
    let (metrics, differing, first_difference) =
        (replayed.metrics, replayed.differing, replayed.first_difference_ns);
    let replay_s = replay_started.elapsed().as_secs_f64();
    let wall_s = started.elapsed().as_secs_f64();
    let mut summary = metrics.summary(&RunInfo {
        world: recording.header.world_name.clone(),
        seed: recording.header.seed,
        sim_time_s: recorded_end_s(&recording),
        wall_time_s: wall_s,
        active_estimator: config.active,
    });
    summary.overrides = settings.overrides.clone();
    let steps = recording.mrl_inputs.len();
    println!("recording        {name}");
    println!("world            {}", recording.header.world_name);
    println!("seed             {}", recording.header.seed);
    println!(
        "estimators       {} (active {}), {} particles",
        config
            .estimators
            .iter()
            .map(|k| k.name())
            .collect::<Vec<_>>()
            .join(", "),
        config.active.name(),
        config.particles
    );
    println!("simulated time   {:.3} s", summary.sim_time_s);
    println!("MRL steps        {steps}");
    println!("read time        {read_s:.3} s");
    println!("replay time      {replay_s:.3} s");
    println!("wall time        {wall_s:.3} s");
    if let Some(run_s) = run_wall_time_s(
        &args.recording,
        &recording.header.world_name,
        recording.header.seed,
    ) {
        println!(
            "the run took     {run_s:.3} s (its summary.json): the replay is {:.1}x faster ({:.1}x with reading)",
            run_s / replay_s.max(1e-9),
            run_s / wall_s.max(1e-9)
        );
    }
    if let Some(step) = gap.filter(|_| same_settings) {
        println!("estimates        not compared: the salvaged input stream lacks steps from {step} on");
    } else if same_settings {
        if differing == 0 {
            println!("estimates        identical to the recording at all {steps} steps (bit for bit)");
        } else {
            println!(
                "estimates        DIFFER from the recording at {differing} of {steps} steps (first at t = {:.3} s)",
                first_difference.map_or(0.0, robots::s_from_ns)
            );
        }
    } else {
        println!("estimates        settings differ from the run's: not compared");
    }
    println!();
    print!("{}", summary.table());
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| failed(anyhow::anyhow!("cannot create {}: {e}", dir.display())))?;
        let path = dir.join("summary.json");
        let json = serde_json::to_string_pretty(&summary).map_err(failed)?;
        std::fs::write(&path, json + "\n")
            .map_err(|e| failed(anyhow::anyhow!("cannot write {}: {e}", path.display())))?;
        println!("summary written to {}", path.display());
    }
    if compare && differing > 0 {
        return Err(failed(anyhow::anyhow!(
            "the replay with the run's own settings does not reproduce the recorded estimates \
             ({differing} of {steps} steps differ): the MRL code changed since the recording, or a bug"
        )));
    }
    Ok(())
}

/// What [`replay`] gives back.
pub struct Replayed<'a> {
    /// The metrics of the replayed steps against the recorded truth.
    pub metrics: RecordedMetrics<'a>,
    /// Steps whose beliefs differ from the recorded fingerprints (0 unless compared).
    pub differing: usize,
    /// Time of the first differing step, ns.
    pub first_difference_ns: Option<i64>,
}

/// Why [`replay`] stopped.
#[derive(Debug)]
pub enum ReplayError {
    /// The configuration does not make an MRL node.
    Config(SimError),
    /// The node refused a recorded input.
    Node {
        /// Recorded step.
        step: u64,
        /// Its time, ns.
        t_ns: i64,
        /// The node's error.
        error: SimError,
    },
    /// The recording's truth does not cover a step.
    Metrics(recordings::RecordingError),
}

/// Re-runs an MRL node with `config` on `recording`'s input stream (its `mrl_inputs` and
/// `truth` must have been read) and scores every step against the recorded truth; with
/// `compare`, checks each step's beliefs against the recorded fingerprints (meaningful only
/// with the run's own settings). No physics, no sensors: this is all `mrl replay` times.
///
/// Runs on a thread of rayon's global pool (the caller waits), so that the particle filter's
/// passes over several thousand particles fork cheaply onto the other threads
/// (`localization::particle_filter::PARALLEL_CHUNKS`); the results do not depend on it.
///
/// The pool's other threads are kept spinning for the replay's duration
/// ([`on_awake_pool`]): between two fix updates (about 17 MRL steps) an idle rayon worker
/// falls asleep, and waking it costs each parallel pass most of what the second core saves
/// (figures in `docs/particle-filter.md`). The spinners steal the passes' chunks as soon as
/// they are forked and return when the replay does.
pub fn replay<'a>(
    recording: &'a Recording,
    config: &MrlConfig,
    compare: bool,
) -> Result<Replayed<'a>, ReplayError> {
    on_awake_pool(|| replay_here(recording, config, compare))
}

/// Steps whose solvability checks one task of [`replay_here`] evaluates.
const SOLVABILITY_BATCH: usize = 16;

/// [`replay`] on the calling thread. The steps' solvability checks (the `exact` method at
/// the truth, the dearest part of the metrics) go in batches of [`SOLVABILITY_BATCH`] to
/// tasks on rayon's pool, which the pool's idle threads run between two particle filter
/// updates; the solvable steps are a count, so the result does not depend on who
/// evaluates which batch when.
fn replay_here<'a>(
    recording: &'a Recording,
    config: &MrlConfig,
    compare: bool,
) -> Result<Replayed<'a>, ReplayError> {
    let mut metrics = RecordedMetrics::new(recording, MetricsConfig::for_node(config));
    let threshold = metrics.solvable_threshold();
    let solvable = AtomicU64::new(0);
    let count = |checks: &[SolvabilityCheck]| {
        let n = checks.iter().filter(|c| c.is_solvable(threshold)).count();
        solvable.fetch_add(n as u64, Ordering::Relaxed);
    };
    let replayed = rayon::scope(|s| {
        let mut checks = Vec::with_capacity(SOLVABILITY_BATCH);
        let replayed = replay_steps(recording, config, compare, &mut metrics, |check| {
            checks.push(check);
            if checks.len() == SOLVABILITY_BATCH {
                let batch = std::mem::replace(&mut checks, Vec::with_capacity(SOLVABILITY_BATCH));
                s.spawn(move |_| count(&batch));
            }
        });
        count(&checks);
        replayed
    })?;
    metrics.count_solvable(solvable.into_inner());
    let (differing, first_difference_ns) = replayed;
    Ok(Replayed {
        metrics,
        differing,
        first_difference_ns,
    })
}

/// The replay's step loop: every recorded step through a new node and into `metrics`,
/// each step's solvability check handed to `check`; the differing steps and the first
/// one's time (with `compare`).
fn replay_steps(
    recording: &Recording,
    config: &MrlConfig,
    compare: bool,
    metrics: &mut RecordedMetrics<'_>,
    mut check: impl FnMut(SolvabilityCheck),
) -> Result<(usize, Option<i64>), ReplayError> {
    let mut node = MrlNode::new(config.clone()).map_err(|e| ReplayError::Config(e.into()))?;
    let mut differing = 0usize;
    let mut first_difference_ns: Option<i64> = None;
    for frame in &recording.mrl_inputs {
        for input in &frame.inputs {
            node.apply(input).map_err(|error| ReplayError::Node {
                step: frame.step,
                t_ns: frame.t_ns,
                error: error.into(),
            })?;
        }
        let u_t = nalgebra::Vector3::from(frame.u_t_mps);
        let out = node.step(frame.t_ns, u_t);
        if compare && beliefs_fnv1a(out) != frame.beliefs_fnv1a {
            differing += 1;
            first_difference_ns.get_or_insert(frame.t_ns);
        }
        if let Some(c) = metrics
            .observe_deferred(out, Some(frame))
            .map_err(ReplayError::Metrics)?
        {
            check(c);
        }
    }
    Ok((differing, first_difference_ns))
}

/// The recorded run's wall time from the `summary.json` that `mrl run` writes beside its MCAP,
/// if it is there and names the recording's world and seed (another run's file is ignored).
fn run_wall_time_s(recording: &std::path::Path, world: &str, seed: u64) -> Option<f64> {
    let text = std::fs::read_to_string(recording.with_file_name("summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let same = v.get("world")?.as_str()? == world && v.get("seed")?.as_u64()? == seed;
    same.then(|| v.get("wall_time_s")?.as_f64())
        .flatten()
        .filter(|s| s.is_finite() && *s > 0.0)
}
