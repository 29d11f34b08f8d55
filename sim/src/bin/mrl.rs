//! The `mrl` command line: run worlds, check world files, draw solvability maps.
//!
//! Every failure is one message on stderr and a non-zero exit code (2 for usage
//! and bad input, 1 for failures while running); never a panic or a backtrace.

use clap::Parser;
use sim::cli::{Cli, CliError};

#[global_allocator]
static GLOBAL: sim::Allocator = sim::ALLOCATOR;

fn main() {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(err) => {
            // clap prints help/version to stdout (exit 0) and usage errors to stderr (exit 2).
            let _ = err.print();
            std::process::exit(err.exit_code());
        }
    };
    if let Err(err) = sim::cli::dispatch(cli) {
        eprintln!("mrl: {err:#}");
        std::process::exit(match err {
            CliError::BadInput(_) => 2,
            CliError::Failed(_) => 1,
        });
    }
}
