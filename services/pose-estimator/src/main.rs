//! `keepsight-pose-estimator`: LED detection and pose estimation as a service. Subscribes
//! `camera/frame` (latest frame only) and `control/command` (drives the optional EKF),
//! publishes one `vision/pose` per frame, valid or with the reason it is not.

use clap::Parser;
use keepsight_ipc::{
    IpcError, Publisher, Subscriber, WaitInput, Wake, monotonic_ns, run_wait_loop,
};
use keepsight_msgs::{PoseEstimate, VelocityCommand, topics};
use keepsight_pose_estimator::PoseEstimator;
use keepsight_runtime::{ServiceArgs, ServiceContext, fail};
use std::ops::ControlFlow;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "keepsight-pose-estimator",
    version,
    about = "LED detection + homography pose estimation"
)]
struct Cli {
    #[command(flatten)]
    service: ServiceArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let ctx = keepsight_runtime::start("pose-estimator", &cli.service);
    let estimator = match PoseEstimator::new(&ctx.config) {
        Ok(e) => e,
        Err(e) => {
            // A missing or mismatched goal-features file is bad input.
            eprintln!("keepsight-pose-estimator: {e}");
            return ExitCode::from(keepsight_runtime::EXIT_BAD_INPUT);
        }
    };
    match run(&ctx, estimator) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail("pose-estimator", &e),
    }
}

fn run(ctx: &ServiceContext, mut estimator: PoseEstimator) -> Result<(), IpcError> {
    let frames = ctx.participant.frame_subscriber(topics::CAMERA_FRAME)?;
    let commands: Subscriber<VelocityCommand> =
        ctx.participant.subscriber(topics::CONTROL_COMMAND)?;
    let poses: Publisher<PoseEstimate> = ctx.participant.publisher(topics::VISION_POSE)?;
    ctx.mark_ready();
    let mut error = None;
    let inputs = [WaitInput::new(&frames), WaitInput::new(&commands)];
    run_wait_loop(&inputs, None, |wake| {
        let result = match wake {
            Wake::Data(0) => match frames.latest() {
                Ok(Some(frame)) => {
                    let mut pose = estimator.estimate(frame.pixels(), frame.header());
                    drop(frame);
                    pose.publish_time_ns = monotonic_ns();
                    poses.send(pose).map(|_| ())
                }
                Ok(None) => Ok(()),
                Err(e) => Err(e),
            },
            Wake::Data(_) => commands
                .drain(|c| estimator.on_command(c.v_mps, c.omega_radps, c.source_capture_time_ns))
                .map(|_| ()),
            Wake::Deadline(_) | Wake::PublisherDied(_) | Wake::Tick => Ok(()),
        };
        match result {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                error = Some(e);
                ControlFlow::Break(())
            }
        }
    })?;
    error.map_or(Ok(()), Err)
}
