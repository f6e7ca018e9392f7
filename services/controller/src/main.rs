//! `keepsight-controller`: the switched controller as a service. Subscribes `vision/pose`
//! (or `plant/state` with `controller.estimator = "ground-truth"`), publishes
//! `control/command` (its only publisher) and `control/status`.
//!
//! One command per pose, stamped with the pose's frame sequence and capture time. When no
//! pose arrives within `controller.pose_timeout_ms` (wall clock), or the newest pose is older
//! than that, the controller commands a stop and holds (mode `hold`, fault `pose-stale`)
//! until poses return.

use keepsight_config::{EstimatorKind, Timing};
use keepsight_controller::{ControlOutput, Controller, Measurement};
use keepsight_geometry::{CameraIntrinsics, Landmark};
use keepsight_ipc::{
    IpcError, Publisher, Subscriber, WaitInput, Wake, monotonic_ns, try_run_wait_loop,
};
use keepsight_msgs::{ControlStatus, PlantState, PoseEstimate, VelocityCommand, topics};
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

/// The controller, its ports and counters.
struct Loop {
    controller: Controller,
    commands: Publisher<VelocityCommand>,
    status: Publisher<ControlStatus>,
    intrinsics: CameraIntrinsics,
    landmark: Landmark,
    realtime: bool,
    pose_timeout: Duration,
    seq: u64,
    poses: u64,
    last_frame_seq: u64,
    last_source: PoseEstimate,
}

impl Loop {
    fn publish(&mut self, out: &ControlOutput, source: &PoseEstimate) -> Result<(), IpcError> {
        let now = monotonic_ns();
        self.commands
            .send(out.velocity_command(self.seq, source, now))?;
        self.seq += 1;
        self.status
            .send(out.status(now, self.poses, self.last_frame_seq))?;
        Ok(())
    }

    /// One command for one pose (a stale pose in realtime makes the controller hold).
    fn on_pose(&mut self, pose: &PoseEstimate, m: Measurement) -> Result<(), IpcError> {
        self.poses += 1;
        self.last_frame_seq = pose.frame_seq;
        self.last_source = *pose;
        let age = Duration::from_nanos(monotonic_ns().saturating_sub(pose.capture_time_ns));
        let time_s = pose.capture_time_ns as f64 * 1e-9;
        let out = if self.realtime && age > self.pose_timeout {
            self.controller.hold(time_s)
        } else {
            self.controller.update(&m, time_s)
        };
        self.publish(&out, pose)
    }

    /// No pose in time: command a stop. Not computed from a frame (source_frame_seq = MAX).
    fn on_silence(&mut self) -> Result<(), IpcError> {
        let now = monotonic_ns();
        let out = self.controller.hold(now as f64 * 1e-9);
        let source = PoseEstimate {
            frame_seq: u64::MAX,
            capture_time_ns: now,
            publish_time_ns: now,
            ..self.last_source
        };
        self.publish(&out, &source)
    }

    /// The ground-truth "pose" of a plant state (simulation only).
    fn on_state(&mut self, s: &PlantState) -> Result<(), IpcError> {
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
        let m = Measurement::from_true_pose(&s.pose, &self.intrinsics, &self.landmark);
        self.on_pose(&source, m)
    }
}

fn run(ctx: &ServiceContext) -> Result<(), Failure> {
    let cfg = &ctx.config;
    let realtime = cfg.scenario.timing == Timing::Realtime;
    let pose_timeout = keepsight_config::duration_from_ms(cfg.controller.pose_timeout_ms);
    // Realtime: a pose older than the timeout means a stale camera, so hold. Lockstep has no
    // wall-clock staleness (a slow machine is not a stale camera, and holding on the wall
    // clock would make runs differ); if the pipeline dies the plant advances without
    // commands and its watchdog stops the robot in scenario time.
    let input = |sub| match realtime {
        true => WaitInput::with_deadline(sub, pose_timeout),
        false => WaitInput::new(sub),
    };
    let mut state = Loop {
        controller: Controller::new(cfg),
        commands: ctx.participant.publisher(topics::CONTROL_COMMAND)?,
        status: ctx.participant.publisher(topics::CONTROL_STATUS)?,
        intrinsics: cfg.camera.intrinsics(),
        landmark: cfg.landmark(),
        realtime,
        pose_timeout,
        seq: 0,
        poses: 0,
        last_frame_seq: u64::MAX,
        last_source: PoseEstimate::default(),
    };
    match cfg.controller.estimator {
        EstimatorKind::Vision => {
            let poses: Subscriber<PoseEstimate> =
                ctx.participant.subscriber(topics::VISION_POSE)?;
            ctx.mark_ready();
            try_run_wait_loop(&[input(&poses)], None, |wake| {
                match wake {
                    Wake::Data(_) => {
                        let mut result = Ok(());
                        poses.drain(|p| {
                            if result.is_ok() {
                                let m = Measurement::from_pose_estimate(p, &state.intrinsics);
                                result = state.on_pose(p, m);
                            }
                        })?;
                        result?;
                    }
                    Wake::Deadline(_) | Wake::PublisherDied(_) => state.on_silence()?,
                    Wake::Tick => {}
                }
                Ok::<_, IpcError>(ControlFlow::Continue(()))
            })?;
        }
        EstimatorKind::GroundTruth => {
            let states: Subscriber<PlantState> = ctx.participant.subscriber(topics::PLANT_STATE)?;
            ctx.mark_ready();
            // Lockstep: one command per published state. Realtime: one per camera period.
            let period = Duration::from_nanos(cfg.camera.period_ns());
            let (inputs, tick) = if realtime {
                (vec![], Some(period))
            } else {
                (vec![input(&states)], None)
            };
            try_run_wait_loop(&inputs, tick, |wake| {
                match wake {
                    Wake::Data(_) => {
                        let mut result = Ok(());
                        states.drain(|s| {
                            if result.is_ok() {
                                result = state.on_state(s);
                            }
                        })?;
                        result?;
                    }
                    Wake::Tick => {
                        if let Some(s) = states.latest()? {
                            state.on_state(&s)?;
                        }
                    }
                    Wake::Deadline(_) | Wake::PublisherDied(_) => {}
                }
                Ok::<_, IpcError>(ControlFlow::Continue(()))
            })?;
        }
    }
    Ok(())
}
