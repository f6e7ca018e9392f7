//! The camera service's loop: publishes `camera/frame` zero-copy from a [`FrameSource`] (the
//! backend `camera.backend` names: synthetic, V4L2 device, GStreamer pipeline
//! or video file). One loop: it asks
//! the source for the next frame, straight into the loaned shared-memory frame, whenever the
//! source's [`FrameTrigger`] says:
//!
//! - synthetic, lockstep: one frame per published state (frame seq = state seq, capture
//!   time = plant time); realtime: one frame per camera period on the wall clock, from the
//!   newest state.
//! - device or GStreamer pipeline (a live camera): each frame as it comes, on the camera's
//!   own clock, stamped at its arrival.
//! - file: at its own rate, or as fast as the estimator consumes it; exits 0 at the end.
//!
//! `publish_time_ns` is always CLOCK_MONOTONIC, so per-hop latency is measurable in both
//! timing modes.
//!
//! Two binaries run it: `keepsight-camera` opens only the synthetic source, so it does not
//! load OpenCV's video I/O (over 200 shared libraries: start-up time and memory); for a
//! device, a pipeline or a file it replaces itself with `keepsight-camera-video`
//! ([`VIDEO_BINARY`]), which opens every backend ([`crate::open_frame_source`]).

use crate::{CameraError, FrameInput, FrameSource, FrameTrigger};
use keepsight_config::CameraBackend;
use keepsight_ipc::{
    FrameLoan, FramePublisher, Subscriber, WaitInput, Wake, monotonic_ns, try_run_wait_loop,
};
use keepsight_msgs::{FrameHeader, PlantState, PoseEstimate, topics};
use keepsight_runtime::{Failure, ServiceContext};
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// The camera binary with every backend (device, GStreamer and file besides synthetic).
pub const VIDEO_BINARY: &str = "keepsight-camera-video";

/// How long the file player waits for the pose of its previous frame before playing on.
const CONSUMER_WAIT: Duration = Duration::from_secs(2);

/// The publisher and the frame size.
struct Output<'a> {
    frames: &'a FramePublisher,
    width_px: u32,
    frame_bytes: usize,
}

impl Output<'_> {
    /// Loans a frame, has the source fill it and publishes it; returns the frame's seq, or
    /// `None` when the source had no frame (ended, or nothing to render from yet).
    fn publish_next(
        &self,
        source: &mut dyn FrameSource,
        input: FrameInput<'_>,
    ) -> Result<Option<u64>, Failure> {
        let loan = self.frames.loan_for_overwrite(self.frame_bytes)?;
        self.publish_in(loan, source, input)
    }

    /// Loans the buffer of frame `seq` and has the source prepare it ahead of the capture
    /// (a camera on a period does this right after publishing the frame before, while its
    /// working set is warm, so at the capture only the pose-dependent part is left).
    fn prepare(&self, source: &mut dyn FrameSource, seq: u64) -> Result<FrameLoan<'_>, Failure> {
        let mut loan = self.frames.loan_for_overwrite(self.frame_bytes)?;
        source
            .prepare(seq, loan.pixels_mut(), self.width_px)
            .map_err(Failure::failed)?;
        Ok(loan)
    }

    /// Has the source complete the frame in `loan` and publishes it; as
    /// [`Output::publish_next`].
    fn publish_in(
        &self,
        mut loan: FrameLoan<'_>,
        source: &mut dyn FrameSource,
        input: FrameInput<'_>,
    ) -> Result<Option<u64>, Failure> {
        let Some(header) = source
            .next_frame(input, loan.pixels_mut(), self.width_px)
            .map_err(Failure::failed)?
        else {
            return Ok(None);
        };
        *loan.header_mut() = FrameHeader {
            publish_time_ns: monotonic_ns(),
            ..header
        };
        loan.send()?;
        Ok(Some(header.seq))
    }
}

