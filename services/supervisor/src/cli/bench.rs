//! `keepsight bench [--out DIR] [--quick]`: the latency benchmark (transport, pipeline,
//! compute) and its hidden subscriber side `keepsight bench-peer`.

use super::CliError;
use clap::Args;
use keepsight::bench::{self, BenchError, BenchOptions, transport::PeerSpec};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Output directory for bench.json, BENCH.md and latency.svg.
    #[arg(long, default_value = "out/bench")]
    pub out: PathBuf,
    /// Fewer samples and 3 s pipeline runs: finishes in under a minute (numbers indicative).
    #[arg(long)]
    pub quick: bool,
    /// Scenario config of the pipeline part (default: the built-in paper scenario).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Before each part, wait up to SECONDS for other load (e.g. builds) to settle.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0)]
    pub wait_quiet: f64,
}

/// Arguments of the hidden `bench-peer` (the subscriber process of a transport case).
#[derive(Debug, Args)]
pub struct BenchPeerArgs {
    /// The case.
    #[command(flatten)]
    pub spec: PeerSpec,
}

/// Runs the bench; exit 0 when every measurement was taken (targets are reported, not
/// enforced), 1 when some are missing.
pub fn run(args: &BenchArgs) -> Result<ExitCode, CliError> {
    if args.out.is_file() {
        return Err(CliError::BadInput(format!(
            "--out: {}: is a file, expected a directory",
            args.out.display()
        )));
    }
    keepsight_runtime::init_logging();
    let exe = std::env::current_exe().map_err(|e| {
        CliError::Failed(anyhow::anyhow!("cannot locate the keepsight binary: {e}"))
    })?;
    let command = std::iter::once("keepsight".to_owned())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let opts = BenchOptions {
        out_dir: args.out.clone(),
        quick: args.quick,
        config: args.config.clone(),
        exe,
        command,
        wait_quiet: keepsight_config::duration_from_s(args.wait_quiet),
    };
    let progress = |line: &str| {
        let mut err = std::io::stderr().lock();
        let _ = writeln!(err, "bench: {line}");
    };
    let result = bench::run(&opts, &progress);
    match result {
        Ok(b) => {
            for t in &b.targets {
                let verdict = match t.met {
                    Some(true) => "met",
                    Some(false) => "NOT met",
                    None => "not measured",
                };
                outln!(
                    "target {}: {} ({} {} {}): {verdict}",
                    t.id,
                    t.measured.map_or("-".into(), |m| format!("{m:.3}")),
                    t.comparison,
                    t.threshold,
                    t.unit
                );
            }
            outln!(
                "bench: {} measurements in {:.0} s; wrote {}/bench.json, BENCH.md, latency.svg",
                b.measurements.len(),
                b.duration_s,
                args.out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(BenchError::BadInput(e)) => Err(CliError::BadInput(e.to_string())),
        Err(e) => Err(CliError::Failed(anyhow::anyhow!(e))),
    }
}

/// The subscriber side of one transport case: prints its report as one JSON line.
pub fn peer(args: &BenchPeerArgs) -> Result<ExitCode, CliError> {
    let report = bench::transport::peer::run_peer(&args.spec)
        .map_err(|e| CliError::Failed(anyhow::anyhow!(e)))?;
    let line = serde_json::to_string(&report).map_err(|e| CliError::Failed(e.into()))?;
    outln!("{line}");
    Ok(ExitCode::SUCCESS)
}
