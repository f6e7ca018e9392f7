//! The base directory that holds every run namespace's root path: one per user, private
//! (mode 0700), refused when another user owns it or others may write to it.

use crate::error::IpcError;
use std::os::unix::fs::{DirBuilderExt, MetadataExt};
use std::path::{Path, PathBuf};

/// Environment variable that overrides the base directory of namespace root paths.
pub const IPC_BASE_ENV: &str = "KEEPSIGHT_IPC_DIR";
/// Default base directory of a user's namespace root paths, followed by the user's uid
/// (`/tmp/keepsight-<uid>`).
pub const DEFAULT_IPC_BASE_PREFIX: &str = "/tmp/keepsight-";

/// The effective uid of this process.
pub fn current_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// The default base directory of the current user: `/tmp/keepsight-<uid>`.
pub fn default_ipc_base() -> PathBuf {
    PathBuf::from(format!("{DEFAULT_IPC_BASE_PREFIX}{}", current_uid()))
}

/// The base directory in use: `$KEEPSIGHT_IPC_DIR` if set, else [`default_ipc_base`].
pub fn ipc_base() -> PathBuf {
    std::env::var_os(IPC_BASE_ENV)
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(default_ipc_base)
}

/// What an existing base directory looks like, as far as the safety rules care.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BaseFacts {
    /// Whether it is a directory (after following a symlink the current user may trust).
    pub is_dir: bool,
    /// Owner uid.
    pub owner_uid: u32,
    /// Permission bits (`st_mode & 0o7777`).
    pub mode: u32,
}

/// Why an existing base directory must not be used, or `None` when it is fine for `uid`.
pub fn refusal(facts: BaseFacts, uid: u32) -> Option<String> {
    if !facts.is_dir {
        return Some("is not a directory".to_owned());
    }
    if facts.owner_uid != uid {
        return Some(format!(
            "is owned by uid {}, not by you (uid {uid})",
            facts.owner_uid
        ));
    }
    if facts.mode & 0o022 != 0 {
        return Some(format!(
            "is writable by {} (mode {:04o}); it must be private (chmod 700)",
            if facts.mode & 0o002 != 0 {
                "every user"
            } else {
                "its group"
            },
            facts.mode
        ));
    }
    None
}

/// Where a base directory's path comes from, for its error messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaseOrigin {
    /// `$KEEPSIGHT_IPC_DIR` names it.
    Env,
    /// The default `/tmp/keepsight-<uid>` (`KEEPSIGHT_IPC_DIR` is not set).
    Default,
    /// The caller chose it (a test, a tool with its own directory).
    Given,
}

impl BaseOrigin {
    /// Where `base` comes from in this process.
    pub fn of(base: &Path) -> Self {
        let env = std::env::var_os(IPC_BASE_ENV).filter(|v| !v.is_empty());
        match env {
            Some(v) if Path::new(&v) == base => BaseOrigin::Env,
            None if base == default_ipc_base() => BaseOrigin::Default,
            _ => BaseOrigin::Given,
        }
    }

    /// The words after the path in an error: where it comes from.
    pub fn describe(self) -> &'static str {
        match self {
            BaseOrigin::Env => " (from KEEPSIGHT_IPC_DIR)",
            BaseOrigin::Default => " (the default: KEEPSIGHT_IPC_DIR is not set)",
            BaseOrigin::Given => "",
        }
    }
}

fn refused(base: &Path, reason: String) -> IpcError {
    IpcError::BaseDir {
        path: base.display().to_string(),
        origin: BaseOrigin::of(base),
        reason,
    }
}

