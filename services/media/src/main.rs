//! `keepsight-media`: the subcommands of `keepsight` that need OpenCV's video and image I/O
//! (`teach`, `record`, `calibrate`, `doctor`); `keepsight` executes this binary for them, so
//! the supervisor of every run does not load those libraries. One module per subcommand.

#[macro_use]
extern crate keepsight;

mod calibrate;
mod doctor;
mod record;
mod teach;

use clap::{Parser, Subcommand};
use keepsight::cli_support::CliError;
use std::process::ExitCode;

/// keepsight's video and image subcommands (run as `keepsight SUBCOMMAND`).
#[derive(Debug, Parser)]
#[command(name = "keepsight", version, about)]
struct Cli {
    /// What to do.
    #[command(subcommand)]
    command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
enum Command {
    /// Save the goal image's LED features (robot standing at the goal).
    Teach(teach::TeachArgs),
    /// Render the synthetic camera along a trajectory into a lossless video to play back
    /// with `camera.backend = "file"` (to record a run itself, use `run --record FILE.mcap`).
    Record(record::RecordArgs),
    /// Camera intrinsics and distortion from chessboard views: a `[camera]` fragment.
    Calibrate(calibrate::CalibrateArgs),
    /// Check that this machine is ready to run a config (camera, LEDs, limits, ...).
    Doctor(doctor::DoctorArgs),
}

fn dispatch(cli: Cli) -> Result<ExitCode, CliError> {
    match cli.command {
        Command::Teach(args) => teach::run(&args),
        Command::Record(args) => record::run(&args),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Doctor(args) => doctor::run(&args),
    }
}

fn main() -> ExitCode {
    keepsight::cli_support::finish(dispatch(Cli::parse()))
}
