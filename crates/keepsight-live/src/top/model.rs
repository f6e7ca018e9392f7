//! The `top` model: what the observer saw on every topic, folded into one [`Snapshot`]
//! (services, topics, controller, plant, frames). Pure apart from /proc reads.

use crate::decode;
use crate::procstat::{CpuMeter, rss_kib};
use crate::rate::RateWindow;
use crate::runinfo::RunInfo;
use keepsight_msgs::topics::{self, TopicId};
use serde::Serialize;
use serde_json::Value;
use std::collections::{BTreeMap, VecDeque};

/// Rate window of every topic, ns.
const RATE_WINDOW_NS: u64 = 2_000_000_000;
/// Latency samples kept per topic.
const LATENCY_SAMPLES: usize = 512;
/// Error samples kept for the sparklines.
pub const HISTORY_SAMPLES: usize = 120;
/// Mode switches kept.
const MODE_HISTORY: usize = 8;

/// A service's row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ServiceRow {
    /// Service name (`supervisor` for the supervisor itself).
    pub name: String,
    /// Its pid.
    pub pid: Option<u32>,
    /// State as the supervisor reports it.
    pub state: String,
    /// CPU %, one core = 100 (none on the first look).
    pub cpu_percent: Option<f64>,
    /// Resident memory, KiB.
    pub rss_kib: Option<u64>,
    /// Restarts so far.
    pub restarts: u32,
}

/// A topic's row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicRow {
    /// Topic name.
    pub topic: &'static str,
    /// Rate over the last 2 s of stamps, Hz.
    pub rate_hz: Option<f64>,
    /// Sequence numbers per second over the same window (see [`crate::rate::RateStats`]).
    pub seq_rate_hz: Option<f64>,
    /// Which hop the latency covers (`capture->pose`, ...).
    pub hop: &'static str,
    /// Median hop latency, ms.
    pub latency_p50_ms: Option<f64>,
    /// 99th percentile hop latency, ms.
    pub latency_p99_ms: Option<f64>,
}

/// A mode switch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeChange {
    /// Seconds after the first status `top` saw.
    pub at_s: f64,
    /// The new mode.
    pub mode: String,
}

/// The controller's part.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct ControllerView {
    /// Current mode.
    pub mode: Option<String>,
    /// Whether the goal is reached.
    pub goal_reached: bool,
    /// Latest e_r, m.
    pub e_r_m: Option<f64>,
    /// Latest e_theta, rad.
    pub e_theta_rad: Option<f64>,
    /// The last mode switches, oldest first.
    pub mode_history: Vec<ModeChange>,
    /// Recent e_r, m (oldest first).
    pub e_r_history_m: Vec<f64>,
    /// Recent e_theta, rad (oldest first).
    pub e_theta_history_rad: Vec<f64>,
}

/// Frames as the observer saw them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct FramesView {
    /// Frames the camera captured (newest sequence number + 1).
    pub captured: u64,
    /// Frames since `top` attached that no pose was estimated from (the estimator skipped
    /// them).
    pub dropped: u64,
}

/// One view of the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Snapshot {
    /// Run id.
    pub run_id: String,
    /// Scenario name.
    pub scenario: String,
    /// `realtime` or `lockstep`.
    pub timing: String,
    /// Whether the run is still live.
    pub run_live: bool,
    /// Supervisor and services.
    pub services: Vec<ServiceRow>,
    /// Every pipeline topic.
    pub topics: Vec<TopicRow>,
    /// The controller.
    pub controller: ControllerView,
    /// The plant's watchdog state (`ok`, ...).
    pub plant_watchdog: Option<String>,
    /// Frames.
    pub frames: FramesView,
}

#[derive(Debug)]
struct TopicStats {
    rate: RateWindow,
    latencies_ns: VecDeque<u64>,
}

