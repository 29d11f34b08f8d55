//! The spanned parse of a world file: byte offsets to `line:column`, spans to field paths and back,
//! the `[robot_defaults]` merge, and the conversion of every error into one [`WorldError`].

use std::ops::Range;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::check::{Issue, IssueKind};
use crate::error::{Location, WorldError};
use crate::field_path::{FieldPath, Segment};
use crate::overrides::{self, Override, OverrideSpans};

/// Name of the table whose keys are merged under every `[[robot]]`.
pub(crate) const ROBOT_DEFAULTS: &str = "robot_defaults";
/// Keys a `[robot_defaults]` table may not set (every robot needs its own).
const NO_DEFAULT_KEYS: [&str; 2] = ["id", "pose"];
/// Keys that a robot's own value replaces whole instead of merging key by key (tagged enums).
const REPLACED_WHOLE_KEYS: [&str; 1] = ["path"];

/// Keys of a `[[robot]]` sub-table that are one physical constant: the sub-table takes its
/// defaults key by key, but the default of one of these only goes with the default of the other,
/// so a robot must give both or neither: `(sub-table, [key, key], why)`.
const PAIRED_KEYS: [(&str, [&str; 2], &str); 1] = [(
    "motor",
    ["torque_constant_nm_per_a", "back_emf_v_s_per_rad"],
    "in SI units k_t [N m/A] and k_e [V s/rad] are the same constant of a DC motor (unequal, \
     the motor would make or lose power), so the default of one does not go with a written \
     value of the other; write both",
)];

/// A parsed world file: its text, the table as written and the table after the
/// `[robot_defaults]` merge.
pub(crate) struct Document<'a> {
    file: &'a str,
    text: &'a str,
    overrides: OverrideSpans,
    original: DeTable<'a>,
    merged: DeTable<'a>,
}

impl<'a> Document<'a> {
    /// Parses `combined` (a file's text followed by the overrides' values, laid out by
    /// [`OverrideSpans::layout`]), applies the overrides and merges `[robot_defaults]` under
    /// every `[[robot]]`.
    pub(crate) fn parse(
        combined: &'a str,
        file: &'a str,
        layout: OverrideSpans,
        overrides: &[Override],
    ) -> Result<Self, WorldError> {
        let text = &combined[..layout.file_len()];
        let mut original = match DeTable::parse(text) {
            Ok(table) => table.into_inner(),
            Err(e) => return Err(syntax_error(text, file, &e)),
        };
        overrides::apply(&mut original, combined, &layout, overrides)?;
        let mut doc = Self {
            file,
            text: combined,
            overrides: layout,
            merged: original.clone(),
            original,
        };
        doc.merge_robot_defaults()?;
        doc.check_paired_keys()?;
        Ok(doc)
    }

