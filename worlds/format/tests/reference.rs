//! `worlds/README.md`, the reference of the world-file format, lists exactly what the parser
//! accepts. Every key table under a heading named in backticks is a section; the test asks the
//! parser for its keys by adding `zz_unknown = 1` to that section of the README's minimal world
//! and reading serde's `expected ...` list from the error, and compares both ways. Tagged enums
//! (`path.kind = "..."`, `triad.kind = "..."`) are probed variant by variant, their variant
//! lists and every other enum value list (`"start"`, `"world"`, ...) with an unknown value. A
//! field added to a struct without a row in its table, a documented key that is not accepted,
//! a sub-table without its own table and a section the test cannot probe all fail.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeSet;

use toml::{Table, Value};
use worlds::{World, WorldError};

const README: &str = include_str!("../../README.md");

/// The key probed into every section.
const PROBE: &str = "zz_unknown";

/// One key table of the README.
#[derive(Debug)]
struct Section {
    /// The first backticked span of its heading (`[[robot]]`, `path.kind = "hold"`), or the
    /// heading's text when it has none.
    id: String,
    /// Column names of its header row.
    columns: Vec<String>,
    /// The cells of each row.
    rows: Vec<Vec<String>>,
}

impl Section {
    fn column(&self, name: &str) -> usize {
        self.columns
            .iter()
            .position(|c| c.starts_with(name))
            .unwrap_or_else(|| panic!("{}: the table has no column {name:?}", self.id))
    }

    /// The key of each row: the first backticked span of its first cell.
    fn keys(&self) -> BTreeSet<String> {
        self.rows.iter().map(|r| key_of(&self.id, r)).collect()
    }

    fn row(&self, key: &str) -> Option<&Vec<String>> {
        self.rows.iter().find(|r| key_of(&self.id, r) == key)
    }

    /// The string values a row's "valid" cell lists (each written `` `"value"` ``).
    fn listed_values(&self, row: &[String]) -> BTreeSet<String> {
        spans(&row[self.column("valid")])
            .into_iter()
            .filter_map(|s| {
                s.strip_prefix('"')
                    .and_then(|s| s.strip_suffix('"'))
                    .map(str::to_owned)
            })
            .collect()
    }
}

fn key_of(section: &str, row: &[String]) -> String {
    spans(&row[0])
        .into_iter()
        .next()
        .unwrap_or_else(|| panic!("{section}: a row without a `key`: {row:?}"))
}

/// The backticked spans of `text`, in order.
fn spans(text: &str) -> Vec<String> {
    text.split('`').skip(1).step_by(2).map(str::to_owned).collect()
}

/// The cells of a table row; `\|` is a pipe inside a cell.
fn cells(line: &str) -> Vec<String> {
    let inner = line.trim().trim_start_matches('|');
    let inner = inner.strip_suffix('|').unwrap_or(inner);
    let mut out = vec![String::new()];
    let mut chars = inner.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&'|') => {
                out.last_mut().unwrap().push('|');
                chars.next();
            }
            '|' => out.push(String::new()),
            _ => out.last_mut().unwrap().push(c),
        }
    }
    out.into_iter().map(|c| c.trim().to_owned()).collect()
}

/// Every heading of the README that is followed by a table, with that table.
fn sections() -> Vec<Section> {
    let mut out: Vec<Section> = Vec::new();
    let mut heading: Option<String> = None;
    let mut in_code = false;
    let mut lines = README.lines().peekable();
    while let Some(line) = lines.next() {
        if line.starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if in_code {
            continue;
        }
        if line.starts_with('#') {
            let text = line.trim_start_matches('#').trim();
            heading = Some(spans(text).into_iter().next().unwrap_or_else(|| text.to_owned()));
            continue;
        }
        if !line.starts_with('|') {
            continue;
        }
        let id = heading
            .take()
            .unwrap_or_else(|| panic!("README: a table without a heading of its own, at {line:?}"));
        let columns = cells(line);
        let separator = lines.next().unwrap_or_default();
        assert!(
            separator.starts_with("|---"),
            "{id}: the header row is not followed by |---|"
        );
        let mut rows = Vec::new();
        while let Some(row) = lines.next_if(|l| l.starts_with('|')) {
            let row = cells(row);
            assert_eq!(
                row.len(),
                columns.len(),
                "{id}: row {row:?} has the wrong number of cells"
            );
            rows.push(row);
        }
        assert!(!out.iter().any(|s| s.id == id), "README: two tables named {id}");
        out.push(Section { id, columns, rows });
    }
    out
}

