//! The machine: group membership, resource limits against the config, `/dev/shm` space,
//! CPU frequency governor and clock source.

use crate::{Check, Status};
use keepsight_config::{CameraBackend, Config, PlantKind};
use std::ffi::CString;
use std::path::Path;

/// Groups of the calling process (effective group included).
fn my_groups() -> Vec<libc::gid_t> {
    // SAFETY: getgroups(0, null) returns the count; the second call fills at most that many.
    let n = unsafe { libc::getgroups(0, std::ptr::null_mut()) };
    let mut groups = vec![0; n.max(0) as usize];
    let got = unsafe { libc::getgroups(n, groups.as_mut_ptr()) };
    groups.truncate(got.max(0) as usize);
    groups.push(unsafe { libc::getegid() });
    groups
}

/// The id of group `name`, if it exists.
fn group_id(name: &str) -> Option<libc::gid_t> {
    let c = CString::new(name).ok()?;
    // SAFETY: getgrnam returns a pointer into static storage or null; read at once.
    let g = unsafe { libc::getgrnam(c.as_ptr()) };
    (!g.is_null()).then(|| unsafe { (*g).gr_gid })
}

/// Membership in `video` (a V4L2 camera) and `dialout` (a serial motor driver), for what the
/// config uses.
pub fn check_groups(config: &Config) -> Check {
    let mut needed = Vec::new();
    // A pipeline's camera source opens a /dev/video* node too (not an RTP or RTSP stream).
    let pipeline = &config.camera.gstreamer.pipeline;
    let video_pipeline = config.camera.backend == CameraBackend::Gstreamer
        && ["v4l2src", "nvarguscamerasrc", "libcamerasrc"]
            .iter()
            .any(|src| pipeline.contains(src));
    if config.camera.backend == CameraBackend::Device || video_pipeline {
        needed.push("video");
    }
    if config.plant.kind != PlantKind::Sim {
        needed.push("dialout");
    }
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    judge_groups(&needed, root, &my_groups(), group_id)
}

/// The group verdict: `needed` groups, whether running as root, the process's groups and a
/// group lookup.
pub fn judge_groups(
    needed: &[&str],
    root: bool,
    mine: &[libc::gid_t],
    lookup: impl Fn(&str) -> Option<libc::gid_t>,
) -> Check {
    if needed.is_empty() {
        return Check::ok("groups", "this config opens no camera or serial device");
    }
    if root {
        return Check::ok(
            "groups",
            format!(
                "running as root (may open any device); the service's user needs {}",
                needed.join(", ")
            ),
        );
    }
    let missing: Vec<&str> = needed
        .iter()
        .copied()
        .filter(|g| lookup(g).is_none_or(|id| !mine.contains(&id)))
        .collect();
    if missing.is_empty() {
        Check::ok("groups", format!("member of {}", needed.join(", ")))
    } else {
        Check::new(
            "groups",
            Status::Fail,
            format!(
                "not a member of {} (needed to open the devices)",
                missing.join(", ")
            ),
            format!(
                "sudo usermod -aG {} $USER, then log in again",
                missing.join(",")
            ),
        )
    }
}

fn rlimit(resource: libc::__rlimit_resource_t) -> Option<libc::rlim_t> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes into r.
    (unsafe { libc::getrlimit(resource, &mut r) } == 0).then_some(r.rlim_cur)
}

fn limit_name(v: libc::rlim_t) -> String {
    if v == libc::RLIM_INFINITY {
        "unlimited".into()
    } else {
        v.to_string()
    }
}

/// RLIMIT_RTPRIO against `supervisor.realtime_priority`.
pub fn check_rtprio(config: &Config) -> Check {
    let asked = config.supervisor.realtime_priority;
    let limit = rlimit(libc::RLIMIT_RTPRIO).unwrap_or(0);
    let probe = keepsight_tuning::affinity::fifo_permitted();
    judge_rtprio(asked, limit, probe.is_ok())
}

