//! The subscriber process: `keepsight-bench-peer ...`, started by the publisher side and
//! read back (one JSON line on stdout) when the case ends.

use crate::transport::{PeerReport, PeerSpec, TransportError};
use std::io::Read;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A running subscriber process (killed if dropped before [`PeerProcess::finish`]).
pub struct PeerProcess {
    child: Option<Child>,
}

impl PeerProcess {
    /// Starts `exe SPEC...` (`exe` is the `keepsight-bench-peer` binary).
    pub fn spawn(exe: &Path, spec: &PeerSpec) -> Result<Self, TransportError> {
        let child = Command::new(exe)
            .args(spec.to_args())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| TransportError::io(format!("start {}", exe.display()), e))?;
        Ok(PeerProcess { child: Some(child) })
    }

    /// Fails if the process has exited already (e.g. it could not open its ports).
    pub fn check_alive(&mut self) -> Result<(), TransportError> {
        let Some(child) = self.child.as_mut() else {
            return Err(TransportError::Peer("already finished".into()));
        };
        match child.try_wait() {
            Ok(None) => Ok(()),
            Ok(Some(status)) => {
                let child = self.child.take().expect("child present");
                let (_, err) = read_pipes(child);
                Err(TransportError::Peer(format!(
                    "exited early ({status}): {}",
                    err.trim()
                )))
            }
            Err(e) => Err(TransportError::io("wait for the subscriber", e)),
        }
    }

    /// Waits up to `timeout` for the process to exit and parses its report.
    pub fn finish(mut self, timeout: Duration) -> Result<PeerReport, TransportError> {
        let mut child = self.child.take().expect("child present");
        let deadline = Instant::now() + timeout;
        let status = loop {
            match child.try_wait() {
                Ok(Some(s)) => break s,
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(2))
                }
                Ok(None) => {
                    let _ = child.kill();
                    let _ = child.wait();
                    return Err(TransportError::Peer(format!(
                        "did not exit within {:.1} s after the end marker",
                        timeout.as_secs_f64()
                    )));
                }
                Err(e) => return Err(TransportError::io("wait for the subscriber", e)),
            }
        };
        let (out, err) = read_pipes(child);
        if !status.success() {
            return Err(TransportError::Peer(format!("{status}: {}", err.trim())));
        }
        let line = out
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("");
        serde_json::from_str(line)
            .map_err(|e| TransportError::Peer(format!("unreadable report {line:?}: {e}")))
    }
}

fn read_pipes(mut child: Child) -> (String, String) {
    let mut out = String::new();
    let mut err = String::new();
    if let Some(mut s) = child.stdout.take() {
        let _ = s.read_to_string(&mut out);
    }
    if let Some(mut s) = child.stderr.take() {
        let _ = s.read_to_string(&mut err);
    }
    let _ = child.wait();
    (out, err)
}

impl Drop for PeerProcess {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}
