//! A process's heartbeat: the CLOCK_MONOTONIC time (ns, 8 bytes little-endian) of the last
//! pass through [`crate::run_wait_loop`], kept in a small file the supervisor reads. A process
//! that is stopped (SIGSTOP, a debugger holding it) or stuck in a callback stops beating,
//! while one that waits for input keeps beating (the wait never blocks longer than
//! [`crate::wait::MAX_BLOCK`]), so the supervisor can tell hung from idle.

use crate::clock::monotonic_ns;
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::Path;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

/// Beats closer together than this are skipped (keeps the hot loop free of syscalls).
pub const BEAT_EVERY_NS: u64 = 50_000_000;

static FILE: OnceLock<File> = OnceLock::new();
static LAST_NS: AtomicU64 = AtomicU64::new(0);

/// Starts beating into `path` (created or truncated); later calls are ignored.
pub fn start(path: &Path) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let file = File::create(path)?;
    let _ = FILE.set(file);
    LAST_NS.store(0, Ordering::Relaxed);
    beat();
    Ok(())
}

/// Records that the process is making progress (cheap when called often).
pub fn beat() {
    let Some(file) = FILE.get() else { return };
    let now = monotonic_ns();
    if now.saturating_sub(LAST_NS.load(Ordering::Relaxed)) < BEAT_EVERY_NS {
        return;
    }
    LAST_NS.store(now, Ordering::Relaxed);
    let _ = file.write_at(&now.to_le_bytes(), 0);
}

/// The last beat recorded in `path` (CLOCK_MONOTONIC ns), if the file holds one.
pub fn read(path: &Path) -> Option<u64> {
    let file = File::open(path).ok()?;
    let mut buf = [0u8; 8];
    file.read_exact_at(&mut buf, 0).ok()?;
    Some(u64::from_le_bytes(buf))
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_beat_is_readable_and_recent() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("hb").join("svc");
        super::start(&path).unwrap();
        let t = super::read(&path).unwrap();
        let now = crate::monotonic_ns();
        assert!(t <= now && now - t < 5_000_000_000);
        assert_eq!(super::read(&dir.path().join("missing")), None);
    }
}
