//! The way back from a recording: a run's metrics recomputed from its frames.

use nalgebra::Vector2;
use recordings::geometry::vec3_to_na;
use recordings::{MrlInputsFrame, Recording, RecordingError, TruthFrame};

use crate::metrics::{MetricsConfig, RunInfo, RunMetrics, SolvabilityCheck, Summary};
use crate::mrl::{MrlInput, MrlStepOutput};
use robots::units::s_from_ns;

/// Recomputes a run's metrics from a recording, feeding [`RunMetrics`] exactly what the run fed
/// it: per MRL step the step output (recorded, [`step_output`](super::step_output), or
/// replayed) with the recorded true quadrotor position at the step's time, the quadrotor's
/// distance from its recorded setpoint, and each robot's pose error from the station pose the
/// robot last pushed to the node (its EKF pose at the step when the robot loop and the MRL run
/// at the same rate, as in every shipped world) against the recorded truth.
pub struct RecordedMetrics<'a> {
    pub(super) truth: &'a [TruthFrame],
    pub(super) robot_ids: Vec<u32>,
    pub(super) next_truth: usize,
    pub(super) last_pose: Vec<Option<[f64; 2]>>,
    pub(super) metrics: RunMetrics,
}

impl<'a> RecordedMetrics<'a> {
    /// Empty metrics over `recording`'s truth (its `truth` must have been read).
    pub fn new(recording: &'a Recording, config: MetricsConfig) -> Self {
        Self {
            truth: &recording.truth,
            robot_ids: recording.header.robots.iter().map(|r| r.id).collect(),
            next_truth: 0,
            last_pose: vec![None; recording.header.robots.len()],
            metrics: RunMetrics::new(config),
        }
    }

    /// One step: `out` is the output of the step at `out.t_ns`, `inputs` its input frame (for
    /// the robots' poses). Errors: no truth frame at the step's time.
    pub fn observe(
        &mut self,
        out: &MrlStepOutput,
        inputs: Option<&MrlInputsFrame>,
    ) -> Result<(), RecordingError> {
        if let Some(check) = self.observe_deferred(out, inputs)? {
            let solvable = check.is_solvable(self.metrics.solvable_threshold());
            self.metrics.count_solvable(u64::from(solvable));
        }
        Ok(())
    }

    /// [`RecordedMetrics::observe`] with the step's solvability check returned instead of
    /// evaluated ([`RunMetrics::observe_step_deferred`]); add the solvable ones with
    /// [`RecordedMetrics::count_solvable`].
    pub fn observe_deferred(
        &mut self,
        out: &MrlStepOutput,
        inputs: Option<&MrlInputsFrame>,
    ) -> Result<Option<SolvabilityCheck>, RecordingError> {
        let t = out.t_ns;
        while self.truth.get(self.next_truth).is_some_and(|f| f.t_ns < t) {
            self.next_truth += 1;
        }
        let truth = self
            .truth
            .get(self.next_truth)
            .filter(|f| f.t_ns == t)
            .ok_or_else(|| RecordingError::InvalidFrame {
                frame: "MrlStepFrame",
                t_ns: t,
                reason: "the recording has no truth frame at the time of this MRL step".into(),
            })?;
        if let Some(inputs) = inputs {
            for input in &inputs.inputs {
                if let MrlInput::RobotPose {
                    robot_index,
                    position,
                    ..
                } = input
                    && let Some(slot) = self.last_pose.get_mut(*robot_index)
                {
                    *slot = Some([position.x, position.y]);
                }
            }
        }
        let uav = vec3_to_na(&truth.uav.position_m);
        let mut check = self.metrics.observe_step_deferred(out, &uav);
        // The run's own result where this check has its inputs, bit for bit.
        let threshold = self.metrics.solvable_threshold();
        if let (Some(c), Some(recorded)) = (&check, inputs.and_then(|f| f.solvability))
            && c.fingerprint(threshold) == recorded.fingerprint
        {
            self.metrics.count_solvable(u64::from(recorded.solvable));
            check = None;
        }
        if let Some(sp) = &truth.uav_setpoint_m {
            self.metrics.observe_uav_path_error((uav - vec3_to_na(sp)).norm());
        }
        let mut robot12 = [None, None];
        for ((id, pose), t) in self.robot_ids.iter().zip(&self.last_pose).zip(&truth.robots) {
            if let Some([x, y]) = pose {
                let error = (Vector2::new(*x, *y) - Vector2::new(t.x_m, t.y_m)).norm();
                self.metrics.observe_robot_pose_error(*id as usize, error);
            }
            if let Some(slot) = (*id as usize).checked_sub(1).and_then(|i| robot12.get_mut(i)) {
                *slot = Some(Vector2::new(t.x_m, t.y_m));
            }
        }
        if let [Some(r1), Some(r2)] = robot12 {
            self.metrics.observe_formation(&r1, &r2);
        }
        Ok(check)
    }

    /// Adds `n` steps whose solvability check held.
    pub fn count_solvable(&mut self, n: u64) {
        self.metrics.count_solvable(n);
    }

    /// The solvable-step threshold of the checks.
    pub fn solvable_threshold(&self) -> f64 {
        self.metrics.solvable_threshold()
    }

    /// The accumulated metrics.
    pub fn metrics(&self) -> &RunMetrics {
        &self.metrics
    }

    /// The summary, as the run would have written it.
    pub fn summary(&self, run: &RunInfo) -> Summary {
        self.metrics.summary(run)
    }
}

/// The simulated end of a recorded run: the latest time of its truth and events, s.
pub fn recorded_end_s(recording: &Recording) -> f64 {
    let t = recording
        .truth
        .iter()
        .map(|f| f.t_ns)
        .chain(recording.events.iter().map(|e| e.t_ns))
        .chain(recording.mrl_inputs.iter().map(|f| f.t_ns))
        .max()
        .unwrap_or(0);
    s_from_ns(t)
}
