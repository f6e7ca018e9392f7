//! What the supervisor records from the topics: plant states (one per frame), commands,
//! poses and controller status, plus latency. Rows are assembled at the end, so the mode of
//! each row comes from the command the plant was actually applying (deterministic in
//! lockstep regardless of the order messages arrived in).
//!
//! Every message is keyed by an identity that survives restarts: a restarted controller or
//! camera numbers its messages from 0 again, so a sequence number alone would join a state
//! to a command (or a command to a pose) of another incarnation. A command is identified by
//! `(seq, publish_time_ns)` and a frame by `(frame_seq, capture_time_ns)`: the plant copies
//! both fields of the command it applies into its state, and CLOCK_MONOTONIC stamps never
//! repeat across the incarnations of a service (they run one after the other).

use crate::run::drive_report::{DriveReport, LinkLog, TruthTrack};
use crate::run::latency::{FrameLatency, PipelineLatency, number_frame_epochs};
use crate::run::taps::Tap;
use crate::trajectory::TrajectoryRow;
use keepsight_config::{Config, Timing};
use keepsight_geometry::{LedProjection, Polar, wrap_angle};
use keepsight_msgs::{
    ControlMode, ControlStatus, Direction, PlantState, PoseEstimate, SampleOrigin, VelocityCommand,
};
pub use keepsight_report::latency::Gaps;
use keepsight_report::latency::track_gap;
use std::collections::{BTreeMap, HashMap, HashSet};

/// Identity of a command across controller restarts: `(seq, publish_time_ns)`.
type CommandKey = (u64, u64);
/// Identity of a frame across camera restarts: `(frame_seq, capture_time_ns)`.
type FrameKey = (u64, u64);

/// Everything recorded during a run.
#[derive(Debug, Default)]
pub struct Recorder {
    realtime: bool,
    period_ns: u64,
    states: Vec<PlantState>,
    commands: HashMap<CommandKey, VelocityCommand>,
    poses: HashMap<FrameKey, PoseEstimate>,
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
    /// Missed `supervisor.topic_deadline_ms` deadlines per topic the supervisor watches
    /// (every [`Tap`]'s topic, 0 when it never missed one).
    pub deadline_misses: BTreeMap<String, u64>,
    /// Samples the supervisor's subscribers dropped because they did not carry the run's
    /// token, per topic (a process outside the run publishing into it).
    pub foreign_samples_rejected: BTreeMap<String, u64>,
    last_state_seq: Option<u64>,
    last_command_seq: Option<u64>,
    last_pose_frame: Option<u64>,
    command_incarnation: Option<u32>,
    pose_incarnation: Option<u32>,
    /// The robot's true pose when a motor emulator stands in for it (`sim/truth`).
    truth: TruthTrack,
    link: LinkLog,
}

