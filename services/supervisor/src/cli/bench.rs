//! `keepsight bench ARGS...`: the latency benchmark. It is its own crate and binary
//! (`keepsight-bench`); this subcommand executes the `keepsight-bench` found next to
//! `keepsight` (else on `PATH`) with the same arguments, under the program name
//! `keepsight bench`, so its help, exit codes and outputs are the bench's own.

use super::CliError;
use clap::Args;
use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::process::ExitCode;

/// The bench's binary.
pub const BENCH_BINARY: &str = "keepsight-bench";

/// Arguments of `bench`, passed on unparsed (`keepsight bench --help` lists them).
#[derive(Debug, Args)]
#[command(disable_help_flag = true)]
pub struct BenchArgs {
    /// Arguments of keepsight-bench (see `keepsight bench --help`).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub args: Vec<OsString>,
}

/// Replaces this process with `keepsight-bench ARGS...`; returns only when that fails.
pub fn run(args: &BenchArgs) -> Result<ExitCode, CliError> {
    let program = keepsight_runtime::locate_binary(BENCH_BINARY).ok_or_else(|| {
        CliError::Failed(anyhow::anyhow!(
            "cannot find {BENCH_BINARY} next to keepsight or on PATH: build it \
             (cargo build --release --workspace --bins)"
        ))
    })?;
    let e = std::process::Command::new(&program)
        .arg0("keepsight bench")
        .args(&args.args)
        .exec();
    Err(CliError::Failed(anyhow::anyhow!(
        "cannot start {}: {e}",
        program.display()
    )))
}
