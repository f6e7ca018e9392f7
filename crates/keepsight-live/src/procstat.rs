//! CPU share and resident memory of a process, from /proc.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Resident set size of `pid`, KiB (from /proc/PID/statm).
pub fn rss_kib(pid: u32) -> Option<u64> {
    let statm = std::fs::read_to_string(format!("/proc/{pid}/statm")).ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    // SAFETY: sysconf has no preconditions.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) }.max(1) as u64;
    Some(pages * page / 1024)
}

/// Resident memory of a process from `/proc/PID/status`, KiB: anonymous (heap, stacks,
/// relocated library data), file-backed (executable and library pages in memory) and shared
/// memory (`RssShmem`: the run's iceoryx2 segments, `/dev/shm`), plus the peak of all three
/// together (`VmHWM`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MemoryKib {
    /// `RssAnon`.
    pub anon: u64,
    /// `RssFile`.
    pub file: u64,
    /// `RssShmem`.
    pub shmem: u64,
    /// `VmHWM`: peak resident set, shared memory included.
    pub peak_total: u64,
}

impl MemoryKib {
    /// Resident memory besides shared memory: `RssAnon + RssFile`.
    pub fn private(&self) -> u64 {
        self.anon + self.file
    }

    /// The fields of a `/proc/PID/status` text (`None` when `RssAnon` is missing).
    pub fn of_status(status: &str) -> Option<Self> {
        let field = |name: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(name)?.strip_prefix(':'))
                .and_then(|v| v.split_whitespace().next()?.parse::<u64>().ok())
        };
        Some(MemoryKib {
            anon: field("RssAnon")?,
            file: field("RssFile").unwrap_or(0),
            shmem: field("RssShmem").unwrap_or(0),
            peak_total: field("VmHWM").unwrap_or(0),
        })
    }
}

/// The resident memory of `pid` now (`None` when it is gone).
pub fn memory_kib(pid: u32) -> Option<MemoryKib> {
    MemoryKib::of_status(&std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?)
}

/// One process's memory over a run, as `summary.json`'s `memory` reports it, MB (10^6 bytes
/// would mislead next to the kernel's KiB: these are MiB).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct ServiceMemory {
    /// `RssAnon + RssFile` at the last sample (the end of the run), MiB.
    pub rss_mb: f64,
    /// Largest `RssAnon + RssFile` sampled, MiB.
    pub rss_max_mb: f64,
    /// Largest `RssShmem` sampled (shared memory mapped and touched), MiB.
    pub shared_max_mb: f64,
    /// `VmHWM` at the last sample: the kernel's peak resident set, shared memory included, MiB.
    pub vm_hwm_mb: f64,
    /// Samples taken.
    pub samples: u64,
}

/// Shortest interval between two memory samples of the same process.
pub const MEMORY_SAMPLE_EVERY: Duration = Duration::from_millis(100);

/// Samples processes' memory by name (a service's successive processes share one entry) at
/// most every [`MEMORY_SAMPLE_EVERY`].
#[derive(Debug, Default)]
pub struct MemoryMeter {
    by_name: BTreeMap<String, ServiceMemory>,
    last: Option<Instant>,
}

impl MemoryMeter {
    /// Samples every `(name, pid)` when the last round is [`MEMORY_SAMPLE_EVERY`] old (or
    /// `force`).
    pub fn sample<'a>(&mut self, procs: impl IntoIterator<Item = (&'a str, u32)>, force: bool) {
        let now = Instant::now();
        if !force && self.last.is_some_and(|t| now - t < MEMORY_SAMPLE_EVERY) {
            return;
        }
        self.last = Some(now);
        let mib = |kib: u64| kib as f64 / 1024.0;
        for (name, pid) in procs {
            let Some(m) = memory_kib(pid) else { continue };
            let e = self.by_name.entry(name.to_owned()).or_default();
            e.rss_mb = mib(m.private());
            e.rss_max_mb = e.rss_max_mb.max(e.rss_mb);
            e.shared_max_mb = e.shared_max_mb.max(mib(m.shmem));
            e.vm_hwm_mb = mib(m.peak_total);
            e.samples += 1;
        }
    }

    /// What was sampled, by name.
    pub fn report(&self) -> BTreeMap<String, ServiceMemory> {
        self.by_name.clone()
    }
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

    #[test]
    fn memory_fields_parse_and_a_growing_heap_shows() {
        let status = "Name:\tx\nVmHWM:\t   9000 kB\nRssAnon:\t    1200 kB\nRssFile:\t 6000 kB\nRssShmem:\t 300 kB\n";
        let m = MemoryKib::of_status(status).unwrap();
        assert_eq!(
            (m.anon, m.file, m.shmem, m.peak_total),
            (1200, 6000, 300, 9000)
        );
        assert_eq!(m.private(), 7200);
        assert_eq!(MemoryKib::of_status("Name: x"), None);
        let me = std::process::id();
        let mut meter = MemoryMeter::default();
        meter.sample([("me", me)], true);
        let before = meter.report()["me"];
        let heap: Vec<u8> = vec![7; 32 << 20];
        meter.sample([("me", me), ("gone", u32::MAX)], true);
        let after = meter.report()["me"];
        assert!(heap.iter().step_by(4096).all(|&b| b == 7));
        assert!(
            after.rss_max_mb >= before.rss_mb + 30.0,
            "{before:?} {after:?}"
        );
        assert_eq!(after.samples, 2);
        assert!(!meter.report().contains_key("gone"));
        // Rate-limited unless forced.
        meter.sample([("me", me)], false);
        assert_eq!(meter.report()["me"].samples, 2);
    }
}
