//! Pipeline part: the real closed loop (`keepsight run`, five processes) in realtime at a
//! given frame rate for a fixed duration, from a start that does not converge within it.
//! Latency per hop comes from the run's own `summary.json` (HDR histograms of the stamps
//! every message carries); frames dropped come from the observer.

use crate::ids;
use crate::model::{Measurement, Params, Part};
use crate::observer::{self, FrameCounts, Observation};
use keepsight_report::stats::Stats;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Realtime priority of the `-rt` variant (SCHED_FIFO, inherited by every service).
pub const RT_PRIORITY: i32 = 50;

/// A pipeline configuration: frame rate, scheduling and CPU idle policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variant {
    /// Camera frame rate, Hz.
    pub fps: f64,
    /// SCHED_FIFO priority of every process of the run (`None`: the default scheduler).
    pub rt_priority: Option<i32>,
    /// `supervisor.cpu_latency_limit_us` of the run (`None`: idle CPUs may sleep).
    pub cpu_latency_limit_us: Option<u32>,
    /// Busy threads competing for the CPUs during the run ([`crate::loaded`]).
    pub cpu_hogs: u32,
    /// Services pinned to cores (`supervisor.cpu_affinity`) and their memory locked
    /// (`supervisor.lock_memory`).
    pub pin_and_lock: bool,
    /// `keepsight top` and two `keepsight echo` attached while the run lasts
    /// ([`crate::observed`]).
    pub observers: bool,
    /// The run is recorded (`--record`, [`crate::recorded`]).
    pub record: bool,
}

impl Variant {
    /// A variant on the default scheduler with the kernel's idle policy.
    pub fn stock(fps: f64) -> Self {
        Variant {
            fps,
            rt_priority: None,
            cpu_latency_limit_us: None,
            cpu_hogs: 0,
            pin_and_lock: false,
            observers: false,
            record: false,
        }
    }

    /// Label used in measurement ids: `30fps`, `30fps-cpu-poll`, `30fps-rt`, `30fps-loaded`,
    /// `30fps-loaded-rt`, `30fps-observed`, `30fps-record`.
    pub fn label(&self) -> String {
        format!(
            "{}fps{}{}{}{}{}",
            self.fps,
            if self.cpu_latency_limit_us.is_some() {
                "-cpu-poll"
            } else {
                ""
            },
            if self.cpu_hogs > 0 { "-loaded" } else { "" },
            if self.rt_priority.is_some() {
                "-rt"
            } else {
                ""
            },
            if self.observers { "-observed" } else { "" },
            if self.record { "-record" } else { "" }
        )
    }

    /// How the processes were scheduled and the CPUs idled, in words.
    pub fn scheduling(&self) -> String {
        let sched = self
            .rt_priority
            .map_or("default (SCHED_OTHER)".into(), |p| {
                format!("SCHED_FIFO priority {p}")
            });
        let mut s = match self.cpu_latency_limit_us {
            Some(us) => format!("{sched}, CPU latency limit {us} µs"),
            None => sched,
        };
        if self.pin_and_lock {
            s.push_str(", cores pinned (cpu_affinity), memory locked (lock_memory)");
        }
        if self.cpu_hogs > 0 {
            s.push_str(&format!(", {} CPU hogs running", self.cpu_hogs));
        }
        if self.observers {
            s.push_str(", observed by keepsight top and two keepsight echo");
        }
        if self.record {
            s.push_str(", recorded (--record, lossless frames)");
        }
        s
    }
}

/// One pipeline run to make.
#[derive(Debug, Clone)]
pub struct PipelineRequest {
    /// The `keepsight` executable.
    pub exe: PathBuf,
    /// Scenario config (the paper's; its start does not converge within the duration).
    pub config: PathBuf,
    /// Frame rate and scheduling.
    pub variant: Variant,
    /// Scenario duration (`scenario.time_limit_s`), seconds.
    pub duration_s: f64,
    /// The run directory is written to `out_dir/run`, its output to `out_dir/run.log`.
    pub out_dir: PathBuf,
    /// Short directory for the run's namespace (`KEEPSIGHT_IPC_DIR`), emptied first.
    pub ipc_base: PathBuf,
}

