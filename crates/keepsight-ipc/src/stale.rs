//! Proof that a path is keepsight's own before anything deletes it: the marker in a run's
//! root directory, the naming of a supervisor run's shared memory, ownership, liveness.

use std::collections::BTreeSet;
use std::os::unix::fs::MetadataExt;
use std::path::Path;
use std::time::Duration;

/// File written into a run's root directory when keepsight creates it; holds the run id.
pub const MARKER_FILE: &str = ".keepsight-run";

/// How old (by modification time) an orphaned shared-memory file must be before startup
/// cleanup removes it: guards against a fresh run of a reused pid.
pub const ORPHAN_MIN_AGE: Duration = Duration::from_secs(30);

/// Whether `dir` is provably the root directory keepsight created for `run_id`: a real
/// directory (not a symlink) owned by `uid`, holding a regular [`MARKER_FILE`] owned by `uid`
/// whose first line is `run_id`. `Err` says why not.
pub fn prove_run_root(dir: &Path, run_id: &str, uid: u32) -> Result<(), String> {
    let meta = std::fs::symlink_metadata(dir).map_err(|e| format!("cannot inspect it: {e}"))?;
    if meta.file_type().is_symlink() {
        return Err("it is a symlink".into());
    }
    if !meta.is_dir() {
        return Err("it is not a directory".into());
    }
    if meta.uid() != uid {
        return Err(format!("it is owned by uid {}, not {uid}", meta.uid()));
    }
    let marker = dir.join(MARKER_FILE);
    let m = std::fs::symlink_metadata(&marker)
        .map_err(|_| format!("it has no {MARKER_FILE} marker"))?;
    if !m.is_file() || m.uid() != uid {
        return Err(format!(
            "its {MARKER_FILE} is not a regular file of uid {uid}"
        ));
    }
    let text = std::fs::read_to_string(&marker).map_err(|e| format!("{MARKER_FILE}: {e}"))?;
    if text.lines().next() != Some(run_id) {
        return Err(format!("its {MARKER_FILE} names another run"));
    }
    Ok(())
}

/// The run id and supervisor pid of a shared-memory file name of a supervisor run:
/// `ks_run-<pid>-<6 base-36 digits>_<anything>`.
pub fn parse_run_shm_name(name: &str) -> Option<(&str, i32)> {
    let rest = name.strip_prefix("ks_")?;
    let (run_id, tail) = rest.split_once('_')?;
    if tail.is_empty() {
        return None;
    }
    let (pid, stamp) = run_id.strip_prefix("run-")?.split_once('-')?;
    let digits_ok = !pid.is_empty() && pid.len() <= 10 && pid.bytes().all(|b| b.is_ascii_digit());
    let stamp_ok = stamp.len() == 6
        && stamp
            .bytes()
            .all(|b| b.is_ascii_digit() || b.is_ascii_lowercase());
    if !digits_ok || !stamp_ok {
        return None;
    }
    let pid: i32 = pid.parse().ok().filter(|&p| p > 0)?;
    Some((run_id, pid))
}

/// Whether process `pid` exists (also when it belongs to another user).
pub fn pid_alive(pid: i32) -> bool {
    // SAFETY: signal 0 only checks whether the process exists and may be signalled.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

/// Run ids whose shared memory (`/dev/shm/ks_<run id>_…`) some live process has mapped,
/// read from every readable `/proc/<pid>/maps`.
pub fn mapped_run_ids() -> BTreeSet<String> {
    let mut ids = BTreeSet::new();
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let name = entry.file_name();
        if !name.to_string_lossy().bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        let Ok(maps) = std::fs::read_to_string(entry.path().join("maps")) else {
            continue;
        };
        for line in maps.lines() {
            if let Some(pos) = line.find("/dev/shm/") {
                let file = &line[pos + "/dev/shm/".len()..];
                if let Some((id, _)) = parse_run_shm_name(file.trim_end_matches(" (deleted)")) {
                    ids.insert(id.to_owned());
                }
            }
        }
    }
    ids
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn supervisor_run_shm_names_are_recognised() {
        assert_eq!(
            parse_run_shm_name("ks_run-12600-p7a1vv_9204dd_node.0_10_0.global_mgmt"),
            Some(("run-12600-p7a1vv", 12600))
        );
        for other in [
            "ks_t123-x-0_abc",
            "ks_run-12-abc_x",
            "ks_run-12-ABCDEF_x",
            "ks_run--abcdef_x",
            "ks_run-0-abcdef_x",
            "ks_run-12-abcdef_",
            "run-12-abcdef_x",
            "ks_bench-1-2_x",
            "something_else",
        ] {
            assert_eq!(parse_run_shm_name(other), None, "{other}");
        }
    }

    #[test]
    fn this_process_is_alive_and_a_reaped_child_is_not() {
        assert!(pid_alive(std::process::id() as i32));
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id() as i32;
        child.wait().unwrap();
        assert!(!pid_alive(pid));
    }

    #[test]
    fn only_a_marked_real_directory_of_ones_own_is_a_run_root() {
        let uid = crate::base_dir::current_uid();
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("run-1-abcdef");
        std::fs::create_dir(&root).unwrap();
        assert!(
            prove_run_root(&root, "run-1-abcdef", uid).is_err(),
            "no marker"
        );
        std::fs::write(root.join(MARKER_FILE), "run-2-abcdef\n").unwrap();
        assert!(
            prove_run_root(&root, "run-1-abcdef", uid).is_err(),
            "other id"
        );
        std::fs::write(root.join(MARKER_FILE), "run-1-abcdef\n").unwrap();
        assert_eq!(prove_run_root(&root, "run-1-abcdef", uid), Ok(()));
        assert!(
            prove_run_root(&root, "run-1-abcdef", uid + 1).is_err(),
            "other uid"
        );
        let link = tmp.path().join("run-3-abcdef");
        std::os::unix::fs::symlink(&root, &link).unwrap();
        let why = prove_run_root(&link, "run-1-abcdef", uid).unwrap_err();
        assert!(why.contains("symlink"), "{why}");
    }
}