/// The RLIMIT_RTPRIO verdict: the priority asked, the soft limit, and whether SCHED_FIFO was
/// permitted when tried (CAP_SYS_NICE or the limit).
pub fn judge_rtprio(asked: u32, limit: libc::rlim_t, fifo_ok: bool) -> Check {
    let detail = format!(
        "supervisor.realtime_priority = {asked}, RLIMIT_RTPRIO = {}",
        limit_name(limit)
    );
    if asked == 0 {
        return Check::ok("rlimit-rtprio", format!("{detail}: no SCHED_FIFO asked"));
    }
    if limit == libc::RLIM_INFINITY || limit >= asked as libc::rlim_t {
        return Check::ok("rlimit-rtprio", detail);
    }
    if fifo_ok {
        return Check::ok(
            "rlimit-rtprio",
            format!("{detail}; SCHED_FIFO permitted (CAP_SYS_NICE)"),
        );
    }
    Check::new(
        "rlimit-rtprio",
        Status::Warn,
        format!("{detail}: the services will run under the default scheduler"),
        "run as the systemd service (LimitRTPRIO=99), or add `keepsight - rtprio 99` to /etc/security/limits.d/keepsight.conf",
    )
}

/// RLIMIT_MEMLOCK against `supervisor.lock_memory`.
pub fn check_memlock(config: &Config) -> Check {
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    judge_memlock(
        config.supervisor.lock_memory,
        rlimit(libc::RLIMIT_MEMLOCK).unwrap_or(0),
        root,
    )
}

/// The RLIMIT_MEMLOCK verdict: whether memory locking is asked, the soft limit (bytes) and
/// whether running as root (CAP_IPC_LOCK).
pub fn judge_memlock(asked: bool, limit: libc::rlim_t, root: bool) -> Check {
    let detail = format!(
        "supervisor.lock_memory = {asked}, RLIMIT_MEMLOCK = {}",
        limit_name(limit)
    );
    if !asked || limit == libc::RLIM_INFINITY {
        return Check::ok("rlimit-memlock", detail);
    }
    if root {
        return Check::ok(
            "rlimit-memlock",
            format!("{detail}; root may lock any amount (CAP_IPC_LOCK)"),
        );
    }
    Check::new(
        "rlimit-memlock",
        Status::Warn,
        format!(
            "{detail}: mlockall of a service (its shared memory included) exceeds this, so it runs unlocked"
        ),
        "run as the systemd service (LimitMEMLOCK=infinity), or add `keepsight - memlock unlimited` to /etc/security/limits.d/keepsight.conf",
    )
}

/// Shared memory a run of `config` maps: every topic's preallocated chunks (one publisher
/// each; frames dominate) plus iceoryx2's management segments, bytes.
pub fn run_footprint_bytes(config: &Config) -> u64 {
    use keepsight_msgs::topics;
    let frame = config.camera.width_px as u64 * config.camera.height_px as u64;
    /// Bytes one publisher of `topic` preallocates.
    fn small<T>(topic: topics::Topic<T>) -> u64 {
        topic.qos().chunks_per_publisher() as u64 * size_of::<T>() as u64
    }
    let small = small(topics::PLANT_STATE)
        + small(topics::CONTROL_COMMAND)
        + small(topics::VISION_POSE)
        + small(topics::CONTROL_STATUS);
    const MANAGEMENT_BYTES: u64 = 4 << 20;
    topics::CAMERA_FRAME.qos().chunks_per_publisher() as u64 * frame + small + MANAGEMENT_BYTES
}

/// Free bytes for an unprivileged user on the file system at `path`.
pub fn free_bytes(path: &Path) -> Option<u64> {
    let c = CString::new(path.as_os_str().as_encoded_bytes()).ok()?;
    // SAFETY: statvfs writes into s.
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    (unsafe { libc::statvfs(c.as_ptr(), &mut s) } == 0)
        .then(|| s.f_bavail as u64 * s.f_frsize as u64)
}

/// `/dev/shm` free space against the run's footprint.
pub fn check_shm(config: &Config) -> Check {
    judge_shm(
        free_bytes(Path::new("/dev/shm")),
        run_footprint_bytes(config),
    )
}

