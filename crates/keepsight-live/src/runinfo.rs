//! The run-info file: what a live run tells its observers about itself (`run-info.json` in
//! the run's own root directory), and the supervisor's lock that proves the run is live.
//!
//! The supervisor writes the file atomically (temporary file + rename) when the run starts
//! and whenever a service changes state; it holds an exclusive `flock` on `supervisor.lock`
//! for the run's whole life. The kernel drops the lock when the supervisor dies, however it
//! dies (SIGKILL included), so a run whose lock is free is dead, whatever its file says.

use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};

/// The run-info file's name in the run's root directory.
pub const RUN_INFO_FILE: &str = "run-info.json";
/// The lock file the supervisor holds for the run's life.
pub const LOCK_FILE: &str = "supervisor.lock";

/// One service of a run, as its supervisor last saw it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServiceInfo {
    /// Service name (`controller`, `pose-estimator`, `camera`, `plant`).
    pub name: String,
    /// Process id of its current process, if one runs.
    pub pid: Option<u32>,
    /// `starting`, `running`, `restarting` or `stopped`.
    pub state: String,
    /// Restarts so far.
    pub restarts: u32,
}

/// What a live run publishes about itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The run id (its namespace directory's name).
    pub run_id: String,
    /// `scenario.name`.
    pub scenario: String,
    /// `scenario.timing`: `realtime` or `lockstep`.
    pub timing: String,
    /// When the run started, milliseconds since the Unix epoch.
    pub started_unix_ms: u64,
    /// The supervisor's process id.
    pub supervisor_pid: u32,
    /// The config file the run was started with.
    pub config_file: String,
    /// The run's output directory.
    pub out_dir: String,
    /// `camera.fps`.
    pub camera_fps: f64,
    /// The plant's step rate, Hz (1000 / `plant.step_ms`).
    pub plant_rate_hz: f64,
    /// The `--live` Foxglove WebSocket address, if one is served.
    pub live_addr: Option<String>,
    /// For a ground station's mirror of a run of another host: that run's id and the
    /// endpoint of its link (the mirror has an id of its own on this host).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub remote: Option<RemoteRun>,
    /// The services, in start order.
    pub services: Vec<ServiceInfo>,
}

/// Where a mirrored run really runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RemoteRun {
    /// The run's id on its own host.
    pub run_id: String,
    /// The Zenoh endpoint of its link.
    pub endpoint: String,
}

impl RunInfo {
    /// The static part of a run's info; services are filled in by [`RunInfoWriter::update`].
    pub fn new(
        run_id: &str,
        config: &keepsight_config::Config,
        config_file: &Path,
        out_dir: &Path,
    ) -> Self {
        RunInfo {
            run_id: run_id.to_owned(),
            scenario: config.scenario.name.clone(),
            timing: format!("{:?}", config.scenario.timing).to_lowercase(),
            started_unix_ms: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_millis() as u64),
            supervisor_pid: std::process::id(),
            config_file: config_file.display().to_string(),
            out_dir: out_dir.display().to_string(),
            camera_fps: config.camera.fps,
            plant_rate_hz: 1000.0 / config.plant.step_ms,
            live_addr: None,
            remote: None,
            services: Vec::new(),
        }
    }

    /// Reads `root/run-info.json`.
    pub fn read(root: &Path) -> std::io::Result<RunInfo> {
        let text = std::fs::read_to_string(root.join(RUN_INFO_FILE))?;
        serde_json::from_str(&text).map_err(std::io::Error::other)
    }
}

/// The supervisor's side: holds the lock and keeps the file current.
#[derive(Debug)]
pub struct RunInfoWriter {
    root: PathBuf,
    info: RunInfo,
    _lock: File,
}

impl RunInfoWriter {
    /// Takes the run's lock and writes the file (the run's root directory must exist).
    pub fn start(root: &Path, info: RunInfo) -> std::io::Result<RunInfoWriter> {
        let lock = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(root.join(LOCK_FILE))?;
        // SAFETY: flock on a file descriptor this function owns.
        if unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            return Err(std::io::Error::last_os_error());
        }
        let w = RunInfoWriter {
            root: root.to_owned(),
            info,
            _lock: lock,
        };
        w.write()?;
        Ok(w)
    }

    /// Replaces the services' part; rewrites the file only when something changed.
    pub fn update(&mut self, services: Vec<ServiceInfo>) {
        if services != self.info.services {
            self.info.services = services;
            if let Err(e) = self.write() {
                tracing::debug!(error = %e, "could not update the run-info file");
            }
        }
    }

    /// The info as last written.
    pub fn info(&self) -> &RunInfo {
        &self.info
    }

    fn write(&self) -> std::io::Result<()> {
        let tmp = self.root.join(format!(".{RUN_INFO_FILE}.tmp"));
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .truncate(true)
            .write(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&tmp)?;
        f.write_all(serde_json::to_string_pretty(&self.info)?.as_bytes())?;
        f.sync_data()?;
        std::fs::rename(&tmp, self.root.join(RUN_INFO_FILE))
    }
}

/// Whether some process holds the run's lock (the supervisor is alive). A missing lock file
/// means no supervisor ever held it.
pub fn lock_held(root: &Path) -> bool {
    let Ok(f) = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(root.join(LOCK_FILE))
    else {
        return false;
    };
    // SAFETY: flock on a file descriptor this function owns; a shared lock taken here is
    // released when `f` closes at the end of the function.
    let rc = unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_SH | libc::LOCK_NB) };
    rc != 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::EWOULDBLOCK)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info() -> RunInfo {
        let config = keepsight_config::parse("t.toml", "", &[]).unwrap();
        RunInfo::new("run-1-abc", &config, Path::new("c.toml"), Path::new("out"))
    }

    #[test]
    fn the_lock_is_held_while_the_writer_lives_and_the_file_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        assert!(!lock_held(dir.path()), "no lock file yet");
        let mut w = RunInfoWriter::start(dir.path(), info()).unwrap();
        assert!(lock_held(dir.path()));
        let svc = ServiceInfo {
            name: "camera".into(),
            pid: Some(42),
            state: "running".into(),
            restarts: 1,
        };
        w.update(vec![svc.clone()]);
        let back = RunInfo::read(dir.path()).unwrap();
        assert_eq!(back.services, vec![svc]);
        assert_eq!(back, *w.info());
        assert!(
            RunInfoWriter::start(dir.path(), info()).is_err(),
            "a second holder"
        );
        drop(w);
        assert!(!lock_held(dir.path()));
        assert!(
            RunInfo::read(dir.path()).is_ok(),
            "the file outlives a dead supervisor"
        );
    }
}
