//! The crate's one error type, [`RecordingError`].

use std::path::PathBuf;

/// Everything that can go wrong writing or reading a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// Creating, writing, reading or flushing a file failed.
    #[error("I/O error on {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },

    /// The file does not start with the MCAP magic bytes.
    #[error("{path} is not an MCAP file (its first bytes are not the MCAP magic)")]
    NotMcap {
        /// The file.
        path: PathBuf,
    },

    /// The file starts like an MCAP but its end (footer, summary, end magic) is missing or
    /// broken: the writer was interrupted or the file was cut.
    #[error("{path} is a truncated or damaged MCAP file: {reason}")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// What the MCAP reader reported.
        reason: String,
    },

    /// A CRC of the file does not match its bytes, or its record framing is broken: the file
    /// was damaged after it was written. [`crate::McapReader::salvage_only`] reads the rest.
    #[error("{path}: damaged {damage}")]
    Damaged {
        /// The file.
        path: PathBuf,
        /// The first damaged part, in file order, and what did not match.
        damage: crate::mcap_integrity::Damage,
    },

    /// A well-formed MCAP that this crate did not write (no `/mrl/header` channel with the
    /// `mrl.RunHeader` schema, or another library in its header record).
    #[error("{path} is an MCAP file but not an mrl recording: {reason}")]
    ForeignMcap {
        /// The file.
        path: PathBuf,
        /// Why it was not recognised.
        reason: String,
    },

    /// An mrl recording of a format version this reader does not know.
    #[error("{path} is an mrl recording of format version {found}, this reader reads version {expected}")]
    UnsupportedVersion {
        /// The file.
        path: PathBuf,
        /// The version in the file.
        found: u32,
        /// The version this crate writes and reads.
        expected: u32,
    },

    /// A message of a known channel could not be decoded with its schema.
    #[error("message {index} on channel {topic} (t = {log_time_ns} ns) does not decode: {reason}")]
    Decode {
        /// The channel.
        topic: String,
        /// Zero-based index of the message within its channel.
        index: usize,
        /// The message's log time, ns.
        log_time_ns: u64,
        /// What the decoder reported.
        reason: String,
    },

    /// The MCAP library refused an operation while writing.
    #[error("MCAP writer error: {0}")]
    Mcap(#[from] mcap::McapError),

    /// Encoding a message failed (protobuf or JSON).
    #[error("encoding a {what} message failed: {reason}")]
    Encode {
        /// The message type.
        what: &'static str,
        /// What the encoder reported.
        reason: String,
    },

    /// The Rerun SDK refused to create the stream or to log.
    #[error("Rerun error: {0}")]
    Rerun(String),

    /// A frame carries a NaN or infinite value where a finite one is required.
    #[error("{frame} at t = {t_ns} ns: field {field} is not finite ({value})")]
    NonFinite {
        /// The frame type.
        frame: &'static str,
        /// The frame's time, ns.
        t_ns: i64,
        /// The field.
        field: String,
        /// The offending value.
        value: f64,
    },

    /// A frame is inconsistent with itself or with the run header.
    #[error("{frame} at t = {t_ns} ns is invalid: {reason}")]
    InvalidFrame {
        /// The frame type.
        frame: &'static str,
        /// The frame's time, ns.
        t_ns: i64,
        /// What is wrong.
        reason: String,
    },

    /// The run header is invalid (duplicate robot ids, unknown active estimator, settings
    /// that are not JSON, ...).
    #[error("invalid run header: {reason}")]
    InvalidHeader {
        /// What is wrong.
        reason: String,
    },

    /// Times are simulated nanoseconds since the start of the run and must not be negative.
    #[error("{frame} has a negative time t = {t_ns} ns (times count from the start of the run)")]
    NegativeTime {
        /// The frame type.
        frame: &'static str,
        /// The offending time.
        t_ns: i64,
    },

    /// A write after [`crate::FrameSink::finish`].
    #[error("the recording was already finished")]
    Finished,
}

impl RecordingError {
    /// Wraps an I/O error with the file it happened on.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
