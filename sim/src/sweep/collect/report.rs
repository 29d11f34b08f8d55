//! `report.md`: the sweep, its run counts, each claim and comparison per grid point, and every
//! failed run with its error and the command that reproduces it.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::Path;

use super::CollectOutcome;
use super::claims::ClaimOutcome;
use super::comparisons::ComparisonOutcome;
use super::error::CollectError;
use super::plan::{Setting, SweepPlan, display_json};
use super::record::RunRecord;

/// Integers as comma-separated ranges of consecutive values, in their order:
/// `[1, 2, 3, 7, 9, 10]` is `1-3, 7, 9-10`.
pub fn ranges(values: &[u64]) -> String {
    let mut out = String::new();
    let mut i = 0;
    while i < values.len() {
        let start = values[i];
        let mut end = start;
        while i + 1 < values.len() && end.checked_add(1) == Some(values[i + 1]) {
            i += 1;
            end = values[i];
        }
        if !out.is_empty() {
            out.push_str(", ");
        }
        if end == start {
            let _ = write!(out, "{start}");
        } else {
            let _ = write!(out, "{start}-{end}");
        }
        i += 1;
    }
    out
}

/// Text for a Markdown table cell: `|` escaped, line breaks as spaces.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace(['\r', '\n'], " ")
}

/// A fenced code block around `body`, its fence longer than any backtick run inside.
fn code_block(out: &mut String, info: &str, body: &str) {
    let mut longest = 0;
    let mut run = 0;
    for c in body.chars() {
        run = if c == '`' { run + 1 } else { 0 };
        longest = longest.max(run);
    }
    let fence = "`".repeat(longest.max(2) + 1);
    let _ = writeln!(out, "{fence}{info}\n{}\n{fence}", body.trim_end_matches('\n'));
}

/// ` with `k = v`, ...` for a claim's or comparison's `where` settings, or nothing.
fn restriction_text(restrict_to: Option<&[Setting]>) -> String {
    let settings = restrict_to.unwrap_or_default();
    if settings.is_empty() {
        return String::new();
    }
    let listed: Vec<String> = settings
        .iter()
        .map(|r| format!("`{} = {}`", r.key, display_json(&r.value)))
        .collect();
    format!(" with {}", listed.join(", "))
}

/// The head of a table with one row per grid point: `point`, the sweep's axes, then `columns`
/// (markdown cells, each ending in `|`) aligned by `rules`.
fn point_table_head(out: &mut String, plan: &SweepPlan, columns: &str, rules: &str) {
    let mut header = String::from("| point |");
    let mut rule = String::from("|---:|");
    for axis in &plan.axes {
        let _ = write!(header, " {} |", cell(&axis.key));
        rule.push_str("---|");
    }
    header.push_str(columns);
    rule.push_str(rules);
    let _ = writeln!(out, "{header}\n{rule}");
}

/// A point row's first cells: its number and its axis values.
fn point_row_start(out: &mut String, plan: &SweepPlan, point: u64) {
    let _ = write!(out, "| {point} |");
    for v in plan.point_values(point) {
        let _ = write!(out, " {} |", cell(&display_json(v)));
    }
}

/// The claim's table: one row per covered point.
fn claim_section(out: &mut String, plan: &SweepPlan, claim: &ClaimOutcome) {
    let verdict = if claim.holds() { "holds" } else { "FAILS" };
    let _ = writeln!(out, "### {}: {verdict}\n", claim.name);
    let where_text = restriction_text(
        plan.claims
            .iter()
            .find(|c| c.name == claim.name)
            .map(|c| &c.restrict_to[..]),
    );
    let _ = writeln!(
        out,
        "`{} {}` in {} of the planned runs at every grid point{}.\n",
        claim.metric,
        claim.bound,
        share_text(claim.in_fraction),
        where_text
    );
    if claim.points.is_empty() {
        let _ = writeln!(out, "The claim covers no grid point, so it does not hold.\n");
        return;
    }
    point_table_head(
        out,
        plan,
        " k/n | fraction | required | result |",
        "---:|---:|---:|---|",
    );
    for p in &claim.points {
        point_row_start(out, plan, p.point);
        let _ = writeln!(
            out,
            " {}/{} | {:.3} | {} | {} |",
            p.passing_runs,
            p.planned_runs,
            p.fraction,
            claim.in_fraction,
            if p.holds { "pass" } else { "FAIL" }
        );
    }
    out.push('\n');
}

