//! `keepsight-controller`: the switched controller as a service. Subscribes `vision/pose`
//! (or `plant/state` with `controller.estimator = "ground-truth"`), publishes
//! `control/command` (its only publisher) and `control/status`.
//!
//! One command per pose, stamped with the pose's frame sequence and capture time. When no
//! pose arrives within `controller.pose_timeout_ms` (wall clock), or the newest pose is older
//! than that, the controller commands a stop and holds (mode `hold`, fault `pose-stale`)
//! until poses return.

use clap::Parser;
use keepsight_config::{EstimatorKind, Timing};
use keepsight_controller::{ControlOutput, Controller, Measurement};
use keepsight_ipc::{
    IpcError, Publisher, Subscriber, WaitInput, Wake, monotonic_ns, run_wait_loop,
};
use keepsight_msgs::{ControlStatus, PlantState, PoseEstimate, VelocityCommand, topics};
use keepsight_runtime::{ServiceArgs, ServiceContext, fail};
use std::ops::ControlFlow;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "keepsight-controller",
    version,
    about = "Switched visual controller (paper Sec. IV / V)"
)]
struct Cli {
    #[command(flatten)]
    service: ServiceArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let ctx = keepsight_runtime::start("controller", &cli.service);
    match run(&ctx) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail("controller", &e),
    }
}

/// The controller's ports and counters.
struct Outputs {
    commands: Publisher<VelocityCommand>,
    status: Publisher<ControlStatus>,
    seq: u64,
    poses: u64,
    last_frame_seq: u64,
}

impl Outputs {
    fn publish(&mut self, out: &ControlOutput, source: &PoseEstimate) -> Result<(), IpcError> {
        let now = monotonic_ns();
        self.commands
            .send(out.velocity_command(self.seq, source, now))?;
        self.seq += 1;
        self.status
            .send(out.status(now, self.poses, self.last_frame_seq))?;
        Ok(())
    }
}

fn run(ctx: &ServiceContext) -> Result<(), IpcError> {
    let cfg = &ctx.config;
    let mut controller = Controller::new(cfg);
    let intrinsics = cfg.camera.intrinsics();
    let landmark = cfg.landmark();
    let mut outputs = Outputs {
        commands: ctx
            .participant
            .publisher::<VelocityCommand>(topics::CONTROL_COMMAND)?,
        status: ctx
            .participant
            .publisher::<ControlStatus>(topics::CONTROL_STATUS)?,
        seq: 0,
        poses: 0,
        last_frame_seq: u64::MAX,
    };
    let realtime = cfg.scenario.timing == Timing::Realtime;
    let timeout = Duration::from_secs_f64(cfg.controller.pose_timeout_ms * 1e-3);
    // In lockstep a slow machine is not a stale camera: only a silent pipeline is.
    let deadline = if realtime {
        timeout
    } else {
        timeout.max(Duration::from_millis(500))
    };
    let mut error = None;
    let step = |outputs: &mut Outputs,
                controller: &mut Controller,
                pose: &PoseEstimate,
                m: Measurement| {
        outputs.poses += 1;
        outputs.last_frame_seq = pose.frame_seq;
        let age = Duration::from_nanos(monotonic_ns().saturating_sub(pose.capture_time_ns));
        let time_s = pose.capture_time_ns as f64 * 1e-9;
        let out = if realtime && age > timeout {
            controller.hold(time_s)
        } else {
            controller.update(&m, time_s)
        };
        outputs.publish(&out, pose)
    };
    let mut on_result = |r: Result<(), IpcError>| match r {
        Ok(()) => ControlFlow::Continue(()),
        Err(e) => {
            error = Some(e);
            ControlFlow::Break(())
        }
    };
    let mut last_source = PoseEstimate::default();
    match cfg.controller.estimator {
        EstimatorKind::Vision => {
            let poses: Subscriber<PoseEstimate> =
                ctx.participant.subscriber(topics::VISION_POSE)?;
            ctx.mark_ready();
            run_wait_loop(
                &[WaitInput::with_deadline(&poses, deadline)],
                None,
                |wake| match wake {
                    Wake::Data(_) => {
                        let mut r = Ok(());
                        let drained = poses.drain(|p| {
                            last_source = *p;
                            if r.is_ok() {
                                r = step(
                                    &mut outputs,
                                    &mut controller,
                                    p,
                                    Measurement::from_pose_estimate(p, &intrinsics),
                                );
                            }
                        });
                        on_result(drained.and(r))
                    }
                    Wake::Deadline(_) | Wake::PublisherDied(_) => {
                        // Not computed from a frame: source_frame_seq = u64::MAX.
                        let now = monotonic_ns();
                        let out = controller.hold(now as f64 * 1e-9);
                        let source = PoseEstimate {
                            frame_seq: u64::MAX,
                            capture_time_ns: now,
                            publish_time_ns: now,
                            ..last_source
                        };
                        on_result(outputs.publish(&out, &source))
                    }
                    Wake::Tick => ControlFlow::Continue(()),
                },
            )?;
        }
        EstimatorKind::GroundTruth => {
            let states: Subscriber<PlantState> = ctx.participant.subscriber(topics::PLANT_STATE)?;
            ctx.mark_ready();
            let period = Duration::from_nanos(cfg.camera.period_ns());
            // Lockstep: one command per published state. Realtime: one per camera period.
            let (inputs, tick) = if realtime {
                (vec![], Some(period))
            } else {
                (vec![WaitInput::with_deadline(&states, deadline)], None)
            };
            let mut on_state = |s: &PlantState| {
                let source = PoseEstimate {
                    frame_seq: s.seq,
                    capture_time_ns: s.time_ns,
                    publish_time_ns: monotonic_ns(),
                    valid: true,
                    pose: s.pose,
                    truth: s.pose,
                    truth_valid: true,
                    ..PoseEstimate::default()
                };
                let m = Measurement::from_true_pose(&s.pose, &intrinsics, &landmark);
                step(&mut outputs, &mut controller, &source, m)
            };
            run_wait_loop(&inputs, tick, |wake| match wake {
                Wake::Data(_) => {
                    let mut r = Ok(());
                    let drained = states.drain(|s| {
                        if r.is_ok() {
                            r = on_state(s);
                        }
                    });
                    on_result(drained.and(r))
                }
                Wake::Tick => match states.latest() {
                    Ok(Some(s)) => on_result(on_state(&s)),
                    Ok(None) => ControlFlow::Continue(()),
                    Err(e) => on_result(Err(e)),
                },
                Wake::Deadline(_) | Wake::PublisherDied(_) => ControlFlow::Continue(()),
            })?;
        }
    }
    error.map_or(Ok(()), Err)
}
