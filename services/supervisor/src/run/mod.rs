//! `keepsight run`: starts the five-process pipeline in a fresh run namespace, watches and
//! restarts the services, injects faults, records every topic, stops on goal / time limit /
//! Ctrl-C / unrecoverable fault, and writes the run directory.

pub mod fault;
pub mod figures;
pub use keepsight_report::frames;
pub mod in_process;
pub mod latency;
pub mod process;
pub mod recorder;
pub mod report;
pub mod restart;
pub mod services;

use crate::metrics::{ConvergenceThresholds, FinalState, evaluate_final};
use crate::tuning::cpu_latency::CpuLatencyLimit;
use fault::FaultSpec;
use keepsight_config::{Config, ConfigError};
use keepsight_ipc::{
    Participant, RunNamespace, Subscriber, WaitInput, Wake, heartbeat, monotonic_ns, run_wait_loop,
    signals,
};
use keepsight_msgs::{ControlStatus, PlantState, PoseEstimate, VelocityCommand, topics};
use keepsight_runtime::process_state::RunState;
use process::Launch;
use recorder::Recorder;
use report::{AppliedTuning, FaultReport, Summary};
use restart::{Decision, Exit, RestartTracker};
use services::{ServiceKind, locate_binary};
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::process::Child;
use std::time::{Duration, Instant};

/// What `keepsight run` was asked to do.
#[derive(Debug, Clone)]
pub struct RunRequest {
    /// The config file (passed on to every service).
    pub config_path: PathBuf,
    /// `--set` overrides (passed on to every service).
    pub overrides: Vec<String>,
    /// Output directory.
    pub out_dir: PathBuf,
    /// Faults to inject.
    pub faults: Vec<FaultSpec>,
}

/// Why a run could not be carried out.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad input: exit code 2.
    #[error(transparent)]
    BadInput(#[from] ConfigError),
    /// A service rejected its input at start (exit code 2 from it): the one line to print,
    /// exit code 2.
    #[error("{0}")]
    Rejected(String),
    /// The run failed (a service could not start, the pipeline stalled, I/O): exit code 1.
    #[error("{0}")]
    Failed(String),
    /// A stop signal (SIGINT/SIGTERM/SIGHUP) arrived while the services were starting:
    /// they were stopped and the shared memory removed; nothing was recorded, so nothing is
    /// written. Exit code 128 + the signal.
    #[error("stopped by {} during start-up; nothing was recorded", signals::signal_name(*.0))]
    Interrupted(libc::c_int),
    /// The run ended but some files of the run directory could not be written (full or
    /// read-only disk): exit code 1. The others were written completely.
    #[error("{}", .failed.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
    OutputsIncomplete {
        /// The run's summary (written to `summary.json` unless that failed too).
        summary: Box<Summary>,
        /// The files that could not be written, with why.
        failed: Vec<crate::output::OutputError>,
    },
}

/// Why the run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The controller reported the goal reached.
    GoalReached,
    /// `scenario.time_limit_s` elapsed.
    TimeLimit,
    /// SIGINT / SIGTERM / SIGHUP.
    Interrupted,
    /// A service died and will not be restarted.
    ServiceLost,
    /// No plant state for a long time although every service is alive.
    Stalled,
    /// The camera played its file to the end.
    SourceEnded,
}

impl StopReason {
    /// Stable name for `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            StopReason::GoalReached => "goal-reached",
            StopReason::TimeLimit => "time-limit",
            StopReason::Interrupted => "interrupted",
            StopReason::ServiceLost => "service-lost",
            StopReason::Stalled => "stalled",
            StopReason::SourceEnded => "source-ended",
        }
    }
}

/// One supervised service.
struct Supervised {
    kind: ServiceKind,
    launch: Launch,
    child: Option<Child>,
    ready: bool,
    restart_at: Option<Instant>,
    tracker: RestartTracker,
    /// CPU seconds of this service's processes, sampled when they are stopped.
    cpu_s: f64,
    /// Consecutive liveness checks that did not find the service's node alive.
    liveness_misses: u32,
    /// When the supervisor last saw this service become ready (CLOCK_MONOTONIC ns).
    ready_since_ns: u64,
}

/// A fault in flight.
struct ActiveFault {
    spec: FaultSpec,
    /// Plant time of the kill.
    fired_at_ns: Option<u64>,
    /// Plant time from the kill to the first state at standstill, ms.
    stopped_after_ms: Option<f64>,
    /// A command computed from a frame captured after the kill was applied before the
    /// robot had to stop (the service came back within the watchdog / pose timeout).
    resumed_without_stop: bool,
}

