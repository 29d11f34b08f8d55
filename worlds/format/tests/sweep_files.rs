//! Sweep files: the shipped ones load, and a bad one is refused with FILE:LINE:COLUMN and the
//! field before any run starts.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use worlds::{Bound, DEFAULT_CONFIDENCE, Expectation, Operand, Sweep, SweepValue, worlds_dir};

const GOOD: &str = r#"[sweep]
name = "t"
world = "hover.toml"
seeds = { first = 10, count = 3 }
set = { "world.duration_s" = 2.0 }

[[axis]]
key = "sensors.camera.range_sigma_m"
values = [0.03, 0.06]

[[axis]]
key = "localization.particles"
values = [250, 500]

[[claim]]
name = "EKF within 0.2 m"
metric = "estimators.ekf.rmse_m.xyz"
at_most = 0.2
in_fraction = 0.5
where = { "sensors.camera.range_sigma_m" = 0.03 }
"#;

/// [`GOOD`] with two comparisons (from line 22 on).
fn with_compares() -> String {
    GOOD.to_owned()
        + r#"
[[compare]]
name = "EKF better than PF"
a = "estimators.ekf.rmse_m.xyz"
b = "estimators.pf.rmse_m.xyz"
expect = "a < b"
where = { "localization.particles" = 500 }

[[compare]]
name = "EKF equal to PF"
a = "estimators.ekf.rmse_m.xyz"
b = 0.1
expect = "equal"
within = 0.003
confidence = 0.9
"#
}

fn load(text: &str) -> Result<Sweep, String> {
    Sweep::from_str(text, "s.toml", worlds_dir()).map_err(|e| e.to_string())
}

fn refused(text: &str) -> String {
    load(text).expect_err("sweep accepted")
}

#[test]
fn a_good_sweep_has_its_grid_in_row_major_order() {
    let s = load(GOOD).expect("valid");
    assert_eq!(s.seeds, [10, 11, 12]);
    assert_eq!((s.points(), s.runs()), (4, 12));
    assert_eq!(
        s.point_values(1),
        [SweepValue::Float(0.03), SweepValue::Integer(500)]
    );
    assert_eq!(
        s.point_values(2),
        [SweepValue::Float(0.06), SweepValue::Integer(250)]
    );
    assert_eq!(s.run(7), (2, 11));
    let args: Vec<String> = s.point_overrides(3).iter().map(|o| o.as_arg()).collect();
    assert_eq!(
        args,
        [
            "world.duration_s=2.0",
            "sensors.camera.range_sigma_m=0.06",
            "localization.particles=500"
        ]
    );
    let c = &s.claims[0];
    assert_eq!(c.bound, Bound::AtMost(0.2));
    assert!(c.applies_to(&s.axes, &s.point_values(0)));
    assert!(!c.applies_to(&s.axes, &s.point_values(2)));
    assert_eq!(c.metric_at.to_string(), "s.toml:17:10");
}

#[test]
fn the_shipped_sweeps_load() {
    let dir = worlds_dir().join("sweeps");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("worlds/sweeps") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|x| x == "toml") {
            Sweep::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 3, "{n} sweeps in {}", dir.display());
}

#[test]
fn an_unknown_axis_key_is_refused_at_its_value() {
    let e = refused(&GOOD.replace(
        "key = \"sensors.camera.range_sigma_m\"",
        "key = \"sensors.camera.range_sigma\"",
    ));
    assert!(
        e.starts_with("s.toml:9:11 (axis[1].values[1]): sensors.camera.range_sigma: unknown field"),
        "{e}"
    );
}

#[test]
fn a_value_of_the_wrong_type_is_refused() {
    let e = refused(&GOOD.replace("values = [250, 500]", "values = [250, \"many\"]"));
    assert!(
        e.starts_with("s.toml:13:16 (axis[2].values[2]): localization.particles: "),
        "{e}"
    );
}

#[test]
fn a_value_out_of_range_is_left_to_its_runs() {
    let s = load(&GOOD.replace("values = [0.03, 0.06]", "values = [0.03, -1.0]")).expect("valid sweep");
    assert_eq!(s.axes[0].values[1], SweepValue::Float(-1.0));
}

