//! The topics the supervisor records, each a named [`Tap`] of the wait loop: plant states,
//! commands, poses and controller status, and the robot's true pose when a motor emulator
//! stands in for it (`sim/truth`: the plant's states are then odometry).

use crate::run::error::RunError;
use crate::run::frames::FrameSchedule;
use crate::run::recorder::Recorder;
use keepsight_ipc::{IpcError, Participant, Subscriber, WaitInput};
use keepsight_msgs::{ControlStatus, PlantState, PoseEstimate, VelocityCommand, topics};
use std::time::Duration;

/// One of the supervisor's inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Tap {
    /// `plant/state`.
    States,
    /// `control/command`.
    Commands,
    /// `vision/pose`.
    Poses,
    /// `control/status`.
    Status,
    /// `sim/truth`: the motor emulator's true pose (emulated runs only).
    Truth,
}

impl Tap {
    /// The inputs of every run, in the order the wait loop attaches them ([`Tap::Truth`]
    /// comes after them in emulated runs).
    pub const ALL: [Tap; 4] = [Tap::States, Tap::Commands, Tap::Poses, Tap::Status];

    /// The topic this input subscribes.
    pub const fn topic_name(self) -> &'static str {
        match self {
            Tap::States => topics::PLANT_STATE.name(),
            Tap::Commands => topics::CONTROL_COMMAND.name(),
            Tap::Poses => topics::VISION_POSE.name(),
            Tap::Status => topics::CONTROL_STATUS.name(),
            Tap::Truth => topics::SIM_TRUTH.name(),
        }
    }
}

/// The supervisor's subscribers.
pub struct Taps {
    states: Subscriber<PlantState>,
    commands: Subscriber<VelocityCommand>,
    poses: Subscriber<PoseEstimate>,
    status: Subscriber<ControlStatus>,
    truth: Option<Subscriber<PlantState>>,
}

impl Taps {
    /// Subscribes every tap; `sim/truth` when `emulated`.
    pub fn open(me: &Participant, emulated: bool) -> Result<Self, RunError> {
        let failed = RunError::ipc;
        Ok(Taps {
            states: me
                .subscriber(topics::PLANT_STATE)
                .map_err(failed("subscribing plant/state"))?,
            commands: me
                .subscriber(topics::CONTROL_COMMAND)
                .map_err(failed("subscribing control/command"))?,
            poses: me
                .subscriber(topics::VISION_POSE)
                .map_err(failed("subscribing vision/pose"))?,
            status: me
                .subscriber(topics::CONTROL_STATUS)
                .map_err(failed("subscribing control/status"))?,
            truth: emulated
                .then(|| me.subscriber(topics::SIM_TRUTH))
                .transpose()
                .map_err(failed("subscribing sim/truth"))?,
        })
    }

    /// The taps this run has, in attach order.
    pub fn active(&self) -> Vec<Tap> {
        let mut taps = Tap::ALL.to_vec();
        if self.truth.is_some() {
            taps.push(Tap::Truth);
        }
        taps
    }

    /// The wait loop's inputs, each reporting a missed `deadline` (the truth has none: the
    /// plant's states already watch the robot side).
    pub fn inputs(&self, deadline: Duration) -> Vec<WaitInput<'_, Tap>> {
        let mut inputs = vec![
            WaitInput::with_deadline(Tap::States, &self.states, deadline),
            WaitInput::with_deadline(Tap::Commands, &self.commands, deadline),
            WaitInput::with_deadline(Tap::Poses, &self.poses, deadline),
            WaitInput::with_deadline(Tap::Status, &self.status, deadline),
        ];
        if let Some(truth) = &self.truth {
            inputs.push(WaitInput::new(Tap::Truth, truth));
        }
        inputs
    }

    /// Records everything queued on `tap`; every plant state also goes to `on_state`
    /// (after the recorder has it), every pose to the camera's frame schedule. A failed
    /// receive is logged with its topic and cause.
    pub fn drain(
        &self,
        tap: Tap,
        recorder: &mut Recorder,
        mut frames: Option<&mut FrameSchedule>,
        mut on_state: impl FnMut(&PlantState, &Recorder),
    ) {
        let result = match tap {
            Tap::States => self.states.drain(|s| {
                recorder.on_state(s);
                on_state(s, recorder);
            }),
            Tap::Commands => self
                .commands
                .drain_with_origin(|c, o| recorder.on_command(c, o)),
            Tap::Poses => self.poses.drain_with_origin(|p, o| {
                if let Some(m) = frames.as_deref_mut() {
                    m.observe(p.frame_seq, p.capture_time_ns);
                }
                recorder.on_pose(p, o)
            }),
            Tap::Status => self.status.drain(|s| recorder.on_status(s)),
            Tap::Truth => self
                .truth
                .as_ref()
                .map_or(Ok(0), |t| t.drain(|s| recorder.on_truth(s))),
        };
        log_receive_error(tap.topic_name(), result);
    }

    /// Notes in the recorder the samples each subscriber dropped for lacking the run's token.
    pub fn note_rejected(&self, recorder: &mut Recorder) {
        recorder.note_rejected(Tap::States.topic_name(), self.states.rejected());
        recorder.note_rejected(Tap::Commands.topic_name(), self.commands.rejected());
        recorder.note_rejected(Tap::Poses.topic_name(), self.poses.rejected());
        recorder.note_rejected(Tap::Status.topic_name(), self.status.rejected());
        if let Some(truth) = &self.truth {
            recorder.note_rejected(Tap::Truth.topic_name(), truth.rejected());
        }
    }
}

/// Logs a failed receive (an IPC error, not a lost sample) with its topic and cause: the
/// record may miss what that drain would have delivered, and the log says so.
fn log_receive_error(topic: &str, result: Result<usize, IpcError>) {
    if let Err(e) = result {
        tracing::error!(topic, error = %e, "receiving failed; the record may miss samples of this topic");
    }
}

#[cfg(test)]
mod tests {
    use super::Tap;

    #[test]
    fn every_tap_names_a_distinct_pipeline_topic() {
        for (i, tap) in Tap::ALL.iter().enumerate() {
            assert!(keepsight_msgs::topics::by_name(tap.topic_name()).is_some());
            assert!(
                Tap::ALL[..i]
                    .iter()
                    .all(|t| t.topic_name() != tap.topic_name())
            );
        }
    }
}
