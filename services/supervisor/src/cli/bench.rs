//! `keepsight bench ARGS...`: the latency benchmark, and the subcommands that need OpenCV's
//! video and image I/O (`teach`, `record`, `calibrate`, `doctor`). Each lives in its own
//! binary (`keepsight-bench`, `keepsight-media`), which this module executes (found next to
//! `keepsight`, else on `PATH`) with the same arguments, so their help, exit codes and
//! outputs are their own, and `keepsight` itself (every run's supervisor) does not load
//! the 200-odd libraries behind OpenCV's video I/O.

use super::CliError;
use clap::Args;
use std::ffi::OsString;
use std::process::ExitCode;

/// The bench's binary.
pub const BENCH_BINARY: &str = "keepsight-bench";
/// The binary of `teach`, `record`, `calibrate` and `doctor`.
pub const MEDIA_BINARY: &str = "keepsight-media";

/// Arguments passed on unparsed (`keepsight SUBCOMMAND --help` lists them).
#[derive(Debug, Args)]
#[command(disable_help_flag = true)]
pub struct PassArgs {
    /// The subcommand's arguments (see `keepsight SUBCOMMAND --help`).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub args: Vec<OsString>,
}

/// Replaces this process with `keepsight-bench ARGS...`; returns only when that fails.
pub fn run(args: &PassArgs) -> Result<ExitCode, CliError> {
    Err(keepsight::cli_support::exec_tool(
        BENCH_BINARY,
        "keepsight bench",
        &args.args,
    ))
}

/// Replaces this process with `keepsight-media SUBCOMMAND ARGS...`.
pub fn media(subcommand: &str, args: &PassArgs) -> Result<ExitCode, CliError> {
    let mut all = vec![OsString::from(subcommand)];
    all.extend(args.args.iter().cloned());
    Err(keepsight::cli_support::exec_tool(
        MEDIA_BINARY,
        "keepsight",
        &all,
    ))
}