impl ActiveFault {
    /// Updates the fault's outcome with a plant state.
    fn observe(&mut self, s: &PlantState) {
        let Some(t) = self.fired_at_ns else { return };
        if self.stopped_after_ms.is_some() || self.resumed_without_stop || s.time_ns < t {
            return;
        }
        if s.v_mps == 0.0 && s.omega_radps == 0.0 {
            self.stopped_after_ms = Some((s.time_ns - t) as f64 * 1e-6);
        } else if s.applied_source_frame_seq != u64::MAX && s.applied_source_capture_time_ns > t {
            self.resumed_without_stop = true;
        }
    }
}

/// Runs the scenario; returns the summary written to `out_dir`.
pub fn run(request: &RunRequest, config: &Config) -> Result<Summary, RunError> {
    // First of all: from here on SIGINT/SIGTERM/SIGHUP stop the run cleanly.
    signals::install();
    let wall_start = Instant::now();
    let out = &request.out_dir;
    let logs = out.join("logs");
    // Before anything starts: a reused --out loses what an earlier run wrote there (logs
    // included), a foreign or unwritable one stops the run here.
    prepare_out_dir(out)?;
    let mut launches = Vec::new();
    for kind in ServiceKind::ALL {
        let binary = kind.binary(config);
        let program = locate_binary(&binary).ok_or_else(|| {
            let key = if kind == ServiceKind::Plant { "plant.service" } else { "(binary)" };
            ConfigError::new(
                request.config_path.display().to_string(),
                key,
                format!("no executable `{binary}` next to keepsight or on PATH; build it with `cargo build --release --workspace`"),
            )
        })?;
        launches.push((kind, program));
    }
    let run_id = RunNamespace::fresh_run_id(std::process::id());
    // A run id is always valid; what can fail is a KEEPSIGHT_IPC_DIR too long for sockets.
    let ns = RunNamespace::new(&run_id)
        .map_err(|e| RunError::Rejected(format!("{}: {e}", keepsight_ipc::IPC_BASE_ENV)))?;
    // A private base directory of this user, a fresh marked root, no world-writable shm.
    ns.create().map_err(|e| match e {
        keepsight_ipc::IpcError::BaseDir { .. } => RunError::Rejected(e.to_string()),
        e => RunError::Failed(e.to_string()),
    })?;
    let stale = ns.remove_stale_runs();
    if !stale.is_empty() {
        tracing::info!(runs = ?stale, "removed shared memory of dead earlier runs");
    }
    let result = supervise(request, config, &ns, launches, &logs, wall_start);
    // Every process of the run has exited: remove everything the namespace created.
    ns.cleanup_dead_nodes();
    if let Err(e) = ns.remove_all() {
        tracing::warn!(error = %e, "could not remove the run namespace");
    }
    result
}