impl PipelineRequest {
    /// The `--set` overrides of the run.
    pub fn overrides(&self) -> Vec<String> {
        let mut v = vec![
            "scenario.timing=\"realtime\"".into(),
            format!("camera.fps={:?}", self.variant.fps),
            format!("scenario.time_limit_s={:?}", self.duration_s),
        ];
        if let Some(us) = self.variant.cpu_latency_limit_us {
            v.push(format!("supervisor.cpu_latency_limit_us={us}"));
        }
        if self.variant.pin_and_lock {
            let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
            v.push(crate::loaded::affinity_override(cpus));
            v.push("supervisor.lock_memory=true".into());
        }
        v
    }
}

/// One hop of `summary.json`'s `latency` (milliseconds).
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct HopSummary {
    /// Samples.
    pub count: u64,
    /// Median, ms.
    pub p50_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// 99.9th percentile, ms.
    pub p99_9_ms: f64,
    /// Largest sample, ms.
    pub max_ms: f64,
}

impl HopSummary {
    /// As bench statistics in nanoseconds.
    pub fn to_stats_ns(&self) -> Stats {
        Stats {
            count: self.count,
            min: None,
            p50: self.p50_ms,
            p90: None,
            p99: self.p99_ms,
            p99_9: self.p99_9_ms,
            max: self.max_ms,
            mean: None,
        }
        .scaled(1e6)
    }
}

/// The parts of `summary.json` the bench reads.
#[derive(Debug, Clone, Deserialize)]
pub struct RunSummary {
    /// Per-hop latency.
    pub latency: BTreeMap<String, Option<HopSummary>>,
    /// Why the run ended.
    pub stop_reason: String,
    /// Scenario time, s.
    pub sim_time_s: f64,
    /// Poses the supervisor received.
    pub poses_received: u64,
    /// Commands the supervisor received.
    pub commands_received: u64,
}

/// The outcome of one pipeline run.
#[derive(Debug, Clone)]
pub struct PipelineOutcome {
    /// Frame rate and scheduling.
    pub variant: Variant,
    /// Image size, e.g. `640x480`.
    pub image: String,
    /// The run's summary.
    pub summary: RunSummary,
    /// Frames counted by the observer.
    pub frames: FrameCounts,
    /// Capture → frame published, ns (observer).
    pub capture_to_frame_published: Option<Stats>,
    /// Frame published → pose published, ns (observer).
    pub frame_published_to_pose: Option<Stats>,
}

/// A pipeline run failed.
#[derive(Debug, thiserror::Error)]
#[error("pipeline {label}: {reason}")]
pub struct PipelineError {
    /// The variant's label.
    pub label: String,
    /// What went wrong.
    pub reason: String,
}

/// Runs `keepsight run` as asked, observing it; `progress` gets a line every second.
pub fn run(
    req: &PipelineRequest,
    image: &str,
    progress: &dyn Fn(&str),
) -> Result<PipelineOutcome, PipelineError> {
    let fail = |reason: String| PipelineError {
        label: req.variant.label(),
        reason,
    };
    std::fs::create_dir_all(&req.out_dir).map_err(|e| fail(format!("create output: {e}")))?;
    // The observer joins the only namespace that appears under the base.
    let _ = std::fs::remove_dir_all(&req.ipc_base);
    std::fs::create_dir_all(&req.ipc_base).map_err(|e| fail(format!("create ipc dir: {e}")))?;
    let run_dir = req.out_dir.join("run");
    let log_path = req.out_dir.join("run.log");
    let log = std::fs::File::create(&log_path).map_err(|e| fail(format!("create log: {e}")))?;
    let log2 = log.try_clone().map_err(|e| fail(format!("log: {e}")))?;
    let mut cmd = Command::new(&req.exe);
    cmd.arg("run").arg(&req.config).arg("--out").arg(&run_dir);
    if req.variant.record {
        cmd.arg("--record").arg(req.out_dir.join("run.mcap"));
    }
    for o in req.overrides() {
        cmd.arg("--set").arg(o);
    }
    if let Some(priority) = req.variant.rt_priority {
        set_fifo_on_exec(&mut cmd, priority);
    }
    // The observer below watches the run from outside: it needs the run's token.
    let token = keepsight_ipc::RunToken::generate().map_err(|e| fail(format!("run token: {e}")))?;
    let credentials = keepsight_ipc::Credentials {
        token,
        incarnation: 0,
    };
    cmd.env(keepsight_ipc::IPC_BASE_ENV, &req.ipc_base)
        .env(keepsight_ipc::RUN_TOKEN_ENV, token.to_hex())
        .stdin(Stdio::null())
        .stdout(Stdio::from(log))
        .stderr(Stdio::from(log2));
    let stop = AtomicBool::new(false);
    let window = keepsight_config::duration_from_s((req.duration_s - 0.6).max(0.3));
    let started = Instant::now();
    let _hogs = crate::loaded::Hogs::start(req.variant.cpu_hogs);
    let (status, counted) = std::thread::scope(|scope| {
        let observer = scope.spawn(|| observer::observe(&req.ipc_base, credentials, window, &stop));
        let observed = req.variant.observers.then(|| {
            scope.spawn(|| crate::observed::Observers::attach(&req.exe, &req.ipc_base, &stop))
        });
        let status = wait_child(&mut cmd, req, started, progress);
        stop.store(true, Ordering::Relaxed);
        let counted = observer.join().expect("observer thread does not panic");
        if let Some(o) = observed {
            drop(o.join().expect("the observers' thread does not panic"));
        }
        (status, counted)
    });
    let code = status.map_err(fail)?;
    let text = std::fs::read_to_string(run_dir.join("summary.json")).map_err(|e| {
        fail(format!(
            "`keepsight run` exited with {code:?} and wrote no summary.json ({e}); see {}",
            log_path.display()
        ))
    })?;
    let summary: RunSummary =
        serde_json::from_str(&text).map_err(|e| fail(format!("summary.json: {e}")))?;
    let seen: Observation = counted.map_err(|e| fail(format!("frame observer: {e}")))?;
    Ok(PipelineOutcome {
        variant: req.variant,
        image: image.to_owned(),
        summary,
        frames: seen.counts,
        capture_to_frame_published: seen.capture_to_frame_published,
        frame_published_to_pose: seen.frame_published_to_pose,
    })
}

