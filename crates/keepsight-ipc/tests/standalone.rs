//! A service started on its own (not by `keepsight run`) through the real binaries:
//!
//! - it creates its namespace when it joins and removes it when it leaves last, so nothing
//!   of it (iceoryx2's `…global_mgmt` segment, the root directory) stays in /dev/shm or
//!   under the base directory; a namespace its owner created is left to the owner;
//! - an unusable default base directory is named as the default (KEEPSIGHT_IPC_DIR unset),
//!   not as if KEEPSIGHT_IPC_DIR had pointed there.

use keepsight_ipc::{IPC_BASE_ENV, RunNamespace};
use keepsight_test_support::{binary, workspace};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const PAPER: &str = "configs/paper.toml";

/// Starts `keepsight-plant-sim PAPER --run-id ns` alone under `ns`'s base directory and waits
/// for its ready marker.
fn start_plant(ns: &RunNamespace) -> Child {
    let mut child = Command::new(binary("keepsight-plant-sim"))
        .current_dir(workspace())
        .env(IPC_BASE_ENV, ns.base())
        .env("RUST_LOG", "warn")
        .args([PAPER, "--run-id", ns.run_id()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let ready = ns.root().join("ready/plant");
    let deadline = Instant::now() + Duration::from_secs(20);
    while !ready.exists() {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("plant exited before it was ready: {status}");
        }
        assert!(Instant::now() < deadline, "plant not ready");
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

/// SIGTERM, as `systemctl stop` or Ctrl-C would; the exit status.
fn stop(mut child: Child) -> std::process::ExitStatus {
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    child.wait().unwrap()
}

#[test]
fn a_service_started_on_its_own_leaves_nothing_behind() {
    let base = tempfile::tempdir().unwrap();
    let ns =
        RunNamespace::with_base(&format!("alone-{}", std::process::id()), base.path()).unwrap();
    let plant = start_plant(&ns);
    let shm: Vec<_> = ns
        .leftovers()
        .into_iter()
        .filter(|p| p.to_string_lossy().ends_with("global_mgmt"))
        .collect();
    assert_eq!(shm.len(), 1, "the namespace is up: {:?}", ns.leftovers());
    let status = stop(plant);
    assert!(status.success(), "{status}");
    assert!(ns.leftovers().is_empty(), "left: {:?}", ns.leftovers());
}

#[test]
fn a_namespace_with_an_owner_is_left_to_the_owner() {
    let base = tempfile::tempdir().unwrap();
    let ns =
        RunNamespace::with_base(&format!("owned-{}", std::process::id()), base.path()).unwrap();
    ns.create().unwrap();
    let status = stop(start_plant(&ns));
    assert!(status.success(), "{status}");
    let left = ns.leftovers();
    assert!(
        left.iter()
            .any(|p| p.to_string_lossy().ends_with("global_mgmt"))
            && left.contains(&ns.root().to_path_buf()),
        "the owner's namespace went: {left:?}"
    );
    ns.remove_all().unwrap();
    assert!(ns.leftovers().is_empty(), "{:?}", ns.leftovers());
}

#[test]
fn an_unusable_default_base_directory_is_named_as_the_default() {
    // SAFETY: no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: needs root to create a directory another user's default collides with");
        return;
    }
    const NOBODY: u32 = 65534;
    let default = std::path::PathBuf::from(format!("/tmp/keepsight-{NOBODY}"));
    if default.exists() {
        eprintln!("skipped: {} exists (nobody's own runs?)", default.display());
        return;
    }
    // Root created nobody's default base directory first: nobody must not use it.
    std::fs::create_dir(&default).unwrap();
    let out = Command::new("setpriv")
        .args([
            &format!("--reuid={NOBODY}"),
            &format!("--regid={NOBODY}"),
            "--clear-groups",
        ])
        .arg(binary("keepsight-plant-sim"))
        .current_dir(workspace())
        .env_remove(IPC_BASE_ENV)
        .args([PAPER, "--run-id", "default-base"])
        .output()
        .unwrap();
    std::fs::remove_dir(&default).unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.starts_with(&format!(
            "keepsight-plant-sim: IPC base directory {} (the default: KEEPSIGHT_IPC_DIR is not set) \
             is owned by uid 0",
            default.display()
        )),
        "{err}"
    );
    assert!(!err.contains("KEEPSIGHT_IPC_DIR:"), "{err}");
}
