//! The run directory: `trajectory.csv`, `summary.json`, `report.md`, `trajectory.svg` and
//! `errors.svg` (docs/design.md §6.1), and `latency.csv` (per frame, realtime).

use crate::metrics::{RunMetrics, Verdict};
use crate::output::{OutputError, RUN_FILES, write_atomic, write_bytes_atomic};
use crate::run::StopReason;
use crate::run::figures;
use crate::run::latency::{FrameLatency, PipelineLatencySummary, write_latency_csv};
use crate::run::recorder::Recorder;
use crate::trajectory::{TrajectoryRow, write_trajectory_csv};
use keepsight_config::{Config, EstimatorKind, Timing};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// One injected fault and its effect.
#[derive(Debug, Clone, Serialize)]
pub struct FaultReport {
    /// The killed service.
    pub service: String,
    /// Scenario time of the kill, seconds.
    pub at_s: f64,
    /// Whether the kill happened (the run may have ended before).
    pub fired: bool,
    /// When it happened: the plant's time (CLOCK_MONOTONIC in realtime runs) of the state
    /// the fault fired on, ns; compare with a service's own log stamps.
    pub fired_at_ns: Option<u64>,
    /// Scenario time from the kill until the plant stood still, ms.
    pub stop_latency_ms: Option<f64>,
    /// The service came back and the pipeline resumed before the robot had to stop.
    pub resumed_without_stop: bool,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// docs/design.md §6.1's metrics (converged, final errors, max |phi|, FOV violations, ...).
    #[serde(flatten)]
    pub metrics: RunMetrics,
    /// Wall-clock duration of the run (start of the first service to the last report), s.
    pub wall_time_s: f64,
    /// Frames per wall-clock second.
    pub frames_per_wall_second: f64,
    /// Why the run ended.
    pub stop_reason: &'static str,
    /// `lockstep` or `realtime`.
    pub timing: &'static str,
    /// `ideal`, `five-mode` or `shortest-path`.
    pub law: &'static str,
    /// L*: the length of the shortest path that keeps the whole landmark in view from
    /// `scenario.start` to the goal (docs/control.md §8), metres; `null` where the planner
    /// has none.
    pub planned_length_m: Option<f64>,
    /// path_length_m / planned_length_m.
    pub path_over_planned: Option<f64>,
    /// The planner's word, D_eff and r_min for this start (the shortest-path law's
    /// parameters, whichever law ran).
    pub planner: Option<keepsight_sweep::planned::PlannedPath>,
    /// `vision` or `ground-truth`.
    pub estimator: &'static str,
    /// The run namespace.
    pub run_id: String,
    /// Restarts over all services.
    pub restarts: u32,
    /// Restarts per service.
    pub restarts_by_service: BTreeMap<String, u32>,
    /// Injected faults.
    pub faults: Vec<FaultReport>,
    /// Largest stop latency over the injected faults, ms (fault to plant stopped).
    pub max_stop_latency_ms: Option<f64>,
    /// Poses the supervisor received.
    pub poses_received: u64,
    /// Commands the supervisor received.
    pub commands_received: u64,
    /// Per-hop latency (capture-based hops in realtime runs only).
    pub latency: PipelineLatencySummary,
    /// Sequence gaps per topic (frames the estimator skipped, messages lost).
    pub gaps: crate::run::recorder::Gaps,
    /// Times each topic was silent for `supervisor.topic_deadline_ms`.
    pub topic_deadline_misses: BTreeMap<String, u64>,
    /// CPU use of each process over the run's wall time, percent of one core (the
    /// supervisor's includes its own start-up and report writing).
    pub cpu_percent_by_service: BTreeMap<String, f64>,
    /// The latency tuning in force during the run (what was asked for and permitted).
    pub tuning: AppliedTuning,
    /// Realtime runs: frames due on the camera's schedule that were not captured, and why
    /// (`null` in lockstep, where every frame is rendered on demand).
    pub frames_missed: Option<crate::run::frames::MissedFrames>,
    /// Realtime runs: when the camera captured the frames seen downstream and how regularly
    /// (its own clock, e.g. a live camera's), `null` in lockstep or before any frame.
    pub capture: Option<crate::run::frames::CaptureTiming>,
    /// Samples dropped per topic because they did not carry the run's token (a process
    /// outside the run published into it); empty when there were none.
    pub foreign_samples_rejected: BTreeMap<String, u64>,
    /// Samples the link rejected from the network, per topic and per peer (the sender id
    /// the frame names): a topic this host does not take in, a malformed frame, another
    /// token. Empty when there were none (docs/security.md, "Network").
    pub network_samples_rejected: keepsight_runtime::network_rejections::NetworkRejections,
    /// What the run warns about, as it warned on stderr at start (e.g. a link reachable from
    /// the network without a credential, `link.allow_unauthenticated`); empty when nothing.
    pub warnings: Vec<String>,
    /// Page faults each service took from ready to exit (getrusage), and whether its memory
    /// was locked (`supervisor.lock_memory`); five-process runs only.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub page_faults: BTreeMap<String, keepsight_runtime::os_tuning::PageFaults>,
    /// Resident memory per process (`RssAnon + RssFile`: besides shared memory), MiB.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub memory: BTreeMap<String, keepsight_live::procstat::ServiceMemory>,
    /// `--live` runs: the live server's clients, refusals, disconnections and dropped
    /// messages (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live: Option<keepsight_live::foxglove_live::LiveReport>,
    /// Runs with a motor driver: its link outages and odometry drift (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drive: Option<crate::run::drive_report::DriveReport>,
    /// Runs with `--record`: how the recording ended (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<crate::run::recording::RecordingReport>,
}

