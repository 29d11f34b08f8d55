//! `mrl figures`: the thesis' quantitative figures and tables regenerated from the code
//! (PNGs, the CSV behind each, and `FIGURES.md` with each beside the thesis' claim).

mod ch7;
mod corridor;
mod error;
mod figure;
mod maps;
mod noise;
mod plot;
mod runs;
mod stats;
mod style;
mod table_7_1;
mod trace;

pub use error::FiguresError;
pub use figure::{FIGURES, Figure, Section, Settings, select, write_index};
pub use style::register_font;
pub use table_7_1::{METHODS as TABLE_7_1_METHODS, RUNS as TABLE_7_1_RUNS, THESIS_MEAN_S};
