//! `keepsight-bench-peer`: the subscriber process of one transport case, started by
//! `keepsight-bench`. Receives until the end marker and prints its report as one JSON line.

use clap::Parser;
use keepsight_bench::transport::{PeerSpec, peer};
use std::process::ExitCode;

/// Subscriber side of a transport benchmark case (started by `keepsight bench`).
#[derive(Debug, Parser)]
#[command(version)]
struct PeerArgs {
    /// The case.
    #[command(flatten)]
    spec: PeerSpec,
}

fn main() -> ExitCode {
    let args = PeerArgs::parse();
    let report = match peer::run_peer(&args.spec) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("keepsight-bench-peer: {e}");
            return ExitCode::from(1);
        }
    };
    match serde_json::to_string(&report) {
        Ok(line) => {
            println!("{line}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("keepsight-bench-peer: {e}");
            ExitCode::from(1)
        }
    }
}
