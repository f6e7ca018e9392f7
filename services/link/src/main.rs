//! `keepsight-link`: a run's link to other hosts over Zenoh, on iceoryx2's link tunnel.
//!
//! - As a service of a run (`[link] enabled = true`; the supervisor starts it like the
//!   others): the topics of `link.topics` cross to and from the peers, the run answers
//!   ground stations' questions, and with `link.credential_file` it accepts remote stops.
//! - `keepsight-link ground --connect ENDPOINT --base DIR`: a ground station's mirror of a
//!   remote run, for `keepsight ls/echo/hz/top --connect` (which start it).

mod carrier;
mod control;
mod gate;
mod ground;
mod member;
mod peers;
mod pump;
mod session_config;
mod traffic;

use clap::Parser;
use std::process::ExitCode;

/// `keepsight-link ground ...`.
#[derive(Debug, Parser)]
#[command(
    name = "keepsight-link ground",
    about = "A ground station's mirror of a remote run"
)]
struct GroundCli {
    #[command(flatten)]
    args: ground::GroundArgs,
}

fn main() -> ExitCode {
    if std::env::args().nth(1).as_deref() == Some("ground") {
        let cli = GroundCli::parse_from(std::env::args().skip(1));
        keepsight_ipc::signals::install();
        keepsight_runtime::init_logging();
        return match ground::run(&cli.args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(keepsight_runtime::Failure::BadInput(line)) => {
                eprintln!("keepsight: {line}");
                ExitCode::from(keepsight_runtime::EXIT_BAD_INPUT)
            }
            Err(keepsight_runtime::Failure::Failed(line)) => {
                eprintln!("keepsight: {line}");
                ExitCode::from(keepsight_runtime::EXIT_FAILURE)
            }
        };
    }
    keepsight_runtime::service_main(
        "keepsight-link",
        "link",
        "The run's link to other hosts (iceoryx2 link tunnel over Zenoh)",
        member::run,
    )
}
