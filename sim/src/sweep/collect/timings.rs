//! `timings.csv`: the wall-clock side of each run (time, real-time factor, host, shard),
//! kept out of the results so that those depend only on the runs' outcomes.

use std::path::Path;

use super::csv;
use super::error::CollectError;
use super::record::RunRecord;

/// Writes `run,point,seed,wall_time_s,real_time_factor,host,shard`, one line per recorded run.
pub struct TimingsWriter {
    file: csv::CsvFile,
}

impl TimingsWriter {
    /// Creates the file and writes its header.
    pub fn create(path: &Path) -> Result<Self, CollectError> {
        let file = csv::CsvFile::create(
            path,
            [
                "run",
                "point",
                "seed",
                "wall_time_s",
                "real_time_factor",
                "host",
                "shard",
            ],
        )?;
        Ok(Self { file })
    }

    /// Writes the record's line.
    pub fn write(&mut self, record: &RunRecord) -> Result<(), CollectError> {
        let line = self.file.line();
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
        self.file.end_line()
    }

    /// Flushes the file.
    pub fn finish(self) -> Result<(), CollectError> {
        self.file.finish()
    }
}
