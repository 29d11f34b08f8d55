//! A run summary's numeric leaves as dotted column names ([`flatten_summary`]).

use serde_json::Value;

/// Top-level summary keys that are not metrics: the run's identity (`world`, `seed`,
/// `active_estimator`, `overrides`) and its wall-clock figures (`wall_time_s`,
/// `real_time_factor`, which go to `timings.csv` because they differ between two runs of
/// the same seed).
pub const SKIPPED_KEYS: [&str; 6] = [
    "world",
    "seed",
    "active_estimator",
    "overrides",
    "wall_time_s",
    "real_time_factor",
];

/// The top-level array whose elements are keyed by their `id` field.
pub const KEYED_BY_ID: &str = "robots";

/// One flattened value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LeafValue {
    /// A JSON integer that fits i64.
    Int(i64),
    /// Any other JSON number (an integer above `i64::MAX` is taken as a float).
    Float(f64),
    /// JSON `null` (NaN in the summary): the column exists, the value is missing.
    Null,
}

impl LeafValue {
    /// The value as f64 (`None` when null).
    pub fn as_f64(self) -> Option<f64> {
        match self {
            Self::Int(i) => Some(i as f64),
            Self::Float(x) => Some(x),
            Self::Null => None,
        }
    }
}

/// One flattened summary leaf: its dotted key and its value.
#[derive(Debug, Clone, PartialEq)]
pub struct Leaf {
    /// Dotted key (`estimators.ekf.rmse_m.xyz`).
    pub key: String,
    /// The value.
    pub value: LeafValue,
}

/// The numeric leaves of a run summary as `(dotted key, value)`, generically, so that a
/// summary with other fields flattens without code changes.
///
/// Rules:
/// * an object recurses, its keys joined to the parent's with `.`, visited in byte order of
///   the key names (so the order depends neither on how the JSON was written nor on
///   serde_json's map type);
/// * a number is a value: [`LeafValue::Int`] when it is an integer that fits i64
///   (`is_i64`), else [`LeafValue::Float`];
/// * `null` is a missing value ([`LeafValue::Null`]): the key still exists;
/// * strings and booleans are skipped;
/// * the top-level keys in [`SKIPPED_KEYS`] are skipped;
/// * the top-level array [`KEYED_BY_ID`] (`robots`) is keyed by each element's `id` (a
///   number or string; an element without one by its position) and each element's other
///   fields recurse under it: `robots.2.pose_rmse_m`; elements that are not objects are
///   skipped;
/// * any other array that is empty or holds only objects (`triads`) contributes only its
///   length, as the integer `<key>.count`; other arrays are skipped;
/// * a key produced twice (a literal dotted key equal to a nested one, two robots with the
///   same id) keeps its first value in this order.
///
/// A summary that is not an object (`null` for a failed run) has no leaves.
pub fn flatten_summary(summary: &Value) -> Vec<Leaf> {
    let mut out = Vec::new();
    let Value::Object(map) = summary else {
        return out;
    };
    let mut key = String::new();
    for (name, value) in sorted_entries(map) {
        if SKIPPED_KEYS.contains(&name) {
            continue;
        }
        key.clear();
        key.push_str(name);
        match value {
            Value::Array(items) if name == KEYED_BY_ID => flatten_keyed_by_id(items, &mut key, &mut out),
            _ => flatten_value(value, &mut key, &mut out),
        }
    }
    drop_repeated_keys(&mut out);
    out
}

/// The object's entries sorted by key.
fn sorted_entries(map: &serde_json::Map<String, Value>) -> Vec<(&str, &Value)> {
    let mut entries: Vec<(&str, &Value)> = map.iter().map(|(k, v)| (k.as_str(), v)).collect();
    entries.sort_unstable_by(|a, b| a.0.cmp(b.0));
    entries
}

/// Appends the leaves of `value` under `key` (which it restores before returning).
fn flatten_value(value: &Value, key: &mut String, out: &mut Vec<Leaf>) {
    match value {
        Value::Null => out.push(Leaf {
            key: key.clone(),
            value: LeafValue::Null,
        }),
        Value::Number(n) => {
            let value = match n.as_i64() {
                Some(i) => LeafValue::Int(i),
                None => LeafValue::Float(n.as_f64().unwrap_or(f64::NAN)),
            };
            out.push(Leaf {
                key: key.clone(),
                value,
            });
        }
        Value::Bool(_) | Value::String(_) => {}
        Value::Object(map) => {
            let len = key.len();
            for (name, v) in sorted_entries(map) {
                key.push('.');
                key.push_str(name);
                flatten_value(v, key, out);
                key.truncate(len);
            }
        }
        Value::Array(items) => {
            if items.iter().all(Value::is_object) {
                out.push(Leaf {
                    key: format!("{key}.count"),
                    value: LeafValue::Int(items.len() as i64),
                });
            }
        }
    }
}