/// The camera service's loop over the source `open` returns for the config: the
/// publisher, the source's trigger and its inputs, until a stop signal or the source ends.
pub fn serve(
    ctx: &ServiceContext,
    open: fn(&keepsight_config::Config) -> Result<Box<dyn FrameSource>, CameraError>,
) -> Result<(), Failure> {
    // One OpenCV thread: the camera shares the cores with the rest of the pipeline.
    opencv::core::set_num_threads(1).map_err(Failure::failed)?;
    let cfg = &ctx.config;
    let (w, h) = (cfg.camera.width_px, cfg.camera.height_px);
    let frames = ctx
        .participant
        .frame_publisher(topics::CAMERA_FRAME, w as usize * h as usize)?;
    let out = Output {
        frames: &frames,
        width_px: w,
        frame_bytes: w as usize * h as usize,
    };
    let mut source = match open(cfg) {
        Ok(source) => source,
        // A stop signal while a live camera was opening: nothing was published yet.
        Err(CameraError::Stopped) => return Ok(()),
        Err(e) => return Err(Failure::bad_input(e)),
    };
    let period = Duration::from_nanos(cfg.camera.period_ns());
    let trigger = source.trigger(cfg.scenario.timing, period);
    // Sources that render from a simulated pose read it: the plant simulator's state, or the
    // motor emulator's true pose behind a motor driver (whose `plant/state` is odometry).
    let pose_topic = if cfg.emulated() {
        topics::SIM_TRUTH
    } else {
        topics::PLANT_STATE
    };
    // Woken by each state only when each state triggers a frame; on a camera period the
    // newest state is read at the frame, and the plant's 1 kHz states wake nobody.
    let states: Option<Subscriber<PlantState>> = match (cfg.camera.backend, trigger) {
        (CameraBackend::Synthetic, FrameTrigger::EachPlantState) => {
            Some(ctx.participant.subscriber(pose_topic)?)
        }
        (CameraBackend::Synthetic, _) => Some(ctx.participant.polled_subscriber(pose_topic)?),
        (CameraBackend::Device | CameraBackend::File | CameraBackend::Gstreamer, _) => None,
    };
    let poses: Option<Subscriber<PoseEstimate>> = match trigger {
        FrameTrigger::PoseOfPrevious => Some(ctx.participant.subscriber(topics::VISION_POSE)?),
        _ => None,
    };
    tracing::info!(?trigger, "source opened");
    ctx.mark_ready();
    let source = source.as_mut();
    let mut seq = 0u64;
    let mut latest: Option<PlantState> = None;
    match trigger {
        FrameTrigger::EachPlantState => {
            let states = states
                .as_ref()
                .ok_or_else(|| Failure::failed("no plant/state input"))?;
            try_run_wait_loop(&[WaitInput::new((), states)], None, |wake| {
                if wake == Wake::Data(()) {
                    let mut result = Ok(None);
                    states.drain(|s| {
                        if result.is_ok() {
                            let input = FrameInput {
                                seq: s.seq,
                                capture_time_ns: s.time_ns,
                                state: Some(s),
                            };
                            result = out.publish_next(source, input);
                        }
                    })?;
                    result?;
                }
                Ok::<_, Failure>(ControlFlow::Continue(()))
            })?;
        }
        FrameTrigger::Period(period) => {
            // Paced on a fine timer (absolute deadlines, so no drift): the wait set's
            // millisecond timeouts put up to a millisecond of jitter on every capture. A
            // recording plays at its own rate the same way.
            let mut next = Instant::now();
            // A rehearsal lead longer than the period (a recording's own rate) is no lead.
            let lead = cfg.camera.rehearsal_lead().filter(|lead| *lead < period);
            // The next frame's buffer, prepared while waiting for its capture.
            let mut prepared: Option<FrameLoan<'_>> = None;
            loop {
                if let Some(states) = &states {
                    states.drain(|s| latest = Some(*s))?;
                }
                if states.is_none() || latest.is_some() {
                    let loan = match prepared.take() {
                        Some(loan) => loan,
                        None => out.prepare(source, seq)?,
                    };
                    let input = FrameInput {
                        seq,
                        capture_time_ns: monotonic_ns(),
                        state: latest.as_ref(),
                    };
                    if out.publish_in(loan, source, input)?.is_none() {
                        break;
                    }
                    seq += 1;
                }
                // Between two captures, nobody else works at mid-period: the next frame's
                // buffer is prepared then (right after the publish it would hold the CPU the
                // estimator is woken on). With rehearsals the frame is announced `lead`
                // before its capture.
                let due = next_capture(next, period);
                if !sleep_until(due - period / 2) {
                    break;
                }
                if prepared.is_none() {
                    prepared = Some(out.prepare(source, seq)?);
                }
                if let Some(lead) = lead {
                    if !sleep_until(due - lead) {
                        break;
                    }
                    frames.announce()?;
                }
                if !sleep_until(due) || terminated(ctx) {
                    break;
                }
                next = due;
            }
        }
        FrameTrigger::Blocking => {
            while !terminated(ctx) {
                let input = FrameInput {
                    seq,
                    capture_time_ns: monotonic_ns(),
                    state: None,
                };
                if out.publish_next(source, input)?.is_none() {
                    break;
                }
                seq += 1;
            }
        }
        FrameTrigger::PoseOfPrevious => {
            let poses = poses
                .as_ref()
                .ok_or_else(|| Failure::failed("no vision/pose input"))?;
            while !terminated(ctx) {
                let input = FrameInput {
                    seq,
                    capture_time_ns: monotonic_ns(),
                    state: None,
                };
                let Some(frame) = out.publish_next(source, input)? else {
                    break;
                };
                seq += 1;
                wait_for_pose(poses, frame)?;
            }
        }
    }
    tracing::info!(frames = seq, "source ended or stopped");
    Ok(())
}

