//! `mrl run WORLD`: runs a world headless with a progress bar, prints a summary and records
//! the run to `DIR/run.mcap` and `DIR/run.rrd` (or streams it to a Rerun viewer).
//!
//! Ctrl-C (SIGINT), SIGTERM (`kill`, `timeout`, job schedulers, systemd) and SIGHUP (the
//! terminal closed) stop the run at the next step; the recordings and the summary of the part
//! that ran are still written, and the command then exits with an error naming the signal. A
//! second signal exits at once (128 + its number), leaving the files as they are.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use recordings::{McapConfig, RerunOutput};
use serde::Serialize;
use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use signal_hook::iterator::Signals;

use super::{CliError, bad_input, failed};
use crate::Simulation;
use crate::record::{FrameCounts, RecordOptions, RunRecorder, RunSettings, run_header};

/// Arguments of `mrl run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The world file.
    pub world: PathBuf,
    /// Output directory (default `<[recording] output_dir>/<world name>/`, i.e.
    /// `recordings/out/<world name>/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overrides the world's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Overrides the world's duration (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Overrides one key of the world before it is validated (repeatable, applied in order):
    /// KEY is a field path as errors print it (`sensors.camera.range_sigma_m`,
    /// `robot[2].pose.x_m`), VALUE a TOML value (`0.02`, `"pf"` or a bare word, `[1.0, 2.0]`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Do not write `run.mcap`.
    #[arg(long)]
    pub no_mcap: bool,
    /// Do not write `run.rrd`.
    #[arg(long)]
    pub no_rrd: bool,
    /// Also stream to a running Rerun viewer (default URL
    /// `rerun+http://127.0.0.1:9876/proxy`).
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = "")]
    pub connect: Option<String>,
    /// Also stream to a Rerun viewer spawned from `PATH` (`rerun`).
    #[arg(long, conflicts_with = "connect")]
    pub spawn: bool,
}

/// What `DIR/recording.json` says about the files of a run.
#[derive(Debug, Serialize)]
struct RecordingReport {
    mcap: Option<PathBuf>,
    rrd: Option<PathBuf>,
    mcap_bytes: Option<u64>,
    rrd_bytes: Option<u64>,
    frames: FrameCounts,
    simulated_s: f64,
    wall_s: f64,
    finish_wall_s: f64,
    interrupted: bool,
}

/// The stop requests of SIGINT, SIGTERM and SIGHUP: how many arrived, and the first one.
pub(crate) struct Interrupts {
    count: Arc<AtomicUsize>,
    first: Arc<AtomicI32>,
}

impl Interrupts {
    /// Installs the handler (a thread that waits for the signals): the first signal asks the
    /// run to stop, the second exits with 128 + its number.
    pub(crate) fn install() -> Result<Self, CliError> {
        let mut signals = Signals::new([SIGINT, SIGTERM, SIGHUP])
            .map_err(|e| failed(anyhow::anyhow!("cannot install the signal handler: {e}")))?;
        let count = Arc::new(AtomicUsize::new(0));
        let first = Arc::new(AtomicI32::new(0));
        let (seen, first_seen) = (Arc::clone(&count), Arc::clone(&first));
        std::thread::Builder::new()
            .name("mrl-signals".into())
            .spawn(move || {
                for signal in signals.forever() {
                    let _ = first_seen.compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
                    if seen.fetch_add(1, Ordering::SeqCst) >= 1 {
                        eprintln!(
                            "mrl: {} after {}, exiting without finishing the recordings",
                            signal_name(signal),
                            signal_name(first_seen.load(Ordering::SeqCst))
                        );
                        std::process::exit(128 + signal);
                    }
                }
            })
            .map_err(|e| failed(anyhow::anyhow!("cannot start the signal thread: {e}")))?;
        Ok(Self { count, first })
    }

    /// The number of signals so far (> 0: stop).
    pub(crate) fn counter(&self) -> &AtomicUsize {
        &self.count
    }

