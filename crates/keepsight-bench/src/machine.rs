//! The machine a bench ran on: CPU, cores, kernel, memory, clock source, governor, rustc and
//! build profile (read from /proc and /sys; fields that cannot be read stay empty).

use serde::{Deserialize, Serialize};

/// Description of the host.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    /// CPU model name (`/proc/cpuinfo`).
    pub cpu_model: String,
    /// Logical CPUs this process may run on.
    pub logical_cpus: usize,
    /// Whether the CPU reports running under a hypervisor (a VM).
    pub virtualized: bool,
    /// Kernel: `uname -srm`.
    pub kernel: String,
    /// Total memory, bytes (`/proc/meminfo`).
    pub memory_bytes: u64,
    /// Kernel clock source behind CLOCK_MONOTONIC (e.g. `tsc`, `kvm-clock`).
    pub clocksource: Option<String>,
    /// cpufreq governor of CPU 0, if the machine exposes one.
    pub governor: Option<String>,
    /// `rustc --version` of the toolchain on PATH, if any.
    pub rustc: Option<String>,
    /// `release` or `debug` (how this keepsight binary was built).
    pub build_profile: String,
}

impl Machine {
    /// Reads the description of this host.
    pub fn detect() -> Self {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let meminfo = std::fs::read_to_string("/proc/meminfo").unwrap_or_default();
        let read_trim = |p: &str| {
            std::fs::read_to_string(p)
                .ok()
                .map(|s| s.trim().to_owned())
                .filter(|s| !s.is_empty())
        };
        Machine {
            cpu_model: cpu_model(&cpuinfo).unwrap_or_else(|| "unknown".into()),
            logical_cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
            virtualized: has_hypervisor_flag(&cpuinfo),
            kernel: kernel(),
            memory_bytes: mem_total_bytes(&meminfo).unwrap_or(0),
            clocksource: read_trim(
                "/sys/devices/system/clocksource/clocksource0/current_clocksource",
            ),
            governor: read_trim("/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor"),
            rustc: std::process::Command::new("rustc")
                .arg("--version")
                .output()
                .ok()
                .filter(|o| o.status.success())
                .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned()),
            build_profile: if cfg!(debug_assertions) {
                "debug".into()
            } else {
                "release".into()
            },
        }
    }

    /// One line, e.g. `Intel Xeon ... (2 logical CPUs, VM), Linux 6.8 x86_64, 7.8 GiB`.
    pub fn one_line(&self) -> String {
        format!(
            "{} ({} logical CPUs{}), {}, {:.1} GiB RAM, clocksource {}, {} build",
            self.cpu_model,
            self.logical_cpus,
            if self.virtualized { ", VM" } else { "" },
            self.kernel,
            self.memory_bytes as f64 / (1u64 << 30) as f64,
            self.clocksource.as_deref().unwrap_or("unknown"),
            self.build_profile
        )
    }
}

/// The first `model name` of `/proc/cpuinfo`.
pub fn cpu_model(cpuinfo: &str) -> Option<String> {
    cpuinfo
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, v)| v.trim().to_owned())
}

/// Whether the `flags` line of `/proc/cpuinfo` has `hypervisor`.
pub fn has_hypervisor_flag(cpuinfo: &str) -> bool {
    cpuinfo
        .lines()
        .find(|l| l.starts_with("flags"))
        .is_some_and(|l| l.split_whitespace().any(|f| f == "hypervisor"))
}

/// `MemTotal` of `/proc/meminfo`, bytes.
pub fn mem_total_bytes(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

fn kernel() -> String {
    // SAFETY: uname fills the zero-initialised struct we pass; the fields are NUL-terminated.
    let mut u: libc::utsname = unsafe { std::mem::zeroed() };
    if unsafe { libc::uname(&mut u) } != 0 {
        return "unknown".into();
    }
    let field = |f: &[libc::c_char]| {
        let bytes: Vec<u8> = f
            .iter()
            .take_while(|&&c| c != 0)
            .map(|&c| c as u8)
            .collect();
        String::from_utf8_lossy(&bytes).into_owned()
    };
    format!(
        "{} {} {}",
        field(&u.sysname),
        field(&u.release),
        field(&u.machine)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const CPUINFO: &str = "processor\t: 0\nvendor_id\t: GenuineIntel\nmodel name\t: Intel(R) Xeon(R) CPU @ 2.20GHz\nflags\t\t: fpu vme hypervisor lahf_lm\n\nprocessor\t: 1\nmodel name\t: Intel(R) Xeon(R) CPU @ 2.20GHz\n";

    #[test]
    fn parses_cpuinfo_and_meminfo() {
        assert_eq!(
            cpu_model(CPUINFO).as_deref(),
            Some("Intel(R) Xeon(R) CPU @ 2.20GHz")
        );
        assert!(has_hypervisor_flag(CPUINFO));
        assert!(!has_hypervisor_flag("flags : fpu vme\n"));
        assert_eq!(
            mem_total_bytes("MemTotal:        8000000 kB\nMemFree: 1 kB\n"),
            Some(8_192_000_000)
        );
        assert_eq!(mem_total_bytes("nothing"), None);
    }

    #[test]
    fn detects_this_host() {
        let m = Machine::detect();
        assert!(m.logical_cpus >= 1);
        assert!(m.kernel.starts_with("Linux"), "{}", m.kernel);
        assert!(m.one_line().contains("logical CPUs"));
    }
}
