//! Boots the host's installed system in a container (`systemd-nspawn`, package
//! systemd-container) with systemd as its init, so that the packaged unit runs with its whole
//! sandbox as on a robot, also where the test machine itself does not run systemd.
//!
//! The container sees the host's `/usr` and `/etc` read-only (the installed package, the
//! `keepsight` user), a fresh `/var` and `/dev`, its own network (loopback only), its own
//! `/etc/systemd/system` holding one unit, `keepsight-e2e.service`, that runs a driver script
//! and powers the container off. `/result` (the script, what it writes) and
//! `/var/lib/keepsight` (the unit's StateDirectory) are directories of the test.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The container's unit that runs `/result/driver.sh` once the system is up.
const DRIVER_UNIT: &str = "[Unit]
Description=keepsight package test driver
After=multi-user.target

[Service]
Type=oneshot
ExecStart=/result/driver.sh
ExecStopPost=/usr/bin/systemctl poweroff --no-block
";

/// What a boot left: the driver's `/result` and the unit's state directory.
pub struct Boot {
    _dir: tempfile::TempDir,
    /// The container's `/result`.
    pub result: PathBuf,
    /// The container's `/var/lib/keepsight`.
    pub state: PathBuf,
}

impl Boot {
    /// A file the driver wrote into `/result` (empty when it did not).
    pub fn read(&self, name: &str) -> String {
        std::fs::read_to_string(self.result.join(name)).unwrap_or_default()
    }
}

/// Whether `systemd-nspawn` is installed (`None`), or why the boot cannot be tried.
pub fn unavailable() -> Option<&'static str> {
    let nspawn = Command::new("systemd-nspawn").arg("--version").output();
    match nspawn {
        Ok(out) if out.status.success() => None,
        _ => Some("systemd-nspawn is not installed (scripts/setup installs systemd-container)"),
    }
}

/// An empty root with the mount points and merged-/usr symlinks the binds need, and the
/// os-release file nspawn looks for before it mounts anything.
fn skeleton(root: &Path) {
    for d in [
        "usr", "etc", "var", "dev", "proc", "sys", "run", "tmp", "home", "root", "result",
    ] {
        std::fs::create_dir_all(root.join(d)).unwrap();
    }
    for (link, target) in [
        ("bin", "usr/bin"),
        ("sbin", "usr/sbin"),
        ("lib", "usr/lib"),
        ("lib64", "usr/lib64"),
    ] {
        std::os::unix::fs::symlink(target, root.join(link)).unwrap();
    }
    std::fs::copy("/etc/os-release", root.join("etc/os-release")).unwrap();
}

/// Boots the container, runs `driver` (a shell script) as its `/result/driver.sh` and waits
/// until the container powered off, at most `timeout_s`; `Err` with nspawn's output when it
/// did not end by itself.
pub fn boot(driver: &str, timeout_s: u64) -> Result<Boot, String> {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let (root, units) = (dir.path().join("root"), dir.path().join("units"));
    let (result, state) = (dir.path().join("result"), dir.path().join("state"));
    skeleton(&root);
    let wants = units.join("multi-user.target.wants");
    for d in [&wants, &result, &state] {
        std::fs::create_dir_all(d).unwrap();
    }
    std::fs::write(units.join("keepsight-e2e.service"), DRIVER_UNIT).unwrap();
    std::os::unix::fs::symlink(
        "/etc/systemd/system/keepsight-e2e.service",
        wants.join("keepsight-e2e.service"),
    )
    .unwrap();
    let script = result.join("driver.sh");
    std::fs::write(&script, driver).unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    let uuid = std::fs::read_to_string("/proc/sys/kernel/random/uuid").unwrap();
    let bind = |from: &Path, to: &str| format!("--bind={}:{to}", from.display());
    let out = Command::new("timeout")
        .args([
            "-s",
            "KILL",
            &timeout_s.to_string(),
            "systemd-nspawn",
            "-q",
            "-D",
        ])
        .arg(&root)
        .args(["--bind-ro=/usr", "--bind-ro=/etc", "--tmpfs=/var"])
        .args(["--private-network", "--link-journal=no", "--register=no"])
        .args(["--keep-unit", "--console=pipe"])
        .arg(format!("--uuid={}", uuid.trim()))
        .arg(format!("--machine=ks-pkg-{}", std::process::id()))
        .arg(bind(&units, "/etc/systemd/system"))
        .arg(bind(&result, "/result"))
        .arg(bind(&state, "/var/lib/keepsight"))
        .arg("-b")
        .output()
        .unwrap();
    let said = || {
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    };
    if out.status.code() == Some(137) || out.status.code().is_none() {
        return Err(format!("the container ran over {timeout_s} s: {}", said()));
    }
    Ok(Boot {
        _dir: dir,
        result,
        state,
    })
}
