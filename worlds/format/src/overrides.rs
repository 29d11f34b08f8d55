//! [`Override`]: one `--set KEY=VALUE` (or a sweep's axis value) that replaces or adds a key of a
//! world file before it is validated, so an overridden world is refused exactly as a world file
//! with that value written in it would be, with the override named as the place of the error.

use std::borrow::Cow;
use std::fmt;
use std::ops::Range;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::error::WorldError;
use crate::field_path::{FieldPath, Segment};

/// One key of a world set from outside the file.
///
/// `key` is a field path as the world-file errors print it (`sensors.camera.range_sigma_m`,
/// `robot[2].pose.x_m` with 1-based indices, `world."a b"` for keys that are not bare);
/// `value` is TOML value text (`0.02`, `"estimate"`, `[1.0, 2.0]`, `true`, `{ x_m = 1.0 }`).
/// A bare word that is not TOML (`estimate`, as a shell leaves `"estimate"`) is taken as that
/// string. The key may be one the file leaves to its default: missing tables on the way are
/// created. Indices must name an array element the file has (an override does not add a
/// `[[robot]]`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Override {
    key: FieldPath,
    key_text: String,
    value: String,
    origin: String,
}

impl Override {
    /// Parses a command-line `KEY=VALUE`; errors and the world's errors name it as
    /// `--set KEY=VALUE`.
    pub fn from_arg(arg: &str) -> Result<Self, WorldError> {
        let origin = format!("--set {arg}");
        let Some((key, value)) = arg.split_once('=') else {
            return Err(WorldError::Override {
                origin,
                message: "expected KEY=VALUE, e.g. sensors.camera.range_sigma_m=0.02".to_owned(),
            });
        };
        Self::new(key.trim(), value.trim(), origin)
    }

    /// An override of `key` with TOML `value`, whose errors name `origin` (e.g.
    /// `sweep.toml:12:11` for a value written in a sweep file).
    pub fn new(key: &str, value: &str, origin: String) -> Result<Self, WorldError> {
        let bad = |message: String| WorldError::Override {
            origin: origin.clone(),
            message,
        };
        let path = FieldPath::parse(key).map_err(|m| bad(format!("key `{key}`: {m}")))?;
        if path.segments().is_empty() {
            return Err(bad("the key is empty".to_owned()));
        }
        if !matches!(path.segments().first(), Some(Segment::Key(_))) {
            return Err(bad(format!("key `{key}` must start with a table name")));
        }
        let value = normalized_value(value).map_err(bad)?;
        Ok(Self {
            key_text: path.to_string(),
            key: path,
            value,
            origin,
        })
    }

    /// The key, as errors print it.
    pub fn key(&self) -> &str {
        &self.key_text
    }

    /// The key's path.
    pub fn path(&self) -> &FieldPath {
        &self.key
    }

    /// The value as TOML text (a bare word already quoted).
    pub fn value(&self) -> &str {
        &self.value
    }

    /// What errors name as the place of this override.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// `KEY=VALUE`, as `--set` takes it back.
    pub fn as_arg(&self) -> String {
        format!("{}={}", self.key_text, self.value)
    }
}

impl fmt::Display for Override {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.as_arg())
    }
}

/// The TOML text of `value`: itself when it is one TOML value, a quoted string when it is a bare
/// word, an error otherwise.
fn normalized_value(value: &str) -> Result<String, String> {
    if value.is_empty() {
        return Err("the value is empty (a string needs quotes: KEY=\"\")".to_owned());
    }
    match DeValue::parse(value) {
        Ok(_) => Ok(value.to_owned()),
        Err(e) => {
            let bare = value
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
                && value.starts_with(|c: char| c.is_ascii_alphabetic());
            if bare {
                Ok(format!("{value:?}"))
            } else {
                Err(format!("`{value}` is not a TOML value: {}", e.message().trim()))
            }
        }
    }
}

/// The byte range of each override's value in the text a document is parsed from (the file's
/// text, then each value on its own line), with the override's origin.
pub(crate) struct OverrideSpans {
    file_len: usize,
    spans: Vec<(Range<usize>, String)>,
}

impl OverrideSpans {
    /// The file's text followed by the overrides' values, and where each value is.
    pub(crate) fn layout(text: &str, overrides: &[Override]) -> (String, Self) {
        let mut combined = String::with_capacity(text.len() + 64 * overrides.len());
        combined.push_str(text);
        let mut spans = Vec::with_capacity(overrides.len());
        for o in overrides {
            combined.push('\n');
            let start = combined.len();
            combined.push_str(&o.value);
            spans.push((start..combined.len(), o.origin.clone()));
        }
        (
            combined,
            Self {
                file_len: text.len(),
                spans,
            },
        )
    }

    /// Length of the file's text at the start of the combined text.
    pub(crate) fn file_len(&self) -> usize {
        self.file_len
    }

    /// The origin of the override whose value holds byte `offset`, or `None` when the offset is
    /// in the file.
    pub(crate) fn origin_at(&self, offset: usize) -> Option<&str> {
        if offset <= self.file_len && !self.spans.iter().any(|(r, _)| r.contains(&offset)) {
            return None;
        }
        self.spans
            .iter()
            .rev()
            .find(|(r, _)| r.start <= offset)
            .map(|(_, origin)| origin.as_str())
    }
}