    /// The merged table, ready for serde.
    pub(crate) fn merged_table(&self) -> Spanned<DeTable<'a>> {
        Spanned::new(0..self.text.len(), self.merged.clone())
    }

    fn merge_robot_defaults(&mut self) -> Result<(), WorldError> {
        let Some(defaults) = self.merged.remove(ROBOT_DEFAULTS) else {
            return Ok(());
        };
        let defaults_path = FieldPath::root().key(ROBOT_DEFAULTS);
        let DeValue::Table(defaults_table) = defaults.get_ref() else {
            return Err(WorldError::WrongType {
                at: self.location(defaults.span().start),
                field: defaults_path.to_string(),
                message: format!("must be a table, got {}", defaults.get_ref().type_str()),
            });
        };
        for key in NO_DEFAULT_KEYS {
            if let Some((k, _)) = defaults_table.get_key_value(key) {
                return Err(WorldError::Inconsistent {
                    at: self.location(k.span().start),
                    field: defaults_path.key(key).to_string(),
                    message: format!("`{key}` cannot have a default, every [[robot]] needs its own"),
                });
            }
        }
        let Some(robots) = self.merged.get_mut("robot") else {
            return Err(WorldError::Inconsistent {
                at: self.location(defaults.span().start),
                field: defaults_path.to_string(),
                message: "there is no [[robot]] table to apply the defaults to".to_owned(),
            });
        };
        if let DeValue::Array(array) = robots.get_mut() {
            for robot in array.iter_mut() {
                if let DeValue::Table(table) = robot.get_mut() {
                    merge_under(table, defaults_table, true);
                }
            }
        }
        // A `robot` that is not an array of tables is reported by serde with its own span.
        Ok(())
    }

    /// Every robot (after the `[robot_defaults]` merge) gives both or neither of the
    /// [`PAIRED_KEYS`]. Tables and values of the wrong type are left to serde.
    fn check_paired_keys(&self) -> Result<(), WorldError> {
        let Some(DeValue::Array(robots)) = self.merged.get("robot").map(Spanned::get_ref) else {
            return Ok(());
        };
        for (i, robot) in robots.iter().enumerate() {
            let DeValue::Table(robot) = robot.get_ref() else {
                continue;
            };
            for (table_key, [a, b], why) in PAIRED_KEYS {
                let Some(DeValue::Table(table)) = robot.get(table_key).map(Spanned::get_ref) else {
                    continue;
                };
                let (written, missing) = match (table.get_key_value(a), table.get_key_value(b)) {
                    (Some((key, _)), None) => (key, b),
                    (None, Some((key, _))) => (key, a),
                    _ => continue,
                };
                let name: &str = written.get_ref();
                let mut message = format!("missing field `{missing}`, written with `{name}`: {why}");
                let written_at = path_at(&self.original, &written.span());
                if written_at.starts_with(&FieldPath::root().key(ROBOT_DEFAULTS)) {
                    message.push_str(&format!(" (`{name}` inherited from {written_at})"));
                }
                return Err(WorldError::MissingField {
                    at: self.location(written.span().start),
                    field: FieldPath::root().key("robot").index(i).key(table_key).to_string(),
                    message,
                });
            }
        }
        Ok(())
    }

    /// Line and column of a byte offset.
    pub(crate) fn location(&self, offset: usize) -> Location {
        let mut at = location(self.text, self.file, offset);
        at.origin = self.overrides.origin_at(offset).map(str::to_owned);
        at
    }

    /// Converts a serde error (unknown field, missing field, wrong type) into a [`WorldError`].
    pub(crate) fn serde_error(&self, error: &toml::de::Error) -> WorldError {
        let message = error.message().to_owned();
        let span = error.span().unwrap_or(0..0);
        let mut path = path_at(&self.original, &span);
        let mut at = span.start;
        if message.starts_with("unknown field") {
            // Inside tagged enums serde reports the table; point at the key itself.
            if let Some(name) = message.split('`').nth(1)
                && let Some(key_span) = child_key_span(&self.original, &path, name)
            {
                path = path.key(name);
                at = key_span.start;
            }
            return WorldError::UnknownField {
                at: self.location(at),
                field: path.to_string(),
                message,
            };
        }
        let at = self.location(at);
        let field = path.to_string();
        if message.starts_with("missing field") {
            WorldError::MissingField { at, field, message }
        } else {
            WorldError::WrongType { at, field, message }
        }
    }

    /// Converts a validation [`Issue`] into a [`WorldError`], locating its path in the file.
    pub(crate) fn issue_error(&self, issue: Issue) -> WorldError {
        let (span, exact) = span_of(&self.merged, &issue.path);
        let mut message = issue.message;
        if exact {
            let written_at = path_at(&self.original, &span);
            if written_at.starts_with(&FieldPath::root().key(ROBOT_DEFAULTS)) {
                message.push_str(&format!(" (inherited from {written_at})"));
            }
        } else {
            message.push_str(" (default value; the key is not written in the file)");
        }
        let at = self.location(span.start);
        let field = issue.path.to_string();
        match issue.kind {
            IssueKind::OutOfRange => WorldError::OutOfRange { at, field, message },
            IssueKind::Inconsistent => WorldError::Inconsistent { at, field, message },
        }
    }
}

/// Merges the keys of `defaults` that `table` lacks into `table`; tables present in both merge
/// key by key, except the [`REPLACED_WHOLE_KEYS`] at the top level, which the robot's own
/// value replaces whole.
fn merge_under<'a>(table: &mut DeTable<'a>, defaults: &DeTable<'a>, top: bool) {
    for (key, value) in defaults.iter() {
        let name: &str = key.get_ref();
        match table.get_mut(name) {
            None => {
                table.insert(key.clone(), value.clone());
            }
            Some(own) => {
                if top && REPLACED_WHOLE_KEYS.contains(&name) {
                    continue;
                }
                if let (DeValue::Table(own_table), DeValue::Table(default_table)) =
                    (own.get_mut(), value.get_ref())
                {
                    merge_under(own_table, default_table, false);
                }
            }
        }
    }
}