fn supervise(
    request: &RunRequest,
    config: &Config,
    ns: &RunNamespace,
    launches: Vec<(ServiceKind, PathBuf)>,
    logs: &std::path::Path,
    wall_start: Instant,
) -> Result<Summary, RunError> {
    let failed = |e: keepsight_ipc::IpcError| RunError::Failed(e.to_string());
    // The run's secret: only processes started with it may publish into the run. A caller
    // that observes the run itself (the latency benchmark) may hand one in the environment.
    let token = match keepsight_ipc::Credentials::from_env()
        .map_err(failed)?
        .token
    {
        given if !given.is_none() => given,
        _ => keepsight_ipc::RunToken::generate()
            .map_err(|e| RunError::Failed(format!("cannot create the run token: {e}")))?,
    };
    let credentials = keepsight_ipc::Credentials {
        token,
        incarnation: 0,
    };
    let me = Participant::join_with(ns, "supervisor", credentials).map_err(failed)?;
    let states: Subscriber<PlantState> = me.subscriber(topics::PLANT_STATE).map_err(failed)?;
    let commands: Subscriber<VelocityCommand> =
        me.subscriber(topics::CONTROL_COMMAND).map_err(failed)?;
    let poses: Subscriber<PoseEstimate> = me.subscriber(topics::VISION_POSE).map_err(failed)?;
    let status: Subscriber<ControlStatus> =
        me.subscriber(topics::CONTROL_STATUS).map_err(failed)?;

    let mut args = vec![request.config_path.display().to_string()];
    for o in &request.overrides {
        args.push("--set".into());
        args.push(o.clone());
    }
    args.push("--run-id".into());
    args.push(ns.run_id().to_owned());
    let fifo_priority = match config.supervisor.realtime_priority {
        0 => None,
        p => match crate::tuning::affinity::fifo_permitted() {
            Ok(()) => Some(p as i32),
            Err(e) => {
                tracing::warn!(priority = p, error = %e, "SCHED_FIFO not permitted (needs CAP_SYS_NICE); services use the default scheduler");
                None
            }
        },
    };
    // Held until the run ends (the kernel also drops it if the supervisor dies).
    let cpu_latency = config.supervisor.cpu_latency_limit_us.and_then(|us| {
        CpuLatencyLimit::hold(us)
            .inspect_err(|e| {
                tracing::warn!(limit_us = us, error = %e, "CPU latency limit not applied (needs root); idle CPUs may sleep deeply");
            })
            .ok()
    });
    let tuning = AppliedTuning {
        realtime_priority: fifo_priority.map(|p| p as u32),
        cpu_latency_limit_us: cpu_latency.as_ref().map(CpuLatencyLimit::limit_us),
    };
    let mut services: Vec<Supervised> = launches
        .into_iter()
        .map(|(kind, program)| Supervised {
            kind,
            launch: Launch {
                program,
                args: args.clone(),
                log: logs.join(format!("{}.log", kind.name())),
                env: vec![
                    (keepsight_ipc::RUN_ID_ENV.into(), ns.run_id().to_owned()),
                    (keepsight_ipc::RUN_TOKEN_ENV.into(), token.to_hex()),
                ],
                fifo_priority,
            },
            child: None,
            ready: false,
            restart_at: None,
            tracker: RestartTracker::new(kind.restart(config)),
            cpu_s: 0.0,
            liveness_misses: 0,
            ready_since_ns: 0,
        })
        .collect();

    let ready_timeout = keepsight_config::duration_from_ms(config.supervisor.ready_timeout_ms);
    for i in 0..services.len() {
        let started = match signals::stop_signal() {
            Some(sig) => Err(RunError::Interrupted(sig)),
            None => start_service(
                ns,
                &request.config_path,
                &mut services[i],
                ready_timeout,
                true,
            ),
        };
        if let Err(e) = started {
            stop_all(&mut services);
            // A service that failed because start-up was interrupted is not the cause.
            return Err(match signals::stop_signal() {
                Some(sig) => RunError::Interrupted(sig),
                None => e,
            });
        }
    }
    tracing::info!(run_id = ns.run_id(), "all services ready");

    let mut recorder = Recorder::new(config);
    let mut faults: Vec<ActiveFault> = request
        .faults
        .iter()
        .map(|&spec| ActiveFault {
            spec,
            fired_at_ns: None,
            stopped_after_ms: None,
            resumed_without_stop: false,
        })
        .collect();
    let mut progress = Progress::new(config.supervisor.progress);
    let deadline = keepsight_config::duration_from_ms(config.supervisor.topic_deadline_ms);
    let mut stop: Option<StopReason> = None;
    // When the goal was first reported reached, and how long to record after it: three
    // camera periods in realtime (the frames that carry the `done` command to the plant and
    // back), none in lockstep (its frames come far faster than the supervisor's tick).
    let mut goal_seen_at: Option<Instant> = None;
    let goal_record_grace = match config.scenario.timing {
        keepsight_config::Timing::Realtime => {
            keepsight_config::duration_from_s(3.0 / config.camera.fps)
        }
        keepsight_config::Timing::Lockstep => Duration::ZERO,
    };
    // Deadline misses in a row per input (reset when it delivers), for warnings and stalls.
    let mut silent_periods = [0u32; 4];
    let mut last_liveness = Instant::now();
    let file_source = config.camera.backend == keepsight_config::CameraBackend::File;
    // Hung services: no heartbeat for this long (see `check_heartbeats`).
    let hang_timeout_ns =
        (config.supervisor.topic_deadline_ms.max(HANG_TIMEOUT_MIN_MS) * 1e6) as u64;
    // Heartbeats are judged only over time the supervisor itself was running.
    let mut watching_since_ns = monotonic_ns();
    let mut last_tick = Instant::now();
    let mut missed_frames = (config.scenario.timing == keepsight_config::Timing::Realtime
        && !file_source)
        .then(|| frames::FrameSchedule::new(config.camera.period_ns()));
    let inputs = [
        WaitInput::with_deadline(&states, deadline),
        WaitInput::with_deadline(&commands, deadline),
        WaitInput::with_deadline(&poses, deadline),
        WaitInput::with_deadline(&status, deadline),
    ];
    let exit = run_wait_loop(&inputs, Some(Duration::from_millis(20)), |wake| {
        if let Wake::Data(i) = wake {
            silent_periods[i] = 0;
        }
        match wake {
            Wake::Data(0) => {
                log_receive_error(
                    states.topic(),
                    states.drain(|s| {
                        recorder.on_state(s);
                        fire_faults(&mut faults, &mut services, s, recorder.scenario_time_s());
                        for f in faults.iter_mut() {
                            f.observe(s);
                        }
                    }),
                );
            }
            Wake::Data(1) => {
                log_receive_error(
                    commands.topic(),
                    commands.drain_with_origin(|c, o| recorder.on_command(c, o)),
                );
            }
            Wake::Data(2) => {
                log_receive_error(
                    poses.topic(),
                    poses.drain_with_origin(|p, o| {
                        if let Some(m) = missed_frames.as_mut() {
                            m.observe(p.frame_seq, p.capture_time_ns);
                        }
                        recorder.on_pose(p, o)
                    }),
                );
            }
            Wake::Data(_) => {
                log_receive_error(status.topic(), status.drain(|s| recorder.on_status(s)));
            }
            Wake::Tick => {
                if signals::take_suspend_request() {
                    suspend_run(&services);
                    watching_since_ns = monotonic_ns();
                } else if last_tick.elapsed() >= SUPERVISOR_GAP {
                    // The supervisor itself did not run for a while (stopped, starved):
                    // give the services a fresh liveness window.
                    watching_since_ns = monotonic_ns();
                }
                last_tick = Instant::now();
                let t_s = recorder.scenario_time_s();
                if let Some(reason) = watch_children(
                    ns,
                    &mut services,
                    &request.config_path,
                    wall_start,
                    file_source,
                ) {
                    stop = Some(reason);
                }
                if recorder.status.is_some_and(|s| s.goal_reached) {
                    // The status can arrive before the plant state that applies the `done`
                    // command (realtime): record a little longer so the record ends there.
                    let seen = *goal_seen_at.get_or_insert_with(Instant::now);
                    if seen.elapsed() >= goal_record_grace {
                        stop = Some(StopReason::GoalReached);
                    }
                } else if t_s >= config.scenario.time_limit_s {
                    stop = Some(StopReason::TimeLimit);
                }
                if last_liveness.elapsed() >= LIVENESS_PERIOD {
                    last_liveness = Instant::now();
                    check_node_liveness(ns, &mut services);
                }
                check_heartbeats(ns, &mut services, hang_timeout_ns, watching_since_ns);
                progress.show(&recorder, wall_start);
            }
            Wake::Deadline(i) => {
                silent_periods[i] += 1;
                recorder.deadline_misses[i] += 1;
                if silent_periods[i] == 1 {
                    tracing::warn!(
                        topic = inputs[i].source.topic_name(),
                        deadline_ms = deadline.as_millis() as u64,
                        "topic missed its deadline"
                    );
                }
                // No plant state for five deadlines while every service runs: stalled.
                if i == 0 && silent_periods[0] >= 5 && services.iter().all(|s| s.child.is_some()) {
                    stop = Some(StopReason::Stalled);
                }
            }
            Wake::PublisherDied(i) => {
                tracing::warn!(topic = inputs[i].source.topic_name(), "a publisher died");
            }
        }
        if stop.is_some() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    let stop = match exit {
        Ok(keepsight_ipc::LoopExit::Terminated) => {
            if let Some(sig) = signals::stop_signal() {
                tracing::warn!(signal = signals::signal_name(sig), "stop requested");
            }
            StopReason::Interrupted
        }
        Ok(_) => stop.unwrap_or(StopReason::Interrupted),
        Err(e) => {
            stop_all(&mut services);
            return Err(RunError::Failed(e.to_string()));
        }
    };
    progress.finish();
    stop_all(&mut services);
    // Pick up what arrived while stopping.
    log_receive_error(states.topic(), states.drain(|s| recorder.on_state(s)));
    log_receive_error(
        commands.topic(),
        commands.drain_with_origin(|c, o| recorder.on_command(c, o)),
    );
    log_receive_error(
        poses.topic(),
        poses.drain_with_origin(|p, o| {
            if let Some(m) = missed_frames.as_mut() {
                m.observe(p.frame_seq, p.capture_time_ns);
            }
            recorder.on_pose(p, o)
        }),
    );
    log_receive_error(status.topic(), status.drain(|s| recorder.on_status(s)));
    recorder.note_rejected(states.topic(), states.rejected());
    recorder.note_rejected(commands.topic(), commands.rejected());
    recorder.note_rejected(poses.topic(), poses.rejected());
    recorder.note_rejected(status.topic(), status.rejected());
    if !recorder.foreign_samples_rejected.is_empty() {
        tracing::warn!(rejected = ?recorder.foreign_samples_rejected, "samples from processes outside the run were dropped");
    }

    if recorder.gaps != recorder::Gaps::default() {
        tracing::warn!(gaps = ?recorder.gaps, "sequence gaps in the recorded topics");
    }
    let (rows, metrics) = judge(config, &recorder);
    let restarts: BTreeMap<String, u32> = services
        .iter()
        .map(|s| (s.kind.name().to_owned(), s.tracker.total))
        .collect();
    let fault_reports: Vec<FaultReport> = faults
        .iter()
        .map(|f| FaultReport {
            service: f.spec.service.name().to_owned(),
            at_s: f.spec.at_s,
            fired: f.fired_at_ns.is_some(),
            stop_latency_ms: f.stopped_after_ms,
            resumed_without_stop: f.resumed_without_stop,
        })
        .collect();
    let wall_s = wall_start.elapsed().as_secs_f64();
    let mut cpu_percent: BTreeMap<String, f64> = services
        .iter()
        .map(|s| (s.kind.name().to_owned(), 100.0 * s.cpu_s / wall_s.max(1e-9)))
        .collect();
    if let Some(own) = process::cpu_seconds(std::process::id()) {
        cpu_percent.insert("supervisor".into(), 100.0 * own / wall_s.max(1e-9));
    }
    let mut summary = Summary::new(
        config,
        ns.run_id(),
        metrics,
        stop,
        wall_start.elapsed().as_secs_f64(),
        restarts,
        fault_reports,
        cpu_percent,
        &recorder,
    );
    summary.tuning = tuning;
    summary.frames_missed = missed_frames.as_ref().map(frames::FrameSchedule::missed);
    if let Some(m) = summary.frames_missed.filter(|m| m.total > 0) {
        tracing::warn!(
            missed = m.total,
            late = m.late,
            camera_restart = m.camera_restart,
            due = m.due,
            "frames due on the camera's schedule were not captured"
        );
    }
    write_outputs(&request.out_dir, config, &rows, &recorder, summary)
}

/// Logs a failed receive (an IPC error, not a lost sample) with its topic and cause: the
/// record may miss what that drain would have delivered, and the log says so.
fn log_receive_error(topic: &str, result: Result<usize, keepsight_ipc::IpcError>) {
    if let Err(e) = result {
        tracing::error!(topic, error = %e, "receiving failed; the record may miss samples of this topic");
    }
}

/// Readies `--out` before anything starts: a reused one loses what an earlier run wrote there
/// (logs included); a foreign or unwritable one stops the run here.
pub(crate) fn prepare_out_dir(out: &std::path::Path) -> Result<(), RunError> {
    let files = crate::output::run_dir_files();
    crate::output::prepare_dir(out, &files, &crate::output::known_outputs()).map_err(|e| match e {
        crate::output::OutputError::Refused { .. } => RunError::Rejected(e.to_string()),
        crate::output::OutputError::Write { .. } => RunError::Failed(e.to_string()),
    })
}

/// The record of a finished run, however it ran (five processes or `--in-process`): the rows
/// up to where the run logically ended, and the metrics, with `converged` judged on the
/// plant's true final state rather than on the recorded rows.
pub(crate) fn judge(
    config: &Config,
    recorder: &Recorder,
) -> (
    Vec<crate::trajectory::TrajectoryRow>,
    crate::metrics::RunMetrics,
) {
    let mut rows = recorder.rows(config);
    crate::trajectory::end_at_logical_stop(&mut rows, config.scenario.time_limit_s);
    let goal_reached = recorder.status.is_some_and(|s| s.goal_reached);
    let final_state = recorder
        .final_state(config.scenario.time_limit_s)
        .map(|s| FinalState {
            pose: s.pose,
            at_rest: s.v_mps == 0.0 && s.omega_radps == 0.0,
        });
    let metrics = evaluate_final(
        &rows,
        final_state.as_ref(),
        &config.scenario.goal.to_pose(),
        goal_reached,
        &ConvergenceThresholds::for_config(config),
    );
    (rows, metrics)
}

/// Writes the run directory (summary first); the files that could not be written make the
/// result [`RunError::OutputsIncomplete`] (exit 1), the others are complete.
pub(crate) fn write_outputs(
    out: &std::path::Path,
    config: &Config,
    rows: &[crate::trajectory::TrajectoryRow],
    recorder: &Recorder,
    summary: Summary,
) -> Result<Summary, RunError> {
    let failed = report::write_run_dir(out, config, rows, &recorder.frame_latencies(), &summary);
    if failed.is_empty() {
        Ok(summary)
    } else {
        Err(RunError::OutputsIncomplete {
            summary: Box::new(summary),
            failed,
        })
    }
}

/// Starts (or restarts) a service; when `wait` is set, blocks until it is ready.
fn start_service(
    ns: &RunNamespace,
    config_path: &std::path::Path,
    s: &mut Supervised,
    ready_timeout: Duration,
    wait: bool,
) -> Result<(), RunError> {
    let marker = keepsight_runtime::ready_file(ns, s.kind.name());
    let _ = std::fs::remove_file(&marker);
    next_incarnation(&mut s.launch.env);
    let mut child = process::spawn(&s.launch).map_err(|e| {
        RunError::Failed(format!(
            "cannot start {} ({}): {e}",
            s.kind.name(),
            s.launch.program.display()
        ))
    })?;
    s.ready = false;
    if wait {
        if let Err(why) = process::wait_ready(&marker, &mut child, ready_timeout) {
            let code = child.try_wait().ok().flatten().and_then(|st| st.code());
            let _ = process::stop(&mut child, Duration::from_millis(500));
            let last = last_log_line(&s.launch.log);
            let line = format!("service {} {why}: {last}", s.kind.name());
            return Err(if code == Some(2) {
                RunError::Rejected(format!(
                    "{}: rejected by {}: {}",
                    config_path.display(),
                    s.launch
                        .program
                        .file_name()
                        .map_or_else(|| s.kind.name().into(), |n| n.to_string_lossy()),
                    last.split_once(": ")
                        .map_or(last.as_str(), |(_, rest)| rest)
                ))
            } else {
                RunError::Failed(line)
            });
        }
        s.ready = true;
        s.ready_since_ns = monotonic_ns();
    }
    tracing::info!(service = s.kind.name(), pid = child.id(), "started");
    s.child = Some(child);
    Ok(())
}

/// Sets the service's [`keepsight_ipc::INCARNATION_ENV`] for its next start: 0 for the first,
/// one more than the previous start's for each restart.
fn next_incarnation(env: &mut Vec<(String, String)>) {
    let key = keepsight_ipc::INCARNATION_ENV;
    match env.iter_mut().find(|(k, _)| k == key) {
        Some((_, v)) => *v = (v.parse::<u32>().unwrap_or(0) + 1).to_string(),
        None => env.push((key.to_owned(), "0".to_owned())),
    }
}

fn last_log_line(path: &std::path::Path) -> String {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| cause_line(&t))
        .unwrap_or_else(|| "no output".into())
}

/// The line of a service's log that says why it stopped: the last non-empty line, skipping
/// Rust's "run with RUST_BACKTRACE" hint; a panic message is prefixed with "panicked: ".
fn cause_line(log: &str) -> Option<String> {
    let lines: Vec<&str> = log
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with("note: run with `RUST_BACKTRACE"))
        .collect();
    let last = lines.last()?;
    let after_panic = lines.len() >= 2 && lines[lines.len() - 2].contains("' panicked at ");
    Some(if after_panic {
        format!("panicked: {last}")
    } else {
        (*last).to_owned()
    })
}

