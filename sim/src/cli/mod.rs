//! Subcommands of the `mrl` binary; each lives in its own module.

pub mod calibrate;
pub mod check;
pub mod figures;
mod recording;
pub mod replay;
pub mod report;
pub mod run;
pub mod solvability;
pub mod sweep;
mod sweep_slurm;

use clap::{Parser, Subcommand};

/// Errors of a subcommand, split by the exit code they map to.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad input (file, flag value, world): exit code 2.
    #[error("{0:#}")]
    BadInput(anyhow::Error),
    /// The command was valid but failed while running: exit code 1.
    #[error("{0:#}")]
    Failed(anyhow::Error),
}

/// Shorthand to turn any error into [`CliError::BadInput`].
pub fn bad_input(err: impl Into<anyhow::Error>) -> CliError {
    CliError::BadInput(err.into())
}

/// Shorthand to turn any error into [`CliError::Failed`].
pub fn failed(err: impl Into<anyhow::Error>) -> CliError {
    CliError::Failed(err.into())
}

/// Checks, before any work, that a file can be written at `path` (its folder exists and is
/// writable), so that an output path fails with one line and not after the computation. A file
/// that did not exist is not left behind.
pub(crate) fn writable_file(path: &std::path::Path) -> anyhow::Result<()> {
    let existed = path.exists();
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    if !existed {
        let _ = std::fs::remove_file(path);
    }
    Ok(())
}

/// Multi-robot UAV localisation co-simulation.
#[derive(Debug, Parser)]
#[command(name = "mrl", version, about)]
pub struct Cli {
    /// The subcommand to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Runs a world headless, prints a summary and records the run (MCAP and Rerun).
    Run(run::RunArgs),
    /// The metrics table of a run from its MCAP recording alone.
    Report(report::ReportArgs),
    /// Re-runs the MRL estimators offline on a recording's measurements (no physics).
    Replay(replay::ReplayArgs),
    /// Validates world files: one line per file, exit code 2 if any is bad.
    Check(check::CheckArgs),
    /// UMB calibration of a robot in simulation (Sec. 4.1).
    Calibrate(calibrate::CalibrateArgs),
    /// Solvability maps of trilateration (thesis Ch. 7) as CSV and PNG.
    Solvability(solvability::SolvabilityArgs),
    /// The thesis' figures and tables (PNG, CSV and FIGURES.md) from the code as it stands.
    Figures(figures::FiguresArgs),
    /// Runs a sweep (a grid of world keys x seeds) here or on Slurm; `sweep collect DIR`
    /// merges its results.
    Sweep(sweep::SweepArgs),
}

/// Runs the parsed command line.
pub fn dispatch(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Run(args) => run::run(&args),
        Command::Report(args) => report::run(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Check(args) => check::run(&args),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Solvability(args) => solvability::run(&args),
        Command::Figures(args) => figures::run(&args),
        Command::Sweep(args) => sweep::run(&args),
    }
}
