//! `keepsight run CONFIG [--out DIR] [--set KEY=TOML_VALUE]... [--fault SERVICE@SECONDS]...
//! [--in-process]`: the scenario through all five processes (or, with `--in-process`, their
//! steps in one process); exit 0 when the goal was reached.

use super::CliError;
use clap::Args;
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
}

/// Validates everything first (nothing is started on bad input), then runs.
pub fn run(args: &RunArgs) -> Result<ExitCode, CliError> {
    let config = keepsight_config::load(&args.config, &args.set)?;
    let faults = args
        .fault
        .iter()
        .map(|f| parse_fault(f))
        .collect::<Result<Vec<_>, _>>()?;
    if args.out.is_file() {
        return Err(CliError::BadInput(format!(
            "--out: {}: is a file, expected a directory",
            args.out.display()
        )));
    }
    let request = RunRequest {
        config_path: args.config.clone(),
        overrides: args.set.clone(),
        out_dir: args.out.clone(),
        faults,
    };
    keepsight_runtime::init_logging();
    let summary = if args.in_process {
        keepsight::run::in_process::run(&request, &config)
    } else {
        keepsight::run::run(&request, &config)
    };
    let summary = summary.map_err(|e| match e {
        RunError::BadInput(e) => CliError::BadInput(e.to_string()),
        RunError::Rejected(line) => CliError::BadInput(line),
        RunError::Failed(e) => CliError::Failed(anyhow::anyhow!(e)),
    })?;
    let m = &summary.metrics;
    println!(
        "{}: {} after {:.2} s scenario time ({:.2} s wall, {} frames); final position error {:.4} m, heading error {:.3} deg, max |phi| {:.2} deg, {} FOV-violation frames; wrote {}",
        config.scenario.name,
        if m.converged {
            "converged"
        } else {
            "NOT converged"
        },
        m.sim_time_s,
        summary.wall_time_s,
        m.frames,
        m.final_position_error_m,
        m.final_heading_error_deg,
        m.max_abs_phi_deg,
        m.fov_violation_frames,
        args.out.display()
    );
    Ok(if m.converged {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
