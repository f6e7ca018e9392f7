//! Command-line interface (clap derive). One module per subcommand.

/// Like `println!`, but a closed stdout (`keepsight check ... | head -1`, `| true`) is not
/// an error: the line is dropped quietly instead of panicking, and the command goes on.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout().lock(), $($arg)*);
    }};
}

/// Like `print!`, with a closed stdout ignored (see `outln!`).
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout().lock(), $($arg)*);
    }};
}

/// Like `eprintln!`, with a closed stderr ignored (see `outln!`).
macro_rules! errln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

mod bench;
mod calibrate;
mod check;
mod doctor;
mod record;
mod replay;
mod run;
mod sweep;
mod teach;

use clap::{Parser, Subcommand};
use keepsight_config::{Config, ConfigError};
use std::process::ExitCode;

/// keepsight: drive a unicycle robot to a goal pose with one camera, keeping a landmark
/// in view (Gans & Hutchinson).
#[derive(Debug, Parser)]
#[command(name = "keepsight", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate a config and print the resolved values.
    Check(check::CheckArgs),
    /// Run the scenario through all five processes and write the run directory.
    Run(run::RunArgs),
    /// Save the goal image's LED features (robot standing at the goal).
    Teach(teach::TeachArgs),
    /// Render the synthetic camera along a trajectory into a lossless video to play back
    /// with `camera.backend = "file"` (to record a run itself, use `run --record FILE.mcap`).
    Record(record::RecordArgs),
    /// Replay a `run --record` MCAP file through the pose estimator and controller and
    /// compare their poses and commands with the recorded ones.
    Replay(replay::ReplayArgs),
    /// Run many start poses in one process (no IPC) and write sweep.csv and sweep.svg.
    Sweep(sweep::SweepArgs),
    /// Latency benchmark: transport (zero-copy vs socket), pipeline, compute.
    Bench(bench::BenchArgs),
    /// Camera intrinsics and distortion from chessboard views: a `[camera]` fragment.
    Calibrate(calibrate::CalibrateArgs),
    /// Check that this machine is ready to run a config (camera, LEDs, limits, ...).
    Doctor(doctor::DoctorArgs),
    /// Live introspection of a running run: ls, echo, hz, top, stop.
    #[command(flatten)]
    Live(keepsight_live::cli::LiveCommand),
}

/// How a subcommand failed: bad input (exit 2, one line `FILE: KEY: REASON`) or a failure
/// while running (exit 1).
#[derive(Debug)]
pub enum CliError {
    /// Bad config, arguments or input file; the line to print.
    BadInput(String),
    /// Anything else.
    Failed(anyhow::Error),
    /// Stopped by a signal: the line to print and the exit code (128 + the signal).
    Stopped(String, u8),
}

impl From<ConfigError> for CliError {
    fn from(e: ConfigError) -> Self {
        CliError::BadInput(e.to_string())
    }
}

impl From<anyhow::Error> for CliError {
    fn from(e: anyhow::Error) -> Self {
        CliError::Failed(e)
    }
}

/// Rejects a goal-features file (`estimator.goal_features_file`) that cannot be read or is
/// not a goal image of the configured landmark and camera, before anything is started. With
/// `missing_ok` (`check`, before `teach` has created it) a file that does not exist passes.
fn check_goal_features(
    config_path: &std::path::Path,
    config: &Config,
    missing_ok: bool,
) -> Result<(), CliError> {
    match &config.estimator.goal_features_file {
        None => return Ok(()),
        Some(path) if missing_ok && !path.exists() => return Ok(()),
        Some(_) => {}
    }
    keepsight_pose_estimator::GoalFeatures::for_config(config)
        .map(|_| ())
        .map_err(|e| CliError::BadInput(format!("{}: {e}", config_path.display())))
}

/// Runs the chosen subcommand.
pub fn dispatch(cli: Cli) -> Result<ExitCode, CliError> {
    match cli.command {
        Command::Check(args) => check::run(&args),
        Command::Run(args) => run::run(&args),
        Command::Teach(args) => teach::run(&args),
        Command::Record(args) => record::run(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Doctor(args) => doctor::run(&args),
        Command::Live(cmd) => match keepsight_live::cli::dispatch(&cmd) {
            Ok(code) => Ok(ExitCode::from(code)),
            Err(e @ keepsight_live::LiveError::BadInput(_)) => {
                Err(CliError::BadInput(e.to_string()))
            }
            Err(e) => Err(CliError::Failed(anyhow::anyhow!(e))),
        },
    }
}