/// Latency tuning a run applied: `None` where not requested or not permitted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct AppliedTuning {
    /// SCHED_FIFO priority of every service (`supervisor.realtime_priority`).
    pub realtime_priority: Option<u32>,
    /// CPU wake-up latency limit held, µs (`supervisor.cpu_latency_limit_us`).
    pub cpu_latency_limit_us: Option<u32>,
    /// Every service was asked to lock its memory (`supervisor.lock_memory`).
    pub lock_memory: bool,
    /// The CPU a lockstep run's services were started on (`supervisor.lockstep_shared_cpu`).
    pub lockstep_cpu: Option<usize>,
}

impl Summary {
    /// Assembles the summary.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        config: &Config,
        run_id: &str,
        metrics: RunMetrics,
        stop: StopReason,
        wall_time_s: f64,
        restarts_by_service: BTreeMap<String, u32>,
        faults: Vec<FaultReport>,
        cpu_percent_by_service: BTreeMap<String, f64>,
        recorder: &Recorder,
    ) -> Self {
        let mut metrics = metrics;
        if stop == StopReason::Interrupted {
            metrics.mark_stopped();
        }
        let max_stop_latency_ms = faults
            .iter()
            .filter_map(|f| f.stop_latency_ms)
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
        let planner = keepsight_sweep::planned::planned_path(config);
        Summary {
            frames_per_wall_second: metrics.frames as f64 / wall_time_s.max(1e-9),
            planned_length_m: planner.as_ref().map(|p| p.length_m),
            path_over_planned: keepsight_sweep::planned::path_over_planned(
                metrics.path_length_m,
                planner.as_ref(),
            ),
            planner,
            metrics,
            wall_time_s,
            stop_reason: stop.name(),
            timing: match config.scenario.timing {
                Timing::Lockstep => "lockstep",
                Timing::Realtime => "realtime",
            },
            law: keepsight_controller::control_law_for(config).name(),
            estimator: match config.controller.estimator {
                EstimatorKind::Vision => "vision",
                EstimatorKind::GroundTruth => "ground-truth",
            },
            run_id: run_id.to_owned(),
            restarts: restarts_by_service.values().sum(),
            restarts_by_service,
            faults,
            max_stop_latency_ms,
            poses_received: recorder.poses_received,
            commands_received: recorder.commands_received,
            latency: recorder.latency.summary(),
            cpu_percent_by_service,
            tuning: AppliedTuning::default(),
            frames_missed: None,
            capture: None,
            gaps: recorder.gaps,
            foreign_samples_rejected: recorder.foreign_samples_rejected.clone(),
            network_samples_rejected: BTreeMap::new(),
            warnings: config.link.warnings(),
            page_faults: BTreeMap::new(),
            memory: BTreeMap::new(),
            live: None,
            topic_deadline_misses: recorder.deadline_misses.clone(),
            drive: recorder.drive_report(),
            recording: None,
        }
    }
}

