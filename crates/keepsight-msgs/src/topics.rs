//! The topic table of docs/design.md §2.1: every pipeline topic as a typed [`Topic`] with its
//! message type, shared-memory sizing ([`TopicQos`]) and publisher policy. The transport
//! (`keepsight-ipc`) takes its settings from the topic value it is handed and never looks at
//! a topic's name, so a topic's policy lives here and nowhere else. Every pub-sub topic is
//! paired with an event service of the same name, so subscribers block on a listener
//! instead of spinning.
//!
//! A node's own topics outside the pipeline (a benchmark's payload stream, a second camera)
//! are [`Topic::new`] values of the same kind.

use crate::{
    ControlStatus, FrameUserHeader, MotorFault, PlantState, PoseEstimate, RecorderAck,
    SampleOrigin, VelocityCommand,
};
use core::marker::PhantomData;
use iceoryx2::prelude::ZeroCopySend;

/// Delivery settings of one topic (iceoryx2 service sizing). Every process of a run opens a
/// topic with the same settings, because they all take them from the same [`Topic`] value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicQos {
    /// Publishers the topic admits at once.
    pub max_publishers: usize,
    /// Subscribers the topic admits at once.
    pub max_subscribers: usize,
    /// Queue depth per subscriber (older samples are overwritten: safe overflow).
    pub subscriber_buffer: usize,
    /// Samples one subscriber may hold at once.
    pub subscriber_borrowed: usize,
    /// Samples delivered to a subscriber that joins late.
    pub history: usize,
    /// Samples a publisher may have loaned at once.
    pub publisher_loans: usize,
    /// Nodes that may open the topic.
    pub max_nodes: usize,
}

impl TopicQos {
    /// Number of payload chunks one publisher preallocates (iceoryx2 0.10 sizing:
    /// subscribers x (buffer + borrowed) + history + loans).
    pub const fn chunks_per_publisher(&self) -> usize {
        self.max_subscribers * (self.subscriber_buffer + self.subscriber_borrowed)
            + self.history
            + self.publisher_loans
    }
}

/// Who may publish on a topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PublisherPolicy {
    /// Any process of the run (up to `max_publishers` at once).
    Shared,
    /// One service of the run publishes; when the slots are taken by live processes, a
    /// second publisher is refused with an error that names the topic and the run.
    Single,
}

/// Which pipeline topic a [`TopicInfo`] describes (for tools that pick a topic by name at
/// run time, such as a command line's `TOPIC` argument).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TopicId {
    /// `camera/frame`.
    CameraFrame,
    /// `vision/pose`.
    VisionPose,
    /// `control/command`.
    ControlCommand,
    /// `plant/state`.
    PlantState,
    /// `control/status`.
    ControlStatus,
}

/// A topic carrying messages of type `M` (`[u8]` for image frames, whose header is a
/// [`crate::FrameHeader`]): its name, sizing and publisher policy.
pub struct Topic<M: ?Sized> {
    name: &'static str,
    qos: TopicQos,
    policy: PublisherPolicy,
    _message: PhantomData<fn() -> *const M>,
}

impl<M: ?Sized> Clone for Topic<M> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<M: ?Sized> Copy for Topic<M> {}

impl<M: ?Sized> core::fmt::Debug for Topic<M> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Topic")
            .field("name", &self.name)
            .field("qos", &self.qos)
            .field("policy", &self.policy)
            .finish()
    }
}

impl<M: ?Sized> Topic<M> {
    /// A topic named `name` with the given sizing and policy.
    pub const fn new(name: &'static str, qos: TopicQos, policy: PublisherPolicy) -> Self {
        Topic {
            name,
            qos,
            policy,
            _message: PhantomData,
        }
    }

    /// The same topic under another name (e.g. a second camera's frames).
    pub const fn renamed(self, name: &'static str) -> Self {
        Topic { name, ..self }
    }

    /// The same topic with other delivery settings.
    pub const fn with_qos(self, qos: TopicQos) -> Self {
        Topic { qos, ..self }
    }

    /// The iceoryx2 service name.
    pub const fn name(&self) -> &'static str {
        self.name
    }

    /// Shared-memory sizing.
    pub const fn qos(&self) -> TopicQos {
        self.qos
    }

    /// Who may publish.
    pub const fn policy(&self) -> PublisherPolicy {
        self.policy
    }
}