/// The hop each topic's latency covers, and the fields it is computed from.
fn hop(topic: TopicId) -> Option<(&'static str, &'static str, &'static str)> {
    match topic {
        TopicId::CameraFrame => Some(("capture->publish", "capture_time_ns", "publish_time_ns")),
        TopicId::VisionPose => Some(("capture->pose", "capture_time_ns", "publish_time_ns")),
        TopicId::ControlCommand => Some((
            "capture->command",
            "source_capture_time_ns",
            "publish_time_ns",
        )),
        TopicId::PlantState => Some((
            "capture->applied",
            "applied_source_capture_time_ns",
            "applied_time_ns",
        )),
        TopicId::ControlStatus => None,
    }
}

fn percentile_ms(sorted: &[u64], q: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    Some(sorted[((last as f64) * q).round() as usize] as f64 / 1e6)
}

/// What `top` has seen so far.
#[derive(Debug, Default)]
pub struct TopModel {
    topics: BTreeMap<TopicId, TopicStats>,
    controller: ControllerView,
    first_status_ns: Option<u64>,
    watchdog: Option<String>,
    frames: FramesView,
    last_pose_frame: Option<u64>,
    last_applied_seq: Option<u64>,
    cpu: CpuMeter,
}

impl TopModel {
    /// Folds in one message of `topic`.
    pub fn on_message(&mut self, topic: TopicId, v: &Value) {
        let stats = self.topics.entry(topic).or_insert_with(|| TopicStats {
            rate: RateWindow::new(RATE_WINDOW_NS),
            latencies_ns: VecDeque::new(),
        });
        if let Some(t) = decode::stamp_ns(topic, v) {
            stats.rate.push(t, decode::seq(topic, v));
        }
        let u = |k: &str| v.get(k).and_then(Value::as_u64);
        let s = |k: &str| v.get(k).and_then(Value::as_str).map(str::to_owned);
        // A plant state repeats its applied command for many steps: count each once.
        let fresh = topic != TopicId::PlantState || {
            let seq = u("applied_command_seq");
            let new = seq != self.last_applied_seq;
            self.last_applied_seq = seq;
            new
        };
        if let Some((_, from, to)) = hop(topic)
            && let (Some(a), Some(b)) = (u(from), u(to))
            && a > 0
            && b >= a
            && fresh
        {
            stats.latencies_ns.push_back(b - a);
            if stats.latencies_ns.len() > LATENCY_SAMPLES {
                stats.latencies_ns.pop_front();
            }
        }
        match topic {
            TopicId::CameraFrame => {
                if let Some(seq) = u("seq") {
                    self.frames.captured = self.frames.captured.max(seq + 1);
                }
            }
            TopicId::VisionPose => {
                if let Some(seq) = u("frame_seq") {
                    if let Some(last) = self.last_pose_frame
                        && seq > last + 1
                    {
                        self.frames.dropped += seq - last - 1;
                    }
                    self.last_pose_frame = Some(seq);
                    self.frames.captured = self.frames.captured.max(seq + 1);
                }
            }
            TopicId::PlantState => self.watchdog = s("watchdog"),
            TopicId::ControlStatus => self.on_status(v),
            TopicId::ControlCommand => {}
        }
    }

    fn on_status(&mut self, v: &Value) {
        let c = &mut self.controller;
        let mode = v.get("mode").and_then(Value::as_str).map(str::to_owned);
        let t_ns = v.get("time_ns").and_then(Value::as_u64).unwrap_or(0);
        let first = *self.first_status_ns.get_or_insert(t_ns);
        if mode.is_some() && mode != c.mode {
            c.mode_history.push(ModeChange {
                at_s: t_ns.saturating_sub(first) as f64 / 1e9,
                mode: mode.clone().unwrap_or_default(),
            });
            if c.mode_history.len() > MODE_HISTORY {
                c.mode_history.remove(0);
            }
        }
        c.mode = mode;
        c.goal_reached = v
            .get("goal_reached")
            .and_then(Value::as_bool)
            .unwrap_or(false);
        c.e_r_m = v.get("e_r_m").and_then(Value::as_f64);
        c.e_theta_rad = v.get("e_theta_rad").and_then(Value::as_f64);
        for (hist, val) in [
            (&mut c.e_r_history_m, c.e_r_m),
            (&mut c.e_theta_history_rad, c.e_theta_rad),
        ] {
            if let Some(x) = val {
                hist.push(x);
                if hist.len() > HISTORY_SAMPLES {
                    hist.remove(0);
                }
            }
        }
    }

