//! `run.rbl`: the Rerun blueprint that `rerun run.mcap run.rbl` opens the MCAP with, a 3D view
//! of what Rerun's MCAP importer makes of the file beside the event log.
//!
//! Rerun 0.36 gives an MCAP opened from its command line the file's stem as application id
//! (`run` for `run.mcap`), and a blueprint applies to the recordings of its application, so the
//! blueprint of `DIR/NAME.mcap` is `DIR/NAME.rbl` for application `NAME`. Its importer turns the
//! Foxglove transforms, poses, point clouds and log into Rerun archetypes; the scene updates,
//! grids, laser scans, odometry and the `mrl.*` records arrive as structured protobuf
//! components. In the Rerun 0.36.3 viewer the 3D view of an imported MCAP stays empty: the
//! transforms and poses carry no geometry, and the point clouds sit in the named frames of the
//! Foxglove transforms, which the view's default frame does not reach (its target frame cannot
//! be set from the Rust SDK's blueprint API). The `.rrd` has the full scene.

use std::path::{Path, PathBuf};

use rerun::RecordingStreamBuilder;
use rerun::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Horizontal, Spatial3DView, TextLogView, TimePanel,
};

use crate::RecordingError;

/// The MCAP importer's timeline of the messages' log times (the simulated time, as
/// nanoseconds since the Unix epoch).
pub const MCAP_TIMELINE: &str = "message_log_time";

/// The layout of an imported `run.mcap`: a 3D view of every entity (the transforms of `/tf/*`,
/// the poses of `/truth/*`, the scan points) and the `/log` events beside it, the time panel
/// on the messages' log time.
pub fn mcap_blueprint() -> Blueprint {
    let view3d: ContainerLike = Spatial3DView::new("scene (run.mcap)")
        .with_origin("/")
        .with_contents(["+ /**"])
        .into();
    let log: ContainerLike = TextLogView::new("events (/log)").with_origin("/log").into();
    Blueprint::new(Horizontal::new([view3d, log]).with_column_shares([0.7, 0.3]))
        .with_time_panel(TimePanel::new().with_timeline(MCAP_TIMELINE))
}

/// Writes [`mcap_blueprint`] beside `mcap_path` (`DIR/NAME.mcap` gives `DIR/NAME.rbl`, for
/// application `NAME`), activated and made the default when the viewer loads it; returns the
/// blueprint's path.
pub fn write_mcap_blueprint(mcap_path: &Path) -> Result<PathBuf, RecordingError> {
    let rr = |e: rerun::RecordingStreamError| RecordingError::Rerun(e.to_string());
    let application_id = mcap_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty())
        .ok_or_else(|| RecordingError::InvalidHeader {
            reason: format!(
                "{} has no file name to name its blueprint after",
                mcap_path.display()
            ),
        })?;
    let path = mcap_path.with_extension("rbl");
    let application_id = rerun::ApplicationId::try_new(application_id)
        .map_err(|e| RecordingError::Rerun(format!("{}: {e}", mcap_path.display())))?;
    let rec = RecordingStreamBuilder::new(application_id)
        .enabled(true)
        .blueprint()
        .save(&path)
        .map_err(rr)?;
    mcap_blueprint()
        .send(
            &rec,
            BlueprintActivation {
                make_active: true,
                make_default: true,
            },
        )
        .map_err(rr)?;
    rec.flush_blocking()
        .map_err(|e| RecordingError::Rerun(e.to_string()))?;
    Ok(path)
}