#[test]
fn empty_values_and_zero_seeds_are_refused() {
    let e = refused(&GOOD.replace("values = [250, 500]", "values = []"));
    assert!(e.starts_with("s.toml:13:10: axis[2].values: no values"), "{e}");
    let e = refused(&GOOD.replace("count = 3", "count = 0"));
    assert!(e.starts_with("s.toml:4:9: sweep.seeds: no seeds"), "{e}");
    let e = refused(&GOOD.replace("seeds = { first = 10, count = 3 }", "seeds = [1, 2, 1]"));
    assert!(e.contains("seed 1 is listed twice"), "{e}");
}

#[test]
fn a_world_that_does_not_exist_is_refused_at_its_path() {
    let e = refused(&GOOD.replace("world = \"hover.toml\"", "world = \"nowhere.toml\""));
    assert!(
        e.starts_with("s.toml:3:9: sweep.world: cannot read world file "),
        "{e}"
    );
}

#[test]
fn a_bad_claim_is_refused() {
    let e = refused(&GOOD.replace("at_most = 0.2", "at_most = 0.2\nat_least = 0.1"));
    assert!(
        e.contains("claim[1].at_least: give `at_most` or `at_least`, not both"),
        "{e}"
    );
    let e = refused(&GOOD.replace("in_fraction = 0.5", "in_fraction = 1.5"));
    assert!(
        e.starts_with("s.toml:19:15: claim[1].in_fraction: must be in (0, 1]"),
        "{e}"
    );
    let e = refused(&GOOD.replace("= 0.03 }", "= 0.04 }"));
    assert!(e.contains("not one of the axis' values"), "{e}");
    let e = refused(&GOOD.replace("where = { \"sensors", "where = { \"sensor"));
    assert!(e.contains("is not an axis of this sweep"), "{e}");
}

#[test]
fn comparisons_parse_with_their_operands_margins_and_defaults() {
    let s = load(&with_compares()).expect("valid");
    assert_eq!(s.compares.len(), 2);
    let (less, equal) = (&s.compares[0], &s.compares[1]);
    assert_eq!(less.a, "estimators.ekf.rmse_m.xyz");
    assert_eq!(less.a_at.to_string(), "s.toml:24:5");
    match &less.b {
        Operand::Metric { name, at } => {
            assert_eq!(name, "estimators.pf.rmse_m.xyz");
            assert_eq!(at.to_string(), "s.toml:25:5");
        }
        other => panic!("b of the first comparison: {other:?}"),
    }
    assert_eq!(less.expect, Expectation::Less);
    assert_eq!(less.confidence, DEFAULT_CONFIDENCE);
    assert!(less.applies_to(&s.axes, &s.point_values(1)));
    assert!(!less.applies_to(&s.axes, &s.point_values(2)));
    assert_eq!(equal.b, Operand::Value(0.1));
    assert_eq!(equal.expect, Expectation::Equal { within: 0.003 });
    assert_eq!(equal.confidence, 0.9);
    assert!((0..4).all(|p| equal.applies_to(&s.axes, &s.point_values(p))));
}

