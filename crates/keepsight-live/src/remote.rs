//! `--connect ENDPOINT`: the live commands on a run of another host. A child process,
//! `keepsight-link ground`, joins the remote run's link and mirrors the run into a private
//! IPC base directory of this user; the commands then watch the mirror as a local run.

use crate::error::LiveError;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The link binary that does the work.
const LINK_BINARY: &str = "keepsight-link";

/// Where a live command looks: this host, or a remote run's link.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct Remote {
    /// Watch a run of another host through its link: the Zenoh endpoint its `[link]`
    /// listens on, e.g. tcp/192.168.1.20:7447.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Option<String>,
    /// With --connect: a file of one `user:password` line, the credential the remote run's
    /// `link.credential_file` holds (needed by `stop --connect`, and by every command when
    /// the remote link requires it).
    #[arg(long, value_name = "FILE", requires = "connect")]
    pub credential: Option<PathBuf>,
    /// With --connect: how long to wait for the remote run to answer, seconds.
    #[arg(long, value_name = "S", default_value_t = 10, requires = "connect")]
    pub connect_timeout_s: u64,
}

fn command(remote: &Remote, endpoint: &str, run: Option<&str>) -> Result<Command, LiveError> {
    let program = keepsight_runtime::locate_binary(LINK_BINARY).ok_or_else(|| {
        LiveError::Failed(format!(
            "--connect: no executable `{LINK_BINARY}` next to keepsight or on PATH; {}",
            keepsight_runtime::build_hint()
        ))
    })?;
    let mut cmd = Command::new(program);
    cmd.args(["ground", "--connect", endpoint]);
    cmd.args(["--timeout-s", &remote.connect_timeout_s.to_string()]);
    if let Some(c) = &remote.credential {
        cmd.arg("--credential").arg(c);
    }
    if let Some(r) = run {
        cmd.args(["--run", r]);
    }
    // The child's own errors come as one `keepsight: ...` line; Zenoh's own records (an
    // ERROR per refused handshake, a dozen before a wrong credential's one line) are not the
    // user's business unless asked for (`RUST_LOG=...,zenoh=debug`).
    let filter = std::env::var("RUST_LOG").unwrap_or_else(|_| "warn".into());
    if !filter.contains("zenoh") {
        cmd.env("RUST_LOG", format!("{filter},zenoh=off"));
    }
    Ok(cmd)
}

/// Copies the child's stderr to ours, keeping its last `keepsight: ...` line (its error).
fn forward_stderr(child: &mut Child) -> Arc<Mutex<Option<String>>> {
    let last = Arc::new(Mutex::new(None));
    if let Some(err) = child.stderr.take() {
        let last = last.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                match line.strip_prefix("keepsight: ") {
                    Some(reason) => *last.lock().expect("not poisoned") = Some(reason.to_owned()),
                    None => eprintln!("{line}"),
                }
            }
        });
    }
    last
}

/// The child's failure as the command's: its exit code and its one line.
fn failure(code: Option<i32>, line: Option<String>, endpoint: &str) -> LiveError {
    let line =
        line.unwrap_or_else(|| format!("--connect {endpoint}: the link ended without a word"));
    match code {
        Some(2) => LiveError::BadInput(line),
        _ => LiveError::Failed(line),
    }
}

/// A remote run mirrored on this host for as long as this value lives.
pub struct Mirror {
    child: Child,
    base: PathBuf,
    run_id: String,
}

impl Mirror {
    /// Starts the mirror of the run at `remote.connect` (`run` when it has several) and
    /// waits until it is ready.
    pub fn start(remote: &Remote, run: Option<&str>) -> Result<Mirror, LiveError> {
        let endpoint = remote.connect.as_deref().expect("called with --connect");
        let base = PathBuf::from(format!(
            "{}-gs{}",
            keepsight_ipc::ipc_base().display(),
            std::process::id()
        ));
        let mut child = command(remote, endpoint, run)?
            .arg("--base")
            .arg(&base)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| LiveError::Failed(format!("--connect: starting {LINK_BINARY}: {e}")))?;
        let last_error = forward_stderr(&mut child);
        let (tx, rx) = mpsc::channel();
        let out = child.stdout.take().expect("piped");
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let deadline = Instant::now() + Duration::from_secs(remote.connect_timeout_s + 5);
        loop {
            match rx.recv_timeout(Duration::from_millis(100)) {
                Ok(line) => {
                    if let Some(id) = line.strip_prefix("ready ") {
                        return Ok(Mirror {
                            child,
                            base,
                            run_id: id.trim().to_owned(),
                        });
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) if Instant::now() < deadline => {}
                Err(_) => {
                    let status = match child.try_wait() {
                        Ok(Some(s)) => Some(s),
                        _ => {
                            let _ = child.kill();
                            child.wait().ok()
                        }
                    };
                    // Let the stderr thread take the last line.
                    std::thread::sleep(Duration::from_millis(50));
                    let line = last_error.lock().expect("not poisoned").take();
                    return Err(failure(status.and_then(|s| s.code()), line, endpoint));
                }
            }
        }
    }

    /// The IPC base directory the run is mirrored under.
    pub fn base(&self) -> &Path {
        &self.base
    }

    /// The remote run's id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }
}

impl Drop for Mirror {
    fn drop(&mut self) {
        // SIGTERM: the mirror removes its namespace and base directory on the way out.
        // SAFETY: kill with our own child's pid and a valid signal.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(3) {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        // It did not clean up: remove what it created (its namespace in its private base).
        if let Ok(ns) = keepsight_ipc::RunNamespace::with_base(&self.run_id, &self.base) {
            ns.cleanup_dead_nodes();
            let _ = ns.remove_all();
        }
        let _ = std::fs::remove_dir(&self.base);
    }
}

/// `stop --connect`: asks the remote run to stop and waits until it has ended; prints the
/// outcome. Refused (exit 2) unless the remote link has a credential and `--credential`
/// gives it.
pub fn stop(remote: &Remote, run: Option<&str>) -> Result<(), LiveError> {
    let endpoint = remote.connect.as_deref().expect("called with --connect");
    let mut child = command(remote, endpoint, run)?
        .arg("--stop")
        .stdin(Stdio::null())
        .stdout(Stdio::inherit())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| LiveError::Failed(format!("--connect: starting {LINK_BINARY}: {e}")))?;
    let last_error = forward_stderr(&mut child);
    let status = child
        .wait()
        .map_err(|e| LiveError::Failed(format!("--connect: waiting for {LINK_BINARY}: {e}")))?;
    if status.success() {
        return Ok(());
    }
    std::thread::sleep(Duration::from_millis(50));
    let line = last_error.lock().expect("not poisoned").take();
    Err(failure(status.code(), line, endpoint))
}