/// Kills services whose fault time has come (checked on every plant state, so the kill
/// lands on the frame where scenario time `t_s` passes the fault time).
fn fire_faults(
    faults: &mut [ActiveFault],
    services: &mut [Supervised],
    state: &PlantState,
    t_s: f64,
) {
    for f in faults
        .iter_mut()
        .filter(|f| f.fired_at_ns.is_none() && t_s >= f.spec.at_s)
    {
        if let Some(s) = services.iter_mut().find(|s| s.kind == f.spec.service)
            && let Some(child) = &s.child
        {
            process::signal(child, libc::SIGKILL);
            f.fired_at_ns = Some(state.time_ns);
            tracing::warn!(
                service = s.kind.name(),
                at_s = t_s,
                "fault injected: SIGKILL"
            );
        }
    }
}

/// Reaps exited services, applies restart policies and starts due restarts; returns a stop
/// reason when a needed service will not come back.
fn watch_children(
    ns: &RunNamespace,
    services: &mut [Supervised],
    config_path: &std::path::Path,
    wall_start: Instant,
    file_source: bool,
) -> Option<StopReason> {
    let now_s = wall_start.elapsed().as_secs_f64();
    for s in services.iter_mut() {
        if let Some(child) = s.child.as_mut()
            && let Ok(Some(status)) = child.try_wait()
        {
            s.child = None;
            if s.kind == ServiceKind::Camera && status.code() == Some(0) && file_source {
                tracing::info!("the camera reached the end of its file");
                return Some(StopReason::SourceEnded);
            }
            // Only the supervisor ends a service while the run goes on, so any exit now, even
            // with code 0 (e.g. someone else's SIGTERM), is a failure of that service.
            let exit = match status.code() {
                Some(2) => Exit::BadInput,
                _ => Exit::Failure,
            };
            tracing::warn!(service = s.kind.name(), %status, "service exited while the run was going");
            // Free the dead process's ports (e.g. the single control/command publisher).
            ns.cleanup_dead_nodes();
            match s.tracker.on_exit(exit, now_s) {
                Decision::Restart(backoff) => s.restart_at = Some(Instant::now() + backoff),
                Decision::GiveUp(why) => {
                    tracing::error!(service = s.kind.name(), "not restarted: {why}");
                    return Some(StopReason::ServiceLost);
                }
            }
        }
        if let Some(at) = s.restart_at
            && Instant::now() >= at
        {
            s.restart_at = None;
            if let Err(e) = start_service(ns, config_path, s, Duration::ZERO, false) {
                tracing::error!(service = s.kind.name(), error = %e, "restart failed");
                return Some(StopReason::ServiceLost);
            }
        }
        if !s.ready
            && s.child.is_some()
            && keepsight_runtime::ready_file(ns, s.kind.name()).exists()
        {
            s.ready = true;
            s.ready_since_ns = monotonic_ns();
            tracing::info!(service = s.kind.name(), "ready again");
        }
    }
    None
}

