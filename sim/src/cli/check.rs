//! `mrl check WORLD...`: validates world files.

use std::path::PathBuf;

use super::{CliError, bad_input};

/// Arguments of `mrl check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// World files to validate.
    #[arg(required = true)]
    pub worlds: Vec<PathBuf>,
}

/// Validates every world; prints `FILE: ok (...)` for each good one on stdout and one line per
/// bad one on stderr (`mrl: FILE:LINE:COLUMN: field: message`, the last one through the
/// caller's error path), so one call reports every broken file. Exit code 2 if any is bad.
pub fn run(args: &CheckArgs) -> Result<(), CliError> {
    let mut errors = Vec::new();
    for path in &args.worlds {
        match worlds::World::from_file(path) {
            Ok(world) => {
                let n = world.robots.len();
                println!(
                    "{}: ok ({n} robot{}, {:.0} s, step {} ms)",
                    path.display(),
                    if n == 1 { "" } else { "s" },
                    world.settings.duration_s,
                    world.settings.physics_step_s * 1e3
                );
            }
            Err(e) => errors.push(e),
        }
    }
    match errors.pop() {
        None => Ok(()),
        Some(last) => {
            for e in &errors {
                eprintln!("mrl: {e}");
            }
            Err(bad_input(last))
        }
    }
}
