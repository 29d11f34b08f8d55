//! The first pass over the run files: where each run's record is (file, byte offset,
//! length) and which summary columns the records make, without keeping any record; and
//! the reader that fetches one record again by its place.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::error::CollectError;
use super::flatten::{LeafValue, flatten_summary};
use super::plan::SweepPlan;
use super::record::RunRecord;
use super::table::ColumnType;

/// The folder of run files inside a sweep folder.
pub const RUNS_DIR: &str = "runs";

/// The ending of a run file's name.
pub const RUN_FILE_SUFFIX: &str = ".jsonl";

/// Where one record is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Place {
    /// Index into [`RecordIndex::files`].
    pub file: u32,
    /// Byte offset of the line.
    pub offset: u64,
    /// Length of the line without its line break.
    pub len: u64,
}

/// A flattened summary column and its type.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryColumn {
    /// The dotted key.
    pub key: String,
    /// Int64 when every value seen is an integer, else Float64 (also when all are null).
    pub ty: ColumnType,
}

/// What the first pass learnt.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordIndex {
    /// The run files, in file-name order.
    pub files: Vec<PathBuf>,
    /// Per planned run, its kept record's place, if any.
    pub places: Vec<Option<Place>>,
    /// The summary columns in first-seen order over the records in run order.
    pub columns: Vec<SummaryColumn>,
    /// Records dropped because an earlier one (file-name order, then line order) has the
    /// same run index.
    pub duplicates: u64,
    /// Unparsable last lines ignored (a run file cut off mid-write).
    pub torn_lines: u64,
}

/// What the first pass keeps per summary key.
struct KeySeen {
    /// (run index, position in that run's leaves) of its first appearance in run order.
    first: (u64, usize),
    int: bool,
    float: bool,
}

impl RecordIndex {
    /// Reads every `*.jsonl` file in `dir/runs` (an absent folder has no records) line by
    /// line, in file-name order.
    ///
    /// A line that does not parse is an error unless it is its file's last non-empty line
    /// (then it is counted in [`RecordIndex::torn_lines`]). A record whose run index is
    /// outside the plan, or whose point or seed is not the plan's for its index, is an error.
    pub fn build(dir: &Path, plan: &SweepPlan) -> Result<Self, CollectError> {
        let files = run_files(&dir.join(RUNS_DIR))?;
        let runs = usize::try_from(plan.runs).unwrap_or(usize::MAX);
        let mut index = Self {
            files,
            places: vec![None; runs],
            columns: Vec::new(),
            duplicates: 0,
            torn_lines: 0,
        };
        let mut keys: HashMap<String, KeySeen> = HashMap::new();
        let mut buf = Vec::new();
        for file_id in 0..index.files.len() {
            let path = index.files[file_id].clone();
            let file = File::open(&path).map_err(CollectError::io(&path))?;
            let mut reader = BufReader::with_capacity(1 << 16, file);
            let mut offset = 0u64;
            let mut line_no = 0u64;
            let mut pending: Option<(u64, serde_json::Error)> = None;
            loop {
                buf.clear();
                let n = reader
                    .read_until(b'\n', &mut buf)
                    .map_err(CollectError::io(&path))?;
                if n == 0 {
                    break;
                }
                line_no += 1;
                let start = offset;
                offset += n as u64;
                let line = trim_line_break(&buf);
                if line.iter().all(u8::is_ascii_whitespace) {
                    continue;
                }
                if let Some((line, source)) = pending.take() {
                    return Err(CollectError::BadRecord { path, line, source });
                }
                let record: RunRecord = match serde_json::from_slice(line) {
                    Ok(r) => r,
                    Err(e) => {
                        pending = Some((line_no, e));
                        continue;
                    }
                };
                check_against_plan(&record, plan, &path, line_no)?;
                let slot = &mut index.places[record.run as usize];
                if slot.is_some() {
                    index.duplicates += 1;
                    continue;
                }
                *slot = Some(Place {
                    file: file_id as u32,
                    offset: start,
                    len: line.len() as u64,
                });
                if let Some(summary) = &record.summary {
                    for (pos, leaf) in flatten_summary(summary).into_iter().enumerate() {
                        let seen = keys.entry(leaf.key).or_insert(KeySeen {
                            first: (record.run, pos),
                            int: false,
                            float: false,
                        });
                        seen.first = seen.first.min((record.run, pos));
                        match leaf.value {
                            LeafValue::Int(_) => seen.int = true,
                            LeafValue::Float(_) => seen.float = true,
                            LeafValue::Null => {}
                        }
                    }
                }
            }
            if pending.is_some() {
                index.torn_lines += 1;
            }
        }
        let mut columns: Vec<(String, KeySeen)> = keys.into_iter().collect();
        columns.sort_by_key(|(_, seen)| seen.first);
        index.columns = columns
            .into_iter()
            .map(|(key, seen)| SummaryColumn {
                key,
                ty: if seen.int && !seen.float {
                    ColumnType::Int64
                } else {
                    ColumnType::Float64
                },
            })
            .collect();
        Ok(index)
    }
}

