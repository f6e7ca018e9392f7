//! `keepsight run`: starts the five-process pipeline in a fresh run namespace, watches and
//! restarts the services, injects faults, records every topic, stops on goal / time limit /
//! Ctrl-C / unrecoverable fault, and writes the run directory.
//!
//! The parts: [`process_set`] (the services, restarts, liveness), [`fault`] (the fault
//! injector), [`stop_policy`] (when the run ends), [`taps`] (what the supervisor records),
//! [`progress`] (the progress line); [`supervise`] wires them into one wait loop.

pub use keepsight_report::drive as drive_report;
pub mod error;
pub mod fault;
pub mod figures;
pub use keepsight_report::frames;
pub mod in_process;
pub use keepsight_report::latency;
pub use keepsight_runtime::process;
pub mod process_set;
pub mod progress;
pub mod recorder;
pub mod recording;
pub mod report;
pub mod restart;
pub mod services;
pub mod stop_policy;
pub mod taps;

pub use error::RunError;
pub use stop_policy::StopReason;

use crate::metrics::{ConvergenceThresholds, FinalState, evaluate_final};
use crate::tuning::cpu_latency::CpuLatencyLimit;
use fault::{FaultInjector, FaultSpec};
use keepsight_config::{Config, ConfigError};
use keepsight_ipc::{LoopExit, Participant, RunNamespace, monotonic_ns, run_wait_loop, signals};
use process::Launch;
use process_set::ProcessSet;
use progress::Progress;
use recorder::Recorder;
use report::{AppliedTuning, Summary};
use services::{ServiceKind, locate_binary};
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use stop_policy::StopPolicy;
use taps::{Tap, Taps};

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
    /// `--record FILE.mcap`: record the run there.
    pub record: Option<PathBuf>,
    /// `--live ADDR`: serve the run to Foxglove there.
    pub live: Option<std::net::SocketAddr>,
}

/// Shortest hang timeout, ms (a heartbeat is written at least every 200 ms).
const HANG_TIMEOUT_MIN_MS: f64 = 500.0;
/// A gap this long between two of the supervisor's own ticks means it was not running.
const SUPERVISOR_GAP: Duration = Duration::from_secs(1);
/// The supervisor's tick: restarts, stop policy, liveness, progress.
const TICK: Duration = Duration::from_millis(20);

/// Runs the scenario; returns the summary written to `out_dir`.
pub fn run(request: &RunRequest, config: &Config) -> Result<Summary, RunError> {
    // First of all: from here on SIGINT/SIGTERM/SIGHUP stop the run cleanly.
    signals::install();
    let wall_start = Instant::now();
    // Before anything starts: a reused --out loses what an earlier run wrote there (logs
    // included), a foreign or unwritable one stops the run here.
    prepare_out_dir(&request.out_dir)?;
    let programs = locate_programs(request, config)?;
    let run_id = RunNamespace::fresh_run_id(std::process::id());
    // A run id is always valid; what can fail is a KEEPSIGHT_IPC_DIR too long for sockets.
    let ns = RunNamespace::new(&run_id).map_err(RunError::IpcBase)?;
    // A private base directory of this user, a fresh marked root, no world-writable shm.
    ns.create().map_err(|e| match e {
        keepsight_ipc::IpcError::BaseDir { .. } => RunError::IpcBase(e),
        source => RunError::Ipc {
            context: "creating the run namespace",
            source,
        },
    })?;
    let stale = ns.remove_stale_runs();
    if !stale.is_empty() {
        tracing::info!(runs = ?stale, "removed shared memory of dead earlier runs");
    }
    let result = supervise(request, config, &ns, programs, wall_start);
    // Every process of the run has exited: remove everything the namespace created.
    ns.cleanup_dead_nodes();
    if let Err(e) = ns.remove_all() {
        tracing::warn!(error = %e, "could not remove the run namespace");
    }
    result
}

/// Every service's executable, or the config key that names a missing one.
fn locate_programs(
    request: &RunRequest,
    config: &Config,
) -> Result<Vec<(ServiceKind, PathBuf)>, RunError> {
    ServiceKind::of_run(config)
        .into_iter()
        .map(|kind| {
            let binary = kind.binary(config);
            let program = locate_binary(&binary).ok_or_else(|| {
                let key = if kind == ServiceKind::Plant {
                    "plant.service"
                } else {
                    "(binary)"
                };
                ConfigError::new(
                    request.config_path.display().to_string(),
                    key,
                    format!(
                        "no executable `{binary}` next to keepsight or on PATH; {}",
                        keepsight_runtime::build_hint()
                    ),
                )
            })?;
            Ok((kind, program))
        })
        .collect()
}