/// A pipeline topic without its type parameter: what the contract check, sizing reports and
/// name lookups need.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicInfo {
    /// Which topic.
    pub id: TopicId,
    /// The iceoryx2 service name.
    pub name: &'static str,
    /// Shared-memory sizing.
    pub qos: TopicQos,
    /// Who may publish.
    pub policy: PublisherPolicy,
    /// `name:size:align` of the payload type and of the user header, as iceoryx2 compares
    /// them when a process opens the topic.
    pub layout: (MessageLayout, MessageLayout),
}

/// A message type's iceoryx2 identity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageLayout {
    /// The versioned `#[type_name]`.
    pub type_name: &'static str,
    /// `size_of`, bytes (0 for the `[u8]` frame payload, whose length varies).
    pub size_bytes: usize,
    /// `align_of`, bytes.
    pub align_bytes: usize,
}

impl MessageLayout {
    /// The layout of `T`.
    pub fn of<T: ZeroCopySend>() -> Self {
        MessageLayout {
            // SAFETY: `type_name` only reads the compile-time name set by `#[type_name]`.
            type_name: unsafe { <T as ZeroCopySend>::type_name() },
            size_bytes: core::mem::size_of::<T>(),
            align_bytes: core::mem::align_of::<T>(),
        }
    }
}

impl core::fmt::Display for MessageLayout {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{}:{}:{}",
            self.type_name, self.size_bytes, self.align_bytes
        )
    }
}

/// Small messages: a deep queue, so an observer such as the recorder loses nothing even when
/// a lockstep run produces thousands of frames per second and the observer is briefly
/// descheduled (about 1 s of frames at 2 000 fps). Eight subscribers: the run's own (at most
/// five on `vision/pose`: controller, supervisor, camera, recording, `--live`) and room for
/// live observers (`keepsight top`, `echo`, `hz`, a benchmark's observer).
pub const SMALL_MESSAGE_QOS: TopicQos = TopicQos {
    max_publishers: 2,
    max_subscribers: 8,
    subscriber_buffer: 2048,
    subscriber_borrowed: 2,
    history: 1,
    publisher_loans: 2,
    max_nodes: 16,
};

/// Image frames: a few frames of queue and no history; four subscribers (estimator,
/// recording, `--live`, one observer such as `keepsight top` or a benchmark's). The queue lets a recorder woken late still get every frame;
/// the pose estimator drains it and estimates only the newest (`latest` holds two frames
/// while it swaps), so a slow estimator still skips frames.
pub const FRAME_QOS: TopicQos = TopicQos {
    max_publishers: 1,
    max_subscribers: 4,
    subscriber_buffer: 4,
    subscriber_borrowed: 2,
    history: 0,
    publisher_loans: 1,
    max_nodes: 8,
};

/// `[u8]` image + [`crate::FrameHeader`]: camera → pose-estimator, recorder.
pub const CAMERA_FRAME: Topic<[u8]> =
    Topic::new("camera/frame", FRAME_QOS, PublisherPolicy::Single);
/// [`PoseEstimate`]: pose-estimator (or the ground-truth pose source) → controller, recorder.
pub const VISION_POSE: Topic<PoseEstimate> =
    Topic::new("vision/pose", SMALL_MESSAGE_QOS, PublisherPolicy::Shared);
/// [`VelocityCommand`]: controller → plant-sim or motor driver, recorder. One publisher: the
/// second slot is a spare, so that a process outside the run holding a slot cannot lock a
/// restarting controller out (its commands are dropped by every subscriber: they lack the
/// run's token).
pub const CONTROL_COMMAND: Topic<VelocityCommand> = Topic::new(
    "control/command",
    SMALL_MESSAGE_QOS,
    PublisherPolicy::Single,
);
/// [`PlantState`]: plant-sim → camera (synthetic), recorder.
pub const PLANT_STATE: Topic<PlantState> =
    Topic::new("plant/state", SMALL_MESSAGE_QOS, PublisherPolicy::Shared);
/// [`PlantState`] with the true pose: motor emulator → camera (synthetic), recorder, when
/// the robot is emulated behind a motor driver (whose `plant/state` carries odometry).
pub const SIM_TRUTH: Topic<PlantState> =
    Topic::new("sim/truth", SMALL_MESSAGE_QOS, PublisherPolicy::Single);
