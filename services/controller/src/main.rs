//! `keepsight-controller`: the switched controller as a service. Subscribes `vision/pose`
//! (from the pose estimator, or ground-truth poses from it with `controller.estimator =
//! "ground-truth"`), publishes `control/command` (its only publisher) and `control/status`.
//!
//! One command per pose, stamped with the pose's frame sequence and capture time (the
//! library's [`ControllerNode::step`]). When no pose arrives within
//! `controller.pose_timeout_ms` (wall clock), or the newest pose is older than that, the
//! controller commands a stop and holds (mode `hold`, fault `pose-stale`) until poses return.

use keepsight_config::Timing;
use keepsight_controller::{ControlStep, ControllerNode};
use keepsight_ipc::{
    IpcError, Publisher, Subscriber, WaitInput, Wake, monotonic_ns, try_run_wait_loop,
};
use keepsight_msgs::{ControlStatus, PoseEstimate, VelocityCommand, topics};
use keepsight_runtime::{Failure, ServiceContext};
use std::ops::ControlFlow;
use std::process::ExitCode;
use std::time::Duration;

fn main() -> ExitCode {
    keepsight_runtime::service_main(
        "keepsight-controller",
        "controller",
        "Switched visual controller (paper Sec. IV / V)",
        run,
    )
}

/// Publishes one step's command and status.
fn publish(
    commands: &Publisher<VelocityCommand>,
    status: &Publisher<ControlStatus>,
    step: ControlStep,
) -> Result<(), IpcError> {
    let step = step.stamped(monotonic_ns());
    commands.send(step.command)?;
    status.send(step.status)?;
    Ok(())
}

fn run(ctx: &ServiceContext) -> Result<(), Failure> {
    let cfg = &ctx.config;
    let realtime = cfg.scenario.timing == Timing::Realtime;
    // A pose's capture time is on its host's clock: when the estimator runs on another host
    // (a split pipeline), only the arrival deadline below can tell a stale camera.
    let same_clock = cfg.supervisor.runs("pose-estimator");
    let pose_timeout = keepsight_config::duration_from_ms(cfg.controller.pose_timeout_ms);
    let mut node = ControllerNode::new(cfg);
    let commands: Publisher<VelocityCommand> =
        ctx.participant.publisher(topics::CONTROL_COMMAND)?;
    let status: Publisher<ControlStatus> = ctx.participant.publisher(topics::CONTROL_STATUS)?;
    let poses: Subscriber<PoseEstimate> = ctx.participant.subscriber(topics::VISION_POSE)?;
    ctx.mark_ready();
    // Realtime: a pose older than the timeout means a stale camera, so hold. Lockstep has no
    // wall-clock staleness (a slow machine is not a stale camera, and holding on the wall
    // clock would make runs differ); if the pipeline dies the plant advances without
    // commands and its watchdog stops the robot in scenario time.
    let input = match realtime {
        true => WaitInput::with_deadline((), &poses, pose_timeout),
        false => WaitInput::new((), &poses),
    };
    try_run_wait_loop(&[input], None, |wake| {
        match wake {
            Wake::Data(()) => {
                let mut result = Ok(());
                poses.drain(|p| {
                    if result.is_ok() {
                        let age = monotonic_ns().saturating_sub(p.capture_time_ns);
                        let stale =
                            realtime && same_clock && Duration::from_nanos(age) > pose_timeout;
                        let step = node.step(p, stale);
                        result = publish(&commands, &status, step);
                    }
                })?;
                result?;
            }
            Wake::Deadline(()) | Wake::PublisherDied(()) => {
                publish(&commands, &status, node.on_silence(monotonic_ns()))?
            }
            // A pose is due soon (`camera.rehearsal_lead_ms`): run the step and the sends'
            // loans without effects, so that they run warm when it comes.
            Wake::Rehearse(()) => {
                std::hint::black_box(node.rehearse());
                commands.rehearse_loan()?;
                status.rehearse_loan()?;
            }
            Wake::Tick => {}
        }
        Ok::<_, IpcError>(ControlFlow::Continue(()))
    })?;
    Ok(())
}
