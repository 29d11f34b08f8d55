//! `run.rbl`: the Rerun blueprint that `rerun run.mcap run.rbl` opens the MCAP with, a 3D view
//! of what Rerun's MCAP importer makes of the file beside the event log.
//!
//! Rerun 0.36 gives an MCAP opened from its command line the file's stem as application id
//! (`run` for `run.mcap`), and a blueprint applies to the recordings of its application, so the
//! blueprint of `DIR/NAME.mcap` is `DIR/NAME.rbl` for application `NAME`. Its importer turns the
//! Foxglove transforms into `Transform3D`s between named frames, the poses into
//! `InstancePoses3D` in frame `world` and the point clouds into `Points3D`; the scene updates,
//! grids, laser scans, odometry and the `mrl.*` records arrive as structured protobuf
//! components, which no view draws. The imported poses carry no geometry, so the 3D view gives
//! them the bodies the `.rrd` draws (visualizer overrides), looks from frame `world` (the frame
//! of every pose and cloud; the view's own default frame reaches none of them), and draws the
//! transforms' frames as axes.

use std::path::{Path, PathBuf};

use rerun::RecordingStreamBuilder;
use rerun::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Horizontal, Spatial3DView, TextLogView, TimePanel,
    VisualizableArchetype as _,
};
use rerun::external::re_sdk_types::blueprint::archetypes::{EyeControls3D, SpatialInformation};
use rerun::log::{Chunk, LogMsg, RowId};
use rerun::{
    Arrows3D, AsComponents, Color, Cylinders3D, EntityPath, LineStrips3D, Points3D, TimePoint, Timeline,
    TransformAxes3D,
};

use crate::codec::{frame_id, topic};
use crate::style::{self, Rgba};
use crate::{RecordingError, RunHeader};

/// The MCAP importer's timeline of the messages' log times (the simulated time, as
/// nanoseconds since the Unix epoch).
pub const MCAP_TIMELINE: &str = "message_log_time";

/// The display name of the 3D view.
pub const MCAP_SCENE_VIEW: &str = "scene (run.mcap)";

/// Length of the axes drawn for the true bodies' frames (`/tf/truth`), m.
const TRUTH_AXIS_LENGTH_M: f32 = 0.3;
/// Length of the axes drawn for the estimates' frames (`/tf/robot_estimates`,
/// `/tf/uav_estimates`), m: longer than the truth's, so an estimate on its truth shows.
const ESTIMATE_AXIS_LENGTH_M: f32 = 0.5;

fn colour(c: Rgba) -> Color {
    Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3])
}

/// A view property the SDK's blueprint builder cannot set: its entity path in the blueprint
/// store and its archetype.
type ViewProperty = (EntityPath, Box<dyn AsComponents>);

