//! The supervised process set of a run: starting the services in order, reaping exits and
//! applying restart policies, judging liveness (iceoryx2 nodes, heartbeats), Ctrl-Z as one
//! job, and stopping them all.

use crate::run::error::RunError;
use crate::run::process::{self, Launch};
use crate::run::restart::{Decision, Exit, RestartTracker};
use crate::run::services::ServiceKind;
use crate::run::stop_policy::StopReason;
use keepsight_config::Config;
use keepsight_ipc::{RunNamespace, heartbeat, monotonic_ns, signals};
use keepsight_runtime::process_state::RunState;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

/// How often the supervisor checks the services' iceoryx2 nodes.
const LIVENESS_PERIOD: Duration = Duration::from_secs(1);
/// How long a service stopped by a signal (SIGSTOP; not a debugger) may stay silent before
/// it counts as hung.
const STOPPED_GRACE_NS: u64 = 5_000_000_000;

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

/// The run's services and what the supervisor knows about each.
pub struct ProcessSet<'a> {
    ns: &'a RunNamespace,
    config_path: PathBuf,
    file_source: bool,
    services: Vec<Supervised>,
    last_liveness: Instant,
}

impl<'a> ProcessSet<'a> {
    /// The services of `launches` (in start order), none started yet. Every one gets the
    /// same `args` and `env` and logs to `logs/<service>.log`.
    pub fn new(
        ns: &'a RunNamespace,
        config_path: &Path,
        config: &Config,
        launches: Vec<(ServiceKind, Launch)>,
    ) -> Self {
        ProcessSet {
            ns,
            config_path: config_path.to_owned(),
            file_source: config.camera.backend == keepsight_config::CameraBackend::File,
            services: launches
                .into_iter()
                .map(|(kind, launch)| Supervised {
                    kind,
                    launch,
                    child: None,
                    ready: false,
                    restart_at: None,
                    tracker: RestartTracker::new(kind.restart(config)),
                    cpu_s: 0.0,
                    liveness_misses: 0,
                    ready_since_ns: 0,
                })
                .collect(),
            last_liveness: Instant::now(),
        }
    }

    /// Starts every service in order, each ready before the next starts, except that the
    /// consumers ([`ServiceKind::starts_with_neighbours`]) start together and are waited for
    /// together. On failure (or a stop signal) the ones started are stopped again.
    pub fn start_all(&mut self, ready_timeout: Duration) -> Result<(), RunError> {
        let mut i = 0;
        while i < self.services.len() {
            let together = |s: &Supervised| s.kind.starts_with_neighbours();
            let group = match together(&self.services[i]) {
                true => self.services[i..]
                    .iter()
                    .take_while(|s| together(s))
                    .count(),
                false => 1,
            };
            let mut started = Ok(());
            for j in i..i + group {
                started = started.and_then(|()| self.start(j, ready_timeout, false));
            }
            for j in i..i + group {
                started = started.and_then(|()| match signals::stop_signal() {
                    Some(sig) => Err(RunError::Interrupted(sig)),
                    None => self.await_ready(j, ready_timeout),
                });
            }
            if let Err(e) = started {
                self.stop_all();
                // A service that failed because start-up was interrupted is not the cause.
                return Err(match signals::stop_signal() {
                    Some(sig) => RunError::Interrupted(sig),
                    None => e,
                });
            }
            i += group;
        }
        Ok(())
    }

    /// Starts (or restarts) service `i`; when `wait` is set, blocks until it is ready.
    fn start(&mut self, i: usize, ready_timeout: Duration, wait: bool) -> Result<(), RunError> {
        let s = &mut self.services[i];
        let marker = keepsight_runtime::ready_file(self.ns, s.kind.name());
        let _ = std::fs::remove_file(&marker);
        next_incarnation(&mut s.launch.env);
        let child = process::spawn(&s.launch).map_err(|source| RunError::Spawn {
            service: s.kind.name(),
            program: s.launch.program.clone(),
            source,
        })?;
        s.ready = false;
        tracing::info!(service = s.kind.name(), pid = child.id(), "started");
        s.child = Some(child);
        if wait {
            self.await_ready(i, ready_timeout)?;
        }
        Ok(())
    }

