//! `keepsight stop`: ends a live run the way Ctrl-C does. The supervisor's stop path stops
//! the services in reverse start order, the plant (simulator or motor driver, which sends
//! zero wheel speeds on its way out) first, so the robot is commanded to zero before
//! anything else ends; then it writes the run's outputs (`stop_reason` `"interrupted"`)
//! and exits 130.

use crate::discover::RunEntry;
use crate::error::LiveError;
use crate::runinfo;
use std::os::unix::fs::MetadataExt;
use std::time::{Duration, Instant};

/// The supervisor binary's process name.
const SUPERVISOR_COMM: &str = "keepsight";

/// Checks that `pid` is a keepsight supervisor of this user.
fn check_supervisor(pid: u32) -> Result<(), LiveError> {
    let proc_dir = format!("/proc/{pid}");
    let meta = std::fs::metadata(&proc_dir)
        .map_err(|_| LiveError::Failed(format!("stop: supervisor pid {pid} is gone")))?;
    // SAFETY: getuid has no preconditions.
    let uid = unsafe { libc::getuid() };
    if meta.uid() != uid {
        return Err(LiveError::Permission(format!(
            "stop: pid {pid} belongs to uid {}, you are uid {uid}: permission denied",
            meta.uid()
        )));
    }
    let comm = std::fs::read_to_string(format!("{proc_dir}/comm")).unwrap_or_default();
    if comm.trim() != SUPERVISOR_COMM {
        return Err(LiveError::Failed(format!(
            "stop: pid {pid} is `{}`, not a keepsight supervisor; nothing was signalled",
            comm.trim()
        )));
    }
    Ok(())
}

/// Sends SIGINT to `pid` after checking that it is a keepsight supervisor of this user: the
/// supervisor then stops its run as Ctrl-C does.
pub fn interrupt_supervisor(pid: u32) -> Result<(), LiveError> {
    check_supervisor(pid)?;
    // SAFETY: kill with a checked pid and a valid signal.
    if unsafe { libc::kill(pid as libc::pid_t, libc::SIGINT) } != 0 {
        return Err(LiveError::Failed(format!(
            "stop: cannot signal pid {pid}: {}",
            std::io::Error::last_os_error()
        )));
    }
    Ok(())
}

/// Sends SIGINT to the run's supervisor and waits (up to `timeout`) until it has let go
/// of the run (written its outputs and removed its namespace).
pub fn stop(run: &RunEntry, timeout: Duration) -> Result<(), LiveError> {
    let pid = run.info.supervisor_pid;
    if !runinfo::lock_held(&run.root) {
        return Err(LiveError::BadInput(format!(
            "--run: {}: the run is not live",
            run.info.run_id
        )));
    }
    interrupt_supervisor(pid)?;
    let start = Instant::now();
    while runinfo::lock_held(&run.root) {
        if start.elapsed() > timeout {
            return Err(LiveError::Failed(format!(
                "stop: run {} (pid {pid}) did not end within {} s",
                run.info.run_id,
                timeout.as_secs()
            )));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(())
}
