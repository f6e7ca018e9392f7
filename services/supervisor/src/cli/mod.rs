//! Command-line interface (clap derive). One module per subcommand; `teach`, `record`,
//! `calibrate` and `doctor` are `keepsight-media`'s and `bench` is `keepsight-bench`'s
//! (see [`bench`]). The output macros and [`CliError`] are `keepsight::cli_support`'s.

mod bench;
mod check;
mod plan;
mod replay;
mod run;
mod sweep;

use clap::{Parser, Subcommand};
pub use keepsight::cli_support::CliError;
use keepsight_config::Config;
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
    Teach(bench::PassArgs),
    /// Render the synthetic camera along a trajectory into a lossless video to play back
    /// with `camera.backend = "file"` (to record a run itself, use `run --record FILE.mcap`).
    Record(bench::PassArgs),
    /// Replay a `run --record` MCAP file through the pose estimator and controller and
    /// compare their poses and commands with the recorded ones.
    Replay(replay::ReplayArgs),
    /// The shortest path that keeps the landmark in view, beside the path the configured
    /// law drives.
    Plan(plan::PlanArgs),
    /// Run many start poses in one process (no IPC) and write sweep.csv and sweep.svg.
    Sweep(sweep::SweepArgs),
    /// Latency benchmark: transport (zero-copy vs socket), pipeline, compute.
    Bench(bench::PassArgs),
    /// Camera intrinsics and distortion from chessboard views: a `[camera]` fragment.
    Calibrate(bench::PassArgs),
    /// Check that this machine is ready to run a config (camera, LEDs, limits, ...).
    Doctor(bench::PassArgs),
    /// Live introspection of a running run: ls, echo, hz, top, stop.
    #[command(flatten)]
    Live(keepsight_live::cli::LiveCommand),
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

/// Reads the files `[link]` names (credentials, token) with the checks the link and the
/// supervisor apply at start, so `check` refuses what `run` would (one line, exit 2).
fn check_link_files(config_path: &std::path::Path, config: &Config) -> Result<(), CliError> {
    config.link.check_files().map_err(|(key, reason)| {
        keepsight_config::ConfigError::new(config_path.display().to_string(), key, reason).into()
    })
}

/// Runs the chosen subcommand.
pub fn dispatch(cli: Cli) -> Result<ExitCode, CliError> {
    match cli.command {
        Command::Check(args) => check::run(&args),
        Command::Run(args) => run::run(&args),
        Command::Teach(args) => bench::media("teach", &args),
        Command::Record(args) => bench::media("record", &args),
        Command::Replay(args) => replay::run(&args),
        Command::Plan(args) => plan::run(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Calibrate(args) => bench::media("calibrate", &args),
        Command::Doctor(args) => bench::media("doctor", &args),
        Command::Live(cmd) => match keepsight_live::cli::dispatch(&cmd) {
            Ok(code) => Ok(ExitCode::from(code)),
            Err(e @ keepsight_live::LiveError::BadInput(_)) => {
                Err(CliError::BadInput(e.to_string()))
            }
            Err(e) => Err(CliError::Failed(anyhow::anyhow!(e))),
        },
    }
}
