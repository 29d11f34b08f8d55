//! The blueprint: the layout of the viewer's views sent with every recording.

use rerun::blueprint::{
    Blueprint, ContainerLike, Horizontal, Spatial3DView, Tabs, TextLogView, TimePanel, TimeSeriesView,
    Vertical,
};

use super::entity;
use super::series::AXES;

/// The estimators whose error series get a view of their own in [`blueprint`]: the names
/// the MRL node gives its three estimators (`sim::mrl::EstimatorKind::name`). A run without
/// one of them leaves its tab empty.
pub const BLUEPRINT_ESTIMATORS: [&str; 3] = ["ekf", "pf", "range_ekf"];

/// The layout sent with every recording: the 3D view on the left; on the right, one plot per
/// quantity so that no axis mixes units: each estimator's error per axis with its ±3σ band (a
/// tab each, a plot per axis), the NEES of all estimators with the χ² 95 % band, DOP with the
/// solvability at the UAV, the triad in use, and the event log. The time panel opens on `sim_time`, the timeline the time series are logged on
/// (on `step` they would show nothing).
pub fn blueprint() -> Blueprint {
    let view3d: ContainerLike = Spatial3DView::new("scene").with_origin("/world").into();
    let errors: Vec<ContainerLike> = BLUEPRINT_ESTIMATORS
        .iter()
        .map(|name| {
            let axes: Vec<ContainerLike> = AXES
                .iter()
                .map(|axis| {
                    TimeSeriesView::new(format!("{name} {axis} error with ±3σ [m]"))
                        .with_origin("/metrics")
                        .with_contents([
                            format!("+ /{}", entity::error(name, axis)),
                            format!("+ /metrics/three_sigma_m/{name}/{axis}/**"),
                        ])
                        .into()
                })
                .collect();
            Vertical::new(axes)
                .with_name(format!("{name} error per axis [m]"))
                .into()
        })
        .collect();
    let errors: ContainerLike = Tabs::new(errors).into();
    let nees: ContainerLike = TimeSeriesView::new("NEES with its χ² 95 % band (3 DOF)")
        .with_origin("/metrics/nees")
        .into();
    let dop: ContainerLike = TimeSeriesView::new("DOP and solvability at the UAV")
        .with_origin("/metrics")
        .with_contents([
            format!("+ /{}", entity::DOP),
            format!("+ /{}", entity::SOLVABILITY_VALUE),
        ])
        .into();
    let triad: ContainerLike = TimeSeriesView::new("triad in use (Table 9.1 number)")
        .with_origin(format!("/{}", entity::TRIAD_NUMBER))
        .into();
    let log: ContainerLike = TextLogView::new("events").with_origin("/events").into();
    let right: ContainerLike = Vertical::new([errors, nees, dop, triad, log])
        .with_row_shares([0.45, 0.2, 0.13, 0.1, 0.12])
        .into();
    Blueprint::new(Horizontal::new([view3d, right]).with_column_shares([0.6, 0.4]))
        .with_time_panel(TimePanel::new().with_timeline("sim_time"))
}