/// Longest single sleep of the paced loop: bounds how late a stop signal is noticed and
/// keeps the heartbeat going at low frame rates (as the wait loop's `MAX_BLOCK` does).
const MAX_SLEEP: Duration = Duration::from_millis(50);

/// The capture after the one at `last`: `last + period`, or now after a stall longer than a
/// period (SIGSTOP, a debugger), so that the schedule restarts instead of bursting the
/// missed frames.
fn next_capture(last: Instant, period: Duration) -> Instant {
    let now = Instant::now();
    let next = last + period;
    if next + period < now { now } else { next }
}

/// Sleeps until `deadline` in slices of at most [`MAX_SLEEP`], beating the heartbeat between
/// them; returns false as soon as a stop signal arrives (a sleep interrupted by another
/// signal resumes; std retries EINTR).
fn sleep_until(deadline: Instant) -> bool {
    loop {
        if keepsight_ipc::signals::stop_requested() {
            return false;
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return true;
        }
        std::thread::sleep(left.min(MAX_SLEEP));
        keepsight_ipc::heartbeat::beat();
    }
}

/// Whether SIGINT/SIGTERM arrived (checked between blocking reads).
fn terminated(_ctx: &ServiceContext) -> bool {
    keepsight_ipc::heartbeat::beat();
    keepsight_ipc::signals::stop_requested()
}

/// Blocks until the pose of `frame` (or a later one) arrives, or [`CONSUMER_WAIT`] passes.
fn wait_for_pose(poses: &Subscriber<PoseEstimate>, frame: u64) -> Result<(), Failure> {
    let wait = [WaitInput::with_deadline((), poses, CONSUMER_WAIT)];
    try_run_wait_loop(&wait, None, |wake| {
        let mut consumed = false;
        match wake {
            Wake::Data(()) => {
                poses.drain(|p| consumed |= p.frame_seq >= frame)?;
            }
            Wake::Deadline(()) => {
                tracing::warn!(
                    frame,
                    "no pose for the frame within {CONSUMER_WAIT:?}; playing on"
                );
                consumed = true;
            }
            Wake::PublisherDied(()) | Wake::Tick | Wake::Rehearse(()) => {}
        }
        Ok::<_, Failure>(if consumed {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        })
    })?;
    Ok(())
}
