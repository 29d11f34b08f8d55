//! CSV fields as the collect writes them: RFC 4180 quoting, floats in Rust's shortest
//! round-trip `{}` form, nulls empty.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

use super::error::CollectError;

/// A CSV file written line by line: its header at creation, then lines built in a reused buffer
/// ([`Self::line`], ended by [`Self::end_line`]); I/O errors name the file.
pub struct CsvFile {
    path: PathBuf,
    out: BufWriter<File>,
    line: String,
}

impl CsvFile {
    /// Creates the file at `path` and writes the header of `names`.
    pub fn create<'a>(path: &Path, names: impl IntoIterator<Item = &'a str>) -> Result<Self, CollectError> {
        let mut out = BufWriter::new(File::create(path).map_err(CollectError::io(path))?);
        let mut line = String::new();
        push_header(&mut line, names);
        out.write_all(line.as_bytes()).map_err(CollectError::io(path))?;
        Ok(Self {
            path: path.to_path_buf(),
            out,
            line,
        })
    }

    /// The next line's buffer, emptied.
    pub fn line(&mut self) -> &mut String {
        self.line.clear();
        &mut self.line
    }

    /// Ends the line built in [`Self::line`] and writes it.
    pub fn end_line(&mut self) -> Result<(), CollectError> {
        self.line.push('\n');
        self.out
            .write_all(self.line.as_bytes())
            .map_err(CollectError::io(&self.path))
    }

    /// Flushes the file.
    pub fn finish(mut self) -> Result<(), CollectError> {
        self.out.flush().map_err(CollectError::io(&self.path))
    }
}

/// Appends `s` as one field, quoted (with inner quotes doubled) when it holds a comma, a
/// quote, a carriage return or a line feed.
pub fn push_str(line: &mut String, s: &str) {
    if s.contains([',', '"', '\r', '\n']) {
        line.push('"');
        for c in s.chars() {
            if c == '"' {
                line.push('"');
            }
            line.push(c);
        }
        line.push('"');
    } else {
        line.push_str(s);
    }
}

/// Appends a float in Rust's shortest round-trip form (`0.1`, `3`, `1e-7` is `0.0000001`).
pub fn push_f64(line: &mut String, x: f64) {
    let _ = write!(line, "{x}");
}

/// Appends an integer.
pub fn push_i64(line: &mut String, i: i64) {
    let _ = write!(line, "{i}");
}

/// Appends an unsigned integer.
pub fn push_u64(line: &mut String, u: u64) {
    let _ = write!(line, "{u}");
}

/// Appends an optional float; `None` is the empty field.
pub fn push_opt_f64(line: &mut String, x: Option<f64>) {
    if let Some(x) = x {
        push_f64(line, x);
    }
}

/// Appends a line of plain header names (quoted where needed) and the line feed.
pub fn push_header<'a>(line: &mut String, names: impl IntoIterator<Item = &'a str>) {
    for (i, name) in names.into_iter().enumerate() {
        if i > 0 {
            line.push(',');
        }
        push_str(line, name);
    }
    line.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quotes_fields_with_separators_quotes_and_line_breaks() {
        let mut line = String::new();
        push_str(&mut line, "plain");
        line.push(',');
        push_str(&mut line, "a,b");
        line.push(',');
        push_str(&mut line, "say \"hi\"");
        line.push(',');
        push_str(&mut line, "two\nlines");
        assert_eq!(line, "plain,\"a,b\",\"say \"\"hi\"\"\",\"two\nlines\"");
    }

    #[test]
    fn floats_print_shortest_round_trip() {
        let mut line = String::new();
        for x in [0.1, 3.0, 0.1 + 0.2, -0.0] {
            push_f64(&mut line, x);
            line.push(' ');
        }
        assert_eq!(line, "0.1 3 0.30000000000000004 -0 ");
    }
}
