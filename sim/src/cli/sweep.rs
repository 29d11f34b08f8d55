//! `mrl sweep SWEEP.toml`: runs a sweep here (all cores, or one shard), or submits it to Slurm
//! as a job array; `mrl sweep collect DIR` merges its run files into the results.

use std::path::{Path, PathBuf};

use anyhow::Context;

use super::{CliError, bad_input, failed};
use crate::sweep::collect::collect;
use crate::sweep::local::{LocalOptions, check_plan, default_jobs, run_local};
use crate::sweep::plan::{load_sweep, sweep_plan};

/// Arguments of `mrl sweep`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    /// `collect DIR`: merge a sweep's run files into results.parquet, CSVs, report and plots.
    #[command(subcommand)]
    pub action: Option<SweepAction>,
    /// The sweep file.
    #[arg(required = true)]
    pub sweep: Option<PathBuf>,
    /// Output folder (default `recordings/out/sweeps/<name>/`). With `--slurm` it must be on
    /// storage that every node shares.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Runs at once (default: `SLURM_CPUS_PER_TASK` in a Slurm job, else this machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Only the runs whose index is I modulo N (0-based), e.g. `--shard $SLURM_ARRAY_TASK_ID/8`.
    #[arg(long, value_name = "I/N", conflicts_with = "slurm")]
    pub shard: Option<String>,
    /// Skip the runs already recorded in DIR/runs/ (a torn last record is redone).
    #[arg(long)]
    pub resume: bool,
    /// Also record each run's MCAP and .rrd under `DIR/runs/<run>/`.
    #[arg(long)]
    pub record: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Submit the sweep to Slurm: a job array of `--shards` tasks and a collect job after it.
    #[arg(long)]
    pub slurm: bool,
    /// Array tasks of the Slurm job (default 1 per 10 runs, at most 1000).
    #[arg(long, requires = "slurm")]
    pub shards: Option<usize>,
    /// An argument for both `sbatch` calls (repeatable), e.g. `--sbatch-arg=--partition=cpu`.
    #[arg(
        long = "sbatch-arg",
        value_name = "ARG",
        requires = "slurm",
        allow_hyphen_values = true
    )]
    pub sbatch_args: Vec<String>,
    /// Wait for the collect job and exit with its status.
    #[arg(long, requires = "slurm")]
    pub wait: bool,
}

/// The subcommands of `mrl sweep`.
#[derive(Debug, clap::Subcommand)]
pub enum SweepAction {
    /// Merges DIR/runs/*.jsonl into DIR/results.parquet, results.csv, timings.csv,
    /// aggregate.csv, report.md and plots/; exit code 1 if a run or a claim failed.
    Collect {
        /// The sweep's output folder.
        dir: PathBuf,
    },
}

/// Runs `mrl sweep`.
pub fn run(args: &SweepArgs) -> Result<(), CliError> {
    if let Some(SweepAction::Collect { dir }) = &args.action {
        return run_collect(dir);
    }
    let Some(sweep_file) = &args.sweep else {
        return Err(bad_input(anyhow::anyhow!(
            "mrl sweep needs a sweep file or `collect DIR`"
        )));
    };
    let sweep = load_sweep(sweep_file).map_err(bad_input)?;
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("recordings/out/sweeps").join(&sweep.name));
    let shard = match &args.shard {
        None => (0, 1),
        Some(text) => parse_shard(text).map_err(bad_input)?,
    };
    let jobs = args.jobs.unwrap_or_else(default_jobs);
    if jobs == 0 {
        return Err(bad_input(anyhow::anyhow!("--jobs must be at least 1")));
    }
    let plan = sweep_plan(&sweep, sweep_file);
    let plan_json = serde_json::to_string_pretty(&plan).map_err(failed)? + "\n";
    check_plan(&out_dir, &plan_json).map_err(bad_input)?;
    if args.slurm {
        return super::sweep_slurm::submit_sweep(args, &sweep, sweep_file, &out_dir);
    }

    let interrupts = super::run::Interrupts::install()?;
    let options = LocalOptions {
        out_dir: out_dir.clone(),
        jobs,
        shard,
        resume: args.resume,
        record: args.record,
        progress: !args.quiet,
    };
    let outcome = run_local(&sweep, &options, interrupts.counter()).map_err(failed)?;
    let shard_text = if shard.1 > 1 {
        format!(" (shard {}/{})", shard.0, shard.1)
    } else {
        String::new()
    };
    println!(
        "sweep {}{shard_text}: {} runs, {} run now ({} failed), {} already recorded",
        sweep.name, outcome.runs, outcome.finished, outcome.failed, outcome.skipped
    );
    if outcome.interrupted {
        return Err(failed(anyhow::anyhow!(
            "interrupted; {} of {} runs recorded in {}; `--resume` runs the rest",
            outcome.finished + outcome.skipped,
            outcome.runs,
            out_dir.display()
        )));
    }
    if shard.1 > 1 {
        if outcome.failed > 0 {
            return Err(failed(anyhow::anyhow!(
                "{} run(s) of this shard failed (see {}); `mrl sweep collect {}` reports them",
                outcome.failed,
                out_dir.join("runs").display(),
                out_dir.display()
            )));
        }
        return Ok(());
    }
    run_collect(&out_dir)
}

/// `mrl sweep collect DIR`.
fn run_collect(dir: &Path) -> Result<(), CliError> {
    let outcome = collect(dir)
        .map_err(|e| failed(anyhow::Error::new(e).context(format!("collecting {}", dir.display()))))?;
    println!("{}", outcome.one_line());
    println!("results in {}", dir.display());
    if outcome.all_passed() {
        Ok(())
    } else {
        Err(failed(anyhow::anyhow!(
            "{}; see {}",
            outcome.problems(),
            dir.join("report.md").display()
        )))
    }
}

/// `I/N` with `I < N`.
fn parse_shard(text: &str) -> anyhow::Result<(usize, usize)> {
    let parse = || -> Option<(usize, usize)> {
        let (i, n) = text.split_once('/')?;
        Some((i.trim().parse().ok()?, n.trim().parse().ok()?))
    };
    match parse() {
        Some((i, n)) if n > 0 && i < n => Ok((i, n)),
        _ => anyhow::bail!("--shard {text}: expected I/N with 0 <= I < N, e.g. --shard 0/4"),
    }
}

/// Makes `path` absolute against the working directory.
pub(crate) fn absolute(path: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(path).with_context(|| format!("cannot resolve {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_are_i_of_n() {
        assert_eq!(parse_shard("2/3").ok(), Some((2, 3)));
        assert!(parse_shard("3/3").is_err());
        assert!(parse_shard("0/0").is_err());
        assert!(parse_shard("1").is_err());
    }
}