/// How often the supervisor checks the services' iceoryx2 nodes.
const LIVENESS_PERIOD: Duration = Duration::from_secs(1);

/// A ready service whose process runs but whose iceoryx2 node is gone (or reported dead) on
/// two checks in a row is hung or half-crashed: kill it, so its restart policy takes over.
fn check_node_liveness(ns: &RunNamespace, services: &mut [Supervised]) {
    let nodes = ns.nodes();
    for s in services.iter_mut().filter(|s| s.ready) {
        let Some(child) = &s.child else { continue };
        let pid = child.id() as i32;
        if nodes.iter().any(|n| n.alive && n.pid == Some(pid)) {
            s.liveness_misses = 0;
            continue;
        }
        s.liveness_misses += 1;
        if s.liveness_misses >= 2 {
            tracing::error!(
                service = s.kind.name(),
                pid,
                "its iceoryx2 node is not alive; killing it"
            );
            process::signal(child, libc::SIGKILL);
            s.liveness_misses = 0;
        }
    }
}

/// Shortest hang timeout, ms (a heartbeat is written at least every 200 ms).
const HANG_TIMEOUT_MIN_MS: f64 = 500.0;
/// How long a service stopped by a signal (SIGSTOP; not a debugger) may stay silent before
/// it counts as hung.
const STOPPED_GRACE_NS: u64 = 5_000_000_000;
/// A gap this long between two of the supervisor's own ticks means it was not running.
const SUPERVISOR_GAP: Duration = Duration::from_secs(1);