    /// Blocks until the started service `i` is ready; when it is not, stops it and says why.
    fn await_ready(&mut self, i: usize, ready_timeout: Duration) -> Result<(), RunError> {
        let s = &mut self.services[i];
        let marker = keepsight_runtime::ready_file(self.ns, s.kind.name());
        let Some(child) = s.child.as_mut() else {
            return Ok(());
        };
        if let Err(why) = process::wait_ready(&marker, child, ready_timeout) {
            let code = child.try_wait().ok().flatten().and_then(|st| st.code());
            let _ = process::stop(child, Duration::from_millis(500));
            s.child = None;
            let last_line = last_log_line(&s.launch.log);
            return Err(if code == Some(2) {
                RunError::ServiceRejected {
                    config: self.config_path.clone(),
                    program: s.launch.program.file_name().map_or_else(
                        || s.kind.name().into(),
                        |n| n.to_string_lossy().into_owned(),
                    ),
                    line: last_line
                        .split_once(": ")
                        .map_or(last_line.as_str(), |(_, rest)| rest)
                        .to_owned(),
                }
            } else {
                RunError::NotReady {
                    service: s.kind.name(),
                    why,
                    last_line,
                }
            });
        }
        s.ready = true;
        s.ready_since_ns = monotonic_ns();
        tracing::debug!(service = s.kind.name(), "ready");
        Ok(())
    }

    /// Whether every service has a running process.
    pub fn all_running(&self) -> bool {
        self.services.iter().all(|s| s.child.is_some())
    }

    /// Sends `signal` to the running process of `kind`; returns whether there was one.
    pub fn signal(&self, kind: ServiceKind, signal: libc::c_int) -> bool {
        match self.services.iter().find(|s| s.kind == kind) {
            Some(Supervised {
                child: Some(child), ..
            }) => {
                process::signal(child, signal);
                true
            }
            _ => false,
        }
    }

    /// Reaps exited services, applies restart policies and starts due restarts; every
    /// [`LIVENESS_PERIOD`] checks the services' iceoryx2 nodes. Returns a stop reason when a
    /// needed service will not come back (or a file camera reached its end).
    pub fn watch(&mut self, wall_start: Instant) -> Option<StopReason> {
        let now_s = wall_start.elapsed().as_secs_f64();
        for i in 0..self.services.len() {
            if let Some(reason) = self.watch_one(i, now_s) {
                return Some(reason);
            }
        }
        if self.last_liveness.elapsed() >= LIVENESS_PERIOD {
            self.last_liveness = Instant::now();
            self.check_node_liveness();
        }
        None
    }