/// The run's secret: only processes started with it may publish into the run. A caller that
/// observes the run itself (the latency benchmark) may hand one in the environment.
fn run_credentials(
    config: &Config,
    config_path: &Path,
) -> Result<keepsight_ipc::Credentials, RunError> {
    let mut given = keepsight_ipc::Credentials::from_env()
        .map_err(RunError::ipc("reading the run credentials"))?
        .token;
    // A split pipeline's halves share the token of `link.token_file`.
    if let Some(file) = &config.link.token_file {
        let bad = |reason: String| {
            ConfigError::new(config_path.display().to_string(), "link.token_file", reason)
        };
        let text = keepsight_config::read_secret_file(file).map_err(bad)?;
        given = keepsight_ipc::RunToken::from_hex(text.trim())
            .map_err(|e| bad(format!("{}: {e}", file.display())))?;
    }
    let token = match given {
        given if !given.is_none() => given,
        _ => keepsight_ipc::RunToken::generate().map_err(RunError::Token)?,
    };
    Ok(keepsight_ipc::Credentials {
        token,
        incarnation: 0,
    })
}

/// Scheduling tuning the config asks for, as far as this process may apply it. The CPU
/// latency limit is held until the returned guard drops (the kernel also drops it if the
/// supervisor dies).
fn apply_tuning(config: &Config) -> (AppliedTuning, Option<CpuLatencyLimit>) {
    let fifo_priority = match config.supervisor.realtime_priority {
        0 => None,
        p => match crate::tuning::affinity::fifo_permitted() {
            Ok(()) => Some(p),
            Err(e) => {
                tracing::warn!(priority = p, error = %e, "SCHED_FIFO not permitted (needs CAP_SYS_NICE); services use the default scheduler");
                None
            }
        },
    };
    let cpu_latency = config.supervisor.cpu_latency_limit_us.and_then(|us| {
        CpuLatencyLimit::hold(us)
            .inspect_err(|e| {
                tracing::warn!(limit_us = us, error = %keepsight_runtime::ErrorChain(e), "CPU latency limit not applied (needs root); idle CPUs may sleep deeply");
            })
            .ok()
    });
    let lockstep = config.scenario.timing == keepsight_config::Timing::Lockstep;
    let tuning = AppliedTuning {
        realtime_priority: fifo_priority,
        cpu_latency_limit_us: cpu_latency.as_ref().map(CpuLatencyLimit::limit_us),
        lock_memory: config.supervisor.lock_memory,
        lockstep_cpu: (lockstep && config.supervisor.lockstep_shared_cpu)
            .then(|| {
                let allowed = crate::tuning::affinity::allowed_cpus();
                crate::tuning::affinity::shared_cpu_for_run(&allowed, std::process::id())
            })
            .flatten(),
    };
    (tuning, cpu_latency)
}

/// How to start each service: the config, the overrides and the run id as arguments, the
/// run id and token in the environment, a log file in `out/logs`.
fn launches(
    request: &RunRequest,
    ns: &RunNamespace,
    credentials: &keepsight_ipc::Credentials,
    tuning: &AppliedTuning,
    programs: Vec<(ServiceKind, PathBuf)>,
) -> Vec<(ServiceKind, Launch)> {
    let mut args = vec![request.config_path.display().to_string()];
    for o in &request.overrides {
        args.push("--set".into());
        args.push(o.clone());
    }
    args.push("--run-id".into());
    args.push(ns.run_id().to_owned());
    let logs = request.out_dir.join("logs");
    programs
        .into_iter()
        .map(|(kind, program)| {
            let launch = Launch {
                program,
                args: args.clone(),
                log: logs.join(format!("{}.log", kind.name())),
                env: vec![
                    (keepsight_ipc::RUN_ID_ENV.into(), ns.run_id().to_owned()),
                    (
                        keepsight_ipc::RUN_TOKEN_ENV.into(),
                        credentials.token.to_hex(),
                    ),
                ],
                fifo_priority: tuning.realtime_priority.map(|p| p as i32),
                // The link is not part of the lockstep chain.
                cpu: tuning.lockstep_cpu.filter(|_| kind != ServiceKind::Link),
            };
            (kind, launch)
        })
        .collect()
}