    /// The first signal's name (`SIGTERM`), empty before any.
    pub(crate) fn first_name(&self) -> &'static str {
        signal_name(self.first.load(Ordering::SeqCst))
    }
}

fn signal_name(signal: i32) -> &'static str {
    match signal {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        SIGHUP => "SIGHUP",
        _ => "",
    }
}

fn file_size(path: &Option<PathBuf>) -> Option<u64> {
    path.as_ref()
        .and_then(|p| std::fs::metadata(p).ok())
        .map(|m| m.len())
}

fn megabytes(bytes: Option<u64>) -> String {
    bytes.map_or("-".into(), |b| format!("{:.2} MB", b as f64 / 1e6))
}

fn rerun_output(args: &RunArgs, rrd: Option<&Path>) -> Option<RerunOutput> {
    let url = args.connect.clone().filter(|u| !u.is_empty());
    match (rrd, args.connect.is_some(), args.spawn) {
        (Some(path), false, false) => Some(RerunOutput::File(path.to_path_buf())),
        (Some(path), true, _) => Some(RerunOutput::FileAndConnect {
            path: path.to_path_buf(),
            url,
        }),
        (Some(path), false, true) => Some(RerunOutput::FileAndSpawn {
            path: path.to_path_buf(),
        }),
        (None, true, _) => Some(RerunOutput::Connect(url)),
        (None, false, true) => Some(RerunOutput::Spawn),
        (None, false, false) => None,
    }
}

/// The longest `--duration`, as `[world] duration_s` allows, s.
const MAX_DURATION_S: f64 = 1e6;

/// A world file read and validated with its overrides, seed and duration applied.
#[derive(Debug, Clone)]
pub struct LoadedWorld {
    /// The world, ready to simulate.
    pub world: worlds::World,
    /// The file's name as given.
    pub file: String,
    /// The file's text.
    pub toml: String,
    /// The overrides applied to it, in order.
    pub overrides: Vec<worlds::Override>,
}

impl LoadedWorld {
    /// Reads `path`, applies `overrides`, then `seed` and `duration_s` when given; every error is
    /// bad input.
    pub fn load(
        path: &Path,
        overrides: Vec<worlds::Override>,
        seed: Option<u64>,
        duration_s: Option<f64>,
    ) -> Result<Self, CliError> {
        let file = path.display().to_string();
        let toml = worlds::read_file(path).map_err(bad_input)?;
        let mut world = worlds::World::from_str_with(&toml, &file, &overrides).map_err(bad_input)?;
        if let Some(seed) = seed {
            world.settings.seed = seed;
        }
        if let Some(duration) = duration_s {
            if !(duration.is_finite() && duration > 0.0 && duration <= MAX_DURATION_S) {
                return Err(bad_input(anyhow::anyhow!(
                    "--duration must be in (0, {MAX_DURATION_S}] s (the world format's range of duration_s), got {duration}"
                )));
            }
            world.settings.duration_s = duration;
        }
        Ok(Self {
            world,
            file,
            toml,
            overrides,
        })
    }

    /// The overrides as `KEY=VALUE` arguments.
    pub fn override_args(&self) -> Vec<String> {
        self.overrides.iter().map(worlds::Override::as_arg).collect()
    }
}

/// Creates `dir` if needed and checks that a file can be written in it, so that a run whose
/// outputs could not be written fails before it starts.
fn writable_dir(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create the output directory {}: {e}", dir.display()))?;
    let probe = dir.join(".mrl-write-check");
    std::fs::write(&probe, b"")
        .and_then(|()| std::fs::remove_file(&probe))
        .map_err(|e| anyhow::anyhow!("cannot write in the output directory {}: {e}", dir.display()))
}

/// The `--set` arguments parsed.
pub fn parse_overrides(args: &[String]) -> Result<Vec<worlds::Override>, CliError> {
    args.iter()
        .map(|a| worlds::Override::from_arg(a).map_err(bad_input))
        .collect()
}