/// Applies the overrides, in order, to `root`; each value is parsed from its place in `combined`
/// (see [`OverrideSpans::layout`]) so that its spans point there.
pub(crate) fn apply<'a>(
    root: &mut DeTable<'a>,
    combined: &'a str,
    layout: &OverrideSpans,
    overrides: &[Override],
) -> Result<(), WorldError> {
    for (o, (range, _)) in overrides.iter().zip(&layout.spans) {
        let bad = |message: String| WorldError::Override {
            origin: o.origin.clone(),
            message,
        };
        let value = DeValue::parse(&combined[range.clone()]).map_err(|e| bad(e.message().to_owned()))?;
        let value = shifted(value, range.start);
        let (first, rest) = match o.key.segments().split_first() {
            Some((Segment::Key(first), rest)) => (first, rest),
            _ => return Err(bad(format!("key `{}` must start with a table name", o.key_text))),
        };
        let span = range.clone();
        let child = root
            .entry(Spanned::new(span.clone(), Cow::Owned(first.clone())))
            .or_insert_with(|| Spanned::new(span.clone(), DeValue::Table(DeTable::new())));
        if rest.is_empty() {
            *child = value;
            continue;
        }
        let at = FieldPath::root().key(first);
        set_in(child.get_mut(), at, rest, value, &span).map_err(bad)?;
    }
    Ok(())
}

/// Sets `value` at `rest` below `node` (whose path is `at`), creating missing tables with `span`.
fn set_in<'a>(
    node: &mut DeValue<'a>,
    at: FieldPath,
    rest: &[Segment],
    value: Spanned<DeValue<'a>>,
    span: &Range<usize>,
) -> Result<(), String> {
    let Some((segment, rest)) = rest.split_first() else {
        *node = value.into_inner();
        return Ok(());
    };
    match (segment, node) {
        (Segment::Key(key), DeValue::Table(table)) => {
            let child = table
                .entry(Spanned::new(span.clone(), Cow::Owned(key.clone())))
                .or_insert_with(|| Spanned::new(span.clone(), DeValue::Table(DeTable::new())));
            if rest.is_empty() {
                *child = value;
                return Ok(());
            }
            set_in(child.get_mut(), at.key(key), rest, value, span)
        }
        (Segment::Index(i), DeValue::Array(array)) => {
            let len = array.len();
            let Some(child) = array.get_mut(*i) else {
                return Err(format!(
                    "{at} has {len} element{}, so {} does not exist (an override cannot add one)",
                    if len == 1 { "" } else { "s" },
                    at.index(*i)
                ));
            };
            if rest.is_empty() {
                *child = value;
                return Ok(());
            }
            set_in(child.get_mut(), at.index(*i), rest, value, span)
        }
        (Segment::Key(_), other) => Err(format!("{at} is {}, not a table", article(other.type_str()))),
        (Segment::Index(_), other) => Err(format!("{at} is {}, not an array", article(other.type_str()))),
    }
}

fn article(type_name: &str) -> String {
    let vowel = type_name.starts_with(['a', 'e', 'i', 'o', 'u']);
    format!("{} {type_name}", if vowel { "an" } else { "a" })
}

/// `value` with every span moved `offset` bytes on.
fn shifted(value: Spanned<DeValue<'_>>, offset: usize) -> Spanned<DeValue<'_>> {
    let span = value.span();
    let moved = (span.start + offset)..(span.end + offset);
    let inner = match value.into_inner() {
        DeValue::Array(array) => {
            let mut out = toml::de::DeArray::new();
            for item in array.iter() {
                out.push(shifted(item.clone(), offset));
            }
            DeValue::Array(out)
        }
        DeValue::Table(table) => {
            let mut out = DeTable::new();
            for (k, v) in table {
                let ks = k.span();
                let key = Spanned::new((ks.start + offset)..(ks.end + offset), k.into_inner());
                out.insert(key, shifted(v, offset));
            }
            DeValue::Table(out)
        }
        other => other,
    };
    Spanned::new(moved, inner)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_bare_word_becomes_a_string_and_junk_is_refused() {
        let o = Override::from_arg("localization.active=pf").unwrap();
        assert_eq!(o.value(), "\"pf\"");
        assert_eq!(o.as_arg(), "localization.active=\"pf\"");
        let e = Override::from_arg("localization.sigma_r=[1, 2")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--set localization.sigma_r=[1, 2: "), "{e}");
        let e = Override::from_arg("no_equals_sign").unwrap_err().to_string();
        assert!(e.contains("expected KEY=VALUE"), "{e}");
    }

    #[test]
    fn keys_print_back_as_written() {
        let o = Override::from_arg("robot[2].pose.x_m=1.5").unwrap();
        assert_eq!(o.key(), "robot[2].pose.x_m");
        assert_eq!(o.path().segments()[1], Segment::Index(1));
        assert!(Override::from_arg("robot[0].pose.x_m=1").is_err());
        assert!(Override::from_arg("[1].x=1").is_err());
    }

    #[test]
    fn origins_cover_each_value_and_nothing_of_the_file() {
        let overrides = [
            Override::from_arg("a.b=1").unwrap(),
            Override::from_arg("c.d=[2, 3]").unwrap(),
        ];
        let (combined, layout) = OverrideSpans::layout("x = 1\n", &overrides);
        assert_eq!(combined, "x = 1\n\n1\n[2, 3]");
        assert_eq!(layout.origin_at(0), None);
        assert_eq!(layout.origin_at(5), None);
        assert_eq!(layout.origin_at(7), Some("--set a.b=1"));
        assert_eq!(layout.origin_at(10), Some("--set c.d=[2, 3]"));
    }
}