/// Starts the services, runs the wait loop until the stop policy, a lost service or a stop
/// signal ends the run, stops the services and writes the run directory.
fn supervise(
    request: &RunRequest,
    config: &Config,
    ns: &RunNamespace,
    programs: Vec<(ServiceKind, PathBuf)>,
    wall_start: Instant,
) -> Result<Summary, RunError> {
    let credentials = run_credentials(config, &request.config_path)?;
    for warning in config.link.warnings() {
        tracing::warn!("{warning}");
    }
    let me = Participant::join_with(ns, "supervisor", credentials)
        .map_err(RunError::ipc("joining the run namespace"))?;
    let recording = recording::start(request, config, ns, credentials)?;
    let taps = Taps::open(&me, config.emulated(), config.scenario.timing)?;
    let (tuning, _cpu_latency) = apply_tuning(config);
    let launches = launches(request, ns, &credentials, &tuning, programs);
    let mut processes = ProcessSet::new(ns, &request.config_path, config, launches);
    let files = (request.config_path.as_path(), request.out_dir.as_path());
    let mut hooks = keepsight_live::RunHooks::start(ns, config, files, request.live, credentials)?;
    processes.start_all(keepsight_config::duration_from_ms(
        config.supervisor.ready_timeout_ms,
    ))?;
    tracing::info!(run_id = ns.run_id(), "all services ready");
    let mut service_manager = crate::service_manager::ServiceManager::from_env();
    service_manager.ready(ns.run_id());

    let mut recorder = Recorder::new(config);
    let motor_faults = request
        .faults
        .iter()
        .any(|f| f.target == fault::FaultTarget::MotorLink)
        .then(|| me.publisher(keepsight_msgs::topics::MOTOR_FAULT))
        .transpose()
        .map_err(RunError::ipc("opening motor/fault"))?;
    let mut faults = FaultInjector::new(
        &request.faults,
        motor_faults,
        config.motor.link_outage_s,
        config.scenario.timing == keepsight_config::Timing::Realtime,
    );
    let mut progress = Progress::new(config.supervisor.progress);
    let mut policy = StopPolicy::new(config);
    let deadline = keepsight_config::duration_from_ms(config.supervisor.topic_deadline_ms);
    let mut stop: Option<StopReason> = None;
    // Hung services: no heartbeat for this long (see `ProcessSet::check_heartbeats`).
    let hang_timeout_ns =
        (config.supervisor.topic_deadline_ms.max(HANG_TIMEOUT_MIN_MS) * 1e6) as u64;
    // Heartbeats are judged only over time the supervisor itself was running.
    let mut watching_since_ns = monotonic_ns();
    let mut last_tick = Instant::now();
    let file_source = config.camera.backend == keepsight_config::CameraBackend::File;
    let mut missed_frames = (config.scenario.timing == keepsight_config::Timing::Realtime
        && !file_source)
        .then(|| frames::FrameSchedule::new(config.camera.period_ns()));
    let active_taps = taps.active();
    let mut silence = taps::SilenceWatch::new(deadline, Instant::now());
    let mut next_tick = Instant::now();
    let poll = taps::poll_interval(config.scenario.timing);
    let exit = run_wait_loop::<Tap>(&taps.wake_inputs(), Some(poll), |_wake| {
        let now = Instant::now();
        for &tap in &active_taps {
            let received = taps.drain(tap, &mut recorder, missed_frames.as_mut(), |s, r| {
                faults.on_state(&processes, s, r.scenario_time_s())
            });
            if received > 0 {
                policy.on_data(tap);
                silence.heard(tap, now);
            }
        }
        faults.batch_done();
        for tap in silence.overdue(now) {
            recorder.on_deadline_miss(tap);
            let (in_a_row, stalled) = policy.on_deadline(tap, processes.all_running());
            if in_a_row == 1 {
                tracing::warn!(
                    topic = tap.topic_name(),
                    deadline_ms = deadline.as_millis() as u64,
                    "topic missed its deadline"
                );
            }
            stop = stop.or(stalled);
        }
        if now >= next_tick {
            next_tick = now + TICK;
            service_manager.progress(recorder.states().len() as u64);
            if signals::take_suspend_request() {
                processes.suspend();
                watching_since_ns = monotonic_ns();
            } else if last_tick.elapsed() >= SUPERVISOR_GAP {
                // The supervisor itself did not run for a while (stopped, starved):
                // give the services a fresh liveness window.
                watching_since_ns = monotonic_ns();
            }
            last_tick = Instant::now();
            let goal_reached = recorder.status.is_some_and(|s| s.goal_reached);
            let lost = processes.watch(wall_start);
            hooks.update(processes.service_infos());
            // The goal or the time limit, when due, is the reason even if a service was
            // lost on the same tick.
            let due = policy
                .on_tick(goal_reached, recorder.scenario_time_s())
                .or(lost);
            stop = stop.or(due);
            processes.check_heartbeats(hang_timeout_ns, watching_since_ns);
            progress.show(&recorder, wall_start);
        }
        if stop.is_some() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    let stop = match exit {
        Ok(LoopExit::Terminated) => {
            if let Some(sig) = signals::stop_signal() {
                tracing::warn!(signal = signals::signal_name(sig), "stop requested");
            }
            StopReason::Interrupted
        }
        Ok(LoopExit::Stopped) => stop.unwrap_or(StopReason::Interrupted),
        Err(source) => {
            service_manager.stopping();
            processes.stop_all();
            return Err(RunError::Ipc {
                context: "waiting for the run's topics",
                source,
            });
        }
    };
    progress.finish();
    service_manager.stopping();
    hooks.sample_memory(&processes.service_infos(), true);
    processes.stop_all();
    let live = hooks.stop_live();
    // Pick up what arrived while stopping.
    for tap in taps.active() {
        taps.drain(tap, &mut recorder, missed_frames.as_mut(), |_, _| {});
    }
    taps.note_rejected(&mut recorder);
    let recording = recording::finish(recording, stop, config, request.record.as_ref());
    let network_rejected = keepsight_runtime::network_rejections::read_rejections(ns);
    if !network_rejected.is_empty() {
        tracing::warn!(
            "samples from the network were rejected by the link: {}",
            keepsight_runtime::network_rejections::summary_line(&network_rejected)
        );
    }
    if !recorder.foreign_samples_rejected.is_empty() {
        tracing::warn!(rejected = ?recorder.foreign_samples_rejected, "samples from processes outside the run were dropped");
    }
    if recorder.gaps != recorder::Gaps::default() {
        tracing::warn!(gaps = ?recorder.gaps, "sequence gaps in the recorded topics");
    }
    let (rows, metrics) = judge(config, &recorder);
    let wall_s = wall_start.elapsed().as_secs_f64();
    let mut cpu_percent: BTreeMap<String, f64> = processes
        .cpu_seconds()
        .into_iter()
        .map(|(name, s)| (name, 100.0 * s / wall_s.max(1e-9)))
        .collect();
    if let Some(own) = process::cpu_seconds(std::process::id()) {
        cpu_percent.insert("supervisor".into(), 100.0 * own / wall_s.max(1e-9));
    }
    let mut summary = Summary::new(
        config,
        ns.run_id(),
        metrics,
        stop,
        wall_s,
        processes.restarts(),
        faults.reports(),
        cpu_percent,
        &recorder,
    );
    summary.tuning = tuning;
    summary.network_samples_rejected = network_rejected;
    summary.recording = recording;
    summary.page_faults = keepsight_runtime::os_tuning::read_faults(ns);
    summary.memory = hooks.memory();
    summary.live = live;
    summary.frames_missed = missed_frames.as_ref().map(frames::FrameSchedule::missed);
    summary.capture = missed_frames
        .as_ref()
        .and_then(|s| s.capture_timing(config.camera.backend.name()));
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

/// Readies `--out` before anything starts: a reused one loses what an earlier run wrote there
/// (logs included); a foreign or unwritable one stops the run here.
pub(crate) fn prepare_out_dir(out: &Path) -> Result<(), RunError> {
    let files = crate::output::run_dir_files();
    crate::output::prepare_dir(out, &files, &crate::output::known_outputs())
        .map_err(RunError::OutDir)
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
    out: &Path,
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