/// A ready service whose heartbeat (see [`keepsight_ipc::heartbeat`]) is older than
/// `timeout_ns` (stuck in a callback), or [`STOPPED_GRACE_NS`] when it is stopped by a
/// signal, is hung; one that a debugger holds is not judged. Kill a hung one with
/// SIGKILL so its restart policy applies, as for a dead one. Time before `watching_since_ns`
/// (when the supervisor itself was not running) does not count.
fn check_heartbeats(
    ns: &RunNamespace,
    services: &mut [Supervised],
    timeout_ns: u64,
    watching_since_ns: u64,
) {
    let now = monotonic_ns();
    for s in services.iter_mut().filter(|s| s.ready) {
        let Some(child) = &s.child else { continue };
        let beat =
            heartbeat::read(&keepsight_runtime::heartbeat_file(ns, s.kind.name())).unwrap_or(0);
        let since = beat.max(watching_since_ns).max(s.ready_since_ns);
        // A debugger holding the service is deliberate: never hung. A service stopped by a
        // signal (SIGSTOP) gets a longer grace, so a short stop and continue costs nothing
        // while one stopped for good is still restarted.
        let limit_ns = match keepsight_runtime::process_state::run_state(child.id()) {
            Some(RunState::Traced) => continue,
            Some(RunState::Stopped) => timeout_ns.max(STOPPED_GRACE_NS),
            _ => timeout_ns,
        };
        if now.saturating_sub(since) > limit_ns {
            tracing::error!(
                service = s.kind.name(),
                pid = child.id(),
                silent_ms = now.saturating_sub(beat.max(s.ready_since_ns)) / 1_000_000,
                "hung: no heartbeat; killing it"
            );
            process::signal(child, libc::SIGKILL);
            // Not judged again until it is ready again.
            s.ready = false;
        }
    }
}

