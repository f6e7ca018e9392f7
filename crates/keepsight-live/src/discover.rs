//! Finding runs: every keepsight run namespace under the IPC base directory that carries a
//! run-info file, live or dead, and the one a command attaches to.

use crate::error::LiveError;
use crate::runinfo::{self, RunInfo};
use keepsight_ipc::{IPC_BASE_ENV, MARKER_FILE};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// A run found under the base directory.
#[derive(Debug, Clone, PartialEq)]
pub struct RunEntry {
    /// Its namespace root.
    pub root: PathBuf,
    /// What its supervisor wrote.
    pub info: RunInfo,
    /// Whether its supervisor still holds the run's lock and its pid is alive. A dead
    /// run's directory is left for the next `keepsight run` to clean up; no observer
    /// deletes anything.
    pub live: bool,
}

fn current_uid() -> u32 {
    // SAFETY: getuid has no preconditions.
    unsafe { libc::getuid() }
}

fn pid_alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

/// Refuses a directory of another user with a clear reason (never a hang or an empty list).
fn check_owner(path: &Path) -> Result<(), LiveError> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.uid() != current_uid() => Err(LiveError::Permission(format!(
            "{}: permission denied: it belongs to uid {}, you are uid {}; observe a run as the user who started it",
            path.display(),
            m.uid(),
            current_uid()
        ))),
        _ => Ok(()),
    }
}

/// Every run under `base` with a run-info file, sorted by start time. A missing base
/// directory has none; one of another user is a [`LiveError::Permission`].
pub fn list_runs(base: &Path) -> Result<Vec<RunEntry>, LiveError> {
    check_owner(base)?;
    let entries = match std::fs::read_dir(base) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied => {
            return Err(LiveError::Permission(format!(
                "{}: permission denied ({e}); observe a run as the user who started it",
                base.display()
            )));
        }
        Err(e) => return Err(LiveError::Failed(format!("{}: {e}", base.display()))),
    };
    let mut runs = Vec::new();
    for entry in entries.flatten() {
        let root = entry.path();
        let is_dir = std::fs::symlink_metadata(&root).is_ok_and(|m| m.is_dir());
        if !is_dir || !root.join(MARKER_FILE).exists() {
            continue;
        }
        check_owner(&root)?;
        let info = match RunInfo::read(&root) {
            Ok(info) => info,
            Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied => {
                return Err(LiveError::Permission(format!(
                    "{}: permission denied ({e})",
                    root.display()
                )));
            }
            // Not a supervised run (a benchmark's, a test's), or one still starting.
            Err(_) => continue,
        };
        let live = runinfo::lock_held(&root) && pid_alive(info.supervisor_pid);
        runs.push(RunEntry { root, info, live });
    }
    runs.sort_by(|a, b| {
        (a.info.started_unix_ms, &a.info.run_id).cmp(&(b.info.started_unix_ms, &b.info.run_id))
    });
    Ok(runs)
}

/// The live run to attach to: `run` when given (it must be live), else the only live run.
pub fn resolve(base: &Path, run: Option<&str>) -> Result<RunEntry, LiveError> {
    let runs = list_runs(base)?;
    let live: Vec<&RunEntry> = runs.iter().filter(|r| r.live).collect();
    match run {
        Some(id) => match runs.iter().find(|r| r.info.run_id == id) {
            Some(r) if r.live => Ok(r.clone()),
            Some(r) => Err(LiveError::BadInput(format!(
                "--run: {id}: the run is not live (its supervisor, pid {}, is gone)",
                r.info.supervisor_pid
            ))),
            None => Err(LiveError::BadInput(format!(
                "--run: {id}: no keepsight run of that id under {} (see `keepsight ls`)",
                base.display()
            ))),
        },
        None => match live.as_slice() {
            [one] => Ok((*one).clone()),
            [] => Err(LiveError::BadInput(format!(
                "keepsight: no live run under {} (start one with `keepsight run`, or set {IPC_BASE_ENV})",
                base.display()
            ))),
            many => Err(LiveError::BadInput(format!(
                "--run: {} live runs under {} ({}): name one",
                many.len(),
                base.display(),
                many.iter()
                    .map(|r| r.info.run_id.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runinfo::RunInfoWriter;

    fn make_run(base: &Path, id: &str) -> PathBuf {
        let root = base.join(id);
        std::fs::create_dir(&root).unwrap();
        std::fs::write(root.join(MARKER_FILE), format!("{id}\n")).unwrap();
        root
    }

    fn info(id: &str) -> RunInfo {
        let config = keepsight_config::parse("t.toml", "", &[]).unwrap();
        RunInfo::new(id, &config, Path::new("c.toml"), Path::new("out"))
    }

    #[test]
    fn live_and_dead_runs_are_told_apart_and_one_live_run_is_chosen() {
        let base = tempfile::tempdir().unwrap();
        assert!(list_runs(&base.path().join("missing")).unwrap().is_empty());
        let live_root = make_run(base.path(), "run-1-aaaaaa");
        let _writer = RunInfoWriter::start(&live_root, info("run-1-aaaaaa")).unwrap();
        let dead_root = make_run(base.path(), "run-2-bbbbbb");
        drop(RunInfoWriter::start(&dead_root, info("run-2-bbbbbb")).unwrap());
        make_run(base.path(), "no-info");
        let runs = list_runs(base.path()).unwrap();
        assert_eq!(runs.len(), 2, "{runs:?}");
        let live: Vec<_> = runs
            .iter()
            .filter(|r| r.live)
            .map(|r| r.info.run_id.as_str())
            .collect();
        assert_eq!(live, ["run-1-aaaaaa"]);
        assert_eq!(
            resolve(base.path(), None).unwrap().info.run_id,
            "run-1-aaaaaa"
        );
        let dead = resolve(base.path(), Some("run-2-bbbbbb")).unwrap_err();
        assert!(
            matches!(&dead, LiveError::BadInput(m) if m.contains("not live")),
            "{dead}"
        );
        let unknown = resolve(base.path(), Some("nope")).unwrap_err();
        assert!(
            unknown.to_string().contains("no keepsight run"),
            "{unknown}"
        );
        assert!(
            dead_root.exists(),
            "a dead run is never deleted by an observer"
        );
    }
}
