//! Whether a process is stopped, read from `/proc/<pid>/stat`: by a signal (SIGSTOP,
//! Ctrl-Z: state `T`) or by a tracer holding it (`gdb -p`, `strace -p` at a stop: `t`).
//! A lockstep plant pauses while its supervisor (the parent) is stopped, so the supervisor's
//! queues never overflow and the record stays complete however long the stop lasts; the
//! supervisor does not take a service a debugger holds for a hung one.

/// How a process is running, as far as liveness cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    /// Running, sleeping or waiting on I/O.
    Running,
    /// Stopped by a signal (SIGSTOP, SIGTSTP).
    Stopped,
    /// Stopped by a tracer (a debugger or strace holds it).
    Traced,
}

/// The run state of a `/proc/<pid>/stat` line (`None` when it cannot be parsed).
pub fn run_state_of_stat(stat: &str) -> Option<RunState> {
    // The command name in parentheses may contain spaces or ')': the state follows the
    // last ')'.
    let state = stat.rsplit_once(')')?.1.split_whitespace().next()?;
    Some(match state {
        "T" => RunState::Stopped,
        "t" => RunState::Traced,
        _ => RunState::Running,
    })
}

/// Whether the process state letter of a `/proc/<pid>/stat` line means stopped (`T`) or
/// stopped by a tracer (`t`).
pub fn stat_says_stopped(stat: &str) -> bool {
    matches!(
        run_state_of_stat(stat),
        Some(RunState::Stopped | RunState::Traced)
    )
}

/// The run state of process `pid` (`None` when it is gone or unreadable).
pub fn run_state(pid: u32) -> Option<RunState> {
    run_state_of_stat(&std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?)
}

/// Whether this process's parent is stopped right now (false when it cannot be read).
pub fn parent_stopped() -> bool {
    // SAFETY: getppid(2) has no preconditions and cannot fail.
    let parent = unsafe { libc::getppid() };
    std::fs::read_to_string(format!("/proc/{parent}/stat")).is_ok_and(|s| stat_says_stopped(&s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_letters() {
        assert!(stat_says_stopped("42 (keepsight) T 1 42 42"));
        assert!(stat_says_stopped("42 (a b) c)) t 1 42 42"));
        assert!(!stat_says_stopped("42 (keepsight) S 1 42 42"));
        assert!(!stat_says_stopped("42 (T) R 1 42 42"));
        assert!(!stat_says_stopped("garbage"));
        assert_eq!(run_state_of_stat("1 (x) t 0"), Some(RunState::Traced));
        assert_eq!(run_state_of_stat("1 (x) T 0"), Some(RunState::Stopped));
        assert_eq!(run_state_of_stat("1 (x) D 0"), Some(RunState::Running));
    }

    #[test]
    fn a_stopped_child_is_seen_stopped_and_a_running_one_not() {
        let mut child = std::process::Command::new("sleep")
            .arg("5")
            .spawn()
            .unwrap();
        let pid = child.id();
        let stat = || std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
        assert!(!stat_says_stopped(&stat()));
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(pid as i32, libc::SIGSTOP) };
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while !stat_says_stopped(&stat()) && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert!(stat_says_stopped(&stat()));
        let _ = child.kill();
        let _ = child.wait();
    }
}
