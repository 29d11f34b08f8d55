//! `mrl check FILE...`: validates world files and sweep files.

use std::path::PathBuf;

use super::{CliError, bad_input};

/// Arguments of `mrl check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// World or sweep files to validate; a directory stands for every `*.toml` in it but
    /// `Cargo.toml`.
    #[arg(required = true)]
    pub worlds: Vec<PathBuf>,
    /// Overrides one key of every world checked (repeatable; see `mrl run --set`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// Validates every world; prints `FILE: ok (...)` for each good one on stdout and one line per
/// bad one on stderr (`mrl: FILE:LINE:COLUMN: field: message`, the last one through the
/// caller's error path), so one call reports every broken file. Exit code 2 if any is bad.
pub fn run(args: &CheckArgs) -> Result<(), CliError> {
    let mut files = Vec::new();
    for path in &args.worlds {
        if path.is_dir() {
            let entries = std::fs::read_dir(path)
                .map_err(|e| bad_input(anyhow::anyhow!("cannot read {}: {e}", path.display())))?;
            let mut in_dir: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.is_file()
                        && p.extension().is_some_and(|x| x == "toml")
                        && p.file_name().is_some_and(|n| n != "Cargo.toml")
                })
                .collect();
            in_dir.sort();
            if in_dir.is_empty() {
                return Err(bad_input(anyhow::anyhow!(
                    "{}: no world files (*.toml) in it",
                    path.display()
                )));
            }
            files.extend(in_dir);
        } else {
            files.push(path.clone());
        }
    }
    let overrides = super::run::parse_overrides(&args.set)?;
    let mut errors: Vec<anyhow::Error> = Vec::new();
    for path in &files {
        let text = match worlds::read_file(path) {
            Ok(text) => text,
            Err(e) => {
                errors.push(e.into());
                continue;
            }
        };
        if worlds::Sweep::is_sweep_text(&text) {
            match crate::sweep::plan::load_sweep(path) {
                Ok(sweep) => println!(
                    "{}: ok (sweep of {} run{}: {} grid point{} x {} seed{}, {} claim{}, {} comparison{})",
                    path.display(),
                    sweep.runs(),
                    plural(sweep.runs()),
                    sweep.points(),
                    plural(sweep.points()),
                    sweep.seeds.len(),
                    plural(sweep.seeds.len()),
                    sweep.claims.len(),
                    plural(sweep.claims.len()),
                    sweep.compares.len(),
                    plural(sweep.compares.len()),
                ),
                Err(e) => errors.push(e),
            }
            continue;
        }
        match worlds::World::from_str_with(&text, &path.display().to_string(), &overrides) {
            Ok(world) => {
                let n = world.robots.len();
                println!(
                    "{}: ok ({n} robot{}, {:.0} s, step {} ms)",
                    path.display(),
                    plural(n),
                    world.settings.duration_s,
                    world.settings.physics_step_s * 1e3
                );
            }
            Err(e) => errors.push(e.into()),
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

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}
