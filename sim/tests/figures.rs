//! `mrl figures` on a cheap subset: every PNG decodes, has its size and is not blank; two
//! runs give the same bytes; the numbers FIGURES.md states are the ones its CSVs give.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use sim::cli::figures::{FiguresArgs, run};

/// The figures of the shared run: the cheap ones (the Ch. 7 maps, two short worlds, the
/// timing table).
const SUBSET: [&str; 5] = [
    "table_7_1",
    "fig_7_15_7_16",
    "fig_7_20_to_7_22",
    "sec_9_2_circle_moving",
    "ch10_rt_circle",
];

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mrl-figures-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn make(dir: &Path, only: &[&str]) {
    run(&FiguresArgs {
        out: dir.to_path_buf(),
        only: only.iter().map(|s| s.to_string()).collect(),
        seeds: 1,
        quiet: true,
    })
    .unwrap_or_else(|e| panic!("mrl figures: {e}"));
}

/// The shared run of [`SUBSET`].
fn shared() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = out_dir("shared");
        make(&dir, &SUBSET);
        dir
    })
}

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

/// A CSV as a header and rows of cells.
fn csv(dir: &Path, file: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let text = read(dir, file);
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines.map(|l| l.split(',').map(String::from).collect()).collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

#[test]
fn every_png_decodes_with_its_size_and_is_not_blank() {
    let dir = shared();
    let mut pngs: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "png"))
        .collect();
    pngs.sort();
    // table_7_1 has no picture; the others one each, fig_7_20 one.
    assert_eq!(pngs.len(), SUBSET.len() - 1, "{pngs:?}");
    for png in &pngs {
        let img = image::open(png)
            .unwrap_or_else(|e| panic!("{}: {e}", png.display()))
            .to_luma8();
        let (w, h) = img.dimensions();
        assert!(
            w >= 1000 && h >= 800,
            "{}: {w} x {h} px, expected at least 1000 x 800",
            png.display()
        );
        let n = f64::from(w * h);
        let mean = img.pixels().map(|p| f64::from(p.0[0])).sum::<f64>() / n;
        let var = img
            .pixels()
            .map(|p| (f64::from(p.0[0]) - mean).powi(2))
            .sum::<f64>()
            / n;
        // A white page with a few labels has a variance of a few hundred; a drawn figure
        // with filled maps or many lines well above that, and a blank one 0.
        assert!(
            var > 500.0,
            "{}: grey variance {var:.1}, expected > 500 (blank?)",
            png.display()
        );
        let csv = png.with_extension("csv");
        let shares = png.with_file_name(format!(
            "{}_shares.csv",
            png.file_stem().unwrap().to_string_lossy()
        ));
        assert!(
            csv.exists() || shares.exists(),
            "{}: no CSV beside it",
            png.display()
        );
    }
    let md = read(dir, "FIGURES.md");
    for png in &pngs {
        let file = png.file_name().unwrap().to_string_lossy().to_string();
        assert!(
            md.contains(&format!("]({file})")),
            "FIGURES.md does not show {file}"
        );
    }
}

#[test]
fn two_runs_give_the_same_png_and_csv_bytes() {
    let only = ["fig_7_15_7_16", "ch10_rt_circle"];
    let again = out_dir("again");
    make(&again, &only);
    let first = shared();
    let mut compared = 0;
    for entry in std::fs::read_dir(&again).unwrap() {
        let path = entry.unwrap().path();
        let file = path.file_name().unwrap().to_string_lossy().to_string();
        if file == "FIGURES.md" {
            continue;
        }
        let a = std::fs::read(first.join(&file)).unwrap();
        let b = std::fs::read(&path).unwrap();
        assert!(
            a == b,
            "{file}: {} bytes against {} bytes, not identical",
            a.len(),
            b.len()
        );
        compared += 1;
    }
    assert_eq!(compared, 4, "two PNGs and two CSVs");
    let _ = std::fs::remove_dir_all(&again);
}

#[test]
fn table_7_1_ratios_in_figures_md_are_the_csvs() {
    let dir = shared();
    let (header, rows) = csv(dir, "table_7_1.csv");
    let (m, d, t) = (
        column(&header, "method"),
        column(&header, "draws"),
        column(&header, "mean_s_per_point"),
    );
    let mut sums: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    for r in &rows {
        let key = if r[d] == "0" {
            r[m].clone()
        } else {
            format!("{} {}", r[m], r[d])
        };
        let e = sums.entry(key).or_default();
        e.0 += r[t].parse::<f64>().unwrap();
        e.1 += 1.0;
    }
    assert_eq!(sums.len(), 6, "six timed methods: {sums:?}");
    assert!(sums.values().all(|(_, n)| *n == 5.0), "five runs each: {sums:?}");
    let mean = |k: &str| sums[k].0 / sums[k].1;
    let md = read(dir, "FIGURES.md");
    for (num, den, thesis) in [
        ("pairwise-mc 50", "pairwise", "51.5x"),
        ("pairwise-mc 1000", "pairwise", "1122.8x"),
        ("exact-mc 50", "exact", "-"),
        ("exact-mc 1000", "exact", "-"),
    ] {
        let ratio = mean(num) / mean(den);
        let row = format!("| {num} / {den} | {ratio:.1}x | {thesis} |");
        assert!(
            md.contains(&row),
            "FIGURES.md lacks the row {row}, computed from table_7_1.csv"
        );
        // Monte Carlo must cost more than the closed form it approximates.
        assert!(ratio > 1.0, "{num} / {den} = {ratio}");
    }
}

