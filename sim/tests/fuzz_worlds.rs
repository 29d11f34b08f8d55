//! `mrl check` ⇔ `mrl run` over mutated shipped worlds: a deterministic mutator (deleted keys and
//! headers, wrong types, extreme and non-finite numbers, huge arrays, duplicated and repeated
//! tables, swapped values, truncation, invalid UTF-8, garbage) makes a few thousand files; each
//! goes through `mrl check`, and each accepted one through a short `mrl run`. Every refusal must
//! be one line naming the file, the line and the field (or the byte, for encoding errors); every
//! accepted world must run without an error, a panic, an abort or a hang.
//!
//! `MRL_FUZZ_CASES=N` runs N cases instead of the default (the longer corpus), `MRL_FUZZ_SEED`
//! another mutator seed.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod recording_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// Cases run by default: enough for every mutation on every shipped world many times over, in
/// about 15 s on two cores (20,000 with `MRL_FUZZ_CASES`: 81 s).
const DEFAULT_CASES: usize = 3000;
/// Simulated seconds of each accepted world's run.
const RUN_DURATION_S: &str = "0.3";
/// A check or a run taking longer than this is a hang.
const TIMEOUT: Duration = Duration::from_secs(60);

/// Numbers a mutation writes in place of one in the file.
const EXTREMES: [&str; 24] = [
    "0",
    "0.0",
    "-0.0",
    "-1.0",
    "1",
    "1e308",
    "-1e308",
    "5e-324",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "9223372036854775807",
    "9223372036854775808",
    "-9223372036854775808",
    "18446744073709551616",
    "4294967296",
    "1e6",
    "1000001.0",
    "100000000",
    "65536",
    "0.001",
    "1e9",
    "-1e9",
];

/// Values of other types a mutation writes in place of a value.
const WRONG_TYPES: [&str; 9] = [
    "\"text\"",
    "true",
    "[]",
    "{}",
    "[1.0, \"a\"]",
    "1",
    "{ a = 1 }",
    "[[1.0]]",
    "1979-05-27T07:32:00Z",
];

/// Bytes a mutation inserts: TOML punctuation and stray syntax.
const GARBAGE: [&str; 10] = [
    "]]",
    "[",
    "=",
    "\"",
    "{",
    "}",
    "\n[[robot]]\n",
    "\n=\n",
    "#",
    ",,",
];

struct Mutator {
    rng: Xoshiro256PlusPlus,
}