/// Writes every file of the run directory (`latency.csv` in realtime runs only), each
/// through a temporary file renamed into place ([`crate::output`]), in the order of
/// [`RUN_FILES`]: `summary.json` first. A file that cannot be written does not stop the
/// others; returns what failed (empty: everything was written).
pub fn write_run_dir(
    dir: &Path,
    config: &Config,
    rows: &[TrajectoryRow],
    frame_latencies: &[FrameLatency],
    summary: &Summary,
) -> Vec<OutputError> {
    let json = serde_json::to_string_pretty(summary).expect("summary serializes") + "\n";
    let svg_err = |e: keepsight_report::plot::PlotError| OutputError::Write {
        path: e.path.into(),
        reason: e.reason,
    };
    let mut failed = Vec::new();
    for name in RUN_FILES {
        let path = dir.join(name);
        let result = match name {
            "summary.json" => write_bytes_atomic(&path, json.as_bytes()),
            "trajectory.csv" => write_atomic(&path, |w| Ok(write_trajectory_csv(w, rows)?)),
            "latency.csv" if config.scenario.timing == Timing::Realtime => {
                write_atomic(&path, |w| Ok(write_latency_csv(w, frame_latencies)?))
            }
            "latency.csv" => Ok(()),
            "report.md" => write_bytes_atomic(&path, report_md(config, summary).as_bytes()),
            "trajectory.svg" => figures::trajectory_svg(&path, config, rows).map_err(svg_err),
            "errors.svg" => figures::errors_svg(&path, config, rows).map_err(svg_err),
            other => unreachable!("{other} is not a run file"),
        };
        if let Err(e) = result {
            failed.push(e);
        }
    }
    failed
}

/// What the robot did, in words, for report.md and the one-line summary: the verdict and
/// the FOV-violation frames always agree.
pub fn verdict_sentence(m: &RunMetrics) -> String {
    match m.verdict {
        Verdict::Converged => "converged with the landmark in view on every frame".into(),
        Verdict::ReachedWithFovViolations => format!(
            "reached the goal but did **not** keep the landmark in view ({} FOV-violation frames)",
            m.fov_violation_frames
        ),
        Verdict::NotConverged => "did **not** converge".into(),
        Verdict::Stopped => "was stopped before the run ended".into(),
    }
}