/// Starts recording `sim` to `mcap_path` and `rerun`, with the run's settings in the header.
pub(crate) fn start_recorder(
    sim: &mut Simulation,
    loaded: &LoadedWorld,
    mcap_path: Option<PathBuf>,
    rerun: Option<RerunOutput>,
) -> Result<RunRecorder, CliError> {
    let settings = RunSettings::new(
        &loaded.file,
        &loaded.toml,
        &loaded.overrides,
        &loaded.world,
        sim.mrl.as_ref().map(|n| n.config()),
    );
    let header = run_header(sim, settings.to_json());
    let options = RecordOptions {
        mcap_path,
        rerun,
        mcap: McapConfig::default(),
    };
    RunRecorder::start(sim, header, &options).map_err(failed)
}

/// How a [`step_loop`] ended.
pub(crate) struct LoopEnd {
    /// The error that stopped it, if one did.
    pub error: Option<CliError>,
    /// Whether a stop was asked for (`stop` > 0) before the end.
    pub interrupted: bool,
}

/// Steps `sim` to the world's duration, recording each step, until an error or a stop request;
/// `progress` is called after every step.
pub(crate) fn step_loop(
    sim: &mut Simulation,
    recorder: &mut Option<RunRecorder>,
    stop: &AtomicUsize,
    mut progress: impl FnMut(&Simulation),
) -> LoopEnd {
    let total_steps = (sim.world().settings.duration_s / sim.dt_s()).round() as u64;
    for _ in 0..total_steps {
        if stop.load(Ordering::SeqCst) > 0 {
            return LoopEnd {
                error: None,
                interrupted: true,
            };
        }
        if let Err(e) = sim.step() {
            return LoopEnd {
                error: Some(failed(e)),
                interrupted: false,
            };
        }
        if let Some(r) = recorder.as_mut()
            && let Err(e) = r.record(sim)
        {
            return LoopEnd {
                error: Some(failed(anyhow::Error::new(e).context("recording the run"))),
                interrupted: false,
            };
        }
        progress(sim);
    }
    LoopEnd {
        error: None,
        interrupted: false,
    }
}

