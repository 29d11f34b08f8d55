//! `mrl figures [--out DIR] [--only NAME]... [--seeds N]`: writes the thesis' figures and
//! tables as PNG and CSV with `DIR/FIGURES.md` ([`crate::figures`]), with a progress bar.
//!
//! The timed figure (Table 7.1) runs first and alone, so that the others do not share its
//! cores; the rest run in parallel (rayon), each on its own files.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context as _;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use super::{CliError, bad_input, failed};
use crate::figures::{Section, Settings, select, write_index};

/// Arguments of `mrl figures`.
#[derive(Debug, Clone, clap::Args)]
pub struct FiguresArgs {
    /// Output folder.
    #[arg(long, default_value = "recordings/out/figures")]
    pub out: PathBuf,
    /// Only this figure (repeatable): table_7_1, fig_7_9_to_7_11, fig_7_15_7_16,
    /// fig_7_17_to_7_19, fig_7_20_to_7_22, ...
    #[arg(long, value_name = "NAME")]
    pub only: Vec<String>,
    /// Seeds per world of the statistics figure (the first of each claims sweep's held-out
    /// seeds); 3 keeps the whole command within a few minutes on two cores.
    #[arg(long, default_value_t = 3)]
    pub seeds: u32,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `mrl figures`.
pub fn run(args: &FiguresArgs) -> Result<(), CliError> {
    let figures = select(&args.only).map_err(bad_input)?;
    if args.seeds == 0 {
        return Err(bad_input(anyhow::anyhow!("--seeds must be at least 1")));
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))
        .map_err(failed)?;
    let settings = Settings {
        out_dir: args.out.clone(),
        seeds: args.seeds,
    };
    let started = Instant::now();
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(figures.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")
            .map_err(|e| failed(anyhow::anyhow!(e)))?
            .progress_chars("=> "),
    );
    let make = |f: &crate::figures::Figure| {
        bar.set_message(f.thesis);
        let section = (f.make)(&settings).with_context(|| format!("figure {}", f.name));
        bar.inc(1);
        section
    };
    let mut sections: Vec<(usize, Section)> = Vec::new();
    for (i, f) in figures.iter().enumerate().filter(|(_, f)| f.timed) {
        sections.push((i, make(f).map_err(failed)?));
    }
    let rest: Vec<(usize, Section)> = figures
        .par_iter()
        .enumerate()
        .filter(|(_, f)| !f.timed)
        .map(|(i, f)| make(f).map(|s| (i, s)))
        .collect::<anyhow::Result<_>>()
        .map_err(failed)?;
    sections.extend(rest);
    sections.sort_by_key(|(i, _)| *i);
    bar.finish_and_clear();
    let sections: Vec<Section> = sections.into_iter().map(|(_, s)| s).collect();
    let index = write_index(&args.out, &sections).map_err(failed)?;
    println!(
        "{} figure(s) in {:.1} s: {}",
        sections.len(),
        started.elapsed().as_secs_f64(),
        index.display()
    );
    Ok(())
}
