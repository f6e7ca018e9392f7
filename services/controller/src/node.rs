//! The controller as a node of the closed loop: pose in, command and status out. The
//! controller service (`main.rs`) and the in-process engine (`keepsight-engine`) both call
//! [`ControllerNode::step`]; only the transport (and the wall-clock staleness check of
//! realtime runs) is theirs.

use crate::{Controller, Measurement};
use keepsight_config::Config;
use keepsight_geometry::CameraIntrinsics;
use keepsight_msgs::{ControlStatus, PoseEstimate, VelocityCommand};

/// One step's output: the `control/command` and `control/status` samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlStep {
    /// The command (carrying the pose's frame and capture time; publish time 0 until
    /// [`ControlStep::stamped`]).
    pub command: VelocityCommand,
    /// The controller status after the step (time 0 until stamped).
    pub status: ControlStatus,
}

impl ControlStep {
    /// The step with the command's publish time and the status time set to `now_ns`.
    pub fn stamped(mut self, now_ns: u64) -> Self {
        self.command.publish_time_ns = now_ns;
        self.status.time_ns = now_ns;
        self
    }
}

/// The [`Controller`] with its message bookkeeping: command sequence, poses processed, the
/// last frame seen.
#[derive(Debug, Clone)]
pub struct ControllerNode {
    controller: Controller,
    intrinsics: CameraIntrinsics,
    seq: u64,
    poses: u64,
    last_frame_seq: u64,
    last_source: PoseEstimate,
}

impl ControllerNode {
    /// The node for `config` (validated).
    pub fn new(config: &Config) -> Self {
        ControllerNode {
            controller: Controller::new(config),
            intrinsics: config.camera.intrinsics(),
            seq: 0,
            poses: 0,
            last_frame_seq: u64::MAX,
            last_source: PoseEstimate::default(),
        }
    }

    /// The controller node's step: one command for one pose, at the pose's capture time.
    /// `stale` (a realtime pose older than `controller.pose_timeout_ms`) makes the
    /// controller hold instead. The wiring stamps the result with [`ControlStep::stamped`].
    pub fn step(&mut self, pose: &PoseEstimate, stale: bool) -> ControlStep {
        self.poses += 1;
        self.last_frame_seq = pose.frame_seq;
        self.last_source = *pose;
        let time_s = pose.capture_time_ns as f64 * 1e-9;
        let out = if stale {
            self.controller.hold(time_s)
        } else {
            let m = Measurement::from_pose_estimate(pose, &self.intrinsics);
            self.controller.update(&m, time_s)
        };
        self.publishable(&out, pose)
    }

    /// No pose in time (noticed at `now_ns`): a stop, not computed from a frame
    /// (`source_frame_seq = u64::MAX`).
    pub fn on_silence(&mut self, now_ns: u64) -> ControlStep {
        let out = self.controller.hold(now_ns as f64 * 1e-9);
        let source = PoseEstimate {
            frame_seq: u64::MAX,
            capture_time_ns: now_ns,
            publish_time_ns: now_ns,
            ..self.last_source
        };
        self.publishable(&out, &source)
    }

    /// Runs [`ControllerNode::step`] on a copy of the node with the last pose and throws
    /// the result away: the step's code runs warm when the next pose comes (a rehearsal,
    /// `camera.rehearsal_lead_ms`). The node itself is unchanged.
    pub fn rehearse(&self) -> ControlStep {
        let mut copy = self.clone();
        copy.step(&self.last_source, false)
    }

    /// The controller itself.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    fn publishable(&mut self, out: &crate::ControlOutput, source: &PoseEstimate) -> ControlStep {
        let command = out.velocity_command(self.seq, source, 0);
        self.seq += 1;
        ControlStep {
            command,
            status: out.status(0, self.poses, self.last_frame_seq),
        }
    }
}
