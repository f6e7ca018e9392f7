//! `keepsight-pose-estimator`: LED detection and pose estimation as a service. Subscribes
//! `camera/frame` (latest frame only) and `control/command` (drives the optional EKF),
//! publishes one `vision/pose` per frame, valid or with the reason it is not.

use keepsight_ipc::{Publisher, Subscriber, WaitInput, Wake, monotonic_ns, try_run_wait_loop};
use keepsight_msgs::{PoseEstimate, VelocityCommand, topics};
use keepsight_pose_estimator::PoseEstimator;
use keepsight_runtime::{Failure, ServiceContext};
use std::ops::ControlFlow;
use std::process::ExitCode;

fn main() -> ExitCode {
    keepsight_runtime::service_main(
        "keepsight-pose-estimator",
        "pose-estimator",
        "LED detection + homography pose estimation",
        run,
    )
}

fn run(ctx: &ServiceContext) -> Result<(), Failure> {
    // One OpenCV thread: no oversubscription next to the other services, and the same
    // floating-point summation order on every run (lockstep determinism).
    opencv::core::set_num_threads(1).map_err(Failure::failed)?;
    // A missing or mismatched goal-features file is bad input.
    let mut estimator = PoseEstimator::new(&ctx.config).map_err(Failure::bad_input)?;
    let frames = ctx.participant.frame_subscriber(topics::CAMERA_FRAME)?;
    let commands: Subscriber<VelocityCommand> =
        ctx.participant.subscriber(topics::CONTROL_COMMAND)?;
    let poses: Publisher<PoseEstimate> = ctx.participant.publisher(topics::VISION_POSE)?;
    let warm_up_start = std::time::Instant::now();
    let warm_up_valid = estimator.warm_up();
    tracing::debug!(
        elapsed_us = warm_up_start.elapsed().as_micros() as u64,
        warm_up_valid,
        "warmed up on the goal view"
    );
    ctx.mark_ready();
    // When a command takes effect: at its frame's capture in lockstep (the plant applies it
    // there), on arrival in realtime.
    let lockstep = ctx.config.scenario.timing == keepsight_config::Timing::Lockstep;
    let apply_commands = |estimator: &mut PoseEstimator| {
        commands.drain(|c| {
            let at = if lockstep {
                c.source_capture_time_ns
            } else {
                c.publish_time_ns
            };
            estimator.on_command(c.v_mps, c.omega_radps, at);
        })
    };
    let inputs = [WaitInput::new(&frames), WaitInput::new(&commands)];
    try_run_wait_loop(&inputs, None, |wake| {
        match wake {
            Wake::Data(0) => {
                // Every command published before this frame is already queued: feed them to
                // the filter first, so the estimate never depends on wake-up order.
                apply_commands(&mut estimator)?;
                if let Some(frame) = frames.latest()? {
                    let mut pose = estimator.estimate(frame.pixels(), frame.header());
                    drop(frame);
                    pose.publish_time_ns = monotonic_ns();
                    poses.send(pose)?;
                }
            }
            Wake::Data(_) => {
                apply_commands(&mut estimator)?;
            }
            Wake::Deadline(_) | Wake::PublisherDied(_) | Wake::Tick => {}
        }
        Ok::<_, Failure>(ControlFlow::Continue(()))
    })?;
    Ok(())
}
