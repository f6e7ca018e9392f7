//! A run namespace: its own iceoryx2 `global.prefix` and root path, derived from a run id, so
//! two runs (or two tests) on one machine never see each other.

use crate::base_dir::{self, IPC_BASE_ENV, current_uid};
use crate::error::IpcError;
use crate::stale::{self, MARKER_FILE};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use std::io::Write;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path as StdPath, PathBuf};

/// Environment variable that carries the run id to child processes.
pub const RUN_ID_ENV: &str = "KEEPSIGHT_RUN_ID";
/// Where iceoryx2 puts its shared-memory segments on Linux.
pub const SHM_DIR: &str = "/dev/shm";
const CONTRACT_FILE: &str = "keepsight-contract";
/// File in a run's root directory when a joining process created the namespace (a service
/// started on its own, a probe, a tool) rather than its owner ([`RunNamespace::create`]): then
/// the last process to leave removes it ([`RunNamespace::leave`]).
pub const SELF_MANAGED_FILE: &str = ".keepsight-self-managed";
/// Longest `root dir + 2 x run id` (bytes) that keeps iceoryx2's Unix-socket paths under the
/// kernel's 108-byte limit: the run id appears in the root path and in the socket prefix
/// (measured: 64 works, 68 fails with `ResourceCreationFailed`).
const MAX_SOCKET_NAME_BUDGET: usize = 64;

/// A node seen in a namespace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// Node name (the service name, e.g. `controller`).
    pub name: String,
    /// Process id of the node's process, if its details were readable.
    pub pid: Option<i32>,
    /// Whether the node's process is alive.
    pub alive: bool,
}

/// What a cleanup of dead nodes achieved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanupReport {
    /// Dead nodes whose resources were removed.
    pub removed: u32,
    /// Dead nodes whose resources could not be removed.
    pub failed: u32,
}

/// A run namespace (iceoryx2 prefix + root path) derived from a run id.
#[derive(Debug, Clone)]
pub struct RunNamespace {
    run_id: String,
    prefix: String,
    root: PathBuf,
    config: Config,
}

impl RunNamespace {
    /// The namespace of `run_id` under the default base directory `/tmp/keepsight-<uid>`
    /// (or `$KEEPSIGHT_IPC_DIR`). Run ids are 1-48 characters of `[A-Za-z0-9_-]`.
    pub fn new(run_id: &str) -> Result<Self, IpcError> {
        Self::with_base(run_id, &base_dir::ipc_base())
    }

    /// The namespace of the run id in `$KEEPSIGHT_RUN_ID` (set by the supervisor for children).
    pub fn from_env() -> Result<Self, IpcError> {
        let id = std::env::var(RUN_ID_ENV).map_err(|_| IpcError::InvalidRunId {
            run_id: String::new(),
            reason: format!("{RUN_ID_ENV} is not set; pass --run-id or start the service through `keepsight run`"),
        })?;
        Self::new(&id)
    }

