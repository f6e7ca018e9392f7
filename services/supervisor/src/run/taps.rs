//! The topics the supervisor records, each a named [`Tap`]: plant states, commands, poses
//! and controller status, and the robot's true pose when a motor emulator stands in for it
//! (`sim/truth`: the plant's states are then odometry).
//!
//! The taps have no listeners: the supervisor drains them every few milliseconds
//! ([`poll_interval`]) and judges their deadlines itself ([`SilenceWatch`]). A listener
//! would cost every publisher of the pipeline one more notification per sample, and the
//! supervisor one wake-up per sample, on the CPUs the pipeline's own hops need; the topics'
//! queues (`SMALL_MESSAGE_QOS`, 2 048 samples) hold far more than a poll interval's worth.

use crate::run::error::RunError;
use crate::run::frames::FrameSchedule;
use crate::run::recorder::Recorder;
use keepsight_config::Timing;
use keepsight_ipc::{IpcError, Participant, Subscriber};
use keepsight_msgs::{ControlStatus, PlantState, PoseEstimate, VelocityCommand, topics};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// How often the supervisor drains its taps: every 2 ms in lockstep (a few frames' worth
/// at thousands of frames per second), every 5 ms in realtime (five of the plant's 1 kHz
/// states).
pub fn poll_interval(timing: Timing) -> Duration {
    match timing {
        Timing::Lockstep => Duration::from_millis(2),
        Timing::Realtime => Duration::from_millis(5),
    }
}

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
    pub fn open(me: &Participant, emulated: bool, timing: Timing) -> Result<Self, RunError> {
        let failed = RunError::ipc;
        // In lockstep the supervisor is woken by each plant state ([`Taps::wake_inputs`]):
        // a `--fault` then lands on the state that passes its time, at a known point of
        // the loop, instead of up to a poll later.
        let states = match timing {
            Timing::Lockstep => me.subscriber(topics::PLANT_STATE),
            Timing::Realtime => me.polled_subscriber(topics::PLANT_STATE),
        };
        Ok(Taps {
            states: states.map_err(failed("subscribing plant/state"))?,
            commands: me
                .polled_subscriber(topics::CONTROL_COMMAND)
                .map_err(failed("subscribing control/command"))?,
            poses: me
                .polled_subscriber(topics::VISION_POSE)
                .map_err(failed("subscribing vision/pose"))?,
            status: me
                .polled_subscriber(topics::CONTROL_STATUS)
                .map_err(failed("subscribing control/status"))?,
            truth: emulated
                .then(|| me.polled_subscriber(topics::SIM_TRUTH))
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

    /// The taps that wake the supervisor's loop besides its poll: plant states in lockstep
    /// (see [`Taps::open`]), none in realtime.
    pub fn wake_inputs(&self) -> Vec<keepsight_ipc::WaitInput<'_, Tap>> {
        match keepsight_ipc::Wakeable::listener(&self.states) {
            Some(_) => vec![keepsight_ipc::WaitInput::new(Tap::States, &self.states)],
            None => Vec::new(),
        }
    }

    /// Records everything queued on `tap`; every plant state also goes to `on_state`
    /// (after the recorder has it), every pose to the camera's frame schedule. Returns how
    /// many samples there were; a failed receive is logged with its topic and cause.
    pub fn drain(
        &self,
        tap: Tap,
        recorder: &mut Recorder,
        mut frames: Option<&mut FrameSchedule>,
        mut on_state: impl FnMut(&PlantState, &Recorder),
    ) -> usize {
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
        log_receive_error(tap.topic_name(), result)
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
fn log_receive_error(topic: &str, result: Result<usize, IpcError>) -> usize {
    result.unwrap_or_else(|e| {
        tracing::error!(topic, error = %e, "receiving failed; the record may miss samples of this topic");
        0
    })
}

/// The deadlines of the watched taps (every tap but [`Tap::Truth`]: the plant's states
/// already watch the robot side): a tap silent for `deadline` is overdue, and again after
/// each further `deadline` of silence, as a wait set's deadline would report it.
#[derive(Debug, Clone)]
pub struct SilenceWatch {
    deadline: Duration,
    /// When each tap last delivered a sample or was last reported overdue.
    since: BTreeMap<Tap, Instant>,
}

impl SilenceWatch {
    /// Every watched tap counts as heard at `now`.
    pub fn new(deadline: Duration, now: Instant) -> Self {
        SilenceWatch {
            deadline,
            since: Tap::ALL.iter().map(|&t| (t, now)).collect(),
        }
    }

    /// `tap` delivered samples at `now`.
    pub fn heard(&mut self, tap: Tap, now: Instant) {
        if let Some(t) = self.since.get_mut(&tap) {
            *t = now;
        }
    }

    /// The taps silent for a whole deadline at `now`; each is reported once per deadline.
    pub fn overdue(&mut self, now: Instant) -> Vec<Tap> {
        let deadline = self.deadline;
        self.since
            .iter_mut()
            .filter(|(_, since)| now.saturating_duration_since(**since) >= deadline)
            .map(|(&tap, since)| {
                *since = now;
                tap
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::{SilenceWatch, Tap};
    use std::time::{Duration, Instant};

    #[test]
    fn a_silent_tap_is_overdue_once_per_deadline_and_a_heard_one_never() {
        let t0 = Instant::now();
        let ms = Duration::from_millis;
        let mut watch = SilenceWatch::new(ms(100), t0);
        assert!(watch.overdue(t0 + ms(99)).is_empty());
        watch.heard(Tap::States, t0 + ms(60));
        watch.heard(Tap::Truth, t0 + ms(60)); // not watched: ignored
        let late = watch.overdue(t0 + ms(100));
        assert_eq!(late, vec![Tap::Commands, Tap::Poses, Tap::Status]);
        // Reported again only after another whole deadline of silence.
        assert!(watch.overdue(t0 + ms(150)).is_empty());
        assert_eq!(watch.overdue(t0 + ms(160)), vec![Tap::States]);
        assert_eq!(watch.overdue(t0 + ms(200)).len(), 3);
    }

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