/// A number for a table cell: 4 decimals (`-0.0031`), in scientific notation below 0.001
/// (`2.500e-5`), `-` for none.
fn number(x: Option<f64>) -> String {
    match x {
        None => "-".to_owned(),
        Some(x) if x != 0.0 && x.abs() < 1e-3 => format!("{x:.3e}"),
        Some(x) => format!("{x:.4}"),
    }
}

/// The comparison's table: one row per covered point.
fn comparison_section(out: &mut String, plan: &SweepPlan, compare: &ComparisonOutcome) {
    let verdict = if compare.holds() { "shown" } else { "NOT SHOWN" };
    let _ = writeln!(
        out,
        "### {}: {verdict}
",
        compare.name
    );
    let where_text = restriction_text(
        plan.compares
            .iter()
            .find(|c| c.name == compare.name)
            .map(|c| &c.restrict_to[..]),
    );
    let _ = writeln!(
        out,
        "a = `{}`, b = `{}`, d = a - b paired by seed over the ok runs where both are non-null; \
         expected `{}` by the {} % t interval of the mean of d at every grid point{}.\n",
        compare.a,
        compare.b,
        compare.expectation_text(),
        100.0 * compare.confidence,
        where_text
    );
    if compare.points.is_empty() {
        let _ = writeln!(out, "The comparison covers no grid point, so it does not hold.\n");
        return;
    }
    point_table_head(
        out,
        plan,
        " n/runs | mean d | sd d | interval | share a<b | verdict |",
        "---:|---:|---:|---|---:|---|",
    );
    for p in &compare.points {
        point_row_start(out, plan, p.point);
        let interval = p.stats.ci.map_or_else(
            || "-".to_owned(),
            |(lo, hi)| format!("[{}, {}]", number(Some(lo)), number(Some(hi))),
        );
        let _ = writeln!(
            out,
            " {}/{} | {} | {} | {interval} | {} | {} |",
            p.stats.n,
            p.planned_runs,
            number(p.stats.mean),
            number(p.stats.sd),
            p.stats
                .share_a_less
                .map_or_else(|| "-".to_owned(), |s| format!("{s:.3}")),
            cell(&compare.verdict_text(p))
        );
    }
    out.push('\n');
}

/// The header part of the report: the sweep, the counts, the claims and the comparisons.
pub fn head(plan: &SweepPlan, outcome: &CollectOutcome, missing_runs: &[u64]) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Sweep {}\n", plan.name);
    let _ = writeln!(out, "- world: `{}`", plan.world);
    if let Some(sweep_file) = &plan.sweep_file {
        let _ = writeln!(out, "- sweep file: `{sweep_file}`");
    }
    let _ = writeln!(out, "- seeds ({}): {}", plan.seeds.len(), ranges(&plan.seeds));
    if plan.set.is_empty() {
        let _ = writeln!(out, "- set: none");
    } else {
        let _ = writeln!(out, "- set:");
        for s in &plan.set {
            let _ = writeln!(out, "  - `{} = {}`", s.key, s.value);
        }
    }
    if plan.axes.is_empty() {
        let _ = writeln!(out, "- axes: none (one grid point)");
    } else {
        let _ = writeln!(out, "- axes ({} grid points):", plan.points());
        for a in &plan.axes {
            let values: Vec<String> = a.values.iter().map(|v| v.to_string()).collect();
            let _ = writeln!(out, "  - `{}`: {}", a.key, values.join(", "));
        }
    }
    let o = outcome;
    let _ = writeln!(out, "\n## Runs\n");
    let _ = writeln!(
        out,
        "| planned | recorded | ok | failed | missing |\n|---:|---:|---:|---:|---:|"
    );
    let _ = writeln!(
        out,
        "| {} | {} | {} | {} | {} |\n",
        o.runs_planned, o.runs_recorded, o.runs_ok, o.runs_failed, o.runs_missing
    );
    if o.duplicate_records > 0 || o.torn_lines > 0 {
        let _ = writeln!(
            out,
            "Records of a run already recorded, dropped: {}. Cut-off last lines ignored: {}.\n",
            o.duplicate_records, o.torn_lines
        );
    }
    if !missing_runs.is_empty() {
        let _ = writeln!(out, "Missing runs: {}.\n", ranges(missing_runs));
    }
    let _ = writeln!(out, "## Claims\n");
    if o.claims.is_empty() {
        let _ = writeln!(out, "The sweep makes no claim.\n");
    } else {
        let _ = writeln!(
            out,
            "{} of {} claims hold.\n",
            o.claims_checked - o.claims_failed,
            o.claims_checked
        );
        for claim in &o.claims {
            claim_section(&mut out, plan, claim);
        }
    }
    if !o.comparisons.is_empty() {
        let _ = writeln!(out, "## Comparisons\n");
        let _ = writeln!(
            out,
            "{} of {} comparisons shown.\n",
            o.comparisons_checked - o.comparisons_failed,
            o.comparisons_checked
        );
        for compare in &o.comparisons {
            comparison_section(&mut out, plan, compare);
        }
    }
    let _ = writeln!(out, "## Failed runs\n");
    if o.runs_failed == 0 {
        let _ = writeln!(out, "None.");
    }
    out
}

