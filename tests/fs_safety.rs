//! File-system and shared-memory safety through the real `keepsight` binary: cleanup never
//! touches what keepsight cannot prove it created, nothing it creates is writable by
//! others, shared memory of a killed run is reclaimed by its naming, and a base directory
//! of another user is refused with a hint naming `KEEPSIGHT_IPC_DIR`.

use keepsight_e2e::{SHORT_START, Sandbox, bin_dir, processes_mentioning, workspace};
use std::ffi::CString;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const PAPER: &str = "configs/paper.toml";
const NOBODY: u32 = 65534;

/// Sets the access and modification time of `path` (not following a symlink) `age_s` into
/// the past.
fn make_old(path: &Path, age_s: i64) {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs() as i64;
    let t = libc::timespec {
        tv_sec: now - age_s,
        tv_nsec: 0,
    };
    let c = CString::new(path.as_os_str().as_bytes()).unwrap();
    // SAFETY: valid NUL-terminated path and two timespecs.
    let r = unsafe {
        libc::utimensat(
            libc::AT_FDCWD,
            c.as_ptr(),
            [t, t].as_ptr(),
            libc::AT_SYMLINK_NOFOLLOW,
        )
    };
    assert_eq!(r, 0, "utimensat {}", path.display());
}

fn is_root() -> bool {
    // SAFETY: no preconditions.
    unsafe { libc::geteuid() == 0 }
}

fn chown(path: &Path, uid: u32) {
    let c = CString::new(path.as_os_str().as_bytes()).unwrap();
    // SAFETY: valid NUL-terminated path.
    assert_eq!(unsafe { libc::chown(c.as_ptr(), uid, uid) }, 0);
}

/// A pid that belonged to a process which has exited and been reaped.
fn dead_pid() -> u32 {
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    pid
}

fn shm_with_prefix(prefix: &str) -> Vec<PathBuf> {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .map(|e| e.path())
        .collect()
}

/// Every path under `dir` (itself included) that is group- or other-writable; symlinks are
/// not followed (their own mode bits mean nothing).
fn writable_by_others(dir: &Path) -> Vec<String> {
    let mut bad = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(p) = stack.pop() {
        let Ok(meta) = std::fs::symlink_metadata(&p) else {
            continue;
        };
        if meta.file_type().is_symlink() {
            continue;
        }
        if meta.mode() & 0o022 != 0 {
            bad.push(format!("{} {:o}", p.display(), meta.mode() & 0o7777));
        }
        if meta.is_dir() {
            stack.extend(
                std::fs::read_dir(&p)
                    .into_iter()
                    .flatten()
                    .flatten()
                    .map(|e| e.path()),
            );
        }
    }
    bad
}

#[test]
fn cleanup_leaves_user_data_in_the_ipc_directory_alone() {
    let sb = Sandbox::new();
    let ipc = sb.ipc.path();
    let elsewhere = tempfile::tempdir().unwrap();
    let user_dir = elsewhere.path().join("holiday");
    std::fs::create_dir(&user_dir).unwrap();
    std::fs::write(user_dir.join("beach.jpg"), "pixels").unwrap();
    let dirs = ["Documents", "photos_2024", "my-project", "run-123-abcdef"];
    for d in dirs {
        std::fs::create_dir(ipc.join(d)).unwrap();
        std::fs::write(ipc.join(d).join("precious.txt"), d).unwrap();
    }
    let link = ipc.join("run-1-aaaaaa");
    std::os::unix::fs::symlink(&user_dir, &link).unwrap();
    for d in dirs {
        make_old(&ipc.join(d).join("precious.txt"), 3600);
        make_old(&ipc.join(d), 3600);
    }
    make_old(&link, 3600);

    let run = sb.run("r", PAPER, &["--set", SHORT_START]);
    run.assert_exit(0);

    for d in dirs {
        let text = std::fs::read_to_string(ipc.join(d).join("precious.txt"))
            .unwrap_or_else(|e| panic!("{d} was touched by the cleanup: {e}"));
        assert_eq!(text, d);
    }
    let meta = std::fs::symlink_metadata(&link).expect("the symlink was removed");
    assert!(meta.file_type().is_symlink());
    assert_eq!(
        std::fs::read_to_string(user_dir.join("beach.jpg")).unwrap(),
        "pixels"
    );
    // The run removed its own namespace, and only that.
    let mut left: Vec<String> = std::fs::read_dir(ipc)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(
        left,
        [
            "Documents",
            "my-project",
            "photos_2024",
            "run-1-aaaaaa",
            "run-123-abcdef"
        ]
    );
}

/// Leftover shared-memory files of made-up supervisor runs, each a case of the orphan rule.
struct FakeShm {
    path: PathBuf,
    should_survive: bool,
    why: &'static str,
}

impl FakeShm {
    fn new(pid: u32, stamp: &str, age_s: i64, uid: u32, survive: bool, why: &'static str) -> Self {
        let path = PathBuf::from(format!(
            "/dev/shm/ks_run-{pid}-{stamp}_fs_safety_test.dynamic"
        ));
        std::fs::write(&path, [0u8; 64]).unwrap();
        if uid != 0 {
            chown(&path, uid);
        }
        make_old(&path, age_s);
        FakeShm {
            path,
            should_survive: survive,
            why,
        }
    }
}

impl Drop for FakeShm {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Maps `path` into this (live) process until dropped.
struct Mapping(*mut libc::c_void);

impl Mapping {
    fn of(path: &Path) -> Self {
        let file = std::fs::File::open(path).unwrap();
        // SAFETY: a fresh shared read-only mapping of a 64-byte file.
        let p = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                64,
                libc::PROT_READ,
                libc::MAP_SHARED,
                std::os::fd::AsRawFd::as_raw_fd(&file),
                0,
            )
        };
        assert_ne!(p, libc::MAP_FAILED);
        Mapping(p)
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        // SAFETY: unmaps the mapping created in `of`.
        unsafe { libc::munmap(self.0, 64) };
    }
}

