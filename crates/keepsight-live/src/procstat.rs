//! CPU share and resident memory of a process, from /proc.

use std::collections::BTreeMap;
use std::time::Instant;

/// Resident set size of `pid`, KiB (from /proc/PID/statm).
pub fn rss_kib(pid: u32) -> Option<u64> {
    let statm = std::fs::read_to_string(format!("/proc/{pid}/statm")).ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    // SAFETY: sysconf has no preconditions.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) }.max(1) as u64;
    Some(pages * page / 1024)
}

/// Shortest interval a CPU share is measured over (the kernel counts CPU time in 10 ms
/// ticks, so shorter intervals read mostly 0 or 100 %).
const MIN_INTERVAL_S: f64 = 1.0;

/// CPU % of processes between looks at least [`MIN_INTERVAL_S`] apart (100 % = one core
/// busy); looks in between repeat the last share.
#[derive(Debug, Default)]
pub struct CpuMeter {
    last: BTreeMap<u32, (f64, Instant, Option<f64>)>,
}

impl CpuMeter {
    /// The CPU share of `pid` (`None` until a first interval has passed).
    pub fn percent(&mut self, pid: u32) -> Option<f64> {
        let now = Instant::now();
        let cpu_s = keepsight_runtime::process::cpu_seconds(pid)?;
        let Some(&(before_s, at, share)) = self.last.get(&pid) else {
            self.last.insert(pid, (cpu_s, now, None));
            return None;
        };
        let wall_s = now.duration_since(at).as_secs_f64();
        if wall_s < MIN_INTERVAL_S {
            return share;
        }
        let share = Some(100.0 * (cpu_s - before_s).max(0.0) / wall_s);
        self.last.insert(pid, (cpu_s, now, share));
        share
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_process_has_memory_and_a_cpu_share() {
        let me = std::process::id();
        assert!(rss_kib(me).is_some_and(|k| k > 0));
        let mut m = CpuMeter::default();
        assert_eq!(m.percent(me), None);
        assert_eq!(m.percent(me), None, "no interval yet");
        std::thread::sleep(std::time::Duration::from_millis(1100));
        assert!(m.percent(me).is_some_and(|p| p >= 0.0));
        assert_eq!(rss_kib(u32::MAX), None);
    }
}
