//! The Python peers of the conformance tests: a virtual environment under the target
//! directory with the pinned packages of `tests/python/requirements.txt` (a Zenoh peer on
//! Zenoh's own API, another MCAP writer, BasicMicro's RoboClaw library, pyserial).
//!
//! `scripts/setup` creates it; the first test that needs it creates it too when it is
//! missing or its requirements changed, so `cargo test --workspace` on a fresh clone needs no
//! manual step. A stamp file holds the requirements it was built from.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The requirements file, relative to the workspace root.
pub const REQUIREMENTS: &str = "tests/python/requirements.txt";

/// The venv directory under the workspace's default target directory.
pub fn venv_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| crate::workspace().join("target"))
        .join("python-venv")
}

/// The venv's `python`, after making sure the venv holds the pinned requirements (once per
/// test process). Panics with the reason when it cannot be set up (no `python3`, no network
/// on a first run).
pub fn python() -> &'static Path {
    static READY: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    match READY.get_or_init(|| ensure_venv(&venv_dir())) {
        Ok(python) => python,
        Err(reason) => panic!("keepsight-test-support: Python venv: {reason}"),
    }
}

/// Creates or updates the venv at `dir` from the workspace's requirements; returns its
/// `python`. A file lock keeps concurrent test processes from installing at once.
pub fn ensure_venv(dir: &Path) -> Result<PathBuf, String> {
    let requirements_path = crate::workspace().join(REQUIREMENTS);
    let requirements = std::fs::read_to_string(&requirements_path)
        .map_err(|e| format!("{}: {e}", requirements_path.display()))?;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let lock_path = dir.join(".keepsight-venv.lock");
    let lock = File::create(&lock_path).map_err(|e| format!("{}: {e}", lock_path.display()))?;
    lock.lock()
        .map_err(|e| format!("cannot lock {}: {e}", lock_path.display()))?;
    let python = dir.join("bin/python");
    let stamp = dir.join(".keepsight-requirements");
    if python.is_file() && std::fs::read_to_string(&stamp).ok().as_deref() == Some(&requirements) {
        return Ok(python);
    }
    if !python.is_file() {
        run(Command::new("python3").args(["-m", "venv"]).arg(dir))?;
    }
    run(Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "-r",
        ])
        .arg(&requirements_path))?;
    std::fs::write(&stamp, &requirements).map_err(|e| format!("{}: {e}", stamp.display()))?;
    Ok(python)
}

fn run(command: &mut Command) -> Result<(), String> {
    let shown = format!("{command:?}");
    let out = command
        .output()
        .map_err(|e| format!("cannot start {shown}: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{shown} failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}
