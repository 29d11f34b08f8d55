//! The writing side of a sweep's run files: each finished run ([`RunRecord`]) appended as one
//! JSON line and flushed to its shard's file under `DIR/runs/` ([`ShardFile`]), and the runs
//! already recorded there ([`recorded_runs`], for `--resume`).

use std::collections::BTreeSet;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Deserialize;

pub use crate::sweep::collect::{RunRecord, RunStatus};

/// The folder of a sweep's run files.
pub fn runs_dir(out_dir: &Path) -> PathBuf {
    out_dir.join("runs")
}

/// The file of shard `index` of `count`.
pub fn shard_path(out_dir: &Path, index: usize, count: usize) -> PathBuf {
    runs_dir(out_dir).join(format!("shard-{index}-of-{count}.jsonl"))
}

/// A shard's run file, open for appending.
pub struct ShardFile {
    file: File,
    path: PathBuf,
}

impl ShardFile {
    /// Opens `path`: emptied when `keep` is false; when it is true the records are kept and a
    /// torn last line (a run killed while it was written) is cut off.
    pub fn open(path: &Path, keep: bool) -> anyhow::Result<Self> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        }
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        if !keep {
            file.set_len(0)
                .with_context(|| format!("cannot empty {}", path.display()))?;
        } else {
            let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
            let whole = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
            if whole < bytes.len() {
                file.set_len(whole as u64)
                    .with_context(|| format!("cannot cut the torn record off {}", path.display()))?;
            }
        }
        Ok(Self {
            file,
            path: path.to_path_buf(),
        })
    }

    /// Appends one record as one line and flushes it to the operating system.
    pub fn append(&mut self, record: &RunRecord) -> anyhow::Result<()> {
        let mut line = serde_json::to_vec(record)?;
        line.push(b'\n');
        self.file
            .write_all(&line)
            .and_then(|()| self.file.flush())
            .with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// Flushes the file to storage.
    pub fn sync(&self) -> anyhow::Result<()> {
        self.file
            .sync_data()
            .with_context(|| format!("cannot sync {}", self.path.display()))
    }
}

/// The run indices recorded in every `*.jsonl` of `DIR/runs/` (lines that do not parse, such as
/// a torn last one, do not count).
pub fn recorded_runs(out_dir: &Path) -> anyhow::Result<BTreeSet<usize>> {
    let dir = runs_dir(out_dir);
    let mut done = BTreeSet::new();
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Ok(done);
    };
    #[derive(Deserialize)]
    struct Index {
        run: usize,
    }
    for entry in entries {
        let path = entry?.path();
        if path.extension().is_none_or(|x| x != "jsonl") {
            continue;
        }
        let file = File::open(&path).with_context(|| format!("cannot read {}", path.display()))?;
        for line in BufReader::new(file).split(b'\n') {
            let line = line.with_context(|| format!("cannot read {}", path.display()))?;
            if let Ok(i) = serde_json::from_slice::<Index>(&line) {
                done.insert(i.run);
            }
        }
    }
    Ok(done)
}

/// This machine's host name.
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_owned())
        .ok()
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown".to_owned())
}
