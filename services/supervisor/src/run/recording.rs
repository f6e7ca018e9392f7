//! `keepsight run --record FILE.mcap`: the hooks that start and finish the recording (its
//! logic lives in `keepsight-mcap`), and the `recording` section of `summary.json`.

use super::{RunError, RunRequest, StopReason};
use keepsight_config::Config;
use keepsight_ipc::{Credentials, RunNamespace};
use keepsight_mcap::{Capture, CaptureRequest};
use serde::Serialize;
use std::path::PathBuf;

/// `summary.json`'s `recording` section (runs with `--record`): how the recording ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RecordingReport {
    /// The MCAP file.
    pub file: PathBuf,
    /// Whether the file holds the whole run (summary and footer written).
    pub complete: bool,
    /// Why the recording ended: `finished` (with the run) or `write-error` (early: the file
    /// could not be written, e.g. a full disk; the run went on without it).
    pub end_reason: &'static str,
    /// The write error, naming the file and the operating system's reason (`null` when
    /// finished).
    pub error: Option<String>,
    /// After a write error: bytes of complete chunks the file kept (it is cut after its last
    /// complete chunk and closed, so it reads up to there).
    pub kept_bytes: Option<u64>,
    /// Messages handed to the writer, over every channel.
    pub messages: u64,
    /// Frames the capture could not queue (realtime, the writer behind).
    pub frames_dropped: u64,
    /// Frames overwritten in shared memory before the capture read them.
    pub frames_missing: u64,
}

/// Starts recording when `--record` was given: before any service starts, so the first
/// frame is in the file. Supervisor events go to the recording from here on.
pub fn start(
    request: &RunRequest,
    config: &Config,
    ns: &RunNamespace,
    credentials: Credentials,
) -> Result<Option<Capture>, RunError> {
    let Some(path) = &request.record else {
        return Ok(None);
    };
    let capture = Capture::start(
        ns,
        credentials,
        CaptureRequest {
            path: path.clone(),
            config: config.clone(),
            config_path: request.config_path.clone(),
            overrides: request.overrides.clone(),
            run_id: ns.run_id().to_owned(),
            log_dir: request.out_dir.join("logs"),
        },
    )?;
    keepsight_mcap::logs::global_tap().connect(capture.events());
    tracing::info!(file = %path.display(), "recording the run");
    Ok(Some(capture))
}

/// Records the stop reason and finishes the file; returns how the recording ended (`None`
/// without `--record`).
pub fn finish(
    capture: Option<Capture>,
    stop: StopReason,
    config: &Config,
    file: Option<&PathBuf>,
) -> Option<RecordingReport> {
    let capture = capture?;
    tracing::info!(stop_reason = stop.name(), "run stopped");
    keepsight_mcap::logs::global_tap().disconnect();
    let summary = capture.end();
    summary.log(config.scenario.timing == keepsight_config::Timing::Lockstep);
    Some(RecordingReport {
        file: file.cloned().unwrap_or_default(),
        complete: summary.write_error.is_none(),
        end_reason: match summary.write_error {
            None => "finished",
            Some(_) => "write-error",
        },
        error: summary.write_error.as_ref().map(ToString::to_string),
        kept_bytes: summary.abandoned.map(|a| a.kept_bytes),
        messages: summary.channels.values().map(|c| c.messages).sum(),
        frames_dropped: summary.loss.dropped,
        frames_missing: summary.loss.missing,
    })
}
