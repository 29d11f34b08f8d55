//! Runs a sweep's runs (all, or one shard's) on worker threads of this process, one thread per
//! run: each run is an ordinary `mrl run` of its grid point's world with its seed, so its summary
//! equals that command's bit for bit (but the wall-clock fields).

use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use recordings::RerunOutput;
use worlds::{Sweep, World};

use crate::Simulation;
use crate::cli::run::{LoadedWorld, start_recorder, step_loop};
use crate::sweep::plan::{json_value, run_command};
use crate::sweep::record::{RunRecord, RunStatus, ShardFile, host_name, recorded_runs, shard_path};

/// How to run a sweep here.
#[derive(Debug, Clone)]
pub struct LocalOptions {
    /// The sweep's output folder.
    pub out_dir: PathBuf,
    /// Worker threads (runs at once).
    pub jobs: usize,
    /// This process runs the runs whose index ≡ `shard.0` (mod `shard.1`).
    pub shard: (usize, usize),
    /// Skip the runs already recorded in `DIR/runs/`.
    pub resume: bool,
    /// Write each run's MCAP and .rrd under `DIR/runs/<run>/`.
    pub record: bool,
    /// Show a progress bar.
    pub progress: bool,
}

/// What a local sweep did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LocalOutcome {
    /// Runs of this shard.
    pub runs: usize,
    /// Runs skipped as already recorded.
    pub skipped: usize,
    /// Runs run and recorded now.
    pub finished: usize,
    /// Of those, failed.
    pub failed: usize,
    /// Whether a stop request ended it early.
    pub interrupted: bool,
}

/// The default number of workers: inside a Slurm job the CPUs it was given
/// (`SLURM_CPUS_PER_TASK`, else the first count of `SLURM_JOB_CPUS_PER_NODE`, e.g. `2(x3)`:
/// without cgroups a task sees every core of its node), else the cores this process may use.
pub fn default_jobs() -> usize {
    let from_env = |name: &str| {
        std::env::var(name).ok().and_then(|v| {
            let digits: String = v.trim().chars().take_while(char::is_ascii_digit).collect();
            digits.parse::<usize>().ok().filter(|&n| n > 0)
        })
    };
    from_env("SLURM_CPUS_PER_TASK")
        .or_else(|| from_env("SLURM_JOB_CPUS_PER_NODE"))
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
}

/// Runs the shard's runs of `sweep` (those not yet recorded when resuming), appending each to
/// the shard's file as it finishes. `stop` > 0 stops the workers after their current run (its
/// record is then not written; a resumed sweep runs it again).
pub fn run_local(sweep: &Sweep, options: &LocalOptions, stop: &AtomicUsize) -> anyhow::Result<LocalOutcome> {
    let (index, count) = options.shard;
    let mine: Vec<usize> = (0..sweep.runs()).filter(|r| r % count == index).collect();
    let done = if options.resume {
        recorded_runs(&options.out_dir)?
    } else {
        Default::default()
    };
    let todo: Vec<usize> = mine.iter().copied().filter(|r| !done.contains(r)).collect();
    let mut shard_file = ShardFile::open(&shard_path(&options.out_dir, index, count), options.resume)?;
    let world_file = sweep.world.display().to_string();
    let world_text = worlds::read_file(&sweep.world)?;
    let context = RunContext {
        sweep,
        world_file: &world_file,
        world_text: &world_text,
        host: host_name(),
        shard: format!("{index}/{count}"),
        record_dir: options.record.then(|| options.out_dir.join("runs")),
        stop,
    };

    let bar = if options.progress {
        let bar = ProgressBar::new(todo.len() as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} runs, {msg} (ETA {eta})",
            )
            .context("progress bar template")?,
        );
        bar.set_message("0 failed");
        bar
    } else {
        ProgressBar::hidden()
    };
    let next = AtomicUsize::new(0);
    let jobs = options.jobs.clamp(1, todo.len().max(1));
    let (tx, rx) = mpsc::channel::<RunRecord>();
    let mut outcome = LocalOutcome {
        runs: mine.len(),
        skipped: mine.len() - todo.len(),
        finished: 0,
        failed: 0,
        interrupted: false,
    };
    let quiet_panics = QuietPanics::install();
    let written: anyhow::Result<()> = std::thread::scope(|scope| {
        for _ in 0..jobs {
            let tx = tx.clone();
            let (next, todo, context) = (&next, &todo, &context);
            scope.spawn(move || {
                // One thread per run: the particle filter's loops stay on this worker.
                let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(1).build() else {
                    return;
                };
                pool.install(|| {
                    loop {
                        if context.stop.load(Ordering::SeqCst) > 0 {
                            break;
                        }
                        let k = next.fetch_add(1, Ordering::SeqCst);
                        let Some(&run) = todo.get(k) else { break };
                        if let Some(record) = context.execute(run)
                            && tx.send(record).is_err()
                        {
                            break;
                        }
                    }
                });
            });
        }
        drop(tx);
        for record in rx {
            shard_file.append(&record)?;
            outcome.finished += 1;
            if record.status != RunStatus::Ok {
                outcome.failed += 1;
                bar.set_message(format!("{} failed", outcome.failed));
            }
            bar.inc(1);
        }
        Ok(())
    });
    drop(quiet_panics);
    bar.finish_and_clear();
    written?;
    shard_file.sync()?;
    outcome.interrupted =
        stop.load(Ordering::SeqCst) > 0 && outcome.skipped + outcome.finished < outcome.runs;
    Ok(outcome)
}

