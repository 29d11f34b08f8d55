//! The crate's one error type, [`WorldError`], and the [`Location`] in a world file it names.

use std::fmt;

/// A position in a world file: the file's name and a 1-based line and column (columns count
/// characters, not bytes). Displays as `worlds/bad.toml:12:5`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file name as given to [`crate::World::from_file`] or [`crate::World::from_str`].
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column (in characters).
    pub column: usize,
    /// When the value was set by an [`crate::Override`] rather than written in the file: the
    /// override's origin (`--set KEY=VALUE`, or the place in a sweep file), printed instead of
    /// `file:line:column` (which then hold the position in the file text followed by the
    /// overrides' values).
    pub origin: Option<String>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.origin {
            Some(origin) => f.write_str(origin),
            None => write!(f, "{}:{}:{}", self.file, self.line, self.column),
        }
    }
}

/// Everything that can be wrong with a world file.
///
/// Every variant but [`WorldError::Io`], [`WorldError::TooLarge`], [`WorldError::NothingToRead`]
/// and [`WorldError::Encoding`]
/// (which name the file, or its line and column) displays as ONE line
/// `FILE:LINE:COLUMN: FIELD.PATH: MESSAGE`, e.g.
/// `worlds/bad.toml:12:5: robot[2].geometry.wheel_radius_m: must be positive, got -0.02`.
/// The field path style is described in [`crate::FieldPath`].
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The file could not be read. (The operating-system error is in the message, and not a
    /// `source`, so that a chain printed whole shows it once.)
    #[error("{file}: cannot read: {reason}")]
    Io {
        /// The path that was read.
        file: String,
        /// The operating-system error.
        reason: std::io::Error,
    },
    /// The file is larger than [`crate::MAX_FILE_BYTES`] (or endless, like `/dev/zero`).
    #[error(
        "{file}: not read: larger than {limit_bytes} bytes (1 MiB), the most a world or sweep file may have"
    )]
    TooLarge {
        /// The path that was read.
        file: String,
        /// The limit, bytes.
        limit_bytes: u64,
    },
    /// A FIFO or pipe that gave no bytes: nothing was writing to it when it was opened, or its
    /// writer sent nothing for 10 s.
    #[error("{file}: not read: {what}")]
    NothingToRead {
        /// The path that was read.
        file: String,
        /// What happened, in words.
        what: String,
    },
    /// The file is not UTF-8 text.
    #[error(
        "{at}: byte 0x{byte:02x} at offset {byte_offset} of the file is not UTF-8 (world files are UTF-8 text)"
    )]
    Encoding {
        /// Where the first invalid byte is (line, and the column it would have).
        at: Location,
        /// Its offset in the file, bytes from 0.
        byte_offset: usize,
        /// The byte.
        byte: u8,
    },
    /// An override that is not `KEY=VALUE`, whose key is not a field path, whose value is not
    /// TOML, or that names an element or a table the world does not have.
    #[error("{origin}: {message}")]
    Override {
        /// `--set KEY=VALUE`, or where the sweep file gives the value.
        origin: String,
        /// What is wrong.
        message: String,
    },
    /// The text is not valid TOML (also: a key defined twice).
    #[error("{at}: {field}: TOML syntax error: {message}")]
    Syntax {
        /// Where the parser stopped.
        at: Location,
        /// The key being parsed there (best effort; `(top level)` when there is none).
        field: String,
        /// The parser's description.
        message: String,
    },
    /// A key that the format does not know (typo, or a field of another section).
    #[error("{at}: {field}: {message}")]
    UnknownField {
        /// The unknown key.
        at: Location,
        /// Path of the unknown key.
        field: String,
        /// Which keys are allowed there.
        message: String,
    },
    /// A required key is absent.
    #[error("{at}: {field}: {message}")]
    MissingField {
        /// The table that lacks the key.
        at: Location,
        /// Path of that table.
        field: String,
        /// Which key is missing.
        message: String,
    },
    /// A value of the wrong TOML type, array length or enum variant (`"lin"` for `"line"`).
    #[error("{at}: {field}: {message}")]
    WrongType {
        /// The value.
        at: Location,
        /// Path of the value.
        field: String,
        /// What was found and what was expected.
        message: String,
    },
    /// A value of the right type outside its valid range (negative mass, `mu` above 2, ...).
    #[error("{at}: {field}: {message}")]
    OutOfRange {
        /// The value.
        at: Location,
        /// Path of the value.
        field: String,
        /// The valid range and the value found.
        message: String,
    },
    /// Values that are valid alone but not together (triangle inequality, two robots on one
    /// spot, duplicate robot ids, localisation with fewer than three robots, ...).
    #[error("{at}: {field}: {message}")]
    Inconsistent {
        /// The value that is reported (the later or the more specific of the two).
        at: Location,
        /// Path of that value.
        field: String,
        /// What contradicts what.
        message: String,
    },
}

impl WorldError {
    /// Where in the file the error is, if it is about the file's content.
    pub fn location(&self) -> Option<&Location> {
        match self {
            Self::Io { .. } | Self::TooLarge { .. } | Self::NothingToRead { .. } | Self::Override { .. } => {
                None
            }
            Self::Encoding { at, .. } => Some(at),
            Self::Syntax { at, .. }
            | Self::UnknownField { at, .. }
            | Self::MissingField { at, .. }
            | Self::WrongType { at, .. }
            | Self::OutOfRange { at, .. }
            | Self::Inconsistent { at, .. } => Some(at),
        }
    }

    /// The field path the error is about (see [`crate::FieldPath`]), if it is about the content.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Io { .. }
            | Self::TooLarge { .. }
            | Self::NothingToRead { .. }
            | Self::Override { .. }
            | Self::Encoding { .. } => None,
            Self::Syntax { field, .. }
            | Self::UnknownField { field, .. }
            | Self::MissingField { field, .. }
            | Self::WrongType { field, .. }
            | Self::OutOfRange { field, .. }
            | Self::Inconsistent { field, .. } => Some(field),
        }
    }
}
