//! keepsight's closed loop in one process. [`Engine`] runs the very node steps the service
//! binaries run around their IPC — the plant ([`LockstepPlant::step`]), the synthetic
//! camera ([`SyntheticCamera::step`]), the pose source ([`PoseSource::estimate`]: the
//! vision estimator or ground truth) and the controller ([`ControllerNode::step`]) — in the
//! order of a five-process lockstep run and with the same message values:
//!
//! ```text
//! state k -> frame k -> pose k -> command k + status k -> (plant steps) -> state k + 1
//! ```
//!
//! Each message goes to an [`Observer`] as it is produced (the supervisor's recorder for
//! `keepsight run --in-process`, the sweep's row builder, the bench's timer), which decides
//! when the run ends. Only the messages' `publish_time_ns` stamps (CLOCK_MONOTONIC) differ
//! from run to run, as they do between five-process runs.
//!
//! [`LockstepPlant::step`]: keepsight_plant_sim::LockstepPlant::step
//! [`SyntheticCamera::step`]: keepsight_camera::SyntheticCamera::step
//! [`PoseSource::estimate`]: keepsight_pose_estimator::PoseSource::estimate
//! [`ControllerNode::step`]: keepsight_controller::ControllerNode::step

use keepsight_camera::{CameraError, SyntheticCamera};
use keepsight_config::{CameraBackend, Config, Timing};
use keepsight_controller::ControllerNode;
use keepsight_ipc::monotonic_ns;
use keepsight_msgs::{
    ControlStatus, FrameHeader, PlantState, Pose2, PoseEstimate, VelocityCommand,
};
use keepsight_plant_sim::LockstepPlant;
use keepsight_pose_estimator::{
    EstimatorError, PoseInput, PoseInputTopic, PoseSource, pose_source_for,
};
use std::ops::ControlFlow;

/// One message of the loop, as the five-process pipeline would publish it.
#[derive(Debug, Clone, Copy)]
pub enum Message<'a> {
    /// `plant/state` k (seq = frame k, time = plant time).
    State(&'a PlantState),
    /// The header of `camera/frame` k (vision only; the pixels are in
    /// [`Engine::last_frame`]).
    Frame(&'a FrameHeader),
    /// `vision/pose` k.
    Pose(&'a PoseEstimate),
    /// `control/command` k.
    Command(&'a VelocityCommand),
    /// `control/status` after command k.
    Status(&'a ControlStatus),
    /// The true pose after one plant integration step between state k and state k + 1
    /// (not a message of the pipeline: for finer checks such as per-step field of view).
    PlantStep(&'a Pose2),
}

/// Receives every message of an in-process run; `Break` ends the run after this message.
pub trait Observer {
    /// One message.
    fn on_message(&mut self, message: Message<'_>) -> ControlFlow<()>;
}

impl<F: FnMut(Message<'_>) -> ControlFlow<()>> Observer for F {
    fn on_message(&mut self, message: Message<'_>) -> ControlFlow<()> {
        self(message)
    }
}

/// Why the loop cannot run in process.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The pose source cannot be built (e.g. an unreadable goal-features file).
    #[error("cannot build the pose source: {0}")]
    PoseSource(#[from] EstimatorError),
    /// The camera could not render a frame.
    #[error("camera: {0}")]
    Camera(#[from] CameraError),
    /// Only the synthetic camera (or no camera, with ground truth) runs in process.
    #[error(
        "camera.backend = \"{0}\" cannot run in process; only \"synthetic\" renders from the simulated plant"
    )]
    UnsupportedCamera(&'static str),
}

/// The five nodes of a lockstep run, in one process.
pub struct Engine {
    plant: LockstepPlant,
    camera: Option<SyntheticCamera>,
    pixels: Vec<u8>,
    width_px: u32,
    source: Box<dyn PoseSource + Send>,
    controller: ControllerNode,
}

impl Engine {
    /// The loop of `config`'s scenario at its start (plant at `scenario.start`, frame 0).
    /// `scenario.timing` is not consulted: the in-process loop is always lockstep.
    pub fn new(config: &Config) -> Result<Self, EngineError> {
        let source = pose_source_for(config)?;
        let camera = match source.input() {
            PoseInputTopic::PlantState => None,
            PoseInputTopic::CameraFrame => match config.camera.backend {
                CameraBackend::Synthetic => Some(SyntheticCamera::new(config)),
                CameraBackend::Device => return Err(EngineError::UnsupportedCamera("device")),
                CameraBackend::File => return Err(EngineError::UnsupportedCamera("file")),
                CameraBackend::Gstreamer => {
                    return Err(EngineError::UnsupportedCamera("gstreamer"));
                }
            },
        };
        let (w, h) = (config.camera.width_px, config.camera.height_px);
        Ok(Engine {
            plant: LockstepPlant::new(config),
            pixels: if camera.is_some() {
                vec![0; w as usize * h as usize]
            } else {
                Vec::new()
            },
            camera,
            width_px: w,
            source,
            controller: ControllerNode::new(config),
        })
    }

    /// Runs frames until `observer` breaks.
    pub fn run(&mut self, observer: &mut dyn Observer) -> Result<(), EngineError> {
        let mut state = self.plant.state();
        loop {
            match self.frame(&state, observer)? {
                Some(next) => state = next,
                None => return Ok(()),
            }
        }
    }

    /// One frame from `state` (state k): its messages to `observer`, then the plant's
    /// period; returns state k + 1, or `None` when the observer broke.
    pub fn frame(
        &mut self,
        state: &PlantState,
        observer: &mut dyn Observer,
    ) -> Result<Option<PlantState>, EngineError> {
        macro_rules! emit {
            ($m:expr) => {
                if observer.on_message($m).is_break() {
                    return Ok(None);
                }
            };
        }
        emit!(Message::State(state));
        let mut pose = match &mut self.camera {
            Some(camera) => {
                let mut header = camera.step(
                    state,
                    state.seq,
                    state.time_ns,
                    &mut self.pixels,
                    self.width_px,
                )?;
                header.publish_time_ns = monotonic_ns();
                emit!(Message::Frame(&header));
                self.source.estimate(PoseInput::Frame {
                    pixels: &self.pixels,
                    header: &header,
                })
            }
            None => self.source.estimate(PoseInput::State {
                state,
                frame_seq: state.seq,
                capture_time_ns: state.time_ns,
            }),
        };
        pose.publish_time_ns = monotonic_ns();
        emit!(Message::Pose(&pose));
        let step = self.controller.step(&pose, false).stamped(monotonic_ns());
        emit!(Message::Command(&step.command));
        emit!(Message::Status(&step.status));
        self.source.on_command(&step.command, Timing::Lockstep);
        let mut broke = false;
        let next = self.plant.step(Some(&step.command), |p| {
            broke |= observer.on_message(Message::PlantStep(p)).is_break();
        });
        Ok((!broke).then_some(next))
    }

    /// The pixels of the newest frame (vision only; empty with ground truth).
    pub fn last_frame(&self) -> &[u8] {
        &self.pixels
    }

    /// The plant node.
    pub fn plant(&self) -> &LockstepPlant {
        &self.plant
    }

    /// The synthetic camera node (vision only) and the pose source node, e.g. to time them
    /// outside the loop.
    pub fn nodes_mut(&mut self) -> (Option<&mut SyntheticCamera>, &mut (dyn PoseSource + Send)) {
        (self.camera.as_mut(), self.source.as_mut())
    }

    /// The controller node.
    pub fn controller(&self) -> &ControllerNode {
        &self.controller
    }
}
