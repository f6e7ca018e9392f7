//! What the supervisor records from the topics: plant states (one per frame), commands,
//! poses and controller status, plus latency. Rows are assembled at the end, so the mode of
//! each row comes from the command the plant was actually applying (deterministic in
//! lockstep regardless of the order messages arrived in).

use crate::run::latency::{FrameLatency, PipelineLatency};
use crate::trajectory::TrajectoryRow;
use keepsight_config::{Config, Timing};
use keepsight_geometry::{LedProjection, Polar, wrap_angle};
use keepsight_msgs::{
    ControlMode, ControlStatus, Direction, PlantState, PoseEstimate, VelocityCommand,
};
use std::collections::HashMap;

/// Everything recorded during a run.
#[derive(Debug, Default)]
pub struct Recorder {
    realtime: bool,
    period_ns: u64,
    states: Vec<PlantState>,
    commands: HashMap<u64, VelocityCommand>,
    poses: HashMap<u64, PoseEstimate>,
    /// Newest controller status.
    pub status: Option<ControlStatus>,
    /// Newest plant state (also between recorded rows).
    pub latest_state: Option<PlantState>,
    first_time_ns: Option<u64>,
    /// Latency histograms.
    pub latency: PipelineLatency,
    last_applied_seq: Option<u64>,
    /// Poses received.
    pub poses_received: u64,
    /// Commands received.
    pub commands_received: u64,
    /// Sequence gaps seen by the recorder, per topic (lost or skipped messages).
    pub gaps: Gaps,
    /// Missed `supervisor.topic_deadline_ms` deadlines of plant/state, control/command,
    /// vision/pose and control/status.
    pub deadline_misses: [u64; 4],
    last_state_seq: Option<u64>,
    last_command_seq: Option<u64>,
    last_pose_frame: Option<u64>,
}

/// Messages missing from a topic's sequence numbers, as the recorder saw them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Gaps {
    /// Plant states missing (lockstep: every state has the next seq; realtime states are
    /// per plant step and may skip steps by design, so this counts only in lockstep).
    pub plant_states: u64,
    /// Commands missing (command seq increases by 1 per command of one controller process).
    pub commands: u64,
    /// Frames without a pose: frames the estimator skipped (latest-frame-only) or poses the
    /// recorder lost.
    pub pose_frames: u64,
}

/// Adds the gap between `last` and `seq` to `count` and remembers `seq` (a restart that
/// resets the sequence is not a gap).
fn track_gap(last: &mut Option<u64>, seq: u64, count: &mut u64) {
    if let Some(prev) = *last
        && seq > prev + 1
    {
        *count += seq - prev - 1;
    }
    *last = Some(seq);
}

impl Recorder {
    /// A recorder for `config`'s timing mode and frame rate.
    pub fn new(config: &Config) -> Self {
        Recorder {
            realtime: config.scenario.timing == Timing::Realtime,
            period_ns: config.camera.period_ns(),
            ..Recorder::default()
        }
    }

    /// Scenario time of the newest plant state, seconds.
    pub fn scenario_time_s(&self) -> f64 {
        match (self.first_time_ns, self.latest_state) {
            (Some(t0), Some(s)) => s.time_ns.saturating_sub(t0) as f64 * 1e-9,
            _ => 0.0,
        }
    }

    /// Converts a plant timestamp to scenario seconds.
    pub fn scenario_s_of(&self, time_ns: u64) -> f64 {
        time_ns.saturating_sub(self.first_time_ns.unwrap_or(time_ns)) as f64 * 1e-9
    }

    /// Records a plant state: every state in lockstep (one per frame), one per camera period
    /// in realtime (the plant publishes every step there).
    pub fn on_state(&mut self, s: &PlantState) {
        let t0 = *self.first_time_ns.get_or_insert(s.time_ns);
        self.latest_state = Some(*s);
        if !self.realtime {
            track_gap(&mut self.last_state_seq, s.seq, &mut self.gaps.plant_states);
        }
        if self.realtime
            && s.applied_command_seq != u64::MAX
            && self.last_applied_seq != Some(s.applied_command_seq)
        {
            self.latency
                .command_to_applied
                .record_between(s.applied_command_publish_time_ns, s.applied_time_ns);
            self.last_applied_seq = Some(s.applied_command_seq);
        }
        let keep = match self.states.last() {
            None => true,
            Some(_) if !self.realtime => true,
            Some(last) => {
                let frame = |t: u64| (t - t0) / self.period_ns.max(1);
                frame(s.time_ns) > frame(last.time_ns)
            }
        };
        if keep {
            self.states.push(*s);
        }
    }