impl Mutator {
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.rng.random_range(0..items.len())]
    }

    /// Line starts and ends (end includes the newline) of `text`.
    fn lines(text: &[u8]) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let mut start = 0;
        for (i, b) in text.iter().enumerate() {
            if *b == b'\n' {
                out.push((start, i + 1));
                start = i + 1;
            }
        }
        if start < text.len() {
            out.push((start, text.len()));
        }
        out
    }

    /// `key = value` lines: (line start, value start, line end without the newline).
    fn value_lines(text: &[u8]) -> Vec<(usize, usize, usize)> {
        Self::lines(text)
            .into_iter()
            .filter_map(|(s, e)| {
                let line = &text[s..e];
                let first = line.iter().position(|b| !b.is_ascii_whitespace())?;
                if matches!(line[first], b'#' | b'[') {
                    return None;
                }
                let eq = line.iter().position(|b| *b == b'=')?;
                let end = if line.ends_with(b"\n") { e - 1 } else { e };
                Some((s, s + eq + 1, end))
            })
            .collect()
    }

    /// Table header lines `[a]`, `[[a]]`: (start, end including the newline).
    fn header_lines(text: &[u8]) -> Vec<(usize, usize)> {
        Self::lines(text)
            .into_iter()
            .filter(|(s, _)| text[*s] == b'[')
            .collect()
    }

    /// Numeric literals outside comments: (start, end).
    fn numbers(text: &[u8]) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for (_, value_start, end) in Self::value_lines(text) {
            let mut i = value_start;
            while i < end {
                if text[i] == b'#' || text[i] == b'"' {
                    break;
                }
                let starts = text[i].is_ascii_digit()
                    || (text[i] == b'-' && text.get(i + 1).is_some_and(u8::is_ascii_digit));
                if starts && (i == 0 || !text[i - 1].is_ascii_alphanumeric()) {
                    let s = i;
                    i += 1;
                    while i < end
                        && (text[i].is_ascii_digit()
                            || matches!(text[i], b'.' | b'e' | b'E' | b'-' | b'+' | b'_'))
                    {
                        i += 1;
                    }
                    out.push((s, i));
                } else {
                    i += 1;
                }
            }
        }
        out
    }

    /// The block of the header at `header`: from it to the next header (or the end).
    fn block(text: &[u8], headers: &[(usize, usize)], k: usize) -> (usize, usize) {
        let start = headers[k].0;
        let end = headers.get(k + 1).map_or(text.len(), |h| h.0);
        (start, end)
    }

    fn splice(text: &[u8], range: (usize, usize), with: &[u8]) -> Vec<u8> {
        let mut out = text[..range.0].to_vec();
        out.extend_from_slice(with);
        out.extend_from_slice(&text[range.1..]);
        out
    }

    /// One mutation of `text`, and its name.
    fn mutate_once(&mut self, text: &[u8]) -> (Vec<u8>, &'static str) {
        let kind = self.rng.random_range(0..13);
        let values = Self::value_lines(text);
        let headers = Self::header_lines(text);
        let numbers = Self::numbers(text);
        match kind {
            0 if !values.is_empty() => {
                let (s, _, e) = *self.pick(&values);
                let e = if text.get(e) == Some(&b'\n') { e + 1 } else { e };
                (Self::splice(text, (s, e), b""), "deleted key")
            }
            1 if !values.is_empty() => {
                let (_, v, e) = *self.pick(&values);
                let with = format!(" {}", self.pick(&WRONG_TYPES));
                (Self::splice(text, (v, e), with.as_bytes()), "wrong type")
            }
            2 | 3 if !numbers.is_empty() => {
                let n = *self.pick(&numbers);
                let with = self.pick(&EXTREMES).to_string();
                (Self::splice(text, n, with.as_bytes()), "extreme number")
            }
            4 if !numbers.is_empty() => {
                let n = *self.pick(&numbers);
                let old: f64 = std::str::from_utf8(&text[n.0..n.1])
                    .ok()
                    .and_then(|t| t.replace('_', "").parse().ok())
                    .unwrap_or(1.0);
                let factor = *self.pick(&[10.0, 1000.0, 1e6, -1.0, 1e-3, 1e-9, 0.5, 2.0]);
                let with = format!("{:?}", old * factor);
                (Self::splice(text, n, with.as_bytes()), "scaled number")
            }
            5 if !values.is_empty() => {
                let (_, v, e) = *self.pick(&values);
                let len = *self.pick(&[3usize, 100, 20_000]);
                let item = self
                    .pick(&["1.0", "0.0", "[0.0, 0.0, 1.0]", "\"ekf\"", "1e308"])
                    .to_string();
                let with = format!(" [{}]", vec![item; len].join(", "));
                (Self::splice(text, (v, e), with.as_bytes()), "huge array")
            }
            6 if !headers.is_empty() => {
                let k = self.rng.random_range(0..headers.len());
                let (s, e) = Self::block(text, &headers, k);
                let mut copy = text[s..e].to_vec();
                if !copy.ends_with(b"\n") {
                    copy.push(b'\n');
                }
                (Self::splice(text, (e, e), &copy), "duplicated table")
            }
            7 if !headers.is_empty() => {
                let k = self.rng.random_range(0..headers.len());
                let (s, e) = Self::block(text, &headers, k);
                let times = *self.pick(&[2usize, 10, 40, 300]);
                let mut copy = text[s..e].to_vec();
                if !copy.ends_with(b"\n") {
                    copy.push(b'\n');
                }
                (Self::splice(text, (e, e), &copy.repeat(times)), "repeated table")
            }
            8 if !headers.is_empty() => {
                let (s, e) = *self.pick(&headers);
                (Self::splice(text, (s, e), b""), "deleted header")
            }
            9 => {
                let at = self.rng.random_range(0..=text.len());
                (text[..at].to_vec(), "truncated")
            }
            10 => {
                let at = self.rng.random_range(0..=text.len());
                let byte = *self.pick(&[0xffu8, 0xc3, 0x80, 0xfe, 0x00]);
                (Self::splice(text, (at, at), &[byte]), "invalid byte")
            }
            11 => {
                let at = self.rng.random_range(0..=text.len());
                let with = self.pick(&GARBAGE).as_bytes().to_vec();
                (Self::splice(text, (at, at), &with), "garbage")
            }
            _ if values.len() >= 2 => {
                let a = *self.pick(&values);
                let b = *self.pick(&values);
                let (first, second) = if a.0 <= b.0 { (a, b) } else { (b, a) };
                if first.0 == second.0 {
                    return (text.to_vec(), "unchanged");
                }
                let va = text[first.1..first.2].to_vec();
                let vb = text[second.1..second.2].to_vec();
                let t = Self::splice(text, (second.1, second.2), &va);
                (Self::splice(&t, (first.1, first.2), &vb), "swapped values")
            }
            _ => (text.to_vec(), "unchanged"),
        }
    }

    /// One to three mutations of `text`, named.
    fn mutate(&mut self, text: &[u8]) -> (Vec<u8>, String) {
        let rounds = *self.pick(&[1, 1, 1, 2, 3]);
        let mut out = text.to_vec();
        let mut names = Vec::new();
        for _ in 0..rounds {
            let (next, name) = self.mutate_once(&out);
            out = next;
            names.push(name);
        }
        (out, names.join(" + "))
    }
}

