//! `keepsight-pose-estimator`: the pose source as a service. Publishes one `vision/pose` per
//! input, valid or with the reason it is not, and subscribes `control/command` (drives the
//! optional EKF).
//!
//! - `controller.estimator = "vision"`: LED detection and pose estimation on `camera/frame`
//!   (latest frame only).
//! - `controller.estimator = "ground-truth"` (simulation only): the true pose of each
//!   `plant/state` (lockstep: one pose per state; realtime: one per camera period, from the
//!   newest state), so the controller has one input topology in both modes.

use keepsight_config::Timing;
use keepsight_ipc::{Publisher, Subscriber, WaitInput, Wake, monotonic_ns, try_run_wait_loop};
use keepsight_msgs::{PlantState, PoseEstimate, VelocityCommand, topics};
use keepsight_pose_estimator::{PoseInput, PoseInputTopic, PoseSource, pose_source_for};
use keepsight_runtime::{Failure, ServiceContext};
use std::ops::ControlFlow;
use std::process::ExitCode;
use std::time::Duration;

fn main() -> ExitCode {
    keepsight_runtime::service_main(
        "keepsight-pose-estimator",
        "pose-estimator",
        "LED detection + homography pose estimation (or ground-truth poses)",
        run,
    )
}

fn run(ctx: &ServiceContext) -> Result<(), Failure> {
    // One OpenCV thread: no oversubscription next to the other services, and the same
    // floating-point summation order on every run (lockstep determinism).
    opencv::core::set_num_threads(1).map_err(Failure::failed)?;
    // A missing or mismatched goal-features file is bad input.
    let mut source = pose_source_for(&ctx.config).map_err(Failure::bad_input)?;
    // Commands are drained at each input (they carry their own times), so they need no
    // listener: one less wake-up of this process, and one less notification for the
    // controller to send, per frame.
    let commands: Subscriber<VelocityCommand> =
        ctx.participant.polled_subscriber(topics::CONTROL_COMMAND)?;
    let poses: Publisher<PoseEstimate> = ctx.participant.publisher(topics::VISION_POSE)?;
    match source.input() {
        PoseInputTopic::CameraFrame => from_frames(ctx, source.as_mut(), &commands, &poses),
        PoseInputTopic::PlantState => from_states(ctx, source.as_mut(), &commands, &poses),
    }
}

/// The inputs of a pose source that estimates from frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FrameInput {
    /// `camera/frame`.
    Frames,
}

/// The inputs of the ground-truth pose source.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StateInput {
    /// `plant/state`.
    States,
}

/// Feeds every queued command to the source (its filter).
fn apply_commands(
    source: &mut dyn PoseSource,
    commands: &Subscriber<VelocityCommand>,
    timing: Timing,
) -> Result<(), Failure> {
    commands.drain(|c| source.on_command(c, timing))?;
    Ok(())
}

/// Stamps and publishes one pose.
fn publish(poses: &Publisher<PoseEstimate>, mut pose: PoseEstimate) -> Result<(), Failure> {
    pose.publish_time_ns = monotonic_ns();
    poses.send(pose)?;
    Ok(())
}

fn from_frames(
    ctx: &ServiceContext,
    source: &mut dyn PoseSource,
    commands: &Subscriber<VelocityCommand>,
    poses: &Publisher<PoseEstimate>,
) -> Result<(), Failure> {
    let timing = ctx.config.scenario.timing;
    let frames = ctx.participant.frame_subscriber(topics::CAMERA_FRAME)?;
    let warm_up_start = std::time::Instant::now();
    let warm_up_valid = source.warm_up();
    tracing::debug!(
        elapsed_us = warm_up_start.elapsed().as_micros() as u64,
        warm_up_valid,
        "warmed up on the goal view"
    );
    // Only a realtime camera on a period announces frames (`camera.rehearsal_lead_ms`).
    let rehearsals = timing == Timing::Realtime && ctx.config.camera.rehearsal_lead().is_some();
    ctx.mark_ready();
    let inputs = [WaitInput::new(FrameInput::Frames, &frames)];
    try_run_wait_loop(&inputs, None, |wake| {
        match wake {
            Wake::Data(FrameInput::Frames) => {
                // Every command published before this frame is already queued: feed them to
                // the filter first, so the estimate never depends on wake-up order.
                apply_commands(source, commands, timing)?;
                if let Some(frame) = frames.latest()? {
                    let input = || PoseInput::Frame {
                        pixels: frame.pixels(),
                        header: frame.header(),
                    };
                    let pose = source.estimate(input());
                    publish(poses, pose)?;
                    // After the publish: the copy is off the frame's path.
                    if rehearsals {
                        source.keep_for_rehearsal(input());
                    }
                }
            }
            // The camera announced its next frame (`camera.rehearsal_lead_ms`): run this
            // process's part of it without effects, and announce the pose to the controller.
            Wake::Rehearse(FrameInput::Frames) => {
                apply_commands(source, commands, timing)?;
                source.rehearse();
                poses.rehearse_loan()?;
                poses.announce()?;
            }
            Wake::Deadline(_) | Wake::PublisherDied(_) | Wake::Tick => {}
        }
        Ok::<_, Failure>(ControlFlow::Continue(()))
    })?;
    Ok(())
}

fn from_states(
    ctx: &ServiceContext,
    source: &mut dyn PoseSource,
    commands: &Subscriber<VelocityCommand>,
    poses: &Publisher<PoseEstimate>,
) -> Result<(), Failure> {
    let timing = ctx.config.scenario.timing;
    source.warm_up();
    match timing {
        // One pose per state: frame k is state k, captured at its plant time.
        Timing::Lockstep => {
            let states: Subscriber<PlantState> = ctx.participant.subscriber(topics::PLANT_STATE)?;
            ctx.mark_ready();
            let inputs = [WaitInput::new(StateInput::States, &states)];
            try_run_wait_loop(&inputs, None, |wake| {
                apply_commands(source, commands, timing)?;
                if wake == Wake::Data(StateInput::States) {
                    let mut result = Ok(());
                    states.drain(|s| {
                        if result.is_ok() {
                            let pose = source.estimate(PoseInput::State {
                                state: s,
                                frame_seq: s.seq,
                                capture_time_ns: s.time_ns,
                            });
                            result = publish(poses, pose);
                        }
                    })?;
                    result?;
                }
                Ok::<_, Failure>(ControlFlow::Continue(()))
            })?;
        }
        // One pose per camera period from the newest state, frames counted like the
        // realtime camera's.
        Timing::Realtime => {
            // Read at the camera's rate, never woken by the plant's 1 kHz states.
            let states: Subscriber<PlantState> =
                ctx.participant.polled_subscriber(topics::PLANT_STATE)?;
            ctx.mark_ready();
            let period = Duration::from_nanos(ctx.config.camera.period_ns());
            let mut frame_seq = 0u64;
            try_run_wait_loop::<StateInput, _>(&[], Some(period), |_| {
                apply_commands(source, commands, timing)?;
                if let Some(s) = states.latest()? {
                    let pose = source.estimate(PoseInput::State {
                        state: &s,
                        frame_seq,
                        capture_time_ns: s.time_ns,
                    });
                    publish(poses, pose)?;
                    frame_seq += 1;
                }
                Ok::<_, Failure>(ControlFlow::Continue(()))
            })?;
        }
    }
    Ok(())
}