/// [`MotorFault`]: supervisor (or a test) → motor emulator, fault injection.
pub const MOTOR_FAULT: Topic<MotorFault> =
    Topic::new("motor/fault", SMALL_MESSAGE_QOS, PublisherPolicy::Shared);
/// [`RecorderAck`]: a lockstep run's recorder → plant-sim (back-pressure: the plant waits
/// until the recorder has taken all but [`RECORDER_MAX_LAG_FRAMES`] of the frames rendered).
pub const RECORDER_ACK: Topic<RecorderAck> =
    Topic::new("record/ack", SMALL_MESSAGE_QOS, PublisherPolicy::Single);

/// Frames a lockstep plant may run ahead of the recorder's newest ack before it waits: with
/// the next frame rendered, at most this many plus one frames are unread in the
/// recorder's `camera/frame` queue, one less than it holds, so none is overwritten.
pub const RECORDER_MAX_LAG_FRAMES: u64 = FRAME_QOS.subscriber_buffer as u64 - 2;

/// `frame_seq` of the last [`RecorderAck`] of a recording that ended early (a write error):
/// the plant no longer waits for that recorder.
pub const RECORDER_RELEASED: u64 = u64::MAX;

/// [`ControlStatus`]: controller → supervisor.
pub const CONTROL_STATUS: Topic<ControlStatus> =
    Topic::new("control/status", SMALL_MESSAGE_QOS, PublisherPolicy::Shared);

fn info<M: ZeroCopySend, H: ZeroCopySend>(
    id: TopicId,
    name: &'static str,
    qos: TopicQos,
    policy: PublisherPolicy,
) -> TopicInfo {
    TopicInfo {
        id,
        name,
        qos,
        policy,
        layout: (MessageLayout::of::<M>(), MessageLayout::of::<H>()),
    }
}

fn typed<M: ZeroCopySend>(id: TopicId, t: Topic<M>) -> TopicInfo {
    info::<M, SampleOrigin>(id, t.name, t.qos, t.policy)
}

/// Every pipeline topic, in pipeline order.
pub fn all() -> [TopicInfo; 5] {
    let frame = CAMERA_FRAME;
    let mut frames =
        info::<u8, FrameUserHeader>(TopicId::CameraFrame, frame.name, frame.qos, frame.policy);
    frames.layout.0 = MessageLayout {
        type_name: "[u8]",
        size_bytes: 0,
        align_bytes: 1,
    };
    [
        frames,
        typed(TopicId::VisionPose, VISION_POSE),
        typed(TopicId::ControlCommand, CONTROL_COMMAND),
        typed(TopicId::PlantState, PLANT_STATE),
        typed(TopicId::ControlStatus, CONTROL_STATUS),
    ]
}

/// The pipeline topic named `name`, if there is one.
pub fn by_name(name: &str) -> Option<TopicInfo> {
    all().into_iter().find(|t| t.name == name)
}

/// The names of every pipeline topic, in pipeline order (for messages listing them).
pub fn names() -> [&'static str; 5] {
    all().map(|t| t.name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_found() {
        let names = names();
        for (i, n) in names.iter().enumerate() {
            assert_eq!(by_name(n).map(|t| t.name), Some(*n));
            assert!(!names[..i].contains(n), "{n} twice");
        }
        assert!(by_name("plant/states").is_none());
    }

    #[test]
    fn policy_is_declared_in_the_table() {
        assert_eq!(CONTROL_COMMAND.policy(), PublisherPolicy::Single);
        assert_eq!(PLANT_STATE.policy(), PublisherPolicy::Shared);
        assert_eq!(CAMERA_FRAME.qos().subscriber_buffer, 4);
        let payload = CAMERA_FRAME.renamed("bench/payload");
        assert_eq!(payload.name(), "bench/payload");
        assert_eq!(payload.qos(), FRAME_QOS);
    }

    #[test]
    fn chunk_count_follows_iceoryx2_sizing() {
        assert_eq!(FRAME_QOS.chunks_per_publisher(), 4 * (4 + 2) + 1);
        assert_eq!(SMALL_MESSAGE_QOS.chunks_per_publisher(), 8 * 2050 + 1 + 2);
    }
}