    /// A fresh run id for process `pid`: `run-<pid>-<6 base-36 digits of the clock>`, short
    /// enough for iceoryx2's socket paths.
    pub fn fresh_run_id(pid: u32) -> String {
        let ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis() as u64);
        let mut n = ms % 36u64.pow(6);
        let mut digits = [b'0'; 6];
        for d in digits.iter_mut().rev() {
            *d = b"0123456789abcdefghijklmnopqrstuvwxyz"[(n % 36) as usize];
            n /= 36;
        }
        format!("run-{pid}-{}", String::from_utf8_lossy(&digits))
    }

    /// The namespace of `run_id` with its root under `base`.
    pub fn with_base(run_id: &str, base: &StdPath) -> Result<Self, IpcError> {
        let invalid = |reason: &str| IpcError::InvalidRunId {
            run_id: run_id.to_owned(),
            reason: reason.to_owned(),
        };
        if run_id.is_empty() || run_id.len() > 48 {
            return Err(invalid("must be 1-48 characters long"));
        }
        if !run_id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(invalid("may contain only letters, digits, '_' and '-'"));
        }
        let budget = base.as_os_str().len() + 2 * run_id.len();
        if budget > MAX_SOCKET_NAME_BUDGET {
            return Err(invalid(&format!(
                "together with the IPC directory `{}` it makes iceoryx2's Unix-socket paths too long \
                 ({budget} > {MAX_SOCKET_NAME_BUDGET} bytes of directory + 2 x run id); use a shorter \
                 {IPC_BASE_ENV} (e.g. /tmp/ks) or run id",
                base.display()
            )));
        }
        let prefix = format!("ks_{run_id}_");
        let root = base.join(run_id);
        let mut config = Config::default();
        config.global.prefix =
            FileName::new(prefix.as_bytes()).map_err(|e| invalid(&format!("{e:?}")))?;
        let mut root_str = root.display().to_string();
        root_str.push('/');
        config.global.set_root_path(
            &Path::new(root_str.as_bytes()).map_err(|e| invalid(&format!("{e:?}")))?,
        );
        Ok(RunNamespace {
            run_id: run_id.to_owned(),
            prefix,
            root,
            config,
        })
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// The iceoryx2 file-name prefix of this namespace (shared-memory names start with it).
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The iceoryx2 root path of this namespace (node and service files).
    pub fn root(&self) -> &StdPath {
        &self.root
    }

    /// The iceoryx2 configuration of this namespace.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Records this build's iceoryx2 version and message contract in the namespace, or checks
    /// them against what an earlier process of the run recorded.
    pub fn check_contract(&self) -> Result<(), IpcError> {
        let io = |operation, source| IpcError::Io {
            run_id: self.run_id.clone(),
            operation,
            path: self.root.display().to_string(),
            source,
        };
        self.ensure_root(true)?;
        let path = self.root.join(CONTRACT_FILE);
        let ours = crate::contract::Contract::of_this_build();
        match std::fs::read_to_string(&path) {
            Ok(text) => ours.check(&self.run_id, &text),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let tmp = self
                    .root
                    .join(format!("{CONTRACT_FILE}.{}", std::process::id()));
                std::fs::write(&tmp, ours.to_text()).map_err(|e| io("write", e))?;
                std::fs::rename(&tmp, &path).map_err(|e| io("rename", e))
            }
            Err(e) => Err(io("read", e)),
        }
    }

    /// Lists the nodes of this namespace.
    pub fn nodes(&self) -> Vec<NodeInfo> {
        let mut out = Vec::new();
        if !self.root.exists() {
            return out;
        }
        let _ = Node::<ipc::Service>::list(&self.config, |state| {
            let (view_details, alive) = match &state {
                NodeState::Alive(v) => (v.details().clone(), true),
                NodeState::Dead(v) => (v.details().clone(), false),
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => (None, false),
            };
            out.push(NodeInfo {
                name: view_details
                    .as_ref()
                    .map(|d| d.name().to_string())
                    .unwrap_or_default(),
                pid: view_details.as_ref().map(|d| d.process_id().value()),
                alive,
            });
            CallbackProgression::Continue
        });
        out
    }

    /// Removes the stale resources of every dead node in this namespace.
    pub fn cleanup_dead_nodes(&self) -> CleanupReport {
        let mut report = CleanupReport::default();
        if !self.root.exists() {
            return report;
        }
        let _ = Node::<ipc::Service>::list(&self.config, |state| {
            if let NodeState::Dead(view) = state {
                match view.try_remove_stale_resources() {
                    Ok(()) => report.removed += 1,
                    Err(_) => report.failed += 1,
                }
            }
            CallbackProgression::Continue
        });
        report
    }

    /// Every file this namespace has in `/dev/shm` and its root directory (if it exists).
    pub fn leftovers(&self) -> Vec<PathBuf> {
        let mut out = self.shm_files();
        if std::fs::symlink_metadata(&self.root).is_ok() {
            out.push(self.root.clone());
        }
        out
    }

    fn shm_files(&self) -> Vec<PathBuf> {
        std::fs::read_dir(SHM_DIR)
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(&self.prefix))
            .map(|e| e.path())
            .collect()
    }

    /// The base directory holding this namespace's root.
    pub fn base(&self) -> &StdPath {
        self.root.parent().unwrap_or(StdPath::new("/"))
    }

    /// Creates the namespace for a new run: checks (or creates, mode 0700) the base
    /// directory, creates the root directory (mode 0700, must not exist yet) with its
    /// [`MARKER_FILE`], creates iceoryx2's management segment and takes away the group and
    /// other access iceoryx2 gives it. Errors name the directory and, for an unusable base
    /// directory, `KEEPSIGHT_IPC_DIR`.
    pub fn create(&self) -> Result<(), IpcError> {
        base_dir::prepare(self.base())?;
        match std::fs::symlink_metadata(&self.root) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                self.ensure_root(false).inspect_err(|_| {
                    let _ = self.remove_all();
                })
            }
            _ => Err(IpcError::NotOurs {
                run_id: self.run_id.clone(),
                path: self.root.display().to_string(),
                reason: "it exists already; a new run needs a fresh namespace".into(),
            }),
        }
    }

    /// Creates the root directory with its marker if it is missing (the first process of a
    /// run does), after checking the base directory. `self_managed`: created by a process
    /// that joins it, not by its owner ([`SELF_MANAGED_FILE`]).
    fn ensure_root(&self, self_managed: bool) -> Result<(), IpcError> {
        let io = |operation, source| IpcError::Io {
            run_id: self.run_id.clone(),
            operation,
            path: self.root.display().to_string(),
            source,
        };
        base_dir::prepare(self.base())?;
        match std::fs::DirBuilder::new().mode(0o700).create(&self.root) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Ok(()),
            Err(e) => return Err(io("create", e)),
        }
        let mut marker = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(self.root.join(MARKER_FILE))
            .map_err(|e| io("create marker in", e))?;
        writeln!(
            marker,
            "{}\nkeepsight run namespace (uid {}); removed by keepsight once no process of the run is alive",
            self.run_id,
            current_uid()
        )
        .map_err(|e| io("write marker in", e))?;
        if self_managed {
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(self.root.join(SELF_MANAGED_FILE))
                .and_then(|mut f| {
                    writeln!(
                        f,
                        "created by pid {} joining it; the last process to leave removes the namespace",
                        std::process::id()
                    )
                })
                .map_err(|e| io("create self-managed mark in", e))?;
        }
        // iceoryx2 creates its management segment with the first node, world-writable
        // (hard-coded); create it now through a short-lived node and restrict it at once.
        let probe: NodeName = "keepsight-namespace"
            .try_into()
            .map_err(|e| IpcError::port("node", "name node", e))?;
        let node = NodeBuilder::new()
            .name(&probe)
            .config(&self.config)
            .create::<ipc::Service>()
            .map_err(|e| IpcError::port("node", "create node", e))?;
        drop(node);
        self.restrict_shm_permissions()?;
        Ok(())
    }

    /// Takes group and other access away from every shared-memory file of this namespace
    /// (never following symlinks); returns how many it changed. A file with this
    /// namespace's prefix that is not a regular file of the current user (squatted by
    /// someone else) is an error.
    pub fn restrict_shm_permissions(&self) -> Result<u32, IpcError> {
        let mut changed = 0;
        for path in self.shm_files() {
            let Ok(link) = std::fs::symlink_metadata(&path) else {
                continue;
            };
            if !link.is_file() || link.uid() != current_uid() {
                return Err(IpcError::NotOurs {
                    run_id: self.run_id.clone(),
                    path: path.display().to_string(),
                    reason: format!(
                        "shared memory with this run's prefix belongs to uid {} or is not a regular file; \
                         another user may be interfering, not using it",
                        link.uid()
                    ),
                });
            }
            let file = match std::fs::OpenOptions::new()
                .read(true)
                .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK | libc::O_CLOEXEC)
                .open(&path)
            {
                Ok(f) => f,
                // Removed meanwhile, or not readable yet (iceoryx2 initialises write-only).
                Err(_) => continue,
            };
            let Ok(meta) = file.metadata() else { continue };
            let mode = meta.mode() & 0o7777;
            if !meta.is_file() || meta.uid() != current_uid() || mode & 0o077 == 0 {
                continue;
            }
            file.set_permissions(std::fs::Permissions::from_mode(mode & 0o700))
                .map_err(|source| IpcError::Io {
                    run_id: self.run_id.clone(),
                    operation: "restrict permissions of",
                    path: path.display().to_string(),
                    source,
                })?;
            changed += 1;
        }
        Ok(changed)
    }

    /// Removes everything the namespace created and can prove it created: its
    /// shared-memory files owned by the current user, and its root directory if it carries
    /// the namespace's marker (see [`crate::stale::prove_run_root`]). Never follows
    /// symlinks. Call only when no process of the run is alive any more. A root directory
    /// that is not provably keepsight's is left alone and reported as [`IpcError::NotOurs`].
    pub fn remove_all(&self) -> Result<(), IpcError> {
        let uid = current_uid();
        let remove_err = |path: &StdPath, source| IpcError::Io {
            run_id: self.run_id.clone(),
            operation: "remove",
            path: path.display().to_string(),
            source,
        };
        for path in self.shm_files() {
            let Ok(meta) = std::fs::symlink_metadata(&path) else {
                continue;
            };
            if !meta.is_file() || meta.uid() != uid {
                continue;
            }
            match std::fs::remove_file(&path) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(remove_err(&path, e)),
            }
        }
        if std::fs::symlink_metadata(&self.root).is_err() {
            return Ok(());
        }
        if let Err(reason) = stale::prove_run_root(&self.root, &self.run_id, uid) {
            return Err(IpcError::NotOurs {
                run_id: self.run_id.clone(),
                path: self.root.display().to_string(),
                reason,
            });
        }
        // remove_dir_all does not follow symlinks inside the tree.
        match std::fs::remove_dir_all(&self.root) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(remove_err(&self.root, e)),
        }
    }

    /// Whether any node of this namespace is alive.
    pub fn has_alive_nodes(&self) -> bool {
        self.nodes().iter().any(|n| n.alive)
    }

    /// Whether a process that joined this namespace created it (not its owner, see
    /// [`SELF_MANAGED_FILE`]), as proven by its marker.
    pub fn is_self_managed(&self) -> bool {
        stale::prove_run_root(&self.root, &self.run_id, current_uid()).is_ok()
            && std::fs::symlink_metadata(self.root.join(SELF_MANAGED_FILE))
                .is_ok_and(|m| m.is_file() && m.uid() == current_uid())
    }

    /// Called by a participant of a self-managed namespace once its node is gone: when no
    /// node of the namespace is alive any more, removes what the namespace created
    /// ([`Self::remove_all`]; iceoryx2's management segment and the root directory remain
    /// otherwise). Returns whether it removed the namespace. A namespace with an owner
    /// (`keepsight run`) is never touched: its owner removes it.
    pub fn leave(&self) -> bool {
        if !self.is_self_managed() || self.has_alive_nodes() {
            return false;
        }
        self.cleanup_dead_nodes();
        self.remove_all().is_ok()
    }

    /// Removes what earlier runs left behind; returns the run ids cleaned.
    ///
    /// - Namespaces under this namespace's base directory that are provably keepsight's (a
    ///   real directory of the current user with a matching [`MARKER_FILE`]) and whose
    ///   nodes are all dead. One without any node that is younger than 10 s counts as still
    ///   starting and is left alone. Anything else under the base directory is never touched.
    /// - Shared memory of supervisor runs (`/dev/shm/ks_run-<pid>-<stamp>_…`) whose root
    ///   directory is gone: removed when the file is the current user's, its supervisor pid
    ///   is dead, it is older than [`crate::stale::ORPHAN_MIN_AGE`] and no live process
    ///   maps any shared memory of that run.
    pub fn remove_stale_runs(&self) -> Vec<String> {
        let base = self.base().to_path_buf();
        let uid = current_uid();
        let mut removed = Vec::new();
        for entry in std::fs::read_dir(&base).into_iter().flatten().flatten() {
            let id = entry.file_name().to_string_lossy().into_owned();
            if id == self.run_id {
                continue;
            }
            let Ok(ns) = RunNamespace::with_base(&id, &base) else {
                continue;
            };
            if stale::prove_run_root(&ns.root, &id, uid).is_err() {
                continue;
            }
            let nodes = ns.nodes();
            let starting = nodes.is_empty()
                && std::fs::symlink_metadata(ns.root.join(MARKER_FILE))
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| t.elapsed().ok())
                    .is_none_or(|age| age < std::time::Duration::from_secs(10));
            if !starting && !nodes.iter().any(|n| n.alive) {
                ns.cleanup_dead_nodes();
                if ns.remove_all().is_ok() {
                    removed.push(id);
                }
            }
        }
        removed.extend(self.remove_orphaned_shm());
        removed
    }

    /// The shared-memory half of [`Self::remove_stale_runs`]: supervisor runs whose root
    /// directory is gone (or lives under another base directory).
    fn remove_orphaned_shm(&self) -> Vec<String> {
        let uid = current_uid();
        let mut candidates: std::collections::BTreeMap<String, Vec<PathBuf>> = Default::default();
        for entry in std::fs::read_dir(SHM_DIR).into_iter().flatten().flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let Some((id, pid)) = stale::parse_run_shm_name(&name) else {
                continue;
            };
            if id == self.run_id || std::fs::symlink_metadata(self.base().join(id)).is_ok() {
                continue;
            }
            let Ok(meta) = std::fs::symlink_metadata(entry.path()) else {
                continue;
            };
            let old = meta
                .modified()
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age >= stale::ORPHAN_MIN_AGE);
            if meta.is_file() && meta.uid() == uid && old && !stale::pid_alive(pid) {
                candidates
                    .entry(id.to_owned())
                    .or_default()
                    .push(entry.path());
            }
        }
        if candidates.is_empty() {
            return Vec::new();
        }
        let mapped = stale::mapped_run_ids();
        let mut removed = Vec::new();
        for (id, files) in candidates {
            if mapped.contains(&id) {
                continue;
            }
            let mut all_gone = true;
            for file in &files {
                match std::fs::remove_file(file) {
                    Ok(()) => {}
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(_) => all_gone = false,
                }
            }
            if all_gone {
                removed.push(id);
            }
        }
        removed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids_are_checked() {
        let base = std::path::Path::new("/tmp/keepsight");
        assert!(RunNamespace::with_base("ok_id-1", base).is_ok());
        for bad in ["", "has space", "semi;colon", &"x".repeat(49)] {
            assert!(RunNamespace::with_base(bad, base).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn fresh_run_ids_fit_the_default_directory_for_any_pid() {
        let id = RunNamespace::fresh_run_id(4_194_304);
        assert!(id.starts_with("run-4194304-") && id.len() == 18, "{id}");
        assert!(RunNamespace::with_base(&id, &crate::base_dir::default_ipc_base()).is_ok());
    }

    #[test]
    fn too_long_a_directory_is_refused_with_the_reason() {
        let long = std::path::Path::new("/tmp/a-rather-long-directory-for-ipc");
        let e = RunNamespace::with_base("run-4194304-abcdef", long)
            .unwrap_err()
            .to_string();
        assert!(e.contains("too long") && e.contains(IPC_BASE_ENV), "{e}");
    }

    #[test]
    fn namespaces_are_isolated_by_prefix_and_root() {
        let base = std::path::Path::new("/tmp/keepsight");
        let a = RunNamespace::with_base("a", base).unwrap();
        let b = RunNamespace::with_base("b", base).unwrap();
        assert_ne!(a.prefix(), b.prefix());
        assert_ne!(a.root(), b.root());
    }

    fn scratch(tag: &str) -> (tempfile::TempDir, RunNamespace) {
        let base = tempfile::tempdir().unwrap();
        let id = format!("t{}-{tag}", std::process::id());
        let ns = RunNamespace::with_base(&id, base.path()).unwrap();
        (base, ns)
    }

    #[test]
    fn a_created_namespace_is_private_and_its_management_segment_not_world_writable() {
        let (_base, ns) = scratch("create");
        ns.create().unwrap();
        let root = std::fs::symlink_metadata(ns.root()).unwrap();
        assert_eq!(root.mode() & 0o777, 0o700);
        let marker = std::fs::read_to_string(ns.root().join(MARKER_FILE)).unwrap();
        assert_eq!(marker.lines().next(), Some(ns.run_id()));
        let shm = ns.shm_files();
        assert!(
            shm.iter()
                .any(|p| p.to_string_lossy().ends_with("global_mgmt")),
            "{shm:?}"
        );
        for p in &shm {
            let mode = std::fs::symlink_metadata(p).unwrap().mode() & 0o777;
            assert_eq!(mode & 0o077, 0, "{} {mode:o}", p.display());
        }
        assert!(
            ns.create().is_err(),
            "a second create must not reuse the root"
        );
        ns.remove_all().unwrap();
        assert!(ns.leftovers().is_empty(), "{:?}", ns.leftovers());
    }

    #[test]
    fn a_namespace_its_first_participant_created_goes_with_its_last() {
        let (_base, ns) = scratch("joined");
        let first = crate::Participant::join_with(&ns, "first", Default::default()).unwrap();
        assert!(ns.is_self_managed());
        let second = crate::Participant::join_with(&ns, "second", Default::default()).unwrap();
        drop(first);
        assert!(!ns.leftovers().is_empty(), "removed while a node was alive");
        drop(second);
        assert!(ns.leftovers().is_empty(), "{:?}", ns.leftovers());

        // An owned namespace stays for its owner to remove.
        let (_base, owned) = scratch("owned");
        owned.create().unwrap();
        drop(crate::Participant::join_with(&owned, "service", Default::default()).unwrap());
        assert!(!owned.is_self_managed());
        assert!(owned.root().join(MARKER_FILE).exists());
        owned.remove_all().unwrap();
    }

    #[test]
    fn remove_all_leaves_an_unmarked_root_and_a_symlinked_root_alone() {
        let (base, ns) = scratch("unmarked");
        std::fs::create_dir(ns.root()).unwrap();
        std::fs::write(ns.root().join("data.txt"), "mine").unwrap();
        assert!(matches!(ns.remove_all(), Err(IpcError::NotOurs { .. })));
        assert!(ns.root().join("data.txt").exists());
        std::fs::remove_dir_all(ns.root()).unwrap();

        let target = base.path().join("user-data");
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join(MARKER_FILE), format!("{}\n", ns.run_id())).unwrap();
        std::os::unix::fs::symlink(&target, ns.root()).unwrap();
        assert!(matches!(ns.remove_all(), Err(IpcError::NotOurs { .. })));
        assert!(
            std::fs::symlink_metadata(ns.root())
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert!(target.join(MARKER_FILE).exists());
    }
}