#[test]
fn noise_spans_in_figures_md_are_the_csvs() {
    let dir = shared();
    let (header, rows) = csv(dir, "fig_7_20_to_7_22_shares.csv");
    let md = read(dir, "FIGURES.md");
    for (method, what, col) in [
        ("pairwise", "sigma_p", "pairwise_vs_sigma_p"),
        ("pairwise", "sigma_l", "pairwise_vs_sigma_l"),
        ("exact", "sigma_p", "exact_vs_sigma_p"),
        ("exact", "sigma_l", "exact_vs_sigma_l"),
    ] {
        let c = column(&header, col);
        let v: Vec<f64> = rows.iter().map(|r| r[c].parse().unwrap()).collect();
        let span = v.iter().copied().fold(f64::MIN, f64::max) - v.iter().copied().fold(f64::MAX, f64::min);
        let row = format!(
            "| {method}, {what} swept | {:.4} | {:.4} | {:.4} | {span:.4} |",
            v[0],
            v[9],
            v[v.len() - 1]
        );
        assert!(md.contains(&row), "FIGURES.md lacks {row}, computed from the CSV");
        // More noise, less solvability: the last share is below the first.
        assert!(
            v[v.len() - 1] < v[0],
            "{col}: {} at 0.3 m against {} at 0.01 m",
            v[v.len() - 1],
            v[0]
        );
    }
}

#[test]
fn circle_moving_lap_sequences_in_figures_md_are_the_csvs() {
    let dir = shared();
    let (header, rows) = csv(dir, "sec_9_2_circle_moving.csv");
    let (t, triad) = (column(&header, "t_s"), column(&header, "triad"));
    let md = read(dir, "FIGURES.md");
    for lap in 0..3 {
        let (start, end) = (25.0 * lap as f64, 25.0 * (lap + 1) as f64);
        let mut seq: Vec<usize> = Vec::new();
        for r in &rows {
            let ts: f64 = r[t].parse().unwrap();
            if ts >= start && ts < end && !r[triad].is_empty() {
                let n: usize = r[triad].parse().unwrap();
                if seq.last() != Some(&n) {
                    seq.push(n);
                }
            }
        }
        assert!(!seq.is_empty(), "lap {}: no triad in the CSV", lap + 1);
        let row = format!("| {} | {}-{} | {seq:?} |", lap + 1, 25 * lap, 25 * (lap + 1));
        assert!(md.contains(&row), "FIGURES.md lacks {row}, computed from the CSV");
    }
}

/// The committed snapshot `docs/figures/` (written by `mrl figures`, see the README).
fn snapshot() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/figures")
}

/// Table 7.1's ratio of the mean times of two columns of a `table_7_1.csv`.
fn table_ratio(dir: &Path, num: (&str, &str), den: &str) -> f64 {
    let (header, rows) = csv(dir, "table_7_1.csv");
    let (m, d, t) = (
        column(&header, "method"),
        column(&header, "draws"),
        column(&header, "mean_s_per_point"),
    );
    let mean = |method: &str, draws: &str| {
        let v: Vec<f64> = rows
            .iter()
            .filter(|r| r[m] == method && r[d] == draws)
            .map(|r| r[t].parse().unwrap())
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    mean(num.0, num.1) / mean(den, "0")
}

#[test]
fn readme_numbers_are_the_committed_snapshot_csvs() {
    let dir = snapshot();
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md")).unwrap();
    let snapshot_md = read(&dir, "FIGURES.md");
    for (draws, thesis) in [("50", "51.5x"), ("1000", "1122.8x")] {
        let r = table_ratio(&dir, ("pairwise-mc", draws), "pairwise");
        let text = format!("{r:.1}x");
        assert!(
            readme.contains(&text),
            "README lacks {text} (pairwise-mc {draws} / pairwise of docs/figures/table_7_1.csv)"
        );
        let row = format!("| pairwise-mc {draws} / pairwise | {text} | {thesis} |");
        assert!(snapshot_md.contains(&row), "docs/figures/FIGURES.md lacks {row}");
    }
    let (header, rows) = csv(&dir, "fig_7_20_to_7_22_shares.csv");
    for col in [
        "pairwise_vs_sigma_p",
        "pairwise_vs_sigma_l",
        "exact_vs_sigma_p",
        "exact_vs_sigma_l",
    ] {
        let c = column(&header, col);
        let v: Vec<f64> = rows.iter().map(|r| r[c].parse().unwrap()).collect();
        let span = v.iter().copied().fold(f64::MIN, f64::max) - v.iter().copied().fold(f64::MAX, f64::min);
        let text = format!("moves by {span:.4}");
        let alt = format!("({span:.4} and");
        let alt2 = format!("and {span:.4} with");
        let alt3 = format!("by {span:.4} as");
        assert!(
            [text, alt, alt2, alt3]
                .iter()
                .any(|t| readme.contains(t.as_str())),
            "README lacks the span {span:.4} of {col} (docs/figures/fig_7_20_to_7_22_shares.csv)"
        );
    }
    for png in ["fig_7_20_to_7_22.png", "sec_9_3_corridor_turn.png"] {
        assert!(
            readme.contains(&format!("docs/figures/{png}")),
            "README does not show {png}"
        );
        let img = image::open(dir.join(png)).unwrap();
        assert!(img.width() >= 1000, "{png}: {} px wide", img.width());
    }
}
