//! `keepsight`: the user's entry point. Each subcommand lives in its own module under
//! `cli/`; adding one is a new module plus a variant of [`cli::Command`].

#[macro_use]
mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::dispatch(args) {
        Ok(code) => code,
        Err(cli::CliError::BadInput(line)) => {
            errln!("{line}");
            ExitCode::from(2)
        }
        Err(cli::CliError::Failed(e)) => {
            errln!("keepsight: {e:#}");
            ExitCode::from(1)
        }
        Err(cli::CliError::Stopped(line, code)) => {
            errln!("keepsight: {line}");
            ExitCode::from(code)
        }
    }
}