/// Ctrl-Z: pauses the whole run like one job. The services (in their own process groups,
/// so the terminal does not stop them) get SIGSTOP, then the supervisor stops itself; on
/// SIGCONT (`fg`) it continues them.
fn suspend_run(services: &[Supervised]) {
    tracing::info!("suspended (Ctrl-Z): stopping the services; `fg` continues the run");
    for s in services.iter().rev() {
        if let Some(child) = &s.child {
            process::signal(child, libc::SIGSTOP);
        }
    }
    // SAFETY: raise has no preconditions; the process stops here until SIGCONT.
    unsafe {
        libc::raise(libc::SIGSTOP);
    }
    for s in services.iter() {
        if let Some(child) = &s.child {
            process::signal(child, libc::SIGCONT);
        }
    }
    tracing::info!("continued");
}

/// Stops every service, the plant first (reverse start order), noting their CPU time.
fn stop_all(services: &mut [Supervised]) {
    for s in services.iter_mut().rev() {
        if let Some(mut child) = s.child.take() {
            s.cpu_s += process::cpu_seconds(child.id()).unwrap_or(0.0);
            process::stop(&mut child, Duration::from_secs(3));
        }
    }
}

/// The live progress line on stderr.
struct Progress {
    enabled: bool,
    tty: bool,
    last: Option<Instant>,
    last_frames: u64,
}

