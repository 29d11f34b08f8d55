//! Reading a recording for `mrl report` and `mrl replay`: every CRC checked and a damaged or
//! cut file refused (exit 2), or with `--salvage` what is intact, with what was skipped on
//! stderr.

use std::path::Path;

use recordings::{McapReader, Recording, RecordingError, Records};

use super::{CliError, bad_input};

/// Reads the records of `kinds` of the recording at `path`; with `salvage`, only its intact
/// chunks, saying on stderr what was skipped and keeping only the MRL steps and inputs whose
/// truth frame was read (the metrics score each step against the truth at its time).
pub(crate) fn read(path: &Path, kinds: &[Records], salvage: bool) -> Result<Recording, CliError> {
    if !salvage {
        return McapReader::open_only(path, kinds).map_err(|e| match e {
            RecordingError::Damaged { .. } | RecordingError::Truncated { .. } => {
                bad_input(anyhow::anyhow!("{e}; `--salvage` reads the intact chunks"))
            }
            other => bad_input(other),
        });
    }
    let salvaged = McapReader::salvage_only(path, kinds).map_err(bad_input)?;
    for line in salvaged.report.lines() {
        eprintln!("mrl: salvage of {}: {line}", path.display());
    }
    let mut recording = salvaged.recording;
    if !salvaged.report.is_complete() {
        keep_steps_with_truth(&mut recording);
    }
    Ok(recording)
}

/// Drops the MRL steps and inputs that have no truth frame at their time.
fn keep_steps_with_truth(recording: &mut Recording) {
    let truth_at: std::collections::BTreeSet<i64> = recording.truth.iter().map(|f| f.t_ns).collect();
    recording.mrl_steps.retain(|f| truth_at.contains(&f.t_ns));
    recording.mrl_inputs.retain(|f| truth_at.contains(&f.t_ns));
}
