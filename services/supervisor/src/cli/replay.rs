//! `keepsight replay FILE.mcap [--out DIR] [--set KEY=TOML_VALUE]... [--tolerance NAME=VALUE]...
//! [--record FILE.mcap]`: exit 0 when nothing differs beyond the tolerance, 1 when something does, 2 on bad input.

use super::CliError;
use clap::Args;
use keepsight_replay::{ReplayError, ReplayRequest, compare::Tolerance};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording (`keepsight run --record FILE.mcap`).
    pub recording: PathBuf,
    /// Output directory for replay.json, report.md and diffs.svg.
    #[arg(long, default_value = "out/replay")]
    pub out: PathBuf,
    /// Override a key of the recorded config for the services under test (repeatable).
    #[arg(long = "set", value_name = "KEY=TOML_VALUE")]
    pub set: Vec<String>,
    /// Largest difference that counts as equal: position_m, heading_deg, v_mps or
    /// omega_radps (repeatable; default 0: bit-exact).
    #[arg(long = "tolerance", value_name = "NAME=VALUE")]
    pub tolerance: Vec<String>,
    /// Record the replay itself into FILE.mcap (the channels of `run --record`).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
}

/// Replays and prints the verdict.
pub fn run(args: &ReplayArgs) -> Result<ExitCode, CliError> {
    let mut tolerance = Tolerance::default();
    for t in &args.tolerance {
        tolerance
            .set(t)
            .map_err(|e| CliError::BadInput(format!("--tolerance: {e}")))?;
    }
    if args.out.is_file() {
        return Err(CliError::BadInput(format!(
            "--out: {}: is a file, expected a directory",
            args.out.display()
        )));
    }
    if let Some(p) = &args.record {
        keepsight_mcap::writer::check_record_path(p, false)
            .map_err(|r| CliError::BadInput(format!("--record: {}: {r}", p.display())))?;
    }
    keepsight_runtime::init_logging();
    keepsight_ipc::signals::install();
    let request = ReplayRequest {
        recording: args.recording.clone(),
        out_dir: args.out.clone(),
        overrides: args.set.clone(),
        tolerance,
        record: args.record.clone(),
    };
    let s = match keepsight_replay::run(&request) {
        Ok(s) => s,
        Err(ReplayError::BadInput(line)) => return Err(CliError::BadInput(line)),
        Err(ReplayError::Failed(e)) => return Err(CliError::Failed(anyhow::anyhow!(e))),
    };
    outln!(
        "replayed {} frames: {} pose and {} command mismatches, mode sequence {}{}; max diff {:.3e} m, {:.3e} deg, {:.3e} m/s, {:.3e} rad/s; wrote {}",
        s.frames,
        s.pose_mismatches,
        s.command_mismatches,
        if s.mode_sequence_equal {
            "equal"
        } else {
            "differs"
        },
        if s.bit_exact { " (bit-exact)" } else { "" },
        s.max_position_diff_m,
        s.max_heading_diff_deg,
        s.max_v_diff_mps,
        s.max_omega_diff_radps,
        args.out.display()
    );
    for n in &s.notes {
        errln!("keepsight replay: note: {n}");
    }
    Ok(if s.equal() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