/// The README's minimal example: the first `toml` block after `## Minimal example`.
fn minimal_example() -> &'static str {
    let (_, after) = README
        .split_once("## Minimal example")
        .expect("README has a ## Minimal example");
    let (_, block) = after.split_once("```toml\n").expect("a toml block");
    block.split_once("```").expect("the block ends").0
}

fn base() -> Table {
    minimal_example()
        .parse::<Table>()
        .expect("the minimal example is TOML")
}

/// Splits a field path as error messages print it (`robot[1].path`, 1-based) into keys and
/// 0-based indices.
fn segments(path: &str) -> Vec<(String, Option<usize>)> {
    path.split('.')
        .filter(|s| !s.is_empty())
        .map(|part| match part.split_once('[') {
            Some((name, index)) => {
                let n: usize = index.trim_end_matches(']').parse().unwrap();
                (name.to_owned(), Some(n - 1))
            }
            None => (part.to_owned(), None),
        })
        .collect()
}

/// The table at `path` (`""` is the document), created (with one array element) if absent.
fn table_at<'a>(doc: &'a mut Table, path: &str) -> &'a mut Table {
    let mut table = doc;
    for (name, index) in segments(path) {
        let value = table.entry(name.clone()).or_insert_with(|| match index {
            Some(_) => Value::Array(Vec::new()),
            None => Value::Table(Table::new()),
        });
        let value = match (value, index) {
            (Value::Array(array), Some(i)) => {
                while array.len() <= i {
                    array.push(Value::Table(Table::new()));
                }
                &mut array[i]
            }
            (value, None) => value,
            (other, Some(_)) => panic!("{path}: {name} is {other:?}, not an array"),
        };
        table = match value {
            Value::Table(t) => t,
            other => panic!("{path}: {name} is {other:?}, not a table"),
        };
    }
    table
}

/// `path` with `key` appended.
fn child(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_owned()
    } else {
        format!("{path}.{key}")
    }
}

/// Sets `key` in the table at `path` and parses the document; it must fail.
fn parse_with(path: &str, key: &str, value: Value) -> WorldError {
    let mut doc = base();
    table_at(&mut doc, path).insert(key.to_owned(), value);
    let text = toml::to_string(&doc).unwrap();
    match World::from_str(&text, "probe.toml") {
        Ok(_) => panic!("{}: accepted by the parser:\n{text}", child(path, key)),
        Err(e) => e,
    }
}

/// The backticked names after `expected` in a serde message (`expected one of `a`, `b``,
/// `expected `a` or `b``, `expected `a``); none for "there are no fields/variants".
fn expected_list(message: &str) -> BTreeSet<String> {
    match message.split_once(", expected ") {
        Some((_, list)) => spans(list).into_iter().collect(),
        None if message.contains("there are no") => BTreeSet::new(),
        None => panic!("no `expected` list in {message:?}"),
    }
}

/// The keys the parser accepts in the table at `path`: the list of the error for an unknown key.
fn accepted_keys(path: &str) -> BTreeSet<String> {
    let err = parse_with(path, PROBE, Value::Integer(1));
    let field = child(path, PROBE);
    match &err {
        WorldError::UnknownField {
            field: f, message, ..
        } if *f == field => expected_list(message),
        other => panic!("{field}: expected an unknown-field error there, got: {other}"),
    }
}

/// The values the parser accepts for `key` in the table at `path` (an array of them when
/// `array`): the list of the error for an unknown value.
fn accepted_values(path: &str, key: &str, array: bool) -> BTreeSet<String> {
    let bad = Value::String(PROBE.to_owned());
    let (value, field) = if array {
        (Value::Array(vec![bad]), format!("{}[1]", child(path, key)))
    } else {
        (bad, child(path, key))
    };
    let err = parse_with(path, key, value);
    match &err {
        WorldError::WrongType {
            field: f, message, ..
        } if *f == field && message.contains("unknown variant") => expected_list(message),
        other => panic!("{field}: expected an unknown-variant error there, got: {other}"),
    }
}

/// The keys the parser accepts in a `kind = "variant"` table at `path`, `kind` included.
fn accepted_variant_keys(path: &str, variant: &str) -> BTreeSet<String> {
    let mut table = Table::new();
    table.insert("kind".to_owned(), Value::String(variant.to_owned()));
    table.insert(PROBE.to_owned(), Value::Integer(1));
    let (parent, key) = path.rsplit_once('.').unwrap_or(("", path));
    let err = parse_with(parent, key, Value::Table(table));
    let field = child(path, PROBE);
    let mut keys = match &err {
        WorldError::UnknownField {
            field: f, message, ..
        } if *f == field => expected_list(message),
        other => panic!("{field} (kind = {variant:?}): expected an unknown-field error, got: {other}"),
    };
    // serde takes the tag before the variant's fields and does not list it.
    keys.insert("kind".to_owned());
    keys
}

