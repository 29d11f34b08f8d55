//! `timings.csv`: the wall-clock side of each run (time, real-time factor, host, shard),
//! kept out of the results so that those depend only on the runs' outcomes.

use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

use super::csv;
use super::error::CollectError;
use super::record::RunRecord;

/// Writes `run,point,seed,wall_time_s,real_time_factor,host,shard`, one line per recorded run.
pub struct TimingsWriter {
    path: PathBuf,
    out: BufWriter<File>,
    line: String,
}

impl TimingsWriter {
    /// Creates the file and writes its header.
    pub fn create(path: &Path) -> Result<Self, CollectError> {
        let mut out = BufWriter::new(File::create(path).map_err(CollectError::io(path))?);
        let mut line = String::new();
        csv::push_header(
            &mut line,
            [
                "run",
                "point",
                "seed",
                "wall_time_s",
                "real_time_factor",
                "host",
                "shard",
            ],
        );
        out.write_all(line.as_bytes()).map_err(CollectError::io(path))?;
        Ok(Self {
            path: path.to_path_buf(),
            out,
            line,
        })
    }

    /// Writes the record's line.
    pub fn write(&mut self, record: &RunRecord) -> Result<(), CollectError> {
        let line = &mut self.line;
        line.clear();
        csv::push_u64(line, record.run);
        line.push(',');
        csv::push_u64(line, record.point);
        line.push(',');
        csv::push_u64(line, record.seed);
        line.push(',');
        csv::push_opt_f64(line, record.wall_time_s);
        line.push(',');
        csv::push_opt_f64(line, record.real_time_factor());
        line.push(',');
        csv::push_str(line, record.host.as_deref().unwrap_or(""));
        line.push(',');
        csv::push_str(line, record.shard.as_deref().unwrap_or(""));
        line.push('\n');
        self.out
            .write_all(line.as_bytes())
            .map_err(CollectError::io(&self.path))
    }

    /// Flushes the file.
    pub fn finish(mut self) -> Result<(), CollectError> {
        self.out.flush().map_err(CollectError::io(&self.path))
    }
}
