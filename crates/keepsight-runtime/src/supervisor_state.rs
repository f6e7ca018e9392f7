//! Whether the supervisor (the parent process) is stopped: SIGSTOP, a debugger holding it
//! (`gdb -p`), or Ctrl-Z. A lockstep plant pauses while it is, so the supervisor's queues
//! never overflow and the record stays complete however long the stop lasts.

/// Whether the process state letter of a `/proc/<pid>/stat` line means stopped (`T`) or
/// stopped by a tracer (`t`).
pub fn stat_says_stopped(stat: &str) -> bool {
    // The command name in parentheses may contain spaces or ')': the state follows the
    // last ')'.
    stat.rsplit_once(')')
        .and_then(|(_, rest)| rest.split_whitespace().next())
        .is_some_and(|state| state == "T" || state == "t")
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