/// Makes the spawned process (and so every service it starts) run under SCHED_FIFO.
fn set_fifo_on_exec(cmd: &mut Command, priority: i32) {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure runs between fork and exec and only calls sched_setscheduler, which
    // is async-signal-safe; it allocates nothing.
    unsafe {
        cmd.pre_exec(move || {
            let param = libc::sched_param {
                sched_priority: priority,
            };
            if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0 {
                Ok(())
            } else {
                Err(std::io::Error::last_os_error())
            }
        });
    }
}

fn wait_child(
    cmd: &mut Command,
    req: &PipelineRequest,
    started: Instant,
    progress: &dyn Fn(&str),
) -> Result<Option<i32>, String> {
    let mut child = cmd
        .spawn()
        .map_err(|e| format!("start keepsight run: {e}"))?;
    let limit = keepsight_config::duration_from_s(req.duration_s + 60.0);
    let mut last_note = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(s)) => return Ok(s.code()),
            Ok(None) => {}
            Err(e) => return Err(format!("wait for keepsight run: {e}")),
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("`keepsight run` did not end within {limit:?}"));
        }
        if last_note.elapsed() >= Duration::from_secs(1) {
            last_note = Instant::now();
            progress(&format!(
                "pipeline {}: {:.0} s of {:.0} s (+ start-up)",
                req.variant.label(),
                started.elapsed().as_secs_f64(),
                req.duration_s
            ));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The measurements of one pipeline run.
pub fn measurements(o: &PipelineOutcome) -> Vec<Measurement> {
    let label = o.variant.label();
    let params = |hop: Option<&str>| Params {
        fps: Some(o.variant.fps),
        scheduling: Some(o.variant.scheduling()),
        hop: hop.map(str::to_owned),
        image: Some(o.image.clone()),
        ..Params::default()
    };
    let mut v = Vec::new();
    for hop in ids::HOPS {
        if let Some(Some(h)) = o.summary.latency.get(hop) {
            v.push(Measurement::distribution(
                ids::pipeline_hop(&label, hop),
                Part::Pipeline,
                "ns",
                hop_description(hop),
                params(Some(hop)),
                h.to_stats_ns(),
            ));
        }
    }
    let split = [
        (
            "capture_to_frame_published",
            o.capture_to_frame_published,
            "capture stamp to frame published (camera: loan, render, send), from the frame headers the observer caught",
        ),
        (
            "frame_published_to_pose",
            o.frame_published_to_pose,
            "frame published to pose published (zero-copy frame hop, estimator wake-up, detection + pose)",
        ),
    ];
    for (name, stats, description) in split {
        if let Some(stats) = stats {
            v.push(Measurement::distribution(
                ids::pipeline_hop(&label, name),
                Part::Pipeline,
                "ns",
                description,
                params(Some(name)),
                stats,
            ));
        }
    }
    let f = &o.frames;
    let scalars = [
        (
            "frames_captured",
            "frames",
            "frames the camera published in the observation window",
            f.captured as f64,
        ),
        (
            "frames_without_pose",
            "frames",
            "captured frames the pose estimator published no pose for (dropped: it takes the latest frame only)",
            f.captured.saturating_sub(f.with_pose) as f64,
        ),
        (
            "frames_without_command",
            "frames",
            "captured frames no command was computed from",
            f.captured.saturating_sub(f.with_command) as f64,
        ),
        (
            "achieved_fps",
            "frames/s",
            "frames captured per second over the observation window",
            if f.window_s > 0.0 {
                f.captured as f64 / f.window_s
            } else {
                f64::NAN
            },
        ),
    ];
    for (name, unit, description, value) in scalars {
        v.push(Measurement::scalar(
            ids::pipeline_scalar(&label, name),
            Part::Pipeline,
            unit,
            description,
            params(None),
            value,
        ));
    }
    v
}

fn hop_description(hop: &str) -> &'static str {
    match hop {
        "capture_to_pose" => {
            "capture stamp to pose published: camera render + zero-copy frame hop + detection + pose"
        }
        "pose_to_command" => "pose published to command published: transport + controller",
        "capture_to_command" => "capture stamp to command published (end to end)",
        _ => "command published to first applied by the plant (plant steps at 1 kHz)",
    }
}