/// The `/dev/shm` verdict: free bytes (`None`: not mounted) and the footprint.
pub fn judge_shm(free: Option<u64>, need: u64) -> Check {
    let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
    let Some(free) = free else {
        return Check::new(
            "shm",
            Status::Fail,
            "/dev/shm is not mounted",
            "mount it: `mount -t tmpfs -o size=256m tmpfs /dev/shm`",
        );
    };
    let detail = format!(
        "/dev/shm has {:.1} MiB free, a run maps about {:.1} MiB",
        mib(free),
        mib(need)
    );
    if free >= 2 * need {
        Check::ok("shm", detail)
    } else {
        Check::new(
            "shm",
            if free >= need {
                Status::Warn
            } else {
                Status::Fail
            },
            detail,
            "remove stale runs (`keepsight run` does it at start) or enlarge it: `mount -o remount,size=256m /dev/shm`",
        )
    }
}

/// The CPU frequency governors in use (one per CPU with cpufreq).
pub fn governors(sys_cpu: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(sys_cpu) else {
        return out;
    };
    let mut dirs: Vec<_> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    dirs.sort();
    for d in dirs {
        let name = d.file_name().and_then(|n| n.to_str()).unwrap_or("");
        let is_cpu = name
            .strip_prefix("cpu")
            .is_some_and(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_digit()));
        if is_cpu && let Ok(g) = std::fs::read_to_string(d.join("cpufreq/scaling_governor")) {
            out.push(g.trim().to_owned());
        }
    }
    out
}

/// The CPU frequency governor.
pub fn check_governor() -> Check {
    judge_governors(&governors(Path::new("/sys/devices/system/cpu")))
}

/// The governor verdict for the governors of every CPU.
pub fn judge_governors(govs: &[String]) -> Check {
    if govs.is_empty() {
        return Check::ok(
            "cpu-governor",
            "no cpufreq interface (fixed clock or virtual machine): nothing to set",
        );
    }
    let slow: Vec<&String> = govs
        .iter()
        .filter(|g| g.as_str() != "performance")
        .collect();
    if slow.is_empty() {
        Check::ok(
            "cpu-governor",
            format!("performance on all {} CPUs", govs.len()),
        )
    } else {
        Check::new(
            "cpu-governor",
            Status::Warn,
            format!(
                "{} of {} CPUs use \"{}\": the clock ramps up late after idle, adding latency",
                slow.len(),
                govs.len(),
                slow[0]
            ),
            "`cpupower frequency-set -g performance` (Debian package linux-cpupower)",
        )
    }
}

/// The kernel's clock source.
pub fn check_clock_source() -> Check {
    let dir = Path::new("/sys/devices/system/clocksource/clocksource0");
    let read = |f: &str| {
        std::fs::read_to_string(dir.join(f))
            .ok()
            .map(|s| s.trim().to_owned())
    };
    judge_clock_source(read("current_clocksource"), read("available_clocksource"))
}

/// Clock sources that are read without a system call (vDSO) and are stable.
pub const GOOD_CLOCK_SOURCES: [&str; 3] = ["tsc", "arch_sys_counter", "kvm-clock"];

