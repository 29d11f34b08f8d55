//! The one error type of the figures: what failed, and for which file.

use std::path::PathBuf;

use thiserror::Error;

/// What can go wrong computing or drawing a figure.
#[derive(Debug, Error)]
pub enum FiguresError {
    /// plotters could not draw or encode a picture.
    #[error("cannot draw {path}: {reason}")]
    Draw {
        /// The PNG being drawn.
        path: PathBuf,
        /// plotters' message.
        reason: String,
    },
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The solvability math refused its input.
    #[error("solvability: {0}")]
    Solvability(#[from] localization::LocalizationError),
    /// A shipped world did not load.
    #[error("world: {0}")]
    World(#[from] worlds::WorldError),
    /// A simulation refused to build or step.
    #[error("simulation: {0}")]
    Sim(#[from] crate::SimError),
    /// A world does not run the MRL (no estimates to plot).
    #[error("world {0} does not run the MRL")]
    NoMrl(String),
    /// `--only` named no figure.
    #[error("unknown figure '{name}' (known: {known})")]
    UnknownFigure {
        /// The name given.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
}

/// A closure that turns a plotters error while drawing `path` into [`FiguresError::Draw`].
pub(crate) fn draw_error<E: std::fmt::Display>(path: &std::path::Path) -> impl Fn(E) -> FiguresError + '_ {
    move |e| FiguresError::Draw {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Writes `text` to `path`.
pub(crate) fn write_file(path: &std::path::Path, text: &str) -> Result<(), FiguresError> {
    std::fs::write(path, text).map_err(|source| FiguresError::Io {
        path: path.to_path_buf(),
        source,
    })
}