/// What every run of a local sweep shares.
struct RunContext<'a> {
    sweep: &'a Sweep,
    world_file: &'a str,
    world_text: &'a str,
    host: String,
    shard: String,
    record_dir: Option<PathBuf>,
    stop: &'a AtomicUsize,
}

impl RunContext<'_> {
    /// Runs run `run`; `None` when a stop request interrupted it.
    fn execute(&self, run: usize) -> Option<RunRecord> {
        let (point, seed) = self.sweep.run(run);
        let started = Instant::now();
        let result = std::panic::catch_unwind(AssertUnwindSafe(|| self.simulate(run, point, seed)));
        let wall_time_s = started.elapsed().as_secs_f64();
        let (status, error, summary) = match result {
            Ok(Ok(Some(summary))) => (RunStatus::Ok, None, summary),
            Ok(Ok(None)) => return None,
            Ok(Err(e)) => (RunStatus::Failed, Some(format!("{e:#}")), None),
            Err(panic) => {
                let message = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                    .unwrap_or_else(|| "a panic without a message".to_owned());
                (RunStatus::Failed, Some(format!("panic: {message}")), None)
            }
        };
        Some(RunRecord {
            run: run as u64,
            point: point as u64,
            seed,
            values: self.sweep.point_values(point).iter().map(json_value).collect(),
            status,
            error,
            command: Some(run_command(self.sweep, run)),
            summary,
            host: Some(self.host.clone()),
            shard: Some(self.shard.clone()),
            wall_time_s: Some(wall_time_s),
        })
    }

    /// The run's summary as JSON (`Some(None)` for a world that writes none), `None` when
    /// interrupted.
    fn simulate(
        &self,
        run: usize,
        point: usize,
        seed: u64,
    ) -> anyhow::Result<Option<Option<serde_json::Value>>> {
        let overrides = self.sweep.point_overrides(point);
        let mut world = World::from_str_with(self.world_text, self.world_file, &overrides)?;
        world.settings.seed = seed;
        let loaded = LoadedWorld {
            world,
            file: self.world_file.to_owned(),
            toml: self.world_text.to_owned(),
            overrides,
        };
        let started = Instant::now();
        let mut sim = Simulation::with_mrl_input_log(&loaded.world, self.record_dir.is_some())?;
        let mut recorder = match &self.record_dir {
            Some(dir) => {
                let dir = dir.join(format!("{run}"));
                std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
                Some(
                    start_recorder(
                        &mut sim,
                        &loaded,
                        Some(dir.join("run.mcap")),
                        Some(RerunOutput::File(dir.join("run.rrd"))),
                    )
                    .map_err(anyhow_of)?,
                )
            }
            None => None,
        };
        let end = step_loop(&mut sim, &mut recorder, self.stop, |_| {});
        if let Some(r) = recorder.take() {
            r.finish(if end.error.is_some() {
                "run failed"
            } else {
                "run finished"
            })
            .context("finishing the recordings")?;
        }
        if let Some(e) = end.error {
            return Err(anyhow_of(e));
        }
        if end.interrupted {
            return Ok(None);
        }
        let Some(mut summary) = sim.summary(started.elapsed().as_secs_f64()) else {
            return Ok(Some(None));
        };
        summary.overrides = loaded.override_args();
        Ok(Some(Some(serde_json::to_value(&summary)?)))
    }
}

fn anyhow_of(e: crate::cli::CliError) -> anyhow::Error {
    match e {
        crate::cli::CliError::BadInput(e) | crate::cli::CliError::Failed(e) => e,
    }
}

/// Replaces the panic hook while the workers run, so that a panicking run is reported once, in
/// its record, not also as a backtrace on stderr.
struct QuietPanics {
    previous: Option<PanicHook>,
}

/// What `std::panic::take_hook` returns.
type PanicHook = Box<dyn Fn(&std::panic::PanicHookInfo<'_>) + Sync + Send + 'static>;

impl QuietPanics {
    fn install() -> Self {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        Self {
            previous: Some(previous),
        }
    }
}

impl Drop for QuietPanics {
    fn drop(&mut self) {
        if let Some(previous) = self.previous.take() {
            std::panic::set_hook(previous);
        }
    }
}

/// Whether `dir` already holds a sweep whose plan differs from `plan_json`.
pub fn check_plan(out_dir: &Path, plan_json: &str) -> anyhow::Result<()> {
    let path = out_dir.join("sweep.json");
    match std::fs::read_to_string(&path) {
        Ok(existing) if existing == plan_json => Ok(()),
        Ok(_) => anyhow::bail!(
            "{} holds another sweep (its sweep.json differs from this sweep's); use another --out or remove it",
            out_dir.display()
        ),
        Err(_) => {
            std::fs::create_dir_all(out_dir)
                .with_context(|| format!("cannot create {}", out_dir.display()))?;
            let tmp = out_dir.join(format!("sweep.json.{}.tmp", std::process::id()));
            std::fs::write(&tmp, plan_json).with_context(|| format!("cannot write {}", tmp.display()))?;
            std::fs::rename(&tmp, &path).with_context(|| format!("cannot write {}", path.display()))
        }
    }
}