fn report_md(config: &Config, s: &Summary) -> String {
    let m = &s.metrics;
    let mut md = String::new();
    let _ = writeln!(md, "# keepsight run: {}\n", config.scenario.name);
    let _ = writeln!(
        md,
        "Verdict: **{}**. The robot {} ({}; {} law, {} estimator, {} timing) after {:.2} s of \
         scenario time ({:.2} s wall, {} frames).\n",
        m.verdict,
        verdict_sentence(m),
        s.stop_reason,
        s.law,
        s.estimator,
        s.timing,
        m.sim_time_s,
        s.wall_time_s,
        m.frames
    );
    if let Some(r) = s.recording.as_ref().filter(|r| !r.complete) {
        let _ = writeln!(
            md,
            "The recording `{}` ended early ({}): {}. The file is closed after its last \
             complete chunk.\n",
            r.file.display(),
            r.end_reason,
            r.error.as_deref().unwrap_or("unknown reason")
        );
    }
    let _ = writeln!(md, "| metric | value |\n|---|---|");
    for (k, v) in [
        (
            "final position error",
            format!("{:.4} m", m.final_position_error_m),
        ),
        (
            "final heading error",
            format!("{:.3} deg", m.final_heading_error_deg),
        ),
        (
            "max abs phi (after first full view)",
            format!("{:.2} deg", m.max_abs_phi_deg),
        ),
        ("FOV-violation frames", m.fov_violation_frames.to_string()),
        ("path length", format!("{:.3} m", m.path_length_m)),
        (
            "shortest path (L*) from the start",
            s.planner.as_ref().map_or("n/a".into(), |p| {
                format!(
                    "{:.3} m, {} (path / L* = {:.3})",
                    p.length_m,
                    p.word,
                    m.path_length_m / p.length_m
                )
            }),
        ),
        ("mode switches", m.mode_switches.to_string()),
        ("restarts", s.restarts.to_string()),
        (
            "max stop latency",
            s.max_stop_latency_ms
                .map_or("n/a".into(), |v| format!("{v:.1} ms")),
        ),
        (
            "scheduling",
            s.tuning
                .realtime_priority
                .map_or("default".into(), |p| format!("SCHED_FIFO {p}")),
        ),
        (
            "CPU latency limit",
            s.tuning
                .cpu_latency_limit_us
                .map_or("none (kernel default)".into(), |us| format!("{us} µs")),
        ),
    ] {
        let _ = writeln!(md, "| {k} | {v} |");
    }
    let modes: Vec<&str> = m.mode_sequence.iter().map(|m| m.name()).collect();
    let _ = writeln!(md, "\nMode sequence: {}\n", modes.join(" → "));
    let _ = writeln!(
        md,
        "![trajectory](trajectory.svg)\n\n![errors](errors.svg)\n"
    );
    let _ = writeln!(
        md,
        "## Latency\n\n| hop | samples | p50 ms | p99 ms | p99.9 ms | max ms |\n|---|---|---|---|---|---|"
    );
    for (name, l) in [
        ("capture → pose", &s.latency.capture_to_pose),
        ("pose → command", &s.latency.pose_to_command),
        ("capture → command", &s.latency.capture_to_command),
        ("command → applied", &s.latency.command_to_applied),
    ] {
        match l {
            Some(l) => {
                let _ = writeln!(
                    md,
                    "| {name} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
                    l.count, l.p50_ms, l.p99_ms, l.p99_9_ms, l.max_ms
                );
            }
            None => {
                let _ = writeln!(md, "| {name} | – | – | – | – | – |");
            }
        }
    }
    if s.timing == "lockstep" {
        let _ = writeln!(
            md,
            "\nIn lockstep, capture stamps are simulated time, so only the publish-to-publish hop is a wall-clock latency."
        );
    }
    let _ = writeln!(
        md,
        "\n## CPU use (percent of one core over the run)\n\n| process | CPU % |\n|---|---|"
    );
    for (name, pct) in &s.cpu_percent_by_service {
        let _ = writeln!(md, "| {name} | {pct:.1} |");
    }
    if !s.faults.is_empty() {
        let _ = writeln!(
            md,
            "\n## Faults\n\n| service | at s | fired | stop latency ms | resumed before a stop was needed |\n|---|---|---|---|---|"
        );
        for f in &s.faults {
            let _ = writeln!(
                md,
                "| {} | {:.2} | {} | {} | {} |",
                f.service,
                f.at_s,
                f.fired,
                f.stop_latency_ms.map_or("–".into(), |v| format!("{v:.1}")),
                f.resumed_without_stop
            );
        }
    }
    if let Some(d) = &s.drive {
        let drift =
            |v: Option<f64>, unit: &str| v.map_or("–".into(), |v| format!("{v:.4} {unit}"));
        let _ = writeln!(
            md,
            "\n## Motor driver\n\nplant/state carries {} at {} Hz; serial link outages: {}, down {:.2} s in all \
             (longest {:.2} s){}; final odometry drift from the truth: {}, {}. Command publish to \
             bytes written on the port: {}.",
            d.pose_source,
            d.odometry_rate_hz.map_or("–".into(), |r| format!("{r:.1}")),
            d.link_outages,
            d.link_down_s,
            d.longest_link_down_s,
            if d.link_down_at_end {
                ", down at the end"
            } else {
                ""
            },
            drift(d.odometry_drift_m, "m"),
            drift(d.odometry_heading_drift_deg, "deg"),
            s.latency.command_to_applied.map_or("–".into(), |l| format!(
                "p50 {:.2} ms, p99 {:.2} ms",
                l.p50_ms, l.p99_ms
            )),
        );
    }
    md
}
