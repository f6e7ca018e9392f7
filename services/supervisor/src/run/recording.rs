//! `keepsight run --record FILE.mcap`: the hooks that start and finish the recording (its
//! logic lives in `keepsight-mcap`).

use super::{RunError, RunRequest, StopReason};
use keepsight_config::Config;
use keepsight_ipc::{Credentials, RunNamespace};
use keepsight_mcap::{Capture, CaptureRequest};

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

/// Records the stop reason and finishes the file.
pub fn finish(capture: Option<Capture>, stop: StopReason, config: &Config) {
    let Some(capture) = capture else { return };
    tracing::info!(stop_reason = stop.name(), "run stopped");
    keepsight_mcap::logs::global_tap().disconnect();
    match capture.finish() {
        Ok(summary) => summary.log(config.scenario.timing == keepsight_config::Timing::Lockstep),
        Err(e) => tracing::error!(error = %e, "the recording is incomplete"),
    }
}