/// Fails with the section's name and the keys missing from / extra in the README.
fn assert_same(what: &str, documented: &BTreeSet<String>, accepted: &BTreeSet<String>) {
    let undocumented: Vec<_> = accepted.difference(documented).collect();
    let not_accepted: Vec<_> = documented.difference(accepted).collect();
    assert!(
        undocumented.is_empty() && not_accepted.is_empty(),
        "{what}: the README's table does not match the parser: accepted but not documented \
         {undocumented:?}, documented but not accepted {not_accepted:?}"
    );
}

/// `[[robot]]` -> `robot`, `[sensors.lrf]` -> `sensors.lrf`; `None` for other ids.
fn table_name(id: &str) -> Option<&str> {
    let inner = id.strip_prefix("[[").and_then(|s| s.strip_suffix("]]"));
    inner.or_else(|| id.strip_prefix('[').and_then(|s| s.strip_suffix(']')))
}

/// Where a `[...]` section is probed: its dotted name with `[1]` after every prefix that the
/// README documents as an array of tables (`[robot.pose]` -> `robot[1].pose`).
fn probe_path(name: &str, all: &[Section]) -> String {
    let mut path = String::new();
    let mut prefix = String::new();
    for part in name.split('.') {
        prefix = child(&prefix, part);
        path = child(&path, part);
        if all.iter().any(|s| s.id == format!("[[{prefix}]]")) {
            path.push_str("[1]");
        }
    }
    path
}

/// A tagged-variant section id `path.kind = "hold"`: (`path`, `hold`).
fn variant_of(id: &str) -> Option<(&str, &str)> {
    let (key, rest) = id.split_once(".kind = ")?;
    Some((key, rest.strip_prefix('"')?.strip_suffix('"')?))
}

/// Probe paths of every section with a row for `key` (the users of a tagged enum).
fn users_of(key: &str, all: &[Section]) -> Vec<String> {
    all.iter()
        .filter(|s| s.row(key).is_some())
        .filter_map(|s| table_name(&s.id).map(|name| child(&probe_path(name, all), key)))
        .collect()
}