impl Progress {
    fn new(enabled: bool) -> Self {
        Progress {
            enabled,
            tty: std::io::stderr().is_terminal(),
            last: None,
            last_frames: 0,
        }
    }

    fn show(&mut self, r: &Recorder, wall_start: Instant) {
        let every = if self.tty {
            Duration::from_millis(250)
        } else {
            Duration::from_secs(5)
        };
        if !self.enabled || self.last.is_some_and(|t| t.elapsed() < every) {
            return;
        }
        let dt = self
            .last
            .map_or(wall_start.elapsed(), |t| t.elapsed())
            .as_secs_f64();
        let frames = r.states().len() as u64;
        let fps = frames.saturating_sub(self.last_frames) as f64 / dt.max(1e-6);
        self.last = Some(Instant::now());
        self.last_frames = frames;
        let (mode, e_r, e_theta) = r.status.map_or(("starting", 0.0, 0.0), |s| {
            (s.mode.name(), s.e_r_m, s.e_theta_rad.to_degrees())
        });
        let lat = r
            .latency
            .capture_to_command
            .summary()
            .or(r.latency.pose_to_command.summary())
            .map_or(String::new(), |l| {
                format!("  latency p50 {:.2} ms p99 {:.2} ms", l.p50_ms, l.p99_ms)
            });
        let line = format!(
            "t={:7.2}s  {:<20} e_r={:+.3} m  e_theta={:+7.2} deg  {:5.1} fps{lat}",
            r.scenario_time_s(),
            mode,
            e_r,
            e_theta,
            fps
        );
        let mut err = std::io::stderr().lock();
        if self.tty {
            let _ = write!(err, "\r\x1b[2K{line}");
        } else {
            let _ = writeln!(err, "{line}");
        }
        let _ = err.flush();
    }

    fn finish(&self) {
        if self.enabled && self.tty && self.last.is_some() {
            let _ = writeln!(std::io::stderr());
        }
    }
}

#[cfg(test)]
mod cause_line_tests {
    #[test]
    fn a_panic_is_quoted_not_the_backtrace_hint() {
        let log = "INFO starting\nthread 'main' panicked at src/main.rs:2:5:\n\
                   cannot convert float seconds to Duration: value is too big\n\
                   note: run with `RUST_BACKTRACE=1` environment variable to display a backtrace\n";
        assert_eq!(
            super::cause_line(log).unwrap(),
            "panicked: cannot convert float seconds to Duration: value is too big"
        );
        assert_eq!(
            super::cause_line("a\nb: bad key\n\n").unwrap(),
            "b: bad key"
        );
        assert_eq!(super::cause_line("\n"), None);
    }
}