impl Recorder {
    /// A recorder for `config`'s timing mode and frame rate.
    pub fn new(config: &Config) -> Self {
        Recorder {
            realtime: config.scenario.timing == Timing::Realtime,
            period_ns: config.camera.period_ns(),
            deadline_misses: Tap::ALL
                .iter()
                .map(|t| (t.topic_name().to_owned(), 0))
                .collect(),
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

    /// Counts a missed deadline of `tap`'s topic.
    pub fn on_deadline_miss(&mut self, tap: Tap) {
        *self
            .deadline_misses
            .entry(tap.topic_name().to_owned())
            .or_default() += 1;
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
        self.link.on_state(s);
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

    /// Records a command published by `origin` (a new controller incarnation starts its
    /// sequence afresh: not a gap).
    pub fn on_command(&mut self, c: &VelocityCommand, origin: &SampleOrigin) {
        self.commands_received += 1;
        self.commands.insert((c.seq, c.publish_time_ns), *c);
        if self.command_incarnation != Some(origin.incarnation) {
            self.command_incarnation = Some(origin.incarnation);
            self.last_command_seq = None;
        }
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

    /// Records a pose published by `origin`.
    pub fn on_pose(&mut self, p: &PoseEstimate, origin: &SampleOrigin) {
        self.poses_received += 1;
        if self.pose_incarnation != Some(origin.incarnation) {
            self.pose_incarnation = Some(origin.incarnation);
            self.last_pose_frame = None;
        }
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
        self.poses.insert((p.frame_seq, p.capture_time_ns), *p);
    }

    /// Notes `count` samples of `topic` dropped for lacking the run's token.
    pub fn note_rejected(&mut self, topic: &str, count: u64) {
        if count > 0 {
            self.foreign_samples_rejected
                .insert(topic.to_owned(), count);
        }
    }

    /// The plant's true final state within the scenario time limit: the newest state the
    /// plant published at or before `time_limit_s` (every state counts here, also those
    /// between recorded rows in realtime).
    pub fn final_state(&self, time_limit_s: f64) -> Option<PlantState> {
        let within = |s: &PlantState| self.scenario_s_of(s.time_ns) <= time_limit_s;
        self.latest_state
            .filter(within)
            .or_else(|| self.states.iter().rev().copied().find(within))
            .map(|s| *self.true_state(&s))
    }

    /// Records the emulated robot's true pose.
    pub fn on_truth(&mut self, s: &PlantState) {
        self.truth.push(s);
    }

    /// The robot as it really was at state `s`: the emulator's truth at its time when there
    /// is one (then `s` is odometry), else `s` itself (the plant simulator's state is true).
    fn true_state<'a>(&'a self, s: &'a PlantState) -> &'a PlantState {
        self.truth.at(s.time_ns).unwrap_or(s)
    }

    /// `summary.json`'s `drive` section: link outages and odometry drift (motor driver runs).
    pub fn drive_report(&self) -> Option<DriveReport> {
        self.link.report(self.latest_state.as_ref(), &self.truth)
    }

    /// Records a controller status.
    pub fn on_status(&mut self, s: &ControlStatus) {
        self.status = Some(*s);
    }

    /// Per-frame latency of every frame a command was computed from, once per frame (the
    /// first command computed from it), in capture order, each with its
    /// [`FrameLatency::frame_epoch`] (realtime runs only: lockstep capture stamps are not on
    /// the wall clock's timeline).
    pub fn frame_latencies(&self) -> Vec<FrameLatency> {
        if !self.realtime {
            return Vec::new();
        }
        let t0 = self.first_time_ns.unwrap_or(0);
        let ms = |from: u64, to: u64| to.saturating_sub(from) as f64 * 1e-6;
        let mut commands: Vec<&VelocityCommand> = self
            .commands
            .values()
            .filter(|c| c.source_frame_seq != u64::MAX)
            .collect();
        // A restarted controller may compute a second command from the last pose it finds;
        // the frame's trip is the first one.
        commands.sort_by_key(|c| (c.publish_time_ns, c.seq));
        let mut seen = HashSet::new();
        let mut rows: Vec<FrameLatency> = commands
            .into_iter()
            .filter(|c| seen.insert((c.source_frame_seq, c.source_capture_time_ns)))
            .filter_map(|c| {
                let p = self
                    .poses
                    .get(&(c.source_frame_seq, c.source_capture_time_ns))?;
                Some(FrameLatency {
                    frame_epoch: 0,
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
        number_frame_epochs(&mut rows);
        rows
    }

    /// Recorded plant states, in order.
    pub fn states(&self) -> &[PlantState] {
        &self.states
    }

    /// The trajectory rows: true pose per recorded state (the emulator's truth at its time
    /// when the states are a motor driver's odometry), the mode and command the plant was
    /// applying, and the measurement (pose estimate) that command was computed from.
    pub fn rows(&self, config: &Config) -> Vec<TrajectoryRow> {
        let intrinsics = config.camera.intrinsics();
        let landmark = config.landmark();
        let goal = config.scenario.goal.to_pose();
        let goal_polar = Polar::of(&goal);
        let t0 = self.first_time_ns.unwrap_or(0);
        self.states
            .iter()
            .map(|state| {
                let s = self.true_state(state);
                let polar = Polar::of(&s.pose);
                let cmd = self.commands.get(&(
                    state.applied_command_seq,
                    state.applied_command_publish_time_ns,
                ));
                // The measurement behind the applied command (always recorded before the
                // state that applies it, so the row does not depend on arrival timing).
                let pose = self.poses.get(&(
                    state.applied_source_frame_seq,
                    state.applied_source_capture_time_ns,
                ));
                let in_view = LedProjection::of(&intrinsics, &landmark, &s.pose).all_in_image;
                let measured =
                    |f: fn(&PoseEstimate) -> f64| pose.filter(|p| p.valid).map_or(f64::NAN, f);
                TrajectoryRow {
                    t_s: state.time_ns.saturating_sub(t0) as f64 * 1e-9,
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

#[cfg(test)]
mod tests {
    use super::*;

    fn origin(incarnation: u32) -> SampleOrigin {
        SampleOrigin {
            incarnation,
            ..SampleOrigin::default()
        }
    }

    fn realtime() -> Recorder {
        Recorder {
            realtime: true,
            period_ns: 10_000_000,
            ..Recorder::default()
        }
    }

    fn command(seq: u64, frame: u64, capture_ns: u64, publish_ns: u64) -> VelocityCommand {
        VelocityCommand {
            seq,
            source_frame_seq: frame,
            source_capture_time_ns: capture_ns,
            source_pose_time_ns: capture_ns + 1_000,
            publish_time_ns: publish_ns,
            mode: ControlMode::DriveOut,
            ..VelocityCommand::default()
        }
    }

    fn pose(frame: u64, capture_ns: u64) -> PoseEstimate {
        PoseEstimate {
            frame_seq: frame,
            capture_time_ns: capture_ns,
            publish_time_ns: capture_ns + 1_000,
            valid: true,
            ..PoseEstimate::default()
        }
    }

    #[test]
    fn a_restarted_camera_gives_unique_frame_identities() {
        let mut r = realtime();
        // Camera incarnation 0: frames 0..3; incarnation 1 starts at 0 again, later.
        for (i, (frame, capture)) in [(0, 100), (1, 200), (2, 300), (0, 900), (1, 1000)]
            .into_iter()
            .enumerate()
        {
            r.on_pose(&pose(frame, capture), &origin(0));
            r.on_command(
                &command(i as u64, frame, capture, capture + 5_000),
                &origin(0),
            );
        }
        let rows = r.frame_latencies();
        assert_eq!(rows.len(), 5);
        let ids: HashSet<(u32, u64)> = rows.iter().map(|l| (l.frame_epoch, l.frame_seq)).collect();
        assert_eq!(ids.len(), 5, "{rows:?}");
        assert_eq!(
            rows.iter().map(|l| l.frame_epoch).collect::<Vec<_>>(),
            [0, 0, 0, 1, 1]
        );
    }

    #[test]
    fn a_frame_used_by_two_controller_incarnations_appears_once() {
        let mut r = realtime();
        r.on_pose(&pose(7, 100), &origin(0));
        r.on_command(&command(40, 7, 100, 5_000), &origin(0));
        // The restarted controller numbers from 0 and recomputes from the same pose.
        r.on_command(&command(0, 7, 100, 90_000), &origin(1));
        let rows = r.frame_latencies();
        assert_eq!(rows.len(), 1);
        assert!(
            (rows[0].pose_to_command_ms - 0.0039).abs() < 1e-9,
            "{rows:?}"
        );
        assert_eq!(r.gaps.commands, 0);
    }

    #[test]
    fn states_join_the_command_of_their_own_controller_incarnation() {
        let config = Config::default();
        let mut r = Recorder::new(&config);
        let mut first = command(5, 5, 50, 1_000);
        first.mode = ControlMode::DriveOut;
        let mut second = command(5, 9, 90, 2_000);
        second.mode = ControlMode::Done;
        r.on_command(&first, &origin(0));
        r.on_command(&second, &origin(1));
        let state = |seq: u64, c: &VelocityCommand| PlantState {
            seq,
            time_ns: seq * 10,
            applied_command_seq: c.seq,
            applied_command_publish_time_ns: c.publish_time_ns,
            applied_source_frame_seq: c.source_frame_seq,
            applied_source_capture_time_ns: c.source_capture_time_ns,
            ..PlantState::default()
        };
        r.on_state(&state(6, &first));
        r.on_state(&state(10, &second));
        let modes: Vec<ControlMode> = r.rows(&config).iter().map(|row| row.mode).collect();
        assert_eq!(modes, [ControlMode::DriveOut, ControlMode::Done]);
    }

    #[test]
    fn the_final_state_is_the_newest_within_the_time_limit() {
        let mut r = Recorder::new(&Config::default());
        for k in 0..5u64 {
            r.on_state(&PlantState {
                seq: k,
                time_ns: k * 1_000_000_000,
                ..PlantState::default()
            });
        }
        assert_eq!(r.final_state(10.0).map(|s| s.seq), Some(4));
        assert_eq!(r.final_state(2.5).map(|s| s.seq), Some(2));
    }
}