/// One failed run's section.
pub fn failed_run(record: &RunRecord) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "### Run {} (point {}, seed {})\n",
        record.run, record.point, record.seed
    );
    code_block(
        &mut out,
        "text",
        record.error.as_deref().unwrap_or("(no error given)"),
    );
    out.push('\n');
    code_block(
        &mut out,
        "sh",
        record.command.as_deref().unwrap_or("(no command given)"),
    );
    out
}

/// Writes the report: [`head`], then the failed runs, each fetched by `fetch` from its
/// handle in `failed_runs` (in run order), so that no more than one is held at a time.
pub fn write_report<H>(
    path: &Path,
    plan: &SweepPlan,
    outcome: &CollectOutcome,
    missing_runs: &[u64],
    failed_runs: &[H],
    mut fetch: impl FnMut(&H) -> Result<RunRecord, CollectError>,
) -> Result<(), CollectError> {
    let mut out = BufWriter::new(File::create(path).map_err(CollectError::io(path))?);
    out.write_all(head(plan, outcome, missing_runs).as_bytes())
        .map_err(CollectError::io(path))?;
    for (i, handle) in failed_runs.iter().enumerate() {
        let record = fetch(handle)?;
        let separator = if i > 0 { "\n" } else { "" };
        out.write_all(format!("{separator}{}", failed_run(&record)).as_bytes())
            .map_err(CollectError::io(path))?;
    }
    out.flush().map_err(CollectError::io(path))
}

/// A claim's required share of runs in words: `all`, or `at least 90 %`.
fn share_text(in_fraction: f64) -> String {
    if in_fraction >= 1.0 {
        "all".to_owned()
    } else {
        format!("at least {} %", (in_fraction * 1e4).round() / 1e2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn consecutive_runs_collapse_to_ranges() {
        assert_eq!(ranges(&[1, 2, 3, 7, 9, 10]), "1-3, 7, 9-10");
        assert_eq!(ranges(&[]), "");
        assert_eq!(ranges(&[5]), "5");
    }

    #[test]
    fn small_numbers_keep_their_digits() {
        let got: Vec<String> = [Some(-0.00312), Some(2.5e-5), Some(0.0), Some(272.25), None]
            .into_iter()
            .map(number)
            .collect();
        assert_eq!(got, ["-0.0031", "2.500e-5", "0.0000", "272.2500", "-"]);
    }

    #[test]
    fn a_claims_share_reads_as_all_or_a_percentage() {
        assert_eq!(share_text(1.0), "all");
        assert_eq!(share_text(0.9), "at least 90 %");
        assert_eq!(share_text(0.95), "at least 95 %");
        assert_eq!(share_text(0.125), "at least 12.5 %");
    }

    #[test]
    fn code_fence_outgrows_backticks_in_the_body() {
        let mut out = String::new();
        code_block(&mut out, "", "a ```` b");
        assert!(out.starts_with("`````\n"), "{out}");
    }
}
