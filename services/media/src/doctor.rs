//! `keepsight doctor CONFIG [--json]`: is this machine ready to run CONFIG? One line per
//! check (`ok`/`warn`/`fail`, with the fix), or JSON. Exit 0 when nothing fails, 1 when
//! something does, 2 on bad input. The checks are `keepsight-doctor`'s.

use super::CliError;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `doctor`.
#[derive(Debug, Args)]
pub struct DoctorArgs {
    /// The scenario config (TOML) the machine should run.
    pub config: PathBuf,
    /// Override a config key (repeatable).
    #[arg(long = "set", value_name = "KEY=TOML_VALUE")]
    pub set: Vec<String>,
    /// Print `{"checks": [{"name", "status", "detail", "fix"}]}` instead of lines.
    #[arg(long)]
    pub json: bool,
}

/// Runs the checks and prints them.
pub fn run(args: &DoctorArgs) -> Result<ExitCode, CliError> {
    let config = keepsight_config::load(&args.config, &args.set)?;
    let report = keepsight_doctor::diagnose(&config);
    if args.json {
        outln!("{}", report.to_json());
    } else {
        for check in &report.checks {
            outln!("{}", check.line());
        }
    }
    Ok(ExitCode::from(report.exit_code()))
}