    fn watch_one(&mut self, i: usize, now_s: f64) -> Option<StopReason> {
        let ns = self.ns;
        let s = &mut self.services[i];
        if let Some(child) = s.child.as_mut()
            && let Ok(Some(status)) = child.try_wait()
        {
            s.child = None;
            if s.kind == ServiceKind::Camera && status.code() == Some(0) && self.file_source {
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
            if let Err(e) = self.start(i, Duration::ZERO, false) {
                tracing::error!(service = self.services[i].kind.name(), error = %keepsight_runtime::ErrorChain(&e), "restart failed");
                return Some(StopReason::ServiceLost);
            }
        }
        let s = &mut self.services[i];
        if !s.ready
            && s.child.is_some()
            && keepsight_runtime::ready_file(ns, s.kind.name()).exists()
        {
            s.ready = true;
            s.ready_since_ns = monotonic_ns();
            tracing::info!(service = s.kind.name(), "ready again");
        }
        None
    }

    /// A ready service whose process runs but whose iceoryx2 node is gone (or reported
    /// dead) on two checks in a row is hung or half-crashed: kill it, so its restart policy
    /// takes over.
    fn check_node_liveness(&mut self) {
        let nodes = self.ns.nodes();
        for s in self.services.iter_mut().filter(|s| s.ready) {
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

    /// A ready service whose heartbeat (see [`keepsight_ipc::heartbeat`]) is older than
    /// `timeout_ns` (stuck in a callback), or [`STOPPED_GRACE_NS`] when it is stopped by a
    /// signal, is hung; one that a debugger holds is not judged. Kill a hung one with
    /// SIGKILL so its restart policy applies, as for a dead one. Time before
    /// `watching_since_ns` (when the supervisor itself was not running) does not count.
    pub fn check_heartbeats(&mut self, timeout_ns: u64, watching_since_ns: u64) {
        let now = monotonic_ns();
        for s in self.services.iter_mut().filter(|s| s.ready) {
            let Some(child) = &s.child else { continue };
            let beat = heartbeat::read(&keepsight_runtime::heartbeat_file(self.ns, s.kind.name()))
                .unwrap_or(0);
            let since = beat.max(watching_since_ns).max(s.ready_since_ns);
            // A debugger holding the service is deliberate: never hung. A service stopped by
            // a signal (SIGSTOP) gets a longer grace, so a short stop and continue costs
            // nothing while one stopped for good is still restarted.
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

    /// Ctrl-Z: pauses the whole run like one job. The services (in their own process
    /// groups, so the terminal does not stop them) get SIGSTOP, then the supervisor stops
    /// itself; on SIGCONT (`fg`) it continues them.
    pub fn suspend(&self) {
        tracing::info!("suspended (Ctrl-Z): stopping the services; `fg` continues the run");
        for child in self.services.iter().rev().filter_map(|s| s.child.as_ref()) {
            process::signal(child, libc::SIGSTOP);
        }
        // SAFETY: raise has no preconditions; the process stops here until SIGCONT.
        unsafe {
            libc::raise(libc::SIGSTOP);
        }
        for child in self.services.iter().filter_map(|s| s.child.as_ref()) {
            process::signal(child, libc::SIGCONT);
        }
        tracing::info!("continued");
    }

    /// Stops every service, the plant first (reverse start order), noting their CPU time.
    pub fn stop_all(&mut self) {
        for s in self.services.iter_mut().rev() {
            if let Some(mut child) = s.child.take() {
                s.cpu_s += process::cpu_seconds(child.id()).unwrap_or(0.0);
                process::stop(&mut child, Duration::from_secs(3));
            }
        }
    }

    /// Each service's pid, state and restarts, for the run-info file.
    pub fn service_infos(&self) -> Vec<keepsight_live::ServiceInfo> {
        let state = |s: &Supervised| match (&s.child, s.ready, s.restart_at) {
            (Some(_), true, _) => "running",
            (Some(_), false, _) => "starting",
            (None, _, Some(_)) => "restarting",
            (None, _, None) => "stopped",
        };
        let info = |s: &Supervised| keepsight_live::ServiceInfo {
            name: s.kind.name().into(),
            pid: s.child.as_ref().map(Child::id),
            state: state(s).into(),
            restarts: s.tracker.total,
        };
        self.services.iter().map(info).collect()
    }

    /// Restarts per service.
    pub fn restarts(&self) -> BTreeMap<String, u32> {
        self.services
            .iter()
            .map(|s| (s.kind.name().to_owned(), s.tracker.total))
            .collect()
    }

    /// CPU seconds per service (of the processes stopped so far).
    pub fn cpu_seconds(&self) -> BTreeMap<String, f64> {
        self.services
            .iter()
            .map(|s| (s.kind.name().to_owned(), s.cpu_s))
            .collect()
    }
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

fn last_log_line(path: &Path) -> String {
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

#[cfg(test)]
mod tests {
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

    #[test]
    fn incarnations_count_the_starts() {
        let mut env = vec![("A".to_owned(), "1".to_owned())];
        super::next_incarnation(&mut env);
        super::next_incarnation(&mut env);
        let key = keepsight_ipc::INCARNATION_ENV;
        assert_eq!(env.iter().find(|(k, _)| k == key).unwrap().1, "1");
    }
}