/// The `*.jsonl` files of `runs_dir`, sorted by name; none when the folder does not exist.
fn run_files(runs_dir: &Path) -> Result<Vec<PathBuf>, CollectError> {
    let entries = match std::fs::read_dir(runs_dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => {
            return Err(CollectError::Io {
                path: runs_dir.to_path_buf(),
                source: e,
            });
        }
    };
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(CollectError::io(runs_dir))?;
        let name = entry.file_name();
        let is_run_file = name.to_str().is_some_and(|n| n.ends_with(RUN_FILE_SUFFIX));
        let is_file = entry
            .file_type()
            .map_err(CollectError::io(entry.path()))?
            .is_file();
        if is_run_file && is_file {
            files.push(entry.path());
        }
    }
    files.sort();
    Ok(files)
}

/// The line without its trailing `\n` or `\r\n`.
fn trim_line_break(line: &[u8]) -> &[u8] {
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    line.strip_suffix(b"\r").unwrap_or(line)
}

/// Checks that the record's run index, point and seed agree with the plan.
fn check_against_plan(
    record: &RunRecord,
    plan: &SweepPlan,
    path: &Path,
    line: u64,
) -> Result<(), CollectError> {
    if record.run >= plan.runs {
        return Err(CollectError::RunOutsidePlan {
            path: path.to_path_buf(),
            line,
            run: record.run,
            runs_planned: plan.runs,
        });
    }
    let mismatch = |field, found, expected| CollectError::RecordMismatch {
        path: path.to_path_buf(),
        line,
        run: record.run,
        field,
        found,
        expected,
    };
    let point = plan.point_of(record.run);
    if record.point != point {
        return Err(mismatch("point", record.point, point));
    }
    let seed = plan.seed_of(record.run);
    if record.seed != seed {
        return Err(mismatch("seed", record.seed, seed));
    }
    Ok(())
}

/// Reads records back by their [`Place`], keeping a few files open.
pub struct RecordReader<'a> {
    files: &'a [PathBuf],
    open: Vec<(u32, File)>,
    next_slot: usize,
    buf: Vec<u8>,
}

/// Files kept open by a [`RecordReader`].
const OPEN_FILES: usize = 32;

impl<'a> RecordReader<'a> {
    /// A reader of the index's files.
    pub fn new(index: &'a RecordIndex) -> Self {
        Self {
            files: &index.files,
            open: Vec::with_capacity(OPEN_FILES),
            next_slot: 0,
            buf: Vec::new(),
        }
    }

    /// The record at `place`.
    pub fn read(&mut self, place: Place) -> Result<RunRecord, CollectError> {
        let path = &self.files[place.file as usize];
        let slot = match self.open.iter().position(|(id, _)| *id == place.file) {
            Some(slot) => slot,
            None => {
                let file = File::open(path).map_err(CollectError::io(path))?;
                if self.open.len() < OPEN_FILES {
                    self.open.push((place.file, file));
                    self.open.len() - 1
                } else {
                    let slot = self.next_slot;
                    self.open[slot] = (place.file, file);
                    self.next_slot = (slot + 1) % OPEN_FILES;
                    slot
                }
            }
        };
        let file = &mut self.open[slot].1;
        let len = usize::try_from(place.len).unwrap_or(usize::MAX);
        self.buf.resize(len, 0);
        file.seek(SeekFrom::Start(place.offset))
            .map_err(CollectError::io(path))?;
        file.read_exact(&mut self.buf).map_err(CollectError::io(path))?;
        serde_json::from_slice(&self.buf).map_err(|source| CollectError::RecordChanged {
            path: path.clone(),
            offset: place.offset,
            source,
        })
    }
}
