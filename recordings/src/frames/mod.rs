//! The plain frame types a run is recorded as: f64 SI values whose names carry their units,
//! in the world frame (right-handed, z up) unless a name says otherwise.
//!
//! Times are `t_ns: i64`, simulated nanoseconds since the start of the run (`t_ns = 0` is the
//! first physics step); they must not be negative. Robots are named by their 1-based `id`
//! (robot 1 is `p_1` of the thesis). Matrices are `[[f64; 3]; 3]` **row-major**
//! (`m[row][col]`); [`crate::geometry`] converts to and from nalgebra. In the protobuf records
//! (`proto/mrl.proto`, [`crate::records`]) an exactly symmetric matrix is stored as its upper
//! triangle `[xx, xy, xz, yy, yz, zz]` and any other as nine numbers, row-major; both read
//! back bit for bit.
//!
//! The MRL step record ([`MrlStepFrame`]) carries every input and output of every estimator
//! at every step, so the filters can be replayed offline without physics, two ways:
//!
//! * through the estimators alone: for each [`EstimatorState`] in order, `reset(reset)` if
//!   present, `predict(u_t_mps, dt_s)` if `predicted`, then `update_fix(fix)` or
//!   `update_ranges(fresh ranges)` as `measurement` says; the replayed belief must equal
//!   `belief` bit for bit (the particle filter also needs its seed, which is in
//!   [`RunHeader::settings_json`]);
//! * through the whole MRL node (triad choice, range alignment, trilateration included): for
//!   each [`MrlInputsFrame`], feed its `inputs` in order, then step at `t_ns` with `u_t_mps`
//!   (`mrl replay`).
//!
//! Parts: `header` (the run header and what it describes), `sensors` (truth and sensing),
//! `mrl` (the MRL node's step), `quality` (metrics, formation, solvability, events), `check`
//! (the value checks every [`Frame`] runs).

mod check;
mod header;
mod mrl;
mod quality;
mod sensors;

pub use header::{FloorPatchInfo, Pose2, Pose3, RobotInfo, RunHeader, WallInfo};
pub use mrl::*;
pub use quality::*;
pub use sensors::*;

use crate::RecordingError;

/// A 3-vector `[x, y, z]`.
pub type Vec3 = [f64; 3];
/// A 3x3 matrix, row-major: `m[row][col]`.
pub type Mat3 = [[f64; 3]; 3];

/// A frame type the writers accept: its name and its checks against the run header.
pub trait Frame {
    /// The frame type's name, for errors.
    const NAME: &'static str;
    /// Simulated time, ns.
    fn t_ns(&self) -> i64;
    /// Checks finiteness and consistency with `header`.
    fn validate(&self, header: &RunHeader) -> Result<(), RecordingError>;
}
