//! One pipeline topic picked by name at run time, subscribed by an [`Observer`], its
//! messages handed over as JSON (frames: their header only, never the pixels).

use crate::decode;
use crate::error::LiveError;
use crate::observer::Observer;
use keepsight_ipc::{FrameSubscriber, Subscriber};
use keepsight_mcap::raw;
use keepsight_msgs::topics::{self, TopicId};
use keepsight_msgs::{ControlStatus, PlantState, PoseEstimate, VelocityCommand};
use serde_json::Value;

/// A subscribed pipeline topic.
pub enum TopicTap {
    /// `camera/frame` (headers).
    Frame(FrameSubscriber),
    /// `vision/pose`.
    Pose(Subscriber<PoseEstimate>),
    /// `control/command`.
    Command(Subscriber<VelocityCommand>),
    /// `plant/state`.
    State(Subscriber<PlantState>),
    /// `control/status`.
    Status(Subscriber<ControlStatus>),
}

/// The pipeline topic named `name`, or the bad-input line listing the names.
pub fn topic_by_name(name: &str) -> Result<TopicId, LiveError> {
    topics::by_name(name).map(|t| t.id).ok_or_else(|| {
        LiveError::BadInput(format!(
            "TOPIC: {name}: not a pipeline topic; expected one of {}",
            topics::names().join(", ")
        ))
    })
}

impl TopicTap {
    /// Subscribes `topic`.
    pub fn open(observer: &Observer, topic: TopicId) -> Result<TopicTap, LiveError> {
        Ok(match topic {
            TopicId::CameraFrame => {
                TopicTap::Frame(observer.frame_subscriber(topics::CAMERA_FRAME)?)
            }
            TopicId::VisionPose => TopicTap::Pose(observer.subscriber(topics::VISION_POSE)?),
            TopicId::ControlCommand => {
                TopicTap::Command(observer.subscriber(topics::CONTROL_COMMAND)?)
            }
            TopicId::PlantState => TopicTap::State(observer.subscriber(topics::PLANT_STATE)?),
            TopicId::ControlStatus => {
                TopicTap::Status(observer.subscriber(topics::CONTROL_STATUS)?)
            }
        })
    }

    /// Which topic.
    pub fn id(&self) -> TopicId {
        match self {
            TopicTap::Frame(_) => TopicId::CameraFrame,
            TopicTap::Pose(_) => TopicId::VisionPose,
            TopicTap::Command(_) => TopicId::ControlCommand,
            TopicTap::State(_) => TopicId::PlantState,
            TopicTap::Status(_) => TopicId::ControlStatus,
        }
    }

    /// Hands every queued message to `f` as JSON, oldest first; returns how many.
    pub fn drain(&self, mut f: impl FnMut(Value)) -> Result<usize, LiveError> {
        let n = match self {
            TopicTap::Frame(s) => s.drain(|fr| f(raw::frame_header_json(fr.header())))?,
            TopicTap::Pose(s) => s.drain(|m| f(raw::pose_estimate_json(m)))?,
            TopicTap::Command(s) => s.drain(|m| f(raw::command_json(m)))?,
            TopicTap::State(s) => s.drain(|m| f(raw::state_json(m)))?,
            TopicTap::Status(s) => s.drain(|m| f(decode::status_json(m)))?,
        };
        Ok(n)
    }
}