#[test]
fn the_minimal_example_parses_and_validates() {
    let world = World::from_str(minimal_example(), "minimal.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(world.settings.name, "minimal");
    assert_eq!(world.robots.len(), 3);
    assert!(world.quadrotor.is_some());
    assert!(
        world.localization.enabled,
        "the example localises, as its text says"
    );
}

#[test]
fn the_error_examples_are_what_the_parser_prints() {
    let example = minimal_example();
    for broken in [
        example.replacen("duration_s", "duraton_s", 1),
        example.replacen("duration_s = 10.0", "duration_s = -1.0", 1),
    ] {
        assert_ne!(broken, example);
        let err = World::from_str(&broken, "minimal.toml").unwrap_err();
        let line = format!("mrl: {err}");
        assert!(
            README.contains(&line),
            "the README does not show this error:\n{line}"
        );
    }
}

#[test]
fn the_sections_table_lists_every_top_level_key() {
    let all = sections();
    let table = all
        .iter()
        .find(|s| s.id == "Sections")
        .expect("a ## Sections table");
    let documented: BTreeSet<String> = table
        .keys()
        .iter()
        .map(|k| {
            table_name(k)
                .unwrap_or_else(|| panic!("Sections: {k} is not a [table]"))
                .to_owned()
        })
        .collect();
    // `[robot_defaults]` is merged into the robots before serde sees the document.
    assert!(documented.contains("robot_defaults"));
    let mut accepted = accepted_keys("");
    accepted.insert("robot_defaults".to_owned());
    assert_same("top level (## Sections)", &documented, &accepted);
    for key in table.keys() {
        assert!(
            README
                .lines()
                .any(|l| l.starts_with('#') && l.contains(&format!("`{key}`"))),
            "Sections lists {key} but no heading documents it"
        );
    }
}

#[test]
fn every_section_lists_exactly_the_keys_the_parser_accepts() {
    let all = sections();
    let mut probed = 0;
    for section in all.iter().filter(|s| s.id != "Sections" && s.id != "Paths") {
        let documented = section.keys();
        if let Some(name) = table_name(&section.id) {
            let path = probe_path(name, &all);
            assert_same(
                &format!("{} (probed at {path})", section.id),
                &documented,
                &accepted_keys(&path),
            );
        } else if let Some((key, variant)) = variant_of(&section.id) {
            let users = users_of(key, &all);
            assert!(!users.is_empty(), "{}: no section has a `{key}` row", section.id);
            for path in users {
                let what = format!("{} (probed at {path})", section.id);
                assert_same(&what, &documented, &accepted_variant_keys(&path, variant));
            }
            let kind = section.row("kind").expect("a variant table has a `kind` row");
            let listed = section.listed_values(kind);
            assert_eq!(
                listed,
                BTreeSet::from([variant.to_owned()]),
                "{}: the kind row",
                section.id
            );
        } else {
            panic!(
                "README section {:?}: the test does not know how to probe it (name tables \
                 `[a.b]` / `[[a]]`, or variants `key.kind = \"name\"`)",
                section.id
            );
        }
        probed += 1;
    }
    assert!(
        probed >= 30,
        "only {probed} sections found: is the README's heading style intact?"
    );
}

#[test]
fn every_tagged_enum_documents_exactly_its_variants() {
    let all = sections();
    let tags: BTreeSet<&str> = all
        .iter()
        .filter_map(|s| variant_of(&s.id).map(|v| v.0))
        .collect();
    assert_eq!(tags, BTreeSet::from(["path", "triad"]), "tagged enums documented");
    for tag in tags {
        let documented: BTreeSet<String> = all
            .iter()
            .filter_map(|s| variant_of(&s.id))
            .filter(|(key, _)| *key == tag)
            .map(|(_, variant)| variant.to_owned())
            .collect();
        for path in users_of(tag, &all) {
            assert_same(
                &format!("{tag}.kind at {path}"),
                &documented,
                &accepted_values(&path, "kind", false),
            );
        }
    }
}

#[test]
fn every_enum_key_lists_exactly_its_values() {
    let all = sections();
    let mut probed = BTreeSet::new();
    for section in &all {
        let Some(name) = table_name(&section.id) else {
            continue;
        };
        let path = probe_path(name, &all);
        let type_column = section.column("type");
        for row in section.rows.iter().filter(|r| r[type_column].contains("string")) {
            let documented = section.listed_values(row);
            if documented.is_empty() {
                continue;
            }
            let key = key_of(&section.id, row);
            let array = row[type_column].starts_with("array");
            let what = format!("{} `{key}` (probed at {path})", section.id);
            assert_same(&what, &documented, &accepted_values(&path, &key, array));
            probed.insert(child(&path, &key));
        }
    }
    let expected = [
        "formation_control.heading_rule",
        "formation_control.mode",
        "localization.active",
        "localization.estimators",
        "quadrotor.feedback",
        "robot[1].path_frame",
    ];
    assert_eq!(
        probed,
        BTreeSet::from(expected.map(str::to_owned)),
        "enum keys with listed values"
    );
}

#[test]
fn every_sub_table_has_its_own_table() {
    let all = sections();
    for section in all.iter().filter(|s| s.id != "Sections") {
        let type_column = section.column("type");
        for row in section.rows.iter().filter(|r| r[type_column].contains("table")) {
            let key = key_of(&section.id, row);
            let name = match table_name(&section.id) {
                Some(parent) => child(parent, &key),
                None => key.clone(),
            };
            let documented = all.iter().any(|s| {
                s.id == format!("[{name}]")
                    || s.id == format!("[[{name}]]")
                    || variant_of(&s.id).is_some_and(|(tag, _)| tag == key)
            });
            assert!(
                documented,
                "{} `{key}` is a table, but no section documents its keys",
                section.id
            );
        }
    }
}

#[test]
fn formation_control_lists_every_key_of_the_controller_config() {
    // `[formation_control]`'s error list is written by hand in the worlds crate; the config's own
    // serde list shows a controller field that list would miss.
    let err = toml::from_str::<worlds::FormationControllerConfig>(&format!("{PROBE} = 1")).unwrap_err();
    let mut accepted = expected_list(err.message());
    assert!(accepted.remove("dt_s"), "the config has dt_s (set from rate_hz)");
    accepted.extend(["enabled".to_owned(), "rate_hz".to_owned()]);
    let all = sections();
    let section = all.iter().find(|s| s.id == "[formation_control]").unwrap();
    assert_same(
        "[formation_control] (controller config)",
        &section.keys(),
        &accepted,
    );
}

#[test]
fn robot_defaults_takes_every_robot_key_but_id_and_pose() {
    let all = sections();
    let robot = all.iter().find(|s| s.id == "[[robot]]").unwrap();
    assert_same(
        "[robot_defaults]",
        &robot.keys(),
        &accepted_keys("robot_defaults"),
    );
    for key in ["id", "pose"] {
        let err = parse_with("robot_defaults", key, Value::Integer(1));
        let field = format!("robot_defaults.{key}");
        assert!(
            matches!(&err, WorldError::Inconsistent { field: f, .. } if *f == field),
            "{field}: {err}"
        );
    }
}