#[test]
fn nothing_is_writable_by_others_and_a_killed_runs_shared_memory_is_reclaimed() {
    let sb = Sandbox::new();
    let (mut sup, run_dir) = sb.spawn_ready_realtime_run("killed", PAPER, Duration::from_secs(30));
    let run_id = run_dir.file_name().unwrap().to_string_lossy().into_owned();
    let prefix = format!("ks_{run_id}_");

    // While the run is live: its shared memory and its root are the owner's alone.
    let shm = shm_with_prefix(&prefix);
    assert!(shm.len() > 10, "the run's shared memory: {shm:?}");
    let open: Vec<String> = shm
        .iter()
        .filter_map(|p| {
            let mode = std::fs::symlink_metadata(p).ok()?.mode() & 0o7777;
            (mode & 0o022 != 0).then(|| format!("{} {mode:o}", p.display()))
        })
        .collect();
    assert!(
        open.is_empty(),
        "shared memory writable by others: {open:?}"
    );
    let bad = writable_by_others(&run_dir);
    assert!(
        bad.is_empty(),
        "files under the root writable by others: {bad:?}"
    );
    assert_eq!(
        std::fs::symlink_metadata(&run_dir).unwrap().mode() & 0o777,
        0o700
    );

    // Kill the supervisor (its services die with it) and lose the run directory.
    sup.kill().unwrap();
    sup.wait().unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    while !processes_mentioning(&run_id).is_empty() {
        assert!(
            Instant::now() < deadline,
            "services outlived the supervisor"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::fs::remove_dir_all(&run_dir).unwrap();
    let leaked = shm_with_prefix(&prefix);
    assert!(
        !leaked.is_empty(),
        "the killed run should have left shared memory"
    );
    for f in &leaked {
        make_old(f, 120);
    }

    let me = std::process::id();
    let dead = dead_pid();
    let mut fakes = vec![
        FakeShm::new(
            dead,
            "fsaaaa",
            120,
            0,
            false,
            "dead pid, old, ours, unmapped",
        ),
        FakeShm::new(me, "fsbbbb", 120, 0, true, "its pid is alive"),
        FakeShm::new(dead, "fscccc", 0, 0, true, "it is too young"),
        FakeShm::new(dead, "fsdddd", 120, 0, true, "a live process maps it"),
    ];
    if is_root() {
        fakes.push(FakeShm::new(
            dead,
            "fseeee",
            120,
            NOBODY,
            true,
            "another user owns it",
        ));
    }
    let _mapping = Mapping::of(&fakes[3].path);

    // A new run under another base directory reclaims by naming alone.
    let other = Sandbox::new();
    other
        .run("next", PAPER, &["--set", SHORT_START])
        .assert_exit(0);
    let still = shm_with_prefix(&prefix);
    assert!(
        still.is_empty(),
        "the killed run's shared memory was not reclaimed: {still:?}"
    );
    for fake in &fakes {
        assert_eq!(
            fake.path.exists(),
            fake.should_survive,
            "{} ({})",
            fake.path.display(),
            fake.why
        );
    }
}

/// Runs `keepsight run` with `base` as `KEEPSIGHT_IPC_DIR`, as `uid` (via setpriv when not
/// root's own uid); returns (exit code, stderr).
fn run_with_base(base: &Path, uid: u32) -> (Option<i32>, String) {
    let out = tempfile::tempdir().unwrap();
    chown(out.path(), uid);
    let exe = bin_dir().join("keepsight");
    let mut cmd = if uid == 0 {
        std::process::Command::new(&exe)
    } else {
        let mut c = std::process::Command::new("setpriv");
        c.args([
            &format!("--reuid={uid}"),
            &format!("--regid={uid}"),
            "--clear-groups",
        ])
        .arg(&exe);
        c
    };
    let output = cmd
        .current_dir(workspace())
        .env("KEEPSIGHT_IPC_DIR", base)
        .env("RUST_LOG", "warn")
        .args(["run", PAPER, "--out"])
        .arg(out.path().join("r"))
        .args(["--set", "supervisor.progress=false", "--set", SHORT_START])
        .output()
        .unwrap();
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn a_base_directory_of_another_user_or_open_to_others_is_refused_with_a_hint() {
    if !is_root() {
        eprintln!("skipped: needs root to create directories of another user and to switch users");
        return;
    }
    // Someone else's directory (e.g. created by another user before root's first run).
    let theirs = tempfile::tempdir().unwrap();
    chown(theirs.path(), NOBODY);
    let (code, err) = run_with_base(theirs.path(), 0);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("KEEPSIGHT_IPC_DIR") && err.contains(&format!("owned by uid {NOBODY}")),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert_eq!(
        std::fs::read_dir(theirs.path()).unwrap().count(),
        0,
        "nothing created"
    );

    // A directory every user may write to.
    let open = tempfile::tempdir().unwrap();
    std::fs::set_permissions(
        open.path(),
        std::os::unix::fs::PermissionsExt::from_mode(0o1777),
    )
    .unwrap();
    let (code, err) = run_with_base(open.path(), 0);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("KEEPSIGHT_IPC_DIR") && err.contains("writable"),
        "{err}"
    );

    // A non-root user after root has used the base directory.
    let roots = Sandbox::new();
    roots
        .run("root-run", PAPER, &["--set", SHORT_START])
        .assert_exit(0);
    let (code, err) = run_with_base(roots.ipc.path(), NOBODY);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("KEEPSIGHT_IPC_DIR") && err.contains("owned by uid 0"),
        "{err}"
    );
}
