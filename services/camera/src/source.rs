//! Frame sources: where the camera's frames come from. The camera service runs one loop
//! over a `dyn` [`FrameSource`] (it only decides when to ask for the next frame, from
//! [`FrameSource::trigger`]), and `keepsight teach` reads its goal frames through the same
//! trait.
//!
//! How to add one: implement [`FrameSource`] for the new backend (write one Gray8 frame into
//! the caller's buffer per call, say what triggers a frame), add a `camera.backend` value in
//! `keepsight-config` and map it in [`open_frame_source`]. Neither the service's loop nor
//! `teach` changes.

use crate::{CameraError, FileSource, LiveSource, SyntheticCamera};
use keepsight_config::{CameraBackend, Config, FilePlayback, Timing};
use keepsight_msgs::{FrameHeader, PlantState};
use std::time::Duration;

/// What makes a source produce its next frame (the service's loop waits on it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrameTrigger {
    /// One frame per `plant/state` sample, with the state's seq and time (lockstep).
    EachPlantState,
    /// One frame per period of the wall clock, from the newest `plant/state` sample.
    Period(Duration),
    /// The source blocks until its next frame, which comes on the camera's own clock (a
    /// live camera: a V4L2 device or a GStreamer pipeline).
    Blocking,
    /// As soon as the estimator published the pose of the previous frame (a file played as
    /// fast as consumed).
    PoseOfPrevious,
}

/// The frame a caller asks for.
#[derive(Debug, Clone, Copy)]
pub struct FrameInput<'a> {
    /// Frame sequence (sources with their own numbering ignore it).
    pub seq: u64,
    /// Capture stamp on the caller's clock, ns (a live camera, whose frames come on its own
    /// clock, stamps each frame itself when it arrives, on the same CLOCK_MONOTONIC).
    pub capture_time_ns: u64,
    /// The newest plant state (needed by sources that render from the simulated plant).
    pub state: Option<&'a PlantState>,
}

/// A camera backend: writes one Gray8 frame per call into a caller-provided buffer (the
/// loaned shared-memory slice in the service).
pub trait FrameSource {
    /// Writes the next frame into `dst` (rows `stride_bytes` apart; every byte of `dst`,
    /// which holds an earlier frame's bytes on entry) and returns its header
    /// (`publish_time_ns` left for the wiring); `None` when the source has ended, or has
    /// nothing to render from yet.
    fn next_frame(
        &mut self,
        input: FrameInput<'_>,
        dst: &mut [u8],
        stride_bytes: u32,
    ) -> Result<Option<FrameHeader>, CameraError>;

    /// What triggers this source's frames in a run with `timing` and the configured camera
    /// period (`camera.fps`).
    fn trigger(&self, timing: Timing, period: Duration) -> FrameTrigger;

    /// Prepares frame `seq` in `dst` ahead of its capture, as far as that does not depend
    /// on what is captured (the synthetic camera writes the background); the next
    /// [`FrameSource::next_frame`] of `seq` into the same buffer completes it. Nothing by
    /// default.
    fn prepare(
        &mut self,
        _seq: u64,
        _dst: &mut [u8],
        _stride_bytes: u32,
    ) -> Result<(), CameraError> {
        Ok(())
    }
}

impl FrameSource for SyntheticCamera {
    fn next_frame(
        &mut self,
        input: FrameInput<'_>,
        dst: &mut [u8],
        stride_bytes: u32,
    ) -> Result<Option<FrameHeader>, CameraError> {
        let Some(state) = input.state else {
            return Ok(None);
        };
        self.step(state, input.seq, input.capture_time_ns, dst, stride_bytes)
            .map(Some)
    }

    fn trigger(&self, timing: Timing, period: Duration) -> FrameTrigger {
        match timing {
            Timing::Lockstep => FrameTrigger::EachPlantState,
            Timing::Realtime => FrameTrigger::Period(period),
        }
    }

    fn prepare(&mut self, seq: u64, dst: &mut [u8], stride_bytes: u32) -> Result<(), CameraError> {
        self.prepare_background(seq, dst, stride_bytes)
    }
}

impl FrameSource for LiveSource {
    /// The camera's next frame, stamped at its arrival; `None` when a stop signal came
    /// while waiting for it.
    fn next_frame(
        &mut self,
        _input: FrameInput<'_>,
        dst: &mut [u8],
        stride_bytes: u32,
    ) -> Result<Option<FrameHeader>, CameraError> {
        self.read_into(dst, stride_bytes)
    }

    fn trigger(&self, _timing: Timing, _period: Duration) -> FrameTrigger {
        FrameTrigger::Blocking
    }
}

/// A recording and how to play it.
pub struct FilePlayer {
    file: FileSource,
    playback: FilePlayback,
}

impl FilePlayer {
    /// Plays `file` with `playback`.
    pub fn new(file: FileSource, playback: FilePlayback) -> Self {
        FilePlayer { file, playback }
    }

    /// The recording.
    pub fn file(&self) -> &FileSource {
        &self.file
    }
}

impl FrameSource for FilePlayer {
    /// The recording's next frame, stamped as captured at `input.capture_time_ns` on this
    /// host's clock (latency, pose staleness); the recording's truth stays in the header's
    /// truth fields.
    fn next_frame(
        &mut self,
        input: FrameInput<'_>,
        dst: &mut [u8],
        stride_bytes: u32,
    ) -> Result<Option<FrameHeader>, CameraError> {
        Ok(self
            .file
            .read_into(dst, stride_bytes)?
            .map(|h| FrameHeader {
                capture_time_ns: input.capture_time_ns,
                ..h
            }))
    }

    fn trigger(&self, _timing: Timing, _period: Duration) -> FrameTrigger {
        match self.playback {
            FilePlayback::Native => FrameTrigger::Period(keepsight_config::duration_from_s(
                1.0 / self.file.fps().max(0.1),
            )),
            FilePlayback::AsFastAsConsumed => FrameTrigger::PoseOfPrevious,
        }
    }
}

/// Opens the source `config.camera.backend` names (errors are bad input: no such device,
/// unreadable file).
pub fn open_frame_source(config: &Config) -> Result<Box<dyn FrameSource>, CameraError> {
    Ok(match config.camera.backend {
        CameraBackend::Synthetic => Box::new(SyntheticCamera::new(config)),
        CameraBackend::Device => Box::new(crate::open_device(config)?),
        CameraBackend::Gstreamer => Box::new(crate::open_gstreamer(config)?),
        CameraBackend::File => Box::new(FilePlayer::new(
            FileSource::open(&config.camera)?,
            config.camera.file.playback,
        )),
    })
}