    /// The current view, with the services of `info`.
    pub fn snapshot(&mut self, info: &RunInfo, run_live: bool) -> Snapshot {
        let mut services = vec![ServiceRow {
            name: "supervisor".into(),
            pid: Some(info.supervisor_pid),
            state: if run_live { "running" } else { "stopped" }.into(),
            cpu_percent: None,
            rss_kib: None,
            restarts: 0,
        }];
        services.extend(info.services.iter().map(|s| ServiceRow {
            name: s.name.clone(),
            pid: s.pid,
            state: s.state.clone(),
            cpu_percent: None,
            rss_kib: None,
            restarts: s.restarts,
        }));
        for row in &mut services {
            if let Some(pid) = row.pid.filter(|_| run_live) {
                row.cpu_percent = self.cpu.percent(pid);
                row.rss_kib = rss_kib(pid);
            }
        }
        let topics = topics::all()
            .into_iter()
            .map(|t| {
                let stats = self.topics.get(&t.id);
                let rate = stats.and_then(|s| s.rate.stats());
                let mut lat: Vec<u64> =
                    stats.map_or(Vec::new(), |s| s.latencies_ns.iter().copied().collect());
                lat.sort_unstable();
                TopicRow {
                    topic: t.name,
                    rate_hz: rate.map(|r| r.rate_hz),
                    seq_rate_hz: rate.and_then(|r| r.seq_rate_hz),
                    hop: hop(t.id).map_or("", |h| h.0),
                    latency_p50_ms: percentile_ms(&lat, 0.5),
                    latency_p99_ms: percentile_ms(&lat, 0.99),
                }
            })
            .collect();
        Snapshot {
            run_id: info.run_id.clone(),
            scenario: info.scenario.clone(),
            timing: info.timing.clone(),
            run_live,
            services,
            topics,
            controller: self.controller.clone(),
            plant_watchdog: self.watchdog.clone(),
            frames: self.frames,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn info() -> RunInfo {
        let config = keepsight_config::parse("t.toml", "", &[]).unwrap();
        RunInfo::new(
            "run-1-abc",
            &config,
            std::path::Path::new("c"),
            std::path::Path::new("o"),
        )
    }

    #[test]
    fn rates_latencies_modes_and_skipped_frames_fold_into_the_snapshot() {
        let mut m = TopModel::default();
        for i in 0..11u64 {
            let cap = 1_000_000_000 + i * 33_000_000;
            let frame_seq = if i < 5 { i } else { i + 2 };
            m.on_message(
                TopicId::VisionPose,
                &json!({"frame_seq": frame_seq, "capture_time_ns": cap, "publish_time_ns": cap + 4_000_000}),
            );
            let mode = if i < 6 { "drive-out" } else { "drive-in" };
            m.on_message(
                TopicId::ControlStatus,
                &json!({"time_ns": cap, "mode": mode, "e_r_m": 0.5, "e_theta_rad": -0.1, "goal_reached": false}),
            );
        }
        let s = m.snapshot(&info(), false);
        let pose = s.topics.iter().find(|t| t.topic == "vision/pose").unwrap();
        assert!(
            (pose.rate_hz.unwrap() - 1e3 / 33.0).abs() < 1e-6,
            "{pose:?}"
        );
        assert_eq!(pose.latency_p50_ms, Some(4.0));
        assert_eq!(pose.hop, "capture->pose");
        assert_eq!(
            s.frames,
            FramesView {
                captured: 13,
                dropped: 2
            }
        );
        let modes: Vec<_> = s
            .controller
            .mode_history
            .iter()
            .map(|c| c.mode.as_str())
            .collect();
        assert_eq!(modes, ["drive-out", "drive-in"]);
        assert!((s.controller.mode_history[1].at_s - 0.198).abs() < 1e-9);
        assert_eq!(s.controller.e_r_history_m.len(), 11);
        assert_eq!(s.services[0].name, "supervisor");
        assert!(
            s.topics
                .iter()
                .find(|t| t.topic == "plant/state")
                .unwrap()
                .rate_hz
                .is_none()
        );
    }
}
