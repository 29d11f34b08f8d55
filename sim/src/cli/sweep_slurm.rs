//! `mrl sweep SWEEP.toml --slurm`: the sweep as a Slurm job array of shards plus a collect job
//! that runs after them, submitted with `sbatch`.

use std::path::Path;
use std::time::Duration;

use worlds::Sweep;

use super::sweep::{SweepArgs, absolute};
use super::{CliError, bad_input, failed};
use crate::sweep::slurm::{SlurmJob, submit, wait_for};

/// Default shards: one per 10 runs, at most 1000 (a common `MaxArraySize` is 1001).
fn default_shards(runs: usize) -> usize {
    runs.div_ceil(10).clamp(1, 1000)
}

/// Writes `DIR/slurm/*.sbatch`, submits them, prints the job ids and, with `--wait`, waits for
/// the collect job and returns its status.
pub(super) fn submit_sweep(
    args: &SweepArgs,
    sweep: &Sweep,
    sweep_file: &Path,
    out_dir: &Path,
) -> Result<(), CliError> {
    let shards = args.shards.unwrap_or_else(|| default_shards(sweep.runs()));
    if shards == 0 {
        return Err(bad_input(anyhow::anyhow!("--shards must be at least 1")));
    }
    let shards = shards.min(sweep.runs());
    let mrl = std::env::current_exe()
        .map_err(|e| failed(anyhow::anyhow!("cannot find the mrl executable: {e}")))?;
    let sweep_abs = absolute(sweep_file).map_err(bad_input)?;
    let dir_abs = absolute(out_dir).map_err(bad_input)?;
    let text = |p: &Path| p.display().to_string();
    let mut shard_argv = vec![
        text(&mrl),
        "sweep".to_owned(),
        text(&sweep_abs),
        "--out".to_owned(),
        text(&dir_abs),
        "--resume".to_owned(),
        "--quiet".to_owned(),
    ];
    if args.record {
        shard_argv.push("--record".to_owned());
    }
    if let Some(jobs) = args.jobs {
        shard_argv.push("--jobs".to_owned());
        shard_argv.push(jobs.to_string());
    }
    let job = SlurmJob {
        out_dir: dir_abs.clone(),
        shards,
        sbatch_args: args.sbatch_args.clone(),
        shard_argv,
        collect_argv: vec![
            text(&mrl),
            "sweep".to_owned(),
            "collect".to_owned(),
            text(&dir_abs),
        ],
        name: format!("mrl-{}", sweep.name),
    };
    let submitted = submit(&job).map_err(failed)?;
    println!(
        "submitted sweep {} ({} runs) to Slurm: array job {} ({shards} tasks), collect job {}",
        sweep.name,
        sweep.runs(),
        submitted.array_job_id,
        submitted.collect_job_id
    );
    println!(
        "scripts in {}; results will be in {}",
        dir_abs.join("slurm").display(),
        dir_abs.display()
    );
    if !args.wait {
        return Ok(());
    }
    let end = wait_for(&submitted.collect_job_id, Duration::from_millis(500), None).map_err(failed)?;
    if end.succeeded() {
        println!(
            "collect job {} finished; results in {}",
            submitted.collect_job_id,
            dir_abs.display()
        );
        Ok(())
    } else {
        Err(failed(anyhow::anyhow!(
            "collect job {} ended {} (exit code {}); see {} and {}",
            submitted.collect_job_id,
            end.state,
            end.exit_status(),
            dir_abs.join("slurm").display(),
            dir_abs.join("report.md").display()
        )))
    }
}
