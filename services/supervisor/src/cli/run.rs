//! `keepsight run CONFIG [--out DIR] [--set KEY=TOML_VALUE]... [--fault SERVICE@SECONDS]...
//! [--in-process]`: the scenario through all five processes (or, with `--in-process`, their
//! steps in one process); exit 0 only when the goal was reached with the landmark kept in
//! view (verdict `converged`), 1 otherwise (`reached-with-fov-violations`, `not-converged`,
//! an output or the recording not written whole), 2 on bad input, 128 + the signal when
//! stopped by SIGHUP (129), SIGINT (130) or SIGTERM (143).

use super::CliError;
use clap::Args;
use keepsight::metrics::Verdict;
use keepsight::run::{RunError, RunRequest, fault::parse_fault};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario config (TOML).
    pub config: PathBuf,
    /// Output directory for trajectory.csv, summary.json, report.md and the figures.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// Override a config key, e.g. --set scenario.timing="realtime" (repeatable).
    #[arg(long = "set", value_name = "KEY=TOML_VALUE")]
    pub set: Vec<String>,
    /// Kill SERVICE with SIGKILL at SECONDS of scenario time, e.g. controller@5 (repeatable).
    #[arg(long = "fault", value_name = "SERVICE@SECONDS")]
    pub fault: Vec<String>,
    /// Run the whole loop in this one process (the services' own steps, no IPC; lockstep
    /// only): the same output files, and the same trajectory.csv as the five-process run.
    #[arg(long)]
    pub in_process: bool,
    /// Record the whole run to this MCAP file (frames, poses, commands, scene, logs), to
    /// open in Foxglove or replay with `keepsight replay`. Frames: see `[record]`.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Serve the run to Foxglove (WebSocket, unauthenticated) at IP:PORT, e.g. 127.0.0.1:8765.
    #[arg(long, value_name = "ADDR", value_parser = keepsight_live::foxglove_live::parse_addr)]
    pub live: Option<std::net::SocketAddr>,
}

/// Validates everything first (nothing is started on bad input), then runs.
pub fn run(args: &RunArgs) -> Result<ExitCode, CliError> {
    let config = keepsight_config::load(&args.config, &args.set)?;
    super::check_goal_features(&args.config, &config, false)?;
    super::check_link_files(&args.config, &config)?;
    let faults = args
        .fault
        .iter()
        .map(|f| parse_fault(f, &config))
        .collect::<Result<Vec<_>, _>>()?;
    if args.out.is_file() {
        return Err(CliError::BadInput(format!(
            "--out: {}: is a file, expected a directory",
            args.out.display()
        )));
    }
    if let Some(path) = &args.record {
        keepsight_mcap::writer::check_record_path(path, args.in_process).map_err(|reason| {
            CliError::BadInput(format!("--record: {}: {reason}", path.display()))
        })?;
    }
    // A reused --out is cleaned (what keepsight wrote there before, listed in its manifest) or,
    // when keepsight did not write it, refused: see keepsight::output.
    let request = RunRequest {
        config_path: args.config.clone(),
        overrides: args.set.clone(),
        out_dir: args.out.clone(),
        faults,
        record: args.record.clone(),
        live: args.live,
    };
    keepsight_runtime::init_logging_with(args.record.as_ref().map(|_| {
        Box::new(keepsight_mcap::EventLayer::new(
            keepsight_mcap::logs::global_tap().clone(),
        )) as keepsight_runtime::ExtraLayer
    }));
    let result = if args.in_process {
        keepsight::run::in_process::run(&request, &config)
    } else {
        keepsight::run::run(&request, &config)
    };
    let (summary, failed) = match result {
        Ok(summary) => (summary, Vec::new()),
        Err(RunError::OutputsIncomplete { summary, failed }) => (*summary, failed),
        Err(e @ RunError::Interrupted(sig)) => {
            return Err(CliError::Stopped(
                e.to_string(),
                keepsight_ipc::signals::exit_code_for(sig),
            ));
        }
        // One line with the whole cause chain: "FILE: KEY: REASON" for bad input.
        Err(e) if e.is_bad_input() => {
            return Err(CliError::BadInput(
                keepsight_runtime::ErrorChain(&e).to_string(),
            ));
        }
        Err(e) => return Err(CliError::Failed(anyhow::Error::new(e))),
    };
    let m = &summary.metrics;
    let recording_note = summary
        .recording
        .as_ref()
        .and_then(|r| r.error.as_ref())
        .map_or(String::new(), |e| {
            format!("; recording ended early (write-error): {e}")
        });
    let recording_note = recording_note + &network_note(&summary.network_samples_rejected);
    outln!(
        "{}: {} after {:.2} s scenario time ({:.2} s wall, {} frames); final position error {:.4} m, heading error {:.3} deg, max |phi| {:.2} deg, {} FOV-violation frames{}; {} {}",
        config.scenario.name,
        one_line_verdict(m),
        m.sim_time_s,
        summary.wall_time_s,
        m.frames,
        m.final_position_error_m,
        m.final_heading_error_deg,
        m.max_abs_phi_deg,
        m.fov_violation_frames,
        recording_note,
        if failed.is_empty() {
            "wrote"
        } else {
            "could not write every file of"
        },
        args.out.display()
    );
    if !failed.is_empty() {
        // One line per file that is missing; the files not named here are complete.
        for e in &failed {
            errln!("keepsight: {e}");
        }
        return Ok(ExitCode::from(1));
    }
    // A recording that ended early is an output that could not be written whole: exit 1,
    // whatever the verdict (summary.json keeps the robot's own verdict).
    if let Some(e) = summary.recording.as_ref().and_then(|r| r.error.as_ref()) {
        errln!(
            "keepsight: {e} (the recording ended early; the file is closed after its last complete chunk)"
        );
        return Ok(ExitCode::from(1));
    }
    // Stopped by SIGINT/SIGTERM/SIGHUP: the outputs are written; exit 128 + the signal.
    if summary.stop_reason == keepsight::run::StopReason::Interrupted.name()
        && let Some(sig) = keepsight_ipc::signals::stop_signal()
    {
        return Ok(ExitCode::from(keepsight_ipc::signals::exit_code_for(sig)));
    }
    // Exit 0 only for "converged": the goal reached with the landmark kept in view.
    Ok(if m.verdict == Verdict::Converged {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The verdict as the one-line summary says it (the same words as report.md).
fn one_line_verdict(m: &keepsight::metrics::RunMetrics) -> String {
    let words = keepsight::run::report::verdict_sentence(m).replace("**", "");
    match m.verdict {
        Verdict::Converged => format!("converged ({words})"),
        Verdict::ReachedWithFovViolations => format!("NOT converged: {words}"),
        Verdict::NotConverged => "NOT converged".into(),
        Verdict::Stopped => "stopped (not converged)".into(),
    }
}

/// The one-line summary's mention of samples the link rejected from the network (empty
/// when none were).
fn network_note(rejected: &keepsight_runtime::network_rejections::NetworkRejections) -> String {
    use keepsight_runtime::network_rejections::{summary_line, total};
    match total(rejected) {
        0 => String::new(),
        n => format!(
            "; {n} samples rejected from the network ({})",
            summary_line(rejected)
        ),
    }
}