/// The layout of an imported `run.mcap` for the run of `header`, and its 3D view's properties.
fn mcap_blueprint(header: &RunHeader) -> (Blueprint, Vec<ViewProperty>) {
    let height = header.robots.iter().map(|r| r.height_m).fold(0.0, f64::max) as f32;
    let radius = header.robots.iter().map(|r| r.radius_m).fold(0.0, f64::max) as f32;
    let robot_body = Cylinders3D::from_lengths_and_radii([height], [radius])
        .with_centers([[0.0, 0.0, 0.5 * height]])
        .with_colors([colour(style::TRUTH)]);
    let arm = header.uav_arm_length_m as f32;
    let s = std::f32::consts::FRAC_1_SQRT_2 * arm;
    let uav_arms = LineStrips3D::new([[[-s, -s, 0.0], [s, s, 0.0]], [[-s, s, 0.0], [s, -s, 0.0]]])
        .with_colors([colour(style::TRUTH)])
        .with_radii([0.01]);
    let uav_rotors = Points3D::new([[s, s, 0.02], [-s, s, 0.02], [-s, -s, 0.02], [s, -s, 0.02]])
        .with_radii([0.3 * arm])
        .with_colors([colour([80, 80, 80, 160])]);
    let formation = Arrows3D::from_vectors([[0.5, 0.0, 0.0]]).with_colors([colour(style::FORMATION)]);
    let mut view = Spatial3DView::new(MCAP_SCENE_VIEW)
        .with_origin("/")
        .with_contents(["+ /**"])
        .with_override(topic::TRUTH_ROBOTS, robot_body.visualizer())
        .with_overrides(topic::TRUTH_UAV, [uav_arms.visualizer(), uav_rotors.visualizer()])
        .with_override(topic::FORMATION_CENTER, formation.visualizer())
        .with_override(
            topic::TF_TRUTH,
            TransformAxes3D::new(TRUTH_AXIS_LENGTH_M).visualizer(),
        );
    for estimates in [topic::TF_ROBOT_ESTIMATES, topic::TF_UAV_ESTIMATES] {
        view = view.with_override(
            estimates,
            TransformAxes3D::new(ESTIMATE_AXIS_LENGTH_M).visualizer(),
        );
    }
    for r in &header.robots {
        let scan = Points3D::update_fields()
            .with_colors([colour(style::LRF)])
            .with_radii([0.015]);
        view = view.with_override(topic::robot_scan_points(r.id), scan.visualizer());
    }
    let view3d: ContainerLike = view.into();
    let ContainerLike::View(v) = &view3d else {
        unreachable!("a Spatial3DView is a view")
    };
    let view_path = v.blueprint_path();
    let properties: Vec<ViewProperty> = vec![
        (
            view_path.join(&EntityPath::from("SpatialInformation")),
            Box::new(SpatialInformation::new(frame_id::WORLD).with_show_axes(true)),
        ),
        (
            view_path.join(&EntityPath::from("EyeControls3D")),
            Box::new(
                EyeControls3D::new()
                    .with_position([-1.5, -2.0, 2.5])
                    .with_look_target([0.5, 0.5, 0.8])
                    .with_tracking_entity(topic::TRUTH_UAV),
            ),
        ),
    ];
    let log: ContainerLike = TextLogView::new("events (/log)").with_origin(topic::LOG).into();
    let blueprint = Blueprint::new(Horizontal::new([view3d, log]).with_column_shares([0.7, 0.3]))
        .with_time_panel(TimePanel::new().with_timeline(MCAP_TIMELINE));
    (blueprint, properties)
}

/// Writes the blueprint of an imported `mcap_path` for the run of `header` beside it
/// (`DIR/NAME.mcap` gives `DIR/NAME.rbl`, for application `NAME`), activated and made the
/// default when the viewer loads it; returns the blueprint's path.
///
/// The 3D view: the robots' and the quadrotor's true bodies on their imported poses
/// (`/truth/robots`, `/truth/uav`), the axes of every Foxglove transform's child frame (truth
/// 0.3 m, the robots' and the estimators' estimates 0.5 m), the scan points, the formation's
/// heading, all in frame `world`; the eye starts behind and above the quadrotor and follows it.
pub fn write_mcap_blueprint(mcap_path: &Path, header: &RunHeader) -> Result<PathBuf, RecordingError> {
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
    let (blueprint, properties) = mcap_blueprint(header);

    // The SDK builds the blueprint in a store of its own and ends it with the command that
    // activates it; the properties go into that store, before the command.
    let (memory, storage) = RecordingStreamBuilder::new(application_id.clone())
        .blueprint()
        .memory()
        .map_err(rr)?;
    let activation = BlueprintActivation {
        make_active: true,
        make_default: true,
    };
    blueprint.send(&memory, activation).map_err(rr)?;
    let mut messages = storage.take();
    let command = messages
        .iter()
        .find_map(|m| match m {
            LogMsg::BlueprintActivationCommand(c) => Some(c.clone()),
            _ => None,
        })
        .ok_or_else(|| RecordingError::Rerun("the blueprint has no activation command".into()))?;
    messages.retain(|m| {
        m.store_id() == &command.blueprint_id && !matches!(m, LogMsg::BlueprintActivationCommand(_))
    });
    let time = TimePoint::default().with(Timeline::new_sequence("blueprint"), 0);
    for (entity, archetype) in &properties {
        let chunk = Chunk::builder(entity.clone())
            .with_archetype(RowId::new(), time.clone(), archetype.as_ref())
            .build()
            .and_then(|c| c.to_arrow_msg())
            .map_err(|e| RecordingError::Rerun(e.to_string()))?;
        messages.push(LogMsg::ArrowMsg(command.blueprint_id.clone(), chunk));
    }

    let rec = RecordingStreamBuilder::new(application_id)
        .enabled(true)
        .blueprint()
        .save(&path)
        .map_err(rr)?;
    rec.send_blueprint(messages, command);
    rec.flush_blocking()
        .map_err(|e| RecordingError::Rerun(e.to_string()))?;
    Ok(path)
}
