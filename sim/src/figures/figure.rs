//! What a figure is (a name, the thesis' number, a function that writes its files and
//! returns its FIGURES.md section), the list of all of them, and the index that joins the
//! sections.

use std::path::{Path, PathBuf};

use super::error::{FiguresError, write_file};

/// Where and how the figures are made.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The output folder (PNGs, CSVs, FIGURES.md).
    pub out_dir: PathBuf,
    /// Seeds per world of the statistics figure.
    pub seeds: u32,
}

impl Settings {
    /// `out_dir/file`.
    pub fn path(&self, file: &str) -> PathBuf {
        self.out_dir.join(file)
    }
}

/// One figure's part of FIGURES.md.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// `## ...` heading: the thesis' figure or table number and what it shows.
    pub heading: String,
    /// The markdown below the heading: the claim with its thesis line, the images, the
    /// numbers read off the data, the verdict.
    pub body: String,
}

/// One figure of `mrl figures`.
#[derive(Debug, Clone, Copy)]
pub struct Figure {
    /// Its `--only` name, also the stem of its files.
    pub name: &'static str,
    /// The thesis' numbers it reproduces, for `--help` and the progress bar.
    pub thesis: &'static str,
    /// Measures wall time, so it runs alone before the others.
    pub timed: bool,
    /// Computes the data, writes the PNGs and CSVs into `Settings::out_dir` and returns
    /// the section.
    pub make: fn(&Settings) -> Result<Section, FiguresError>,
}

/// All figures, in the order of the thesis (and of FIGURES.md).
pub const FIGURES: &[Figure] = &[
    Figure {
        name: "table_7_1",
        thesis: "Table 7.1",
        timed: true,
        make: super::table_7_1::make,
    },
    Figure {
        name: "fig_7_9_to_7_11",
        thesis: "Figs 7.9-7.11",
        timed: false,
        make: super::maps::make_methods,
    },
    Figure {
        name: "fig_7_15_7_16",
        thesis: "Figs 7.15-7.16",
        timed: false,
        make: super::maps::make_addition,
    },
    Figure {
        name: "fig_7_17_to_7_19",
        thesis: "Figs 7.17-7.19",
        timed: false,
        make: super::maps::make_threshold,
    },
    Figure {
        name: "fig_7_20_to_7_22",
        thesis: "Figs 7.20-7.22",
        timed: false,
        make: super::noise::make,
    },
    Figure {
        name: "sec_9_1_linear_five",
        thesis: "Sec. 9.1, Figs 9.2-9.5",
        timed: false,
        make: super::runs::make_linear_five,
    },
    Figure {
        name: "sec_9_2_circle_moving",
        thesis: "Sec. 9.2, Figs 9.8-9.10",
        timed: false,
        make: super::runs::make_circle_moving,
    },
    Figure {
        name: "sec_9_3_corridor_turn",
        thesis: "Sec. 9.3, Figs 9.11-9.17",
        timed: false,
        make: super::corridor::make,
    },
    Figure {
        name: "ch10_rt_circle",
        thesis: "Sec. 10.2, Figs 10.5-10.7",
        timed: false,
        make: super::runs::make_rt_circle,
    },
    Figure {
        name: "ch10_rt_square",
        thesis: "Sec. 10.3, Figs 10.9-10.11",
        timed: false,
        make: super::runs::make_rt_square,
    },
    Figure {
        name: "statistics",
        thesis: "claims over seeds",
        timed: false,
        make: super::stats::make,
    },
];

/// The figures named in `only` (all for none), in [`FIGURES`] order; errors on an unknown
/// name.
pub fn select(only: &[String]) -> Result<Vec<Figure>, FiguresError> {
    for name in only {
        if !FIGURES.iter().any(|f| f.name == name) {
            return Err(FiguresError::UnknownFigure {
                name: name.clone(),
                known: FIGURES.iter().map(|f| f.name).collect::<Vec<_>>().join(", "),
            });
        }
    }
    Ok(FIGURES
        .iter()
        .filter(|f| only.is_empty() || only.iter().any(|n| n == f.name))
        .copied()
        .collect())
}

/// Writes `out_dir/FIGURES.md` from `sections` (in order) and returns its path.
pub fn write_index(out_dir: &Path, sections: &[Section]) -> Result<PathBuf, FiguresError> {
    let mut s = String::from(
        "# The thesis' figures, regenerated\n\n\
         Written by `mrl figures` (every PNG and CSV in this folder, and this file). Each \
         section names the thesis figure or table, quotes its caption's claim with the line \
         of the thesis text (`/work/shared/thesis/000_86b98bb2f8559d12.txt`), shows the \
         figure, gives the numbers read off its CSV and a verdict: **reproduced**, \
         **differs** (same direction, other size or shape) or **contradicted**. The numbers \
         are computed from the data by the command, never typed. Two runs give the same \
         bytes except Table 7.1's timings, which are measured each time.\n\n",
    );
    for sec in sections {
        s.push_str(&format!("## {}\n\n{}\n", sec.heading, sec.body.trim_end()));
        s.push_str("\n\n");
    }
    let path = out_dir.join("FIGURES.md");
    write_file(&path, s.trim_end())?;
    Ok(path)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_select_refuses_unknown_names() {
        let mut names: Vec<_> = FIGURES.iter().map(|f| f.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), FIGURES.len());
        assert_eq!(select(&[]).unwrap().len(), FIGURES.len());
        assert_eq!(select(&["table_7_1".into()]).unwrap()[0].name, "table_7_1");
        let err = select(&["fig_99".into()]).unwrap_err().to_string();
        assert!(err.contains("fig_99") && err.contains("table_7_1"), "{err}");
    }
}
