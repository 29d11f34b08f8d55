//! [`FieldPath`]: the name of a value in a world file, as error messages print it.

use std::fmt;

/// One step of a [`FieldPath`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Segment {
    /// A table key.
    Key(String),
    /// An array element, 0-based in memory (printed 1-based).
    Index(usize),
}

/// The path of a value in a world file.
///
/// Style (one for every message): table keys joined by `.`, array elements as `[n]` with `n`
/// **1-based** in file order, like the thesis numbers robots and wheels from 1. So
/// `robot[2].geometry.wheel_radius_m` is the key `wheel_radius_m` in the table `geometry` of the
/// second `[[robot]]` table of the file (the robot with `id = 2`), and `corridor[1].centreline_m[3]`
/// is the third point of the first corridor. Keys that are not bare TOML keys are quoted
/// (`world."a b"`). The empty path, the document itself, prints as `(top level)`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct FieldPath {
    segments: Vec<Segment>,
}

impl FieldPath {
    /// The document itself.
    pub fn root() -> Self {
        Self::default()
    }

    /// This path extended by a table key.
    pub fn key(&self, key: &str) -> Self {
        let mut p = self.clone();
        p.segments.push(Segment::Key(key.to_owned()));
        p
    }

    /// This path extended by an array element (`index` 0-based).
    pub fn index(&self, index: usize) -> Self {
        let mut p = self.clone();
        p.segments.push(Segment::Index(index));
        p
    }

    /// This path extended by a relative path written as `a.b[0].c` with **0-based** indices, as
    /// the `field` of [`robots::RobotsError::InvalidParameter`] is written.
    pub fn join_zero_based(&self, relative: &str) -> Self {
        let mut p = self.clone();
        for part in relative.split('.').filter(|s| !s.is_empty()) {
            let (name, mut rest) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            if !name.is_empty() {
                p.segments.push(Segment::Key(name.to_owned()));
            }
            while let Some(close) = rest.find(']') {
                match rest[1..close].parse::<usize>() {
                    Ok(i) => p.segments.push(Segment::Index(i)),
                    Err(_) => p.segments.push(Segment::Key(rest[1..close].to_owned())),
                }
                rest = &rest[close + 1..];
            }
        }
        p
    }

    /// Parses a path as [`fmt::Display`] prints it: keys joined by `.`, `"quoted"` keys, and
    /// `[n]` elements with `n` **1-based**. The empty text is refused (the top level is not a
    /// value one can set).
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut p = Self::root();
        let mut chars = text.char_indices().peekable();
        let mut expect_key = true;
        while let Some(&(i, c)) = chars.peek() {
            match c {
                '.' if !expect_key => {
                    chars.next();
                    expect_key = true;
                    if chars.peek().is_none() {
                        return Err("ends with `.`".to_owned());
                    }
                }
                '[' => {
                    chars.next();
                    let digits: String = chars
                        .by_ref()
                        .take_while(|&(_, c)| c != ']')
                        .map(|(_, c)| c)
                        .collect();
                    let n: usize = digits
                        .trim()
                        .parse()
                        .map_err(|_| format!("`[{digits}]` at byte {i} is not an element number"))?;
                    if n == 0 {
                        return Err("element numbers start at 1 (`[1]` is the first)".to_owned());
                    }
                    p.segments.push(Segment::Index(n - 1));
                    expect_key = false;
                }
                '"' if expect_key => {
                    chars.next();
                    let mut key = String::new();
                    let mut closed = false;
                    while let Some((_, c)) = chars.next() {
                        match c {
                            '"' => {
                                closed = true;
                                break;
                            }
                            '\\' => {
                                if let Some((_, escaped)) = chars.next() {
                                    key.push(escaped);
                                }
                            }
                            c => key.push(c),
                        }
                    }
                    if !closed {
                        return Err("a quoted key is not closed".to_owned());
                    }
                    p.segments.push(Segment::Key(key));
                    expect_key = false;
                }
                _ if expect_key => {
                    let mut key = String::new();
                    while let Some(&(_, c)) = chars.peek() {
                        if c == '.' || c == '[' {
                            break;
                        }
                        key.push(c);
                        chars.next();
                    }
                    if !is_bare_key(&key) {
                        return Err(format!(
                            "`{key}` is not a key (letters, digits, `_` and `-`; quote other keys)"
                        ));
                    }
                    p.segments.push(Segment::Key(key));
                    expect_key = false;
                }
                c => return Err(format!("unexpected `{c}` at byte {i}")),
            }
        }
        if p.segments.is_empty() {
            return Err("empty".to_owned());
        }
        Ok(p)
    }

    /// The steps of the path.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Whether `prefix` is the start of this path.
    pub fn starts_with(&self, prefix: &FieldPath) -> bool {
        self.segments.starts_with(&prefix.segments)
    }

    pub(crate) fn push(&mut self, segment: Segment) {
        self.segments.push(segment);
    }

    pub(crate) fn pop(&mut self) {
        self.segments.pop();
    }
}

fn is_bare_key(key: &str) -> bool {
    !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.segments.is_empty() {
            return f.write_str("(top level)");
        }
        for (i, segment) in self.segments.iter().enumerate() {
            match segment {
                Segment::Key(key) => {
                    if i > 0 {
                        f.write_str(".")?;
                    }
                    if is_bare_key(key) {
                        f.write_str(key)?;
                    } else {
                        write!(f, "{key:?}")?;
                    }
                }
                Segment::Index(index) => write!(f, "[{}]", index + 1)?,
            }
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn prints_keys_dotted_and_indices_one_based() {
        let p = FieldPath::root()
            .key("robot")
            .index(1)
            .key("geometry")
            .key("wheel_radius_m");
        assert_eq!(p.to_string(), "robot[2].geometry.wheel_radius_m");
        assert_eq!(FieldPath::root().to_string(), "(top level)");
        assert_eq!(FieldPath::root().key("a b").to_string(), "\"a b\"");
    }

    #[test]
    fn parses_what_it_prints() {
        for text in [
            "robot[2].geometry.wheel_radius_m",
            "corridor[1].centreline_m[3]",
            "world.\"a b\"",
            "a",
        ] {
            assert_eq!(FieldPath::parse(text).unwrap().to_string(), text);
        }
        let p = FieldPath::parse("robot[2].pose.x_m").unwrap();
        assert_eq!(p, FieldPath::root().key("robot").index(1).key("pose").key("x_m"));
        for bad in ["", "a.", ".a", "a..b", "a[0]", "a[x]", "a b", "a.\"b", "a]"] {
            assert!(FieldPath::parse(bad).is_err(), "{bad:?} parsed");
        }
    }

    #[test]
    fn joins_zero_based_relative_paths() {
        let p = FieldPath::root()
            .key("robot")
            .index(0)
            .join_zero_based("deviations.diameter_factor[2]");
        assert_eq!(p.to_string(), "robot[1].deviations.diameter_factor[3]");
    }
}