/// The clock-source verdict: the current and the available sources.
pub fn judge_clock_source(current: Option<String>, available: Option<String>) -> Check {
    let Some(current) = current else {
        return Check::new(
            "clock-source",
            Status::Warn,
            "cannot read the clock source",
            "",
        );
    };
    if GOOD_CLOCK_SOURCES.contains(&current.as_str()) {
        return Check::ok(
            "clock-source",
            format!("{current}: timestamps cost no system call"),
        );
    }
    let avail = available.unwrap_or_default();
    let better = avail
        .split_whitespace()
        .find(|s| GOOD_CLOCK_SOURCES.contains(s));
    Check::new(
        "clock-source",
        Status::Warn,
        format!("{current} (available: {avail}): every timestamp is a slow system call"),
        match better {
            Some(b) => format!(
                "echo {b} > /sys/devices/system/clocksource/clocksource0/current_clocksource"
            ),
            None => "use a machine with a stable TSC or architected timer".into(),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_are_needed_only_for_devices_and_root_may_open_any() {
        let lookup = |g: &str| match g {
            "video" => Some(44),
            "dialout" => Some(20),
            _ => None,
        };
        assert_eq!(judge_groups(&[], false, &[], lookup).status, Status::Ok);
        assert_eq!(
            judge_groups(&["video"], true, &[], lookup).status,
            Status::Ok
        );
        assert_eq!(
            judge_groups(&["video", "dialout"], false, &[44, 20], lookup).status,
            Status::Ok
        );
        let c = judge_groups(&["video", "dialout"], false, &[44], lookup);
        assert_eq!(c.status, Status::Fail);
        assert!(c.fix.contains("usermod -aG dialout"), "{}", c.fix);
    }

    #[test]
    fn limits_are_judged_against_what_the_config_asks() {
        assert_eq!(judge_rtprio(0, 0, false).status, Status::Ok);
        assert_eq!(judge_rtprio(50, 99, false).status, Status::Ok);
        assert_eq!(judge_rtprio(50, 0, true).status, Status::Ok);
        let c = judge_rtprio(50, 10, false);
        assert_eq!(c.status, Status::Warn);
        assert!(c.fix.contains("LimitRTPRIO"));
        assert_eq!(judge_memlock(false, 65536, false).status, Status::Ok);
        assert_eq!(
            judge_memlock(true, libc::RLIM_INFINITY, false).status,
            Status::Ok
        );
        assert_eq!(judge_memlock(true, 65536, true).status, Status::Ok);
        let c = judge_memlock(true, 65536, false);
        assert_eq!(c.status, Status::Warn);
        assert!(c.detail.contains("65536") && c.fix.contains("LimitMEMLOCK"));
    }

    #[test]
    fn shm_space_is_judged_against_the_footprint() {
        let need = run_footprint_bytes(&Config::default());
        // Frames dominate: at least a few 640x480 frames.
        assert!(need > 3 * 640 * 480, "{need}");
        assert_eq!(judge_shm(Some(3 * need), need).status, Status::Ok);
        assert_eq!(judge_shm(Some(need + 1), need).status, Status::Warn);
        assert_eq!(judge_shm(Some(need / 2), need).status, Status::Fail);
        assert_eq!(judge_shm(None, need).status, Status::Fail);
        assert!(free_bytes(Path::new("/dev/shm")).is_some());
    }

    #[test]
    fn governor_and_clock_source_verdicts() {
        assert_eq!(judge_governors(&[]).status, Status::Ok);
        assert_eq!(
            judge_governors(&["performance".to_owned(), "performance".to_owned()]).status,
            Status::Ok
        );
        let c = judge_governors(&["performance".into(), "powersave".into()]);
        assert_eq!(c.status, Status::Warn);
        assert!(c.detail.contains("1 of 2"));
        assert_eq!(
            judge_clock_source(Some("tsc".into()), None).status,
            Status::Ok
        );
        let c = judge_clock_source(Some("hpet".into()), Some("hpet tsc acpi_pm".into()));
        assert_eq!(c.status, Status::Warn);
        assert!(c.fix.starts_with("echo tsc"), "{}", c.fix);
        assert_eq!(judge_clock_source(None, None).status, Status::Warn);
    }

    #[test]
    fn governors_are_read_from_sysfs_layout() {
        let dir = tempfile::tempdir().unwrap();
        for (cpu, g) in [("cpu0", "performance"), ("cpu1", "schedutil")] {
            std::fs::create_dir_all(dir.path().join(cpu).join("cpufreq")).unwrap();
            std::fs::write(
                dir.path().join(cpu).join("cpufreq/scaling_governor"),
                format!("{g}\n"),
            )
            .unwrap();
        }
        std::fs::create_dir_all(dir.path().join("cpufreq")).unwrap();
        assert_eq!(governors(dir.path()), vec!["performance", "schedutil"]);
    }
}
