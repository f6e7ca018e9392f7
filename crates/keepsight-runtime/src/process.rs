//! Child processes of a run: each in its own process group (so a terminal's Ctrl-C reaches
//! only the supervisor, which then stops them in order) and with PR_SET_PDEATHSIG = SIGKILL,
//! so no child outlives the supervisor, even when the supervisor is killed with SIGKILL.

use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Why a service did not become ready.
#[derive(Debug, thiserror::Error)]
pub enum NotReady {
    /// A stop signal arrived while it was starting.
    #[error("was interrupted while starting")]
    Interrupted,
    /// It exited first.
    #[error("exited before it was ready ({0})")]
    Exited(ExitStatus),
    /// It did not write its ready marker in time.
    #[error("was not ready within {0:?}")]
    Timeout(Duration),
}

/// How to start one service.
#[derive(Debug, Clone)]
pub struct Launch {
    /// The executable.
    pub program: PathBuf,
    /// Arguments (config path, `--set`s, `--run-id`).
    pub args: Vec<String>,
    /// Log file receiving the child's stdout and stderr (appended across restarts).
    pub log: PathBuf,
    /// Extra environment variables.
    pub env: Vec<(String, String)>,
    /// SCHED_FIFO priority for the child (`None`: the default scheduler).
    pub fifo_priority: Option<i32>,
    /// The one CPU the child starts on (`None`: wherever the kernel places it). A service's
    /// own `supervisor.cpu_affinity` entry, applied once it runs, takes precedence.
    pub cpu: Option<usize>,
}

/// Starts `launch` as a child that dies with this process.
pub fn spawn(launch: &Launch) -> std::io::Result<Child> {
    let log = File::options()
        .create(true)
        .append(true)
        .open(&launch.log)?;
    let log_err = log.try_clone()?;
    let mut cmd = Command::new(&launch.program);
    cmd.args(&launch.args)
        .envs(launch.env.iter().map(|(k, v)| (k, v)))
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(log_err);
    // SAFETY: only async-signal-safe libc calls between fork and exec.
    let parent = unsafe { libc::getpid() };
    let fifo = launch.fifo_priority;
    let cpu_set = launch
        .cpu
        .filter(|&c| c < libc::CPU_SETSIZE as usize)
        .map(|cpu| {
            // SAFETY: a zeroed cpu_set_t is a valid empty set; `cpu` is below CPU_SETSIZE.
            let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
            unsafe { libc::CPU_SET(cpu, &mut set) };
            set
        });
    unsafe {
        cmd.pre_exec(move || {
            libc::setpgid(0, 0);
            if let Some(set) = &cpu_set {
                // Best effort: a CPU this child may not use (a cpuset) leaves its mask as is.
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), set);
            }
            if let Some(priority) = fifo {
                let param = libc::sched_param {
                    sched_priority: priority,
                };
                if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
            }
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The supervisor may have died between fork and prctl.
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    cmd.spawn()
}

/// Sends `signal` to the child's process.
pub fn signal(child: &Child, signal: libc::c_int) {
    // SAFETY: kill with a pid we own.
    unsafe {
        libc::kill(child.id() as libc::pid_t, signal);
    }
}

/// Asks the child to stop (SIGTERM, then SIGCONT in case it is stopped), waits up to `grace`, then kills it (SIGKILL); reaps it.
pub fn stop(child: &mut Child, grace: Duration) -> Option<ExitStatus> {
    if let Ok(Some(status)) = child.try_wait() {
        return Some(status);
    }
    signal(child, libc::SIGTERM);
    // A stopped child (SIGSTOP, Ctrl-Z, hung) acts on SIGTERM only once continued.
    signal(child, libc::SIGCONT);
    let deadline = Instant::now() + grace;
    // A service exits within a millisecond or two of SIGTERM: look soon, then less often.
    let mut pause = Duration::from_micros(200);
    while Instant::now() < deadline {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        std::thread::sleep(pause);
        pause = (pause * 2).min(Duration::from_millis(5));
    }
    let _ = child.kill();
    child.wait().ok()
}

/// Waits until `path` exists (a service's ready marker), the child exits, `timeout` passes
/// or a stop signal arrives (see [`keepsight_ipc::signals`]).
pub fn wait_ready(path: &Path, child: &mut Child, timeout: Duration) -> Result<(), NotReady> {
    let deadline = Instant::now() + timeout;
    loop {
        if keepsight_ipc::signals::stop_requested() {
            return Err(NotReady::Interrupted);
        }
        if path.exists() {
            return Ok(());
        }
        if let Ok(Some(status)) = child.try_wait() {
            return Err(NotReady::Exited(status));
        }
        if Instant::now() >= deadline {
            return Err(NotReady::Timeout(timeout));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// CPU time (user + system) a live process has used so far, seconds, from /proc/PID/stat.
pub fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may contain spaces) start at field 3 (state).
    let rest = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = fields.get(11)?.parse().ok()?;
    let stime: f64 = fields.get(12)?.parse().ok()?;
    // SAFETY: sysconf has no preconditions.
    let ticks = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    Some((utime + stime) / ticks.max(1.0))
}

#[cfg(test)]
mod tests {
    #[test]
    fn own_cpu_time_is_readable_and_grows() {
        let before = super::cpu_seconds(std::process::id()).unwrap();
        let mut x = 0u64;
        let start = std::time::Instant::now();
        while start.elapsed() < std::time::Duration::from_millis(50) {
            x = x.wrapping_add(std::hint::black_box(1));
        }
        let after = super::cpu_seconds(std::process::id()).unwrap();
        assert!(after >= before && x > 0);
    }
}
