//! Reading a world or sweep file as text: at most [`MAX_FILE_BYTES`] (so a device or a huge
//! file fails at once instead of filling memory), never waiting forever on a FIFO, and UTF-8
//! checked with the line, column and byte of the first invalid byte.

use std::fs::OpenOptions;
use std::io::{ErrorKind, Read};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;
use std::time::{Duration, Instant};

use crate::error::{Location, WorldError};

/// The largest world or sweep file read, bytes (1 MiB; the shipped worlds are under 10 KiB).
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// How long a pipe or FIFO whose writer is connected may stay silent before the read gives up \[s\].
pub const PIPE_WAIT_S: f64 = 10.0;

/// Reads the file at `path` as UTF-8 text; errors name the file as `path` displays.
///
/// The file is opened non-blocking, so a FIFO with no writer does not block the open: it reads as
/// empty and is refused with [`WorldError::NothingToRead`], as is a pipe whose writer stays silent
/// for `PIPE_WAIT_S` (10 s). Pipes with a writer (`mrl check <(sed ... w.toml)`) read as usual.
pub fn read_file(path: &Path) -> Result<String, WorldError> {
    let file = path.display().to_string();
    let io = |source: std::io::Error| WorldError::Io {
        file: file.clone(),
        reason: source,
    };
    let mut f = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(io)?;
    let is_pipe = f.metadata().map_err(io)?.file_type().is_fifo();
    let mut bytes = Vec::new();
    let mut buf = vec![0u8; 64 * 1024];
    let wait = Duration::from_secs_f64(PIPE_WAIT_S);
    let mut last_data = Instant::now();
    while bytes.len() as u64 <= MAX_FILE_BYTES {
        match f.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => {
                bytes.extend_from_slice(&buf[..n]);
                last_data = Instant::now();
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                if last_data.elapsed() > wait {
                    return Err(WorldError::NothingToRead {
                        file,
                        what: format!("its writer sent nothing for {PIPE_WAIT_S} s"),
                    });
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            Err(e) => return Err(io(e)),
        }
    }
    if is_pipe && bytes.is_empty() {
        return Err(WorldError::NothingToRead {
            file,
            what: "a FIFO with no writer (nothing was writing to it when it was opened)".into(),
        });
    }
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(WorldError::TooLarge {
            file,
            limit_bytes: MAX_FILE_BYTES,
        });
    }
    text_from_bytes(bytes, &file)
}

/// `bytes` as UTF-8 text, or [`WorldError::Encoding`] at the first invalid byte.
pub(crate) fn text_from_bytes(bytes: Vec<u8>, file: &str) -> Result<String, WorldError> {
    String::from_utf8(bytes).map_err(|e| {
        let bytes = e.as_bytes();
        let offset = e.utf8_error().valid_up_to();
        let before = &bytes[..offset];
        let line_start = before.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        // The prefix is valid UTF-8, so the column counts its characters.
        let column = String::from_utf8_lossy(&before[line_start..]).chars().count() + 1;
        WorldError::Encoding {
            at: Location {
                file: file.to_string(),
                line: before.iter().filter(|&&b| b == b'\n').count() + 1,
                column,
                origin: None,
            },
            byte_offset: offset,
            byte: bytes[offset],
        }
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn invalid_utf8_names_its_line_column_and_byte() {
        let text = b"[world]\nname = \"a\xffb\"\n".to_vec();
        let e = text_from_bytes(text, "w.toml").unwrap_err();
        assert_eq!(
            e.to_string(),
            "w.toml:2:10: byte 0xff at offset 17 of the file is not UTF-8 (world files are UTF-8 text)"
        );
    }

    #[test]
    fn a_file_over_the_cap_is_refused_without_reading_it_all() {
        let e = read_file(Path::new("/dev/zero")).unwrap_err();
        assert!(matches!(e, WorldError::TooLarge { .. }), "{e}");
        assert_eq!(
            e.to_string(),
            "/dev/zero: not read: larger than 1048576 bytes (1 MiB), the most a world or sweep file may have"
        );
    }
}
