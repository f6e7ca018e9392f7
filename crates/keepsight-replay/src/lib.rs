//! `keepsight replay FILE.mcap`: the recorded frames through the real pose-estimator and
//! controller (the code and config under test), compared with what the run published.
//!
//! The recorded config is the base, `--set` applies on top. Frames are fed in recorded
//! order, one at a time: frame k, then its pose and command, then frame k+1. A lockstep
//! recording with lossless frames of every frame replays bit-exact with unchanged code and
//! config; anything else is reported with why it may differ.

pub mod compare;
pub mod driver;
pub mod frames;
mod load;
pub mod report;

use compare::{FrameDiff, Tolerance, compare, mode_sequence};
use report::ReplaySummary;
use std::path::PathBuf;

/// What to replay.
#[derive(Debug, Clone)]
pub struct ReplayRequest {
    /// The recording.
    pub recording: PathBuf,
    /// Output directory (replay.json, report.md, diffs.svg, logs/).
    pub out_dir: PathBuf,
    /// `--set KEY=TOML_VALUE` on top of the recorded config.
    pub overrides: Vec<String>,
    /// Largest differences that count as equal.
    pub tolerance: Tolerance,
    /// `--record FILE.mcap`: record the replay itself there.
    pub record: Option<PathBuf>,
}

/// Why a replay could not be carried out.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Bad input (exit 2): the one line to print.
    #[error("{0}")]
    BadInput(String),
    /// The replay failed (exit 1).
    #[error("{0}")]
    Failed(String),
}

/// Replays and writes the output directory.
pub fn run(request: &ReplayRequest) -> Result<ReplaySummary, ReplayError> {
    let recorded = load::load(&request.recording).map_err(ReplayError::BadInput)?;
    let (config, overrides) = recorded_config(request, &recorded)?;
    let out = &request.out_dir;
    std::fs::create_dir_all(out)
        .map_err(|e| ReplayError::Failed(format!("{}: cannot create: {e}", out.display())))?;
    // The services read the recorded config from a file: replay's copy of it.
    let config_path = out.join("replay-config.toml");
    keepsight_report::output::write_bytes_atomic(&config_path, recorded.config_toml.as_bytes())
        .map_err(|e| ReplayError::Failed(e.to_string()))?;
    let record = request.record.as_ref().map(|path| driver::RecordReplay {
        path: path.clone(),
        config: config.clone(),
    });
    let replayed = driver::replay(
        &recorded.file,
        (&config_path, &overrides),
        &driver::log_dir(out),
        record.as_ref(),
        |seq| recorded.poses.contains_key(&seq),
    )?;
    let (summary, diffs) = summarize(request, &recorded, &replayed);
    report::write(out, &summary, &diffs).map_err(ReplayError::Failed)?;
    Ok(summary)
}

/// The recorded config with `--set` on top (and lockstep for a realtime recording). A bad
/// key is blamed on the recording (and the metadata record it came from), or on `--set`.
fn recorded_config(
    request: &ReplayRequest,
    recorded: &load::Recorded,
) -> Result<(keepsight_config::Config, Vec<String>), ReplayError> {
    let mut overrides = Vec::new();
    if recorded.timing == "realtime" {
        overrides.push("scenario.timing=\"lockstep\"".to_owned());
        overrides.push("camera.backend=\"synthetic\"".to_owned());
    }
    overrides.extend(request.overrides.iter().cloned());
    let origin = format!(
        "{} (metadata `{}`)",
        request.recording.display(),
        keepsight_mcap::encoder::META_CONFIG
    );
    let config = keepsight_config::parse(&origin, &recorded.config_toml, &overrides)
        .map_err(|e| ReplayError::BadInput(e.to_string()))?;
    if config.controller.estimator != keepsight_config::EstimatorKind::Vision {
        return Err(ReplayError::BadInput(format!(
            "{}: controller.estimator: the run used ground-truth poses, not the camera: there are no estimated poses to replay",
            request.recording.display()
        )));
    }
    Ok((config, overrides))
}

/// Why this replay may differ from the run, and whether it can be bit-exact at all.
fn notes(request: &ReplayRequest, recorded: &load::Recorded) -> (Vec<String>, bool) {
    let realtime = recorded.timing == "realtime";
    let mut notes = Vec::new();
    if realtime {
        notes.push("recorded in realtime, replayed in lockstep: the run's estimator skipped frames it was too slow for, its filter got commands at wall-clock times the replay does not reproduce, and the controller's hold on stale poses follows the wall clock, so differences are expected".to_owned());
    }
    if recorded.frames != "lossless" {
        notes.push("frames were stored as JPEG: the estimator sees decoded JPEG, not the captured pixels, so the replay cannot be bit-exact".to_owned());
    }
    if recorded.frame_every_n > 1 {
        notes.push(format!(
            "only every {}th frame was recorded: the estimator and controller see fewer frames than in the run",
            recorded.frame_every_n
        ));
    }
    if !request.overrides.is_empty() {
        notes.push(format!("changed: {}", request.overrides.join(", ")));
    }
    let bit_exact_possible =
        !realtime && recorded.frames == "lossless" && recorded.frame_every_n <= 1;
    (notes, bit_exact_possible)
}

/// Each replayed frame compared with the recording, and the summary of it all.
fn summarize(
    request: &ReplayRequest,
    recorded: &load::Recorded,
    replayed: &[driver::Replayed],
) -> (ReplaySummary, Vec<FrameDiff>) {
    let poses = &recorded.poses;
    let t0 = replayed.first().map_or(0, |r| r.header.capture_time_ns);
    let diffs: Vec<FrameDiff> = replayed
        .iter()
        .map(|r| {
            let seq = r.header.seq;
            let t_s = r.header.capture_time_ns.saturating_sub(t0) as f64 * 1e-9;
            compare(
                t_s,
                (&poses[&seq], recorded.commands.get(&seq)),
                (&r.pose, r.command.as_ref()),
                &request.tolerance,
            )
        })
        .collect();
    let recorded_modes = mode_sequence(
        replayed
            .iter()
            .filter_map(|r| recorded.commands.get(&r.header.seq).map(|c| c.mode)),
    );
    let new_modes = mode_sequence(replayed.iter().filter_map(|r| r.command.map(|c| c.mode)));
    let max = |f: fn(&FrameDiff) -> f64| diffs.iter().map(f).fold(0.0, f64::max);
    let (notes, bit_exact_possible) = notes(request, recorded);
    let summary = ReplaySummary {
        frames: diffs.len(),
        pose_mismatches: diffs.iter().filter(|d| d.pose_mismatch).count(),
        command_mismatches: diffs.iter().filter(|d| d.command_mismatch).count(),
        mode_sequence_equal: recorded_modes == new_modes,
        max_position_diff_m: max(|d| d.position_diff_m),
        max_heading_diff_deg: max(|d| d.heading_diff_deg),
        max_v_diff_mps: max(|d| d.v_diff_mps),
        max_omega_diff_radps: max(|d| d.omega_diff_radps),
        bit_exact: !diffs.is_empty() && diffs.iter().all(|d| d.bit_exact),
        bit_exact_possible,
        first_mismatch_frame: diffs
            .iter()
            .find(|d| d.pose_mismatch || d.command_mismatch)
            .map(|d| d.frame_seq),
        frames_recorded: recorded.frame_count,
        recorded_timing: recorded.timing.clone(),
        notes,
    };
    (summary, diffs)
}
