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
    fn joins_zero_based_relative_paths() {
        let p = FieldPath::root()
            .key("robot")
            .index(0)
            .join_zero_based("deviations.diameter_factor[2]");
        assert_eq!(p.to_string(), "robot[1].deviations.diameter_factor[3]");
    }
}