/// Appends the leaves of the elements of the array [`KEYED_BY_ID`], each under its id.
fn flatten_keyed_by_id(items: &[Value], key: &mut String, out: &mut Vec<Leaf>) {
    let len = key.len();
    for (position, item) in items.iter().enumerate() {
        let Value::Object(map) = item else {
            continue;
        };
        let id = match map.get("id") {
            Some(Value::Number(n)) => n.to_string(),
            Some(Value::String(s)) => s.clone(),
            _ => position.to_string(),
        };
        for (name, v) in sorted_entries(map) {
            if name == "id" {
                continue;
            }
            key.push('.');
            key.push_str(&id);
            key.push('.');
            key.push_str(name);
            flatten_value(v, key, out);
            key.truncate(len);
        }
    }
}

/// Removes every leaf whose key an earlier leaf already has.
fn drop_repeated_keys(out: &mut Vec<Leaf>) {
    let mut order: Vec<usize> = (0..out.len()).collect();
    order.sort_by(|&a, &b| out[a].key.cmp(&out[b].key).then(a.cmp(&b)));
    let mut repeated = vec![false; out.len()];
    let mut any = false;
    for pair in order.windows(2) {
        if out[pair[0]].key == out[pair[1]].key {
            repeated[pair[1]] = true;
            any = true;
        }
    }
    if any {
        let mut i = 0;
        out.retain(|_| {
            let keep = !repeated[i];
            i += 1;
            keep
        });
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use serde_json::json;

    fn keys(leaves: &[Leaf]) -> Vec<&str> {
        leaves.iter().map(|l| l.key.as_str()).collect()
    }

    #[test]
    fn nested_numbers_become_dotted_keys_in_key_order() {
        let s = json!({"b": {"y": 2, "x": 1.5}, "a": 3});
        let leaves = flatten_summary(&s);
        assert_eq!(keys(&leaves), ["a", "b.x", "b.y"]);
        assert_eq!(leaves[0].value, LeafValue::Int(3));
        assert_eq!(leaves[1].value, LeafValue::Float(1.5));
    }

    #[test]
    fn whole_floats_stay_floats_and_integers_stay_integers() {
        let s: Value = serde_json::from_str(r#"{"f": 2.0, "i": 2, "big": 18446744073709551615}"#).unwrap();
        let leaves = flatten_summary(&s);
        assert_eq!(leaves[0].value, LeafValue::Float(18446744073709551615.0));
        assert_eq!(leaves[1].value, LeafValue::Float(2.0));
        assert_eq!(leaves[2].value, LeafValue::Int(2));
    }

    #[test]
    fn null_is_a_missing_value_with_a_column() {
        let leaves = flatten_summary(&json!({"e": {"nees_mean": null}}));
        assert_eq!(
            leaves,
            [Leaf {
                key: "e.nees_mean".into(),
                value: LeafValue::Null
            }]
        );
    }

    #[test]
    fn identity_and_wall_clock_keys_strings_and_booleans_are_skipped() {
        let s = json!({
            "world": "w", "seed": 3, "active_estimator": "ekf", "overrides": ["a=1"],
            "wall_time_s": 1.0, "real_time_factor": 20.0, "name": "x", "flag": true,
            "sim_time_s": 30.0
        });
        assert_eq!(keys(&flatten_summary(&s)), ["sim_time_s"]);
    }

    #[test]
    fn robots_are_keyed_by_id_and_other_object_arrays_by_count() {
        let s = json!({
            "robots": [{"id": 2, "pose_rmse_m": 0.1}, {"id": 1, "pose_rmse_m": null}],
            "triads": [{"t_s": 0.0, "number": 1, "robots": [1, 2, 3]}, {"t_s": 1.0}],
            "empty": [],
            "numbers": [1, 2, 3]
        });
        let leaves = flatten_summary(&s);
        assert_eq!(
            keys(&leaves),
            [
                "empty.count",
                "robots.2.pose_rmse_m",
                "robots.1.pose_rmse_m",
                "triads.count"
            ]
        );
        assert_eq!(leaves[0].value, LeafValue::Int(0));
        assert_eq!(leaves[3].value, LeafValue::Int(2));
    }

    #[test]
    fn a_key_produced_twice_keeps_its_first_value() {
        let s = json!({"a": {"b": 1}, "a.b": 2});
        let leaves = flatten_summary(&s);
        assert_eq!(
            leaves,
            [Leaf {
                key: "a.b".into(),
                value: LeafValue::Int(1)
            }]
        );
    }

    #[test]
    fn a_failed_runs_null_summary_has_no_leaves() {
        assert!(flatten_summary(&Value::Null).is_empty());
    }
}