/// Runs `mrl` with `args`, killed after [`TIMEOUT`]; `None` if it hung.
fn mrl_within_timeout(args: &[&str]) -> Option<Output> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_mrl"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn mrl");
    let started = Instant::now();
    loop {
        if child.try_wait().expect("wait for mrl").is_some() {
            return Some(child.wait_with_output().expect("mrl output"));
        }
        if started.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// What is wrong with `mrl check`'s refusal of `file` (stderr `stderr`), if anything: one line,
/// `mrl: FILE:LINE:COL: FIELD: message`, or the file-level refusals (too large, nothing to read,
/// not UTF-8 with its byte).
fn refusal_problem(stderr: &str, file: &str) -> Option<String> {
    let text = stderr.trim_end();
    if text.lines().count() != 1 {
        return Some(format!("not one line: {text:?}"));
    }
    if text.contains("panicked") || text.contains("RUST_BACKTRACE") {
        return Some(format!("panic: {text}"));
    }
    let Some(rest) = text.strip_prefix(&format!("mrl: {file}")) else {
        return Some(format!("does not start with the file: {text}"));
    };
    if rest.starts_with(": not read: larger than") {
        return None;
    }
    let mut parts = rest.splitn(4, ':');
    let (_, line, col, after) = (parts.next(), parts.next(), parts.next(), parts.next());
    let located =
        line.is_some_and(|l| l.parse::<usize>().is_ok()) && col.is_some_and(|c| c.parse::<usize>().is_ok());
    if !located {
        return Some(format!("no line and column: {text}"));
    }
    let after = after.unwrap_or_default();
    if after.starts_with(" byte 0x") && after.contains("is not UTF-8") {
        return None;
    }
    // The field path comes first: keys joined by `.`, `[n]` indices, quoted keys (which may hold
    // anything but an unescaped quote), no spaces outside quotes; then ": ".
    let after = after.trim_start();
    let mut in_quote = false;
    let mut escaped = false;
    let mut end = None;
    for (i, c) in after.char_indices() {
        match c {
            _ if escaped => escaped = false,
            '\\' if in_quote => escaped = true,
            '"' => in_quote = !in_quote,
            ':' if !in_quote && after[i..].starts_with(": ") => {
                end = Some(i);
                break;
            }
            ' ' if !in_quote && !after.starts_with("(top level)") => break,
            _ => {}
        }
    }
    if end.is_none_or(|e| e == 0) {
        return Some(format!("no field path: {text}"));
    }
    None
}

struct Case {
    number: usize,
    world: &'static str,
    mutation: String,
    bytes: Vec<u8>,
}

/// Checks one case; a failure message if `check` or `run` broke the promise.
fn run_case(case: &Case, dir: &Path) -> (bool, Option<String>) {
    let file = dir.join(format!("case{:05}.toml", case.number));
    std::fs::write(&file, &case.bytes).unwrap();
    let name = file.to_str().unwrap();
    let what = format!(
        "case {} ({} of {}), kept in {name}",
        case.number, case.mutation, case.world
    );
    let Some(check) = mrl_within_timeout(&["check", name]) else {
        return (false, Some(format!("{what}: check hung")));
    };
    let stderr = String::from_utf8_lossy(&check.stderr);
    match check.status.code() {
        Some(0) => {}
        Some(2) => {
            if let Some(problem) = refusal_problem(&stderr, name) {
                return (false, Some(format!("{what}: {problem}")));
            }
            let _ = std::fs::remove_file(&file);
            return (false, None);
        }
        other => return (false, Some(format!("{what}: check exited {other:?}: {stderr}"))),
    }
    let out = dir.join(format!("out{:05}", case.number));
    let out_name = out.to_str().unwrap();
    let args = [
        "run",
        name,
        "--duration",
        RUN_DURATION_S,
        "--no-mcap",
        "--no-rrd",
        "--quiet",
        "--out",
        out_name,
    ];
    let Some(run) = mrl_within_timeout(&args) else {
        return (true, Some(format!("{what}: accepted by check, run hung")));
    };
    let _ = std::fs::remove_dir_all(&out);
    if !run.status.success() {
        let stderr = String::from_utf8_lossy(&run.stderr);
        return (
            true,
            Some(format!(
                "{what}: accepted by check, run exited {:?}: {stderr}",
                run.status.code()
            )),
        );
    }
    let _ = std::fs::remove_file(&file);
    (true, None)
}

#[test]
fn every_mutated_world_is_refused_with_its_location_or_runs() {
    let cases: usize =
        std::env::var("MRL_FUZZ_CASES").map_or(DEFAULT_CASES, |v| v.parse().expect("MRL_FUZZ_CASES"));
    let seed: u64 = std::env::var("MRL_FUZZ_SEED").map_or(0x5eed_f022, |v| v.parse().expect("MRL_FUZZ_SEED"));
    let dir: PathBuf = recording_support::temp_dir("fuzz");
    let sources: Vec<(&'static str, Vec<u8>)> = worlds::SHIPPED_WORLDS
        .iter()
        .map(|w| (*w, std::fs::read(worlds::shipped_world_path(w)).unwrap()))
        .collect();
    let mut mutator = Mutator {
        rng: Xoshiro256PlusPlus::seed_from_u64(seed),
    };
    let all: Vec<Case> = (0..cases)
        .map(|number| {
            let (world, text) = &sources[number % sources.len()];
            let (bytes, mutation) = mutator.mutate(text);
            Case {
                number,
                world,
                mutation,
                bytes,
            }
        })
        .collect();

    let next = AtomicUsize::new(0);
    let accepted = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    let started = Instant::now();
    let workers = std::thread::available_parallelism().map_or(2, |n| n.get());
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(case) = all.get(i) else { break };
                    let (was_accepted, failure) = run_case(case, &dir);
                    if was_accepted {
                        accepted.fetch_add(1, Ordering::Relaxed);
                    }
                    if let Some(f) = failure {
                        failures.lock().unwrap().push(f);
                    }
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    let accepted = accepted.into_inner();
    println!(
        "{cases} mutated worlds (seed {seed:#x}): {accepted} accepted and run {RUN_DURATION_S} s, {} refused, {} broke the promise, in {:.1} s",
        cases - accepted,
        failures.len(),
        started.elapsed().as_secs_f64()
    );
    // Both outcomes occur, so the mutator makes valid worlds as well as broken ones.
    assert!(accepted >= cases / 20, "only {accepted} of {cases} accepted");
    assert!(accepted < cases, "nothing refused");
    assert!(
        failures.is_empty(),
        "{} of {cases} cases broke check ⇔ run:\n{}",
        failures.len(),
        failures.iter().take(30).cloned().collect::<Vec<_>>().join("\n")
    );
}