/// Runs the world.
pub fn run(args: &RunArgs) -> Result<(), CliError> {
    let loaded = LoadedWorld::load(&args.world, parse_overrides(&args.set)?, args.seed, args.duration)?;
    let world = &loaded.world;
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(&world.recording.output_dir).join(&world.settings.name));
    let mcap_path = (world.recording.mcap && !args.no_mcap).then(|| out_dir.join("run.mcap"));
    let rrd_path = (world.recording.rrd && !args.no_rrd).then(|| out_dir.join("run.rrd"));
    let rerun = rerun_output(args, rrd_path.as_deref());
    let recording = mcap_path.is_some() || rerun.is_some();
    writable_dir(&out_dir).map_err(bad_input)?;

    let mut sim = Simulation::with_mrl_input_log(world, recording).map_err(bad_input)?;
    let interrupts = Interrupts::install()?;
    let duration_s = world.settings.duration_s;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let bar = ProgressBar::new((duration_s * 10.0).round() as u64);
        bar.set_style(
            ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {msg}").map_err(failed)?,
        );
        bar
    };
    let started = Instant::now();
    let mut recorder = if recording {
        std::fs::create_dir_all(&out_dir)
            .map_err(|e| failed(anyhow::anyhow!("cannot create {}: {e}", out_dir.display())))?;
        Some(start_recorder(
            &mut sim,
            &loaded,
            mcap_path.clone(),
            rerun.clone(),
        )?)
    } else {
        None
    };
    let mut shown = 0u64;
    let end = step_loop(&mut sim, &mut recorder, interrupts.counter(), |sim| {
        let tenths = (sim.now_s() * 10.0) as u64;
        if tenths != shown {
            shown = tenths;
            bar.set_position(tenths);
            bar.set_message(format!("{:.1} / {:.1} s", sim.now_s(), duration_s));
        }
    });
    let (step_error, interrupted) = (end.error, end.interrupted);
    bar.finish_and_clear();
    let loop_s = started.elapsed().as_secs_f64();
    let reason = match (&step_error, interrupted) {
        (Some(_), _) => "run failed".to_string(),
        (None, true) => format!("run interrupted ({})", interrupts.first_name()),
        (None, false) => "run finished".to_string(),
    };
    let finished = recorder.take().map(|r| r.finish(&reason));
    let wall_s = started.elapsed().as_secs_f64();
    let finish_s = wall_s - loop_s;
    println!("world            {}", world.settings.name);
    println!("seed             {}", world.settings.seed);
    println!("simulated time   {:.3} s", sim.now_s());
    println!("wall time        {wall_s:.3} s");
    println!("real-time factor {:.1}x", sim.now_s() / wall_s.max(1e-9));
    println!("state hash       {:016x}", sim.state_hash());
    let (counts, finish_error) = match finished {
        Some(Ok(counts)) => (Some(counts), None),
        Some(Err(e)) => (
            None,
            Some(failed(anyhow::Error::new(e).context("finishing the recordings"))),
        ),
        None => (None, None),
    };
    if let Some(counts) = counts {
        let (mcap_bytes, rrd_bytes) = (file_size(&mcap_path), file_size(&rrd_path));
        let mut files = Vec::new();
        if let Some(p) = &mcap_path {
            files.push(format!("{} ({})", p.display(), megabytes(mcap_bytes)));
        }
        if let Some(p) = &rrd_path {
            files.push(format!("{} ({})", p.display(), megabytes(rrd_bytes)));
        }
        if let Some(RerunOutput::Connect(_) | RerunOutput::Spawn) = &rerun {
            files.push("a Rerun viewer".into());
        }
        println!(
            "recorded         {} MRL steps, {} camera ranges, {} scans, {} events to {} (finishing {finish_s:.3} s)",
            counts.mrl_steps,
            counts.camera_ranges,
            counts.laser_scans,
            counts.events,
            files.join(", ")
        );
        let report = RecordingReport {
            mcap: mcap_path.clone(),
            rrd: rrd_path.clone(),
            mcap_bytes,
            rrd_bytes,
            frames: counts,
            simulated_s: sim.now_s(),
            wall_s,
            finish_wall_s: finish_s,
            interrupted,
        };
        let path = out_dir.join("recording.json");
        let json = serde_json::to_string_pretty(&report).map_err(failed)?;
        std::fs::write(&path, json + "\n")
            .map_err(|e| failed(anyhow::anyhow!("cannot write {}: {e}", path.display())))?;
    }
    if let Some(e) = step_error {
        return Err(e);
    }
    let path = out_dir.join("summary.json");
    let json = match sim.summary(wall_s) {
        Some(mut summary) => {
            summary.overrides = loaded.override_args();
            println!();
            print!("{}", summary.table());
            serde_json::to_string_pretty(&summary)
        }
        None => {
            let mut summary = sim.plain_summary(wall_s);
            summary.overrides = loaded.override_args();
            serde_json::to_string_pretty(&summary)
        }
    }
    .map_err(failed)?;
    std::fs::create_dir_all(&out_dir)
        .map_err(|e| failed(anyhow::anyhow!("cannot create {}: {e}", out_dir.display())))?;
    std::fs::write(&path, json + "\n")
        .map_err(|e| failed(anyhow::anyhow!("cannot write {}: {e}", path.display())))?;
    println!("summary written to {}", path.display());
    if let Some(e) = finish_error {
        return Err(e);
    }
    if interrupted {
        return Err(failed(anyhow::anyhow!(
            "interrupted ({}) at t = {:.3} s of {duration_s:.3} s; the recordings and the summary of the part that ran were written",
            interrupts.first_name(),
            sim.now_s()
        )));
    }
    Ok(())
}