/// The config text written next to the bench output when no `--config` is given: the
/// paper scenario this binary was built with.
pub const PAPER_CONFIG: &str = include_str!("../../../configs/paper.toml");

/// Writes [`PAPER_CONFIG`] to `dir/paper.toml` and returns the path.
pub fn write_paper_config(dir: &Path) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let path = dir.join("paper.toml");
    std::fs::write(&path, PAPER_CONFIG)?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_run_summary_and_converts_ms_to_ns() {
        let text = r#"{"converged": false, "stop_reason": "time-limit", "sim_time_s": 3.0,
            "poses_received": 88, "commands_received": 90,
            "latency": {"capture_to_pose": {"count": 88, "p50_ms": 0.5, "p99_ms": 1.0, "p99_9_ms": 1.5, "max_ms": 2.0},
                        "pose_to_command": null}}"#;
        let summary: RunSummary = serde_json::from_str(text).unwrap();
        let o = PipelineOutcome {
            variant: Variant::stock(30.0),
            image: "640x480".into(),
            summary,
            frames: FrameCounts {
                captured: 90,
                with_pose: 88,
                with_command: 87,
                window_s: 3.0,
            },
            capture_to_frame_published: None,
            frame_published_to_pose: None,
        };
        let m = measurements(&o);
        let hop = m
            .iter()
            .find(|m| m.id == "pipeline/30fps/capture_to_pose")
            .unwrap();
        assert_eq!(hop.stats.unwrap().p50, 500_000.0);
        assert!(m.iter().all(|x| x.id != "pipeline/30fps/pose_to_command"));
        let dropped = m
            .iter()
            .find(|m| m.id == "pipeline/30fps/frames_without_pose")
            .unwrap();
        assert_eq!(dropped.value, Some(2.0));
        assert!(m.iter().all(|x| x.is_complete()));
        assert!(PAPER_CONFIG.contains("[scenario]"));
    }

    #[test]
    fn overrides_are_toml_values() {
        let r = PipelineRequest {
            exe: "k".into(),
            config: "c".into(),
            variant: Variant {
                fps: 120.0,
                rt_priority: Some(RT_PRIORITY),
                cpu_latency_limit_us: Some(0),
                ..Variant::stock(120.0)
            },
            duration_s: 3.0,
            out_dir: "o".into(),
            ipc_base: "i".into(),
        };
        assert_eq!(
            r.overrides(),
            [
                "scenario.timing=\"realtime\"",
                "camera.fps=120.0",
                "scenario.time_limit_s=3.0",
                "supervisor.cpu_latency_limit_us=0"
            ]
        );
        assert_eq!(r.variant.label(), "120fps-cpu-poll-rt");
        assert_eq!(
            r.variant.scheduling(),
            "SCHED_FIFO priority 50, CPU latency limit 0 µs"
        );
    }
}
