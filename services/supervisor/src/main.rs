//! `keepsight`: the user's entry point. Each subcommand lives in its own module under
//! `cli/`; adding one is a new module plus a variant of [`cli::Command`].

#[macro_use]
extern crate keepsight;

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    keepsight::cli_support::finish(cli::dispatch(cli::Cli::parse()))
}
