//! Pose sources: what publishes `vision/pose`. The controller consumes poses only, whether
//! they come from the vision pipeline ([`PoseEstimator`], `camera/frame` in) or from ground
//! truth ([`TruthPoses`], `plant/state` in, simulation only); the pose-estimator service and
//! the in-process engine pick the source with [`pose_source_for`].
//!
//! How to add one: implement [`PoseSource`] (say which topic it reads with
//! [`PoseSource::input`], turn each input into one [`PoseEstimate`] in
//! [`PoseSource::estimate`]), add a `controller.estimator` value in `keepsight-config` and
//! map it in [`pose_source_for`]. The service's wait loop and the engine need no change.

use crate::{EstimatorError, PoseEstimator};
use keepsight_config::{Config, EstimatorKind, Timing};
use keepsight_geometry::{CameraIntrinsics, Landmark, true_pose_estimate};
use keepsight_msgs::{FrameHeader, PlantState, PoseEstimate, PoseInvalidReason, VelocityCommand};

/// The topic a pose source reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseInputTopic {
    /// `camera/frame`: one pose per frame.
    CameraFrame,
    /// `plant/state`: one pose per state (lockstep) or per camera period (realtime).
    PlantState,
}

/// One input of a pose source.
#[derive(Debug, Clone, Copy)]
pub enum PoseInput<'a> {
    /// A Gray8 frame and its header.
    Frame {
        /// The pixels (rows `header.stride_bytes` apart).
        pixels: &'a [u8],
        /// The frame's header.
        header: &'a FrameHeader,
    },
    /// A plant state, seen as frame `frame_seq` captured at `capture_time_ns`.
    State {
        /// The state.
        state: &'a PlantState,
        /// Frame sequence of the pose.
        frame_seq: u64,
        /// Capture time of the pose, ns.
        capture_time_ns: u64,
    },
}

/// A node that turns its input into one `vision/pose` sample per input.
pub trait PoseSource {
    /// The topic this source reads.
    fn input(&self) -> PoseInputTopic;

    /// The pose for one input; `publish_time_ns` is left for the wiring to stamp. An input
    /// of the other kind gives an invalid pose (`bad-frame`).
    fn estimate(&mut self, input: PoseInput<'_>) -> PoseEstimate;

    /// A `control/command` sample (drives a temporal filter). It takes effect at its
    /// frame's capture in lockstep (the plant applies it there), on arrival in realtime.
    fn on_command(&mut self, _command: &VelocityCommand, _timing: Timing) {}

    /// Prepares the source before the first input (the estimator warms up on synthetic
    /// views and resets); returns whether the warm-up produced a valid pose.
    fn warm_up(&mut self) -> bool {
        true
    }

    /// Forgets tracking and filter state (e.g. after the camera restarted).
    fn reset(&mut self) {}

    /// Keeps what [`PoseSource::rehearse`] needs of the input just estimated from (call it
    /// after publishing that pose). Nothing by default.
    fn keep_for_rehearsal(&mut self, _input: PoseInput<'_>) {}

    /// Runs the per-input path without effects, shortly before an input is due, so that it
    /// runs warm when the input comes (see [`crate::rehearsal`]); returns whether anything
    /// ran. Nothing by default.
    fn rehearse(&mut self) -> bool {
        false
    }
}

/// When a command takes effect for a filter: at its frame's capture in lockstep, on arrival
/// in realtime.
pub fn command_time_ns(command: &VelocityCommand, timing: Timing) -> u64 {
    match timing {
        Timing::Lockstep => command.source_capture_time_ns,
        Timing::Realtime => command.publish_time_ns,
    }
}

/// An invalid pose for an input the source cannot use.
fn unusable(frame_seq: u64, capture_time_ns: u64) -> PoseEstimate {
    PoseEstimate {
        frame_seq,
        capture_time_ns,
        reason: PoseInvalidReason::BadFrame,
        ..PoseEstimate::default()
    }
}

impl PoseSource for PoseEstimator {
    fn input(&self) -> PoseInputTopic {
        PoseInputTopic::CameraFrame
    }

    fn estimate(&mut self, input: PoseInput<'_>) -> PoseEstimate {
        match input {
            PoseInput::Frame { pixels, header } => PoseEstimator::estimate(self, pixels, header),
            PoseInput::State {
                frame_seq,
                capture_time_ns,
                ..
            } => unusable(frame_seq, capture_time_ns),
        }
    }

    fn on_command(&mut self, command: &VelocityCommand, timing: Timing) {
        PoseEstimator::on_command(
            self,
            command.v_mps,
            command.omega_radps,
            command_time_ns(command, timing),
        );
    }

    fn warm_up(&mut self) -> bool {
        PoseEstimator::warm_up(self)
    }

    fn reset(&mut self) {
        PoseEstimator::reset(self);
    }

    fn keep_for_rehearsal(&mut self, input: PoseInput<'_>) {
        if let PoseInput::Frame { pixels, header } = input {
            PoseEstimator::keep_for_rehearsal(self, pixels, header);
        }
    }

    fn rehearse(&mut self) -> bool {
        PoseEstimator::rehearse(self).is_some()
    }
}

/// Ground truth as a pose source (`controller.estimator = "ground-truth"`): the plant's true
/// pose, valid when every LED projects into the image (see [`true_pose_estimate`]).
#[derive(Debug, Clone)]
pub struct TruthPoses {
    intrinsics: CameraIntrinsics,
    landmark: Landmark,
}

impl TruthPoses {
    /// Ground truth through `config`'s camera and landmark.
    pub fn new(config: &Config) -> Self {
        TruthPoses {
            intrinsics: config.camera.intrinsics(),
            landmark: config.landmark(),
        }
    }
}

impl PoseSource for TruthPoses {
    fn input(&self) -> PoseInputTopic {
        PoseInputTopic::PlantState
    }

    fn estimate(&mut self, input: PoseInput<'_>) -> PoseEstimate {
        match input {
            PoseInput::State {
                state,
                frame_seq,
                capture_time_ns,
            } => true_pose_estimate(
                &self.intrinsics,
                &self.landmark,
                state,
                frame_seq,
                capture_time_ns,
            ),
            PoseInput::Frame { header, .. } => unusable(header.seq, header.capture_time_ns),
        }
    }
}

/// The pose source `config.controller.estimator` asks for.
pub fn pose_source_for(config: &Config) -> Result<Box<dyn PoseSource + Send>, EstimatorError> {
    Ok(match config.controller.estimator {
        EstimatorKind::Vision => Box::new(PoseEstimator::new(config)?),
        EstimatorKind::GroundTruth => Box::new(TruthPoses::new(config)),
    })
}