#[test]
fn a_bad_comparison_is_refused_at_its_place() {
    let c = with_compares();
    for (from, to, expected) in [
        (
            "expect = \"a < b\"",
            "expect = \"a < b\"\nzz = 1",
            "s.toml:27:1: compare[1].zz: unknown field `zz`",
        ),
        (
            "a = \"estimators.ekf.rmse_m.xyz\"\nb = \"",
            "b = \"",
            "s.toml:22:1: compare[1]: missing field `a`",
        ),
        (
            "b = \"estimators.pf.rmse_m.xyz\"\n",
            "",
            "s.toml:22:1: compare[1]: missing field `b`",
        ),
        (
            "b = \"estimators.pf.rmse_m.xyz\"",
            "b = \"estimators.ekf.rmse_m.xyz\"",
            "s.toml:25:5: compare[1].b: `estimators.ekf.rmse_m.xyz` is also `a`",
        ),
        (
            "b = 0.1",
            "b = [0.1]",
            "s.toml:32:5: compare[2].b: expected a metric name (string) or a number, got array",
        ),
        (
            "expect = \"a < b\"",
            "expect = \"a <= b\"",
            "s.toml:26:10: compare[1].expect: \"a <= b\": expected \"a < b\", \"a > b\" or \"equal\"",
        ),
        (
            "expect = \"a < b\"",
            "expect = \"a < b\"\nwithin = 0.01",
            "s.toml:27:10: compare[1].within: `within` is the margin of `expect = \"equal\"`",
        ),
        (
            "within = 0.003\n",
            "",
            "s.toml:29:1: compare[2]: missing field `within`",
        ),
        (
            "within = 0.003",
            "within = 0.0",
            "s.toml:34:10: compare[2].within: the equivalence margin must be > 0, got 0",
        ),
        (
            "within = 0.003",
            "within = -0.003",
            "s.toml:34:10: compare[2].within: the equivalence margin must be > 0, got -0.003",
        ),
        (
            "confidence = 0.9",
            "confidence = 1.0",
            "s.toml:35:14: compare[2].confidence: must be in (0, 1), got 1",
        ),
        (
            "confidence = 0.9",
            "confidence = 0",
            "s.toml:35:14: compare[2].confidence: must be in (0, 1), got 0",
        ),
        (
            "\"localization.particles\" = 500 }",
            "\"localization.particles\" = 600 }",
            "s.toml:27:38: compare[1].where.\"localization.particles\": 600 is not one of the axis' values, so the comparison would never be checked",
        ),
        (
            "where = { \"localization.particles\"",
            "where = { \"localization.particle\"",
            "s.toml:27:11: compare[1].where.\"localization.particle\": `localization.particle` is not an axis",
        ),
    ] {
        assert!(c.contains(from), "the test's sweep lacks {from:?}");
        let e = refused(&c.replacen(from, to, 1));
        assert!(
            e.starts_with(expected),
            "{from:?} -> {to:?}:\n got      {e}\n expected {expected}..."
        );
    }
}

#[test]
fn unknown_keys_and_bad_syntax_are_refused_with_their_place() {
    let e = refused(&GOOD.replace("[[claim]]", "[[claims]]"));
    assert!(
        e.starts_with("s.toml:15:3: claims: unknown field `claims`"),
        "{e}"
    );
    let e = refused(&GOOD.replace("name = \"t\"", "name = \"t\"\nnmae = \"u\""));
    assert!(e.starts_with("s.toml:3:1: sweep.nmae: unknown field"), "{e}");
    let e = refused(&GOOD.replace("name = \"t\"", "name = \"../t\""));
    assert!(e.contains("sweep.name: \"../t\": must be letters"), "{e}");
    let e = refused("[sweep\nname = 1");
    assert!(e.starts_with("s.toml:1:7: "), "{e}");
}

#[test]
fn the_reference_documents_every_sweep_key() {
    let readme = include_str!("../../README.md");
    let start = readme.find("## Sweep files").expect("README has a sweep section");
    let section = &readme[start..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |i| i + 3)];
    for key in [
        "[sweep]",
        "name",
        "world",
        "seeds",
        "first",
        "count",
        "set",
        "[[axis]]",
        "key",
        "values",
        "[[claim]]",
        "metric",
        "at_most",
        "at_least",
        "in_fraction",
        "where",
        "[[compare]]",
        "a",
        "b",
        "expect",
        "within",
        "confidence",
    ] {
        assert!(
            section.contains(&format!("`{key}`")),
            "the sweep section does not document `{key}`"
        );
    }
    // The parser refuses what the section does not list: an unknown key at each level.
    for (from, to) in [
        ("name = \"t\"", "name = \"t\"\nzz = 1"),
        (
            "key = \"localization.particles\"",
            "key = \"localization.particles\"\nzz = 1",
        ),
        ("at_most = 0.2", "at_most = 0.2\nzz = 1"),
        ("confidence = 0.9", "confidence = 0.9\nzz = 1"),
    ] {
        assert!(refused(&with_compares().replace(from, to)).contains("unknown field `zz`"));
    }
}