/// The error for text that is not TOML; the field is the key being parsed (best effort).
fn syntax_error(text: &str, file: &str, error: &toml::de::Error) -> WorldError {
    let span = error.span().unwrap_or(0..0);
    let (partial, _) = DeTable::parse_recoverable(text);
    let mut path = duplicate_key_path(text, partial.get_ref(), &span, error.message())
        .unwrap_or_else(|| path_at(partial.get_ref(), &span));
    // A key cut short (`nt.` from a truncated comment, a stray `=`) parses as an empty key: the
    // table it is in is the useful name.
    while matches!(path.segments().last(), Some(Segment::Key(k)) if k.is_empty()) {
        path.pop();
    }
    WorldError::Syntax {
        at: location(text, file, span.start),
        field: path.to_string(),
        message: error.message().to_owned(),
    }
}

/// The path of a duplicate key in a table body (`start_m` written twice under one `[[wall]]`):
/// the table that holds it and the key at `span`. The recoverable parse keeps only the first
/// definition, so the node nearest the span is the key *before* the duplicate, a wrong name. A
/// duplicate table header (`[world]` twice) keeps the nearest-node path, which is right there.
fn duplicate_key_path(
    text: &str,
    root: &DeTable<'_>,
    span: &Range<usize>,
    message: &str,
) -> Option<FieldPath> {
    if !message.starts_with("duplicate key") {
        return None;
    }
    let key = text.get(span.clone())?.trim();
    let line_start = text[..span.start].rfind('\n').map_or(0, |i| i + 1);
    if key.is_empty() || text[line_start..span.start].trim_start().starts_with('[') {
        return None;
    }
    let mut finder = TableFinder {
        text,
        target: span.start,
        inline: None,
        header: None,
    };
    visit_nodes(root, &mut FieldPath::root(), &mut |node, path| {
        finder.consider(node, path)
    });
    let mut path = finder
        .inline
        .map(|(_, p)| p)
        .or(finder.header.map(|(_, p)| p))
        .unwrap_or_default();
    for part in key.split('.') {
        path.push(Segment::Key(part.trim().trim_matches('"').to_string()));
    }
    Some(path)
}

/// Finds the table whose body holds byte `target`: the innermost inline table (`{ ... }`) whose
/// span contains it, else the table header (`[a]`, `[[a]]`) starting last before it.
struct TableFinder<'t> {
    text: &'t str,
    target: usize,
    /// Innermost inline table containing the target: its span length and path.
    inline: Option<(usize, FieldPath)>,
    /// Header table starting last at or before the target: its start and path.
    header: Option<(usize, FieldPath)>,
}

impl TableFinder<'_> {
    fn consider(&mut self, node: Node<'_, '_>, path: &FieldPath) {
        let Node::Value(value) = node else { return };
        if !matches!(value.get_ref(), DeValue::Table(_)) {
            return;
        }
        let span = value.span();
        let opens = self.text.get(span.start..).and_then(|t| t.chars().next());
        if opens == Some('{') && span.start <= self.target && self.target < span.end {
            let len = span.end - span.start;
            if self.inline.as_ref().is_none_or(|(l, _)| len <= *l) {
                self.inline = Some((len, path.clone()));
            }
        } else if opens == Some('[')
            && span.start <= self.target
            && self.header.as_ref().is_none_or(|(s, _)| span.start >= *s)
        {
            self.header = Some((span.start, path.clone()));
        }
    }
}

/// A key's span or a value of a spanned document, as [`visit_nodes`] hands them over.
enum Node<'r, 'a> {
    Key(Range<usize>),
    Value(&'r Spanned<DeValue<'a>>),
}

/// Calls `visit` on every key and value under `table`, depth first in document order (a key,
/// then its value, then what the value holds), with the path of each.
fn visit_nodes<'r, 'a>(
    table: &'r DeTable<'a>,
    path: &mut FieldPath,
    visit: &mut dyn FnMut(Node<'r, 'a>, &FieldPath),
) {
    for (key, value) in table.iter() {
        path.push(Segment::Key(key.get_ref().to_string()));
        visit(Node::Key(key.span()), path);
        visit_value(value, path, visit);
        path.pop();
    }
}