/// Creates `base` (mode 0700, parents too) when it is missing; then checks that it is a
/// directory owned by the current user that nobody else may write to. A symlink is followed
/// only when the current user or root owns the link itself.
pub fn prepare(base: &Path) -> Result<(), IpcError> {
    match std::fs::symlink_metadata(base) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            match std::fs::DirBuilder::new()
                .recursive(true)
                .mode(0o700)
                .create(base)
            {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(refused(base, format!("cannot be created: {e}"))),
            }
        }
        Err(e) => return Err(refused(base, format!("cannot be inspected: {e}"))),
        Ok(_) => {}
    }
    let link = std::fs::symlink_metadata(base)
        .map_err(|e| refused(base, format!("cannot be inspected: {e}")))?;
    let uid = current_uid();
    if link.file_type().is_symlink() && link.uid() != uid && link.uid() != 0 {
        return Err(refused(
            base,
            format!(
                "is a symlink owned by uid {}, not by you (uid {uid})",
                link.uid()
            ),
        ));
    }
    let meta =
        std::fs::metadata(base).map_err(|e| refused(base, format!("cannot be inspected: {e}")))?;
    let facts = BaseFacts {
        is_dir: meta.is_dir(),
        owner_uid: meta.uid(),
        mode: meta.mode() & 0o7777,
    };
    match refusal(facts, uid) {
        Some(reason) => Err(refused(base, reason)),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINE: u32 = 1000;

    fn dir(owner_uid: u32, mode: u32) -> BaseFacts {
        BaseFacts {
            is_dir: true,
            owner_uid,
            mode,
        }
    }

    #[test]
    fn a_private_directory_of_ones_own_is_accepted() {
        assert_eq!(refusal(dir(MINE, 0o700), MINE), None);
        assert_eq!(refusal(dir(MINE, 0o755), MINE), None);
    }

    #[test]
    fn another_users_directory_is_refused() {
        let why = refusal(dir(0, 0o700), MINE).unwrap();
        assert!(why.contains("uid 0") && why.contains("uid 1000"), "{why}");
    }

    #[test]
    fn a_directory_others_may_write_is_refused() {
        for mode in [0o777, 0o1777, 0o770, 0o702] {
            assert!(refusal(dir(MINE, mode), MINE).is_some(), "{mode:o}");
        }
    }

    #[test]
    fn a_file_is_refused() {
        let facts = BaseFacts {
            is_dir: false,
            owner_uid: MINE,
            mode: 0o600,
        };
        assert!(refusal(facts, MINE).is_some());
    }

    #[test]
    fn the_default_is_per_user() {
        let base = default_ipc_base();
        assert_eq!(
            base,
            PathBuf::from(format!("/tmp/keepsight-{}", current_uid()))
        );
    }

    #[test]
    fn prepare_creates_a_private_directory_and_refuses_a_shared_one() {
        let tmp = tempfile::tempdir().unwrap();
        let base = tmp.path().join("a/b");
        prepare(&base).unwrap();
        let mode = std::fs::metadata(&base).unwrap().mode() & 0o777;
        assert_eq!(mode, 0o700);
        std::fs::set_permissions(&base, std::os::unix::fs::PermissionsExt::from_mode(0o777))
            .unwrap();
        let e = prepare(&base).unwrap_err().to_string();
        assert!(e.contains(IPC_BASE_ENV) && e.contains("writable"), "{e}");
    }

    #[test]
    fn the_error_names_where_the_path_comes_from() {
        let refused_as = |origin: BaseOrigin| {
            IpcError::BaseDir {
                path: "/tmp/keepsight-1000".into(),
                origin,
                reason: "is owned by uid 0, not by you (uid 1000)".into(),
            }
            .to_string()
        };
        let default = refused_as(BaseOrigin::Default);
        assert!(
            default.starts_with(
                "IPC base directory /tmp/keepsight-1000 (the default: KEEPSIGHT_IPC_DIR is not \
                 set) is owned by uid 0"
            ),
            "{default}"
        );
        assert!(default.contains("remove it"), "{default}");
        let env = refused_as(BaseOrigin::Env);
        assert!(
            env.starts_with("IPC base directory /tmp/keepsight-1000 (from KEEPSIGHT_IPC_DIR) is"),
            "{env}"
        );
        assert!(env.contains("point KEEPSIGHT_IPC_DIR at"), "{env}");
        assert_eq!(
            BaseOrigin::of(Path::new("/nonexistent/keepsight-base")),
            BaseOrigin::Given
        );
    }
}
