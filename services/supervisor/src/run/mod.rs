//! `keepsight run`: starts the five-process pipeline in a fresh run namespace, watches and
//! restarts the services, injects faults, records every topic, stops on goal / time limit /
//! Ctrl-C / unrecoverable fault, and writes the run directory.

pub mod fault;
pub mod figures;
pub mod in_process;
pub mod latency;
pub mod process;
pub mod recorder;
pub mod report;
pub mod restart;
pub mod services;

use crate::metrics::{ConvergenceThresholds, evaluate};
use crate::tuning::cpu_latency::CpuLatencyLimit;
use fault::FaultSpec;
use keepsight_config::{Config, ConfigError};
use keepsight_ipc::{Participant, RunNamespace, Subscriber, WaitInput, Wake, run_wait_loop};
use keepsight_msgs::{ControlStatus, PlantState, PoseEstimate, VelocityCommand, topics};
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
}

/// Why the run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The controller reported the goal reached.
    GoalReached,
    /// `scenario.time_limit_s` elapsed.
    TimeLimit,
    /// SIGINT / SIGTERM.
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
    let wall_start = Instant::now();
    let out = &request.out_dir;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| {
        ConfigError::new(
            "--out",
            out.display().to_string(),
            format!("cannot create the output directory: {e}"),
        )
    })?;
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
    let me = Participant::join(ns, "supervisor").map_err(failed)?;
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
                env: vec![(keepsight_ipc::RUN_ID_ENV.into(), ns.run_id().to_owned())],
                fifo_priority,
            },
            child: None,
            ready: false,
            restart_at: None,
            tracker: RestartTracker::new(kind.restart(config)),
            cpu_s: 0.0,
            liveness_misses: 0,
        })
        .collect();

    let ready_timeout = Duration::from_secs_f64(config.supervisor.ready_timeout_ms * 1e-3);
    for s in services.iter_mut() {
        if let Err(e) = start_service(ns, &request.config_path, s, ready_timeout, true) {
            stop_all(&mut services);
            return Err(e);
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
    let deadline = Duration::from_secs_f64(config.supervisor.topic_deadline_ms * 1e-3);
    let mut stop: Option<StopReason> = None;
    // Deadline misses in a row per input (reset when it delivers), for warnings and stalls.
    let mut silent_periods = [0u32; 4];
    let mut last_liveness = Instant::now();
    let file_source = config.camera.backend == keepsight_config::CameraBackend::File;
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
                let _ = states.drain(|s| {
                    recorder.on_state(s);
                    fire_faults(&mut faults, &mut services, s, recorder.scenario_time_s());
                    for f in faults.iter_mut() {
                        f.observe(s);
                    }
                });
            }
            Wake::Data(1) => {
                let _ = commands.drain(|c| recorder.on_command(c));
            }
            Wake::Data(2) => {
                let _ = poses.drain(|p| recorder.on_pose(p));
            }
            Wake::Data(_) => {
                let _ = status.drain(|s| recorder.on_status(s));
            }
            Wake::Tick => {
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
                    stop = Some(StopReason::GoalReached);
                } else if t_s >= config.scenario.time_limit_s {
                    stop = Some(StopReason::TimeLimit);
                }
                if last_liveness.elapsed() >= LIVENESS_PERIOD {
                    last_liveness = Instant::now();
                    check_node_liveness(ns, &mut services);
                }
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
        Ok(keepsight_ipc::LoopExit::Terminated) => StopReason::Interrupted,
        Ok(_) => stop.unwrap_or(StopReason::Interrupted),
        Err(e) => {
            stop_all(&mut services);
            return Err(RunError::Failed(e.to_string()));
        }
    };
    progress.finish();
    stop_all(&mut services);
    // Pick up what arrived while stopping.
    let _ = states.drain(|s| recorder.on_state(s));
    let _ = commands.drain(|c| recorder.on_command(c));
    let _ = poses.drain(|p| recorder.on_pose(p));
    let _ = status.drain(|s| recorder.on_status(s));

    if recorder.gaps != recorder::Gaps::default() {
        tracing::warn!(gaps = ?recorder.gaps, "sequence gaps in the recorded topics");
    }
    let mut rows = recorder.rows(config);
    crate::trajectory::end_at_logical_stop(&mut rows, config.scenario.time_limit_s);
    let goal_reached = recorder.status.is_some_and(|s| s.goal_reached);
    let metrics = evaluate(
        &rows,
        &config.scenario.goal.to_pose(),
        goal_reached,
        &ConvergenceThresholds::for_config(config),
    );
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
    report::write_run_dir(
        &request.out_dir,
        config,
        &rows,
        &recorder.frame_latencies(),
        &summary,
    )
    .map_err(RunError::Failed)?;
    Ok(summary)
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
    }
    tracing::info!(service = s.kind.name(), pid = child.id(), "started");
    s.child = Some(child);
    Ok(())
}

fn last_log_line(path: &std::path::Path) -> String {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| {
            t.lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .map(str::to_owned)
        })
        .unwrap_or_else(|| "no output".into())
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
            let exit = match status.code() {
                Some(0) => Exit::Success,
                Some(2) => Exit::BadInput,
                _ => Exit::Failure,
            };
            if s.kind == ServiceKind::Camera && exit == Exit::Success && file_source {
                tracing::info!("the camera reached the end of its file");
                return Some(StopReason::SourceEnded);
            }
            tracing::warn!(service = s.kind.name(), %status, "service exited");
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
            eprintln!();
        }
    }
}