    /// Records a command.
    pub fn on_command(&mut self, c: &VelocityCommand) {
        self.commands_received += 1;
        self.commands.insert(c.seq, *c);
        track_gap(&mut self.last_command_seq, c.seq, &mut self.gaps.commands);
        if c.source_frame_seq == u64::MAX {
            return; // a hold without a fresh pose: not a pipeline latency
        }
        self.latency
            .pose_to_command
            .record_between(c.source_pose_time_ns, c.publish_time_ns);
        if self.realtime {
            self.latency
                .capture_to_command
                .record_between(c.source_capture_time_ns, c.publish_time_ns);
        }
    }

    /// Records a pose.
    pub fn on_pose(&mut self, p: &PoseEstimate) {
        self.poses_received += 1;
        track_gap(
            &mut self.last_pose_frame,
            p.frame_seq,
            &mut self.gaps.pose_frames,
        );
        if self.realtime {
            self.latency
                .capture_to_pose
                .record_between(p.capture_time_ns, p.publish_time_ns);
        }
        self.poses.insert(p.frame_seq, *p);
    }

    /// Records a controller status.
    pub fn on_status(&mut self, s: &ControlStatus) {
        self.status = Some(*s);
    }

    /// Per-frame latency of every command computed from a fresh pose, in frame order
    /// (realtime runs only: lockstep capture stamps are not on the wall clock's timeline).
    pub fn frame_latencies(&self) -> Vec<FrameLatency> {
        if !self.realtime {
            return Vec::new();
        }
        let t0 = self.first_time_ns.unwrap_or(0);
        let ms = |from: u64, to: u64| to.saturating_sub(from) as f64 * 1e-6;
        let mut rows: Vec<FrameLatency> = self
            .commands
            .values()
            .filter(|c| c.source_frame_seq != u64::MAX)
            .filter_map(|c| {
                let p = self.poses.get(&c.source_frame_seq)?;
                Some(FrameLatency {
                    frame_seq: c.source_frame_seq,
                    capture_s: p.capture_time_ns.saturating_sub(t0) as f64 * 1e-9,
                    capture_to_pose_ms: ms(p.capture_time_ns, p.publish_time_ns),
                    pose_to_command_ms: ms(c.source_pose_time_ns, c.publish_time_ns),
                    capture_to_command_ms: ms(c.source_capture_time_ns, c.publish_time_ns),
                    pose_valid: p.valid,
                })
            })
            .collect();
        rows.sort_by(|a, b| a.capture_s.total_cmp(&b.capture_s));
        rows
    }

    /// Recorded plant states, in order.
    pub fn states(&self) -> &[PlantState] {
        &self.states
    }

    /// The trajectory rows: true pose per recorded state, the mode and command the plant was
    /// applying, and the measurement (pose estimate) that command was computed from.
    pub fn rows(&self, config: &Config) -> Vec<TrajectoryRow> {
        let intrinsics = config.camera.intrinsics();
        let landmark = config.landmark();
        let goal = config.scenario.goal.to_pose();
        let goal_polar = Polar::of(&goal);
        let t0 = self.first_time_ns.unwrap_or(0);
        self.states
            .iter()
            .map(|s| {
                let polar = Polar::of(&s.pose);
                let cmd = self.commands.get(&s.applied_command_seq);
                // The measurement behind the applied command (always recorded before the
                // state that applies it, so the row does not depend on arrival timing).
                let pose = self.poses.get(&s.applied_source_frame_seq);
                let in_view = LedProjection::of(&intrinsics, &landmark, &s.pose).all_in_image;
                let measured =
                    |f: fn(&PoseEstimate) -> f64| pose.filter(|p| p.valid).map_or(f64::NAN, f);
                TrajectoryRow {
                    t_s: s.time_ns.saturating_sub(t0) as f64 * 1e-9,
                    x: s.pose.x_m,
                    y: s.pose.y_m,
                    psi: s.pose.psi_rad,
                    r: polar.r_m,
                    theta: polar.theta_rad,
                    phi: polar.phi_rad,
                    mode: cmd.map_or(ControlMode::Idle, |c| c.mode),
                    v: s.v_mps,
                    omega: s.omega_radps,
                    direction: cmd.map_or(Direction::Undecided, |c| c.direction),
                    v_cmd: cmd.map_or(0.0, |c| c.v_mps),
                    omega_cmd: cmd.map_or(0.0, |c| c.omega_radps),
                    e_r: polar.r_m - goal_polar.r_m,
                    e_theta: wrap_angle(polar.theta_rad - goal_polar.theta_rad),
                    e_psi: wrap_angle(s.pose.psi_rad - goal.psi_rad),
                    measurement_valid: pose.is_some_and(|p| p.valid),
                    leds_in_view: in_view,
                    leds_in_view_all_steps: in_view,
                    u_left: measured(|p| p.u_left_px),
                    u_right: measured(|p| p.u_right_px),
                    path_length_m: s.path_length_m,
                }
            })
            .collect()
    }
}