fn visit_value<'r, 'a>(
    value: &'r Spanned<DeValue<'a>>,
    path: &mut FieldPath,
    visit: &mut dyn FnMut(Node<'r, 'a>, &FieldPath),
) {
    visit(Node::Value(value), path);
    match value.get_ref() {
        DeValue::Table(table) => visit_nodes(table, path, visit),
        DeValue::Array(array) => {
            for (i, item) in array.iter().enumerate() {
                path.push(Segment::Index(i));
                visit_value(item, path, visit);
                path.pop();
            }
        }
        _ => {}
    }
}

/// Line and column (1-based, columns in characters) of byte `offset` in `text`.
pub(crate) fn location(text: &str, file: &str, offset: usize) -> Location {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    Location {
        file: file.to_owned(),
        line: before.matches('\n').count() + 1,
        column: before[line_start..].chars().count() + 1,
        origin: None,
    }
}

/// Walks a spanned table looking for the key or value whose span best covers a target span.
struct Finder {
    target: Range<usize>,
    /// Smallest span containing the target (ties go to the deeper node).
    best: Option<(usize, FieldPath)>,
    /// Node starting last at or before the target, for targets between nodes.
    preceding: Option<(usize, FieldPath)>,
}

impl Finder {
    fn consider(&mut self, span: Range<usize>, path: &FieldPath) {
        if span.start <= self.target.start && self.target.end <= span.end {
            let len = span.end - span.start;
            if self.best.as_ref().is_none_or(|(l, _)| len <= *l) {
                self.best = Some((len, path.clone()));
            }
        }
        if span.start <= self.target.start && self.preceding.as_ref().is_none_or(|(s, _)| span.start >= *s) {
            self.preceding = Some((span.start, path.clone()));
        }
    }
}

/// The field path of the key or value at `span` in `root`.
pub(crate) fn path_at(root: &DeTable<'_>, span: &Range<usize>) -> FieldPath {
    let mut finder = Finder {
        target: span.clone(),
        best: None,
        preceding: None,
    };
    visit_nodes(root, &mut FieldPath::root(), &mut |node, path| match node {
        Node::Key(span) => finder.consider(span, path),
        Node::Value(value) => finder.consider(value.span(), path),
    });
    finder
        .best
        .or(finder.preceding)
        .map(|(_, p)| p)
        .unwrap_or_default()
}

/// The deepest value along `path` that is in `root` and the number of segments it took.
fn walk<'r, 'a>(root: &'r DeTable<'a>, path: &FieldPath) -> (Option<&'r Spanned<DeValue<'a>>>, usize) {
    let mut current: Option<&'r Spanned<DeValue<'a>>> = None;
    for (depth, segment) in path.segments().iter().enumerate() {
        let next = match (segment, current.map(Spanned::get_ref)) {
            (Segment::Key(k), None) => root.get(k.as_str()),
            (Segment::Key(k), Some(DeValue::Table(t))) => t.get(k.as_str()),
            (Segment::Index(n), Some(DeValue::Array(a))) => a.get(*n),
            _ => None,
        };
        match next {
            Some(value) => current = Some(value),
            None => return (current, depth),
        }
    }
    (current, path.segments().len())
}

/// The span of the value at `path` in `root`, and whether the whole path was found; when it was
/// not, the span of the deepest ancestor that is in the file (0..0 when none is).
pub(crate) fn span_of(root: &DeTable<'_>, path: &FieldPath) -> (Range<usize>, bool) {
    let (value, depth) = walk(root, path);
    (value.map_or(0..0, Spanned::span), depth == path.segments().len())
}

/// Span of the key `name` directly inside the table at `path`.
fn child_key_span(root: &DeTable<'_>, path: &FieldPath, name: &str) -> Option<Range<usize>> {
    let table = match walk(root, path) {
        (_, depth) if depth < path.segments().len() => return None,
        (None, _) => root,
        (Some(value), _) => match value.get_ref() {
            DeValue::Table(t) => t,
            _ => return None,
        },
    };
    table.get_key_value(name).map(|(k, _)| k.span())
}
