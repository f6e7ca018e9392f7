//! Is the machine otherwise busy? CPU time from `/proc/stat` and per process from
//! `/proc/PID/stat` over a short window while the bench itself sleeps, plus `/proc/loadavg`.

use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::time::{Duration, Instant};

/// Other load above this many busy CPUs (of all logical CPUs) is reported as a warning.
pub const BUSY_CPUS_WARNING: f64 = 0.5;

/// How busy the machine was just before a part of the bench.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoadSample {
    /// The part that was about to start.
    pub part: String,
    /// 1-minute load average.
    pub loadavg_1m: f64,
    /// Length of the sampling window, seconds.
    pub window_s: f64,
    /// CPUs busy on average over the window (all processes; the bench was sleeping).
    pub busy_cpus: f64,
    /// `busy_cpus` as a fraction of all logical CPUs.
    pub busy_fraction: f64,
    /// CPU time the hypervisor took from this VM, as a fraction of all CPUs.
    pub steal_fraction: f64,
    /// The busiest other processes over the window.
    pub top: Vec<ProcessLoad>,
    /// Set when the other load exceeds [`BUSY_CPUS_WARNING`].
    pub warning: Option<String>,
    /// Time spent waiting for the load to settle before this sample, seconds.
    #[serde(default)]
    pub waited_s: f64,
}

/// One process's CPU use over the window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessLoad {
    /// Process id.
    pub pid: u32,
    /// Command name (`/proc/PID/stat` comm).
    pub command: String,
    /// CPUs it kept busy on average.
    pub cpus: f64,
}

/// Aggregate CPU counters of the `cpu` line of `/proc/stat`, clock ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CpuTimes {
    /// All time (user .. steal).
    pub total: u64,
    /// Idle + iowait.
    pub idle: u64,
    /// Steal.
    pub steal: u64,
}

/// Parses the aggregate `cpu` line of `/proc/stat`.
pub fn parse_cpu_times(stat: &str) -> Option<CpuTimes> {
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    let v: Vec<u64> = line
        .split_whitespace()
        .skip(1)
        .map(|x| x.parse().unwrap_or(0))
        .collect();
    if v.len() < 5 {
        return None;
    }
    let get = |i: usize| v.get(i).copied().unwrap_or(0);
    Some(CpuTimes {
        total: (0..8).map(get).sum(),
        idle: get(3) + get(4),
        steal: get(7),
    })
}

/// Parses `/proc/PID/stat`: (comm, utime + stime in ticks).
pub fn parse_process_stat(stat: &str) -> Option<(String, u64)> {
    let open = stat.find('(')?;
    let close = stat.rfind(')')?;
    let comm = stat.get(open + 1..close)?.to_owned();
    let rest: Vec<&str> = stat.get(close + 1..)?.split_whitespace().collect();
    // rest[0] is field 3 (state); utime and stime are fields 14 and 15.
    let utime: u64 = rest.get(11)?.parse().ok()?;
    let stime: u64 = rest.get(12)?.parse().ok()?;
    Some((comm, utime + stime))
}

/// Parses the 1-minute value of `/proc/loadavg`.
pub fn parse_loadavg(text: &str) -> Option<f64> {
    text.split_whitespace().next()?.parse().ok()
}

fn process_ticks() -> HashMap<u32, (String, u64)> {
    let mut out = HashMap::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return out;
    };
    for entry in dir.flatten() {
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u32>().ok())
        else {
            continue;
        };
        if let Some(p) = std::fs::read_to_string(entry.path().join("stat"))
            .ok()
            .and_then(|s| parse_process_stat(&s))
        {
            out.insert(pid, p);
        }
    }
    out
}

/// Samples the machine's load over `window` while this thread sleeps.
pub fn sample(part: &str, window: Duration, logical_cpus: usize) -> LoadSample {
    let read_stat = || {
        std::fs::read_to_string("/proc/stat")
            .ok()
            .and_then(|s| parse_cpu_times(&s))
            .unwrap_or_default()
    };
    let loadavg_1m = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| parse_loadavg(&s))
        .unwrap_or(f64::NAN);
    let procs0 = process_ticks();
    let cpu0 = read_stat();
    let t0 = Instant::now();
    std::thread::sleep(window);
    let cpu1 = read_stat();
    let procs1 = process_ticks();
    let window_s = t0.elapsed().as_secs_f64();
    // SAFETY: sysconf has no preconditions.
    let ticks_per_s = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    let me = std::process::id();
    let mut top: Vec<ProcessLoad> = procs1
        .iter()
        .filter(|(pid, _)| **pid != me)
        .filter_map(|(pid, (comm, ticks))| {
            let before = procs0.get(pid).map_or(0, |p| p.1);
            let cpus = ticks.saturating_sub(before) as f64 / ticks_per_s / window_s;
            (cpus > 0.0).then(|| ProcessLoad {
                pid: *pid,
                command: comm.clone(),
                cpus,
            })
        })
        .collect();
    top.sort_by(|a, b| b.cpus.total_cmp(&a.cpus));
    top.truncate(5);
    let total = cpu1.total.saturating_sub(cpu0.total).max(1) as f64;
    let idle = cpu1.idle.saturating_sub(cpu0.idle) as f64;
    let steal = cpu1.steal.saturating_sub(cpu0.steal) as f64;
    let busy_fraction = ((total - idle) / total).clamp(0.0, 1.0);
    let busy_cpus = busy_fraction * logical_cpus as f64;
    let warning = (busy_cpus > BUSY_CPUS_WARNING).then(|| {
        let who: Vec<String> = top
            .iter()
            .take(3)
            .map(|p| format!("{} {:.2}", p.command, p.cpus))
            .collect();
        format!(
            "before {part}: other load kept {busy_cpus:.2} of {logical_cpus} CPUs busy (load average {loadavg_1m:.2}; busiest: {}); expect inflated tails",
            who.join(", ")
        )
    });
    LoadSample {
        part: part.to_owned(),
        loadavg_1m,
        window_s,
        busy_cpus,
        busy_fraction,
        steal_fraction: steal / total,
        top,
        warning,
        waited_s: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_proc_stat_lines() {
        let t = parse_cpu_times("cpu  100 5 50 800 20 1 2 7 0 0\ncpu0 1 2 3 4 5\n").unwrap();
        assert_eq!(t.total, 100 + 5 + 50 + 800 + 20 + 1 + 2 + 7);
        assert_eq!((t.idle, t.steal), (820, 7));
        assert!(parse_cpu_times("intr 1 2").is_none());
    }

    #[test]
    fn parses_process_stat_with_spaces_in_comm() {
        let s = "1234 (rustc (x) y) R 1 2 3 4 5 6 7 8 9 10 300 40 0 0 20 0 1";
        assert_eq!(parse_process_stat(s), Some(("rustc (x) y".into(), 340)));
        assert_eq!(parse_loadavg("1.54 1.74 1.69 3/200 999\n"), Some(1.54));
    }

    #[test]
    fn samples_this_machine() {
        let s = sample("test", Duration::from_millis(50), 2);
        assert!(s.window_s >= 0.05);
        assert!((0.0..=1.0).contains(&s.busy_fraction));
    }
}
