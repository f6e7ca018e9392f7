//! `keepsight-bench [--out DIR] [--quick]`: the latency benchmark (transport, pipeline,
//! compute). Users run it as `keepsight bench ...`, which executes this binary with the
//! program name `keepsight bench` (so help, usage and the command recorded in `BENCH.md` read
//! as before).

use clap::Parser;
use keepsight_bench::{self as bench, BenchError, BenchOptions};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// Latency benchmark: transport (zero-copy vs socket), pipeline, compute.
#[derive(Debug, Parser)]
struct BenchArgs {
    /// Output directory for bench.json, BENCH.md and latency.svg.
    #[arg(long, default_value = "out/bench")]
    out: PathBuf,
    /// Fewer samples and 3 s pipeline runs: finishes in under a minute (numbers indicative).
    #[arg(long)]
    quick: bool,
    /// Scenario config of the pipeline part (default: the built-in paper scenario).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Before each part, wait up to SECONDS for other load (e.g. builds) to settle.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0)]
    wait_quiet: f64,
    /// Run only these parts (comma-separated: transport, pipeline, compute).
    #[arg(
        long,
        value_name = "LIST",
        default_value = "transport,pipeline,compute"
    )]
    parts: String,
}

/// How the bench failed: bad input (exit 2, one line) or a failure while running (exit 1).
enum Failure {
    BadInput(String),
    Failed(anyhow::Error),
}

/// The program name: `keepsight bench` when started by `keepsight`, else this binary's name.
fn program_name() -> String {
    std::env::args_os()
        .next()
        .map(PathBuf::from)
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "keepsight-bench".into())
}

fn main() -> ExitCode {
    let program = program_name();
    let args = BenchArgs::parse();
    match run(&args, &program) {
        Ok(code) => code,
        Err(Failure::BadInput(line)) => {
            eprintln!("{line}");
            ExitCode::from(2)
        }
        Err(Failure::Failed(e)) => {
            eprintln!("{program}: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// Finds a binary the bench runs, next to this one or on `PATH`.
fn binary(name: &str) -> Result<PathBuf, Failure> {
    keepsight_runtime::locate_binary(name).ok_or_else(|| {
        Failure::Failed(anyhow::anyhow!(
            "cannot find {name} next to keepsight-bench or on PATH: {}",
            keepsight_runtime::build_hint()
        ))
    })
}

/// Runs the bench; exit 0 when every measurement was taken (targets are reported, not
/// enforced), 1 when some are missing.
fn run(args: &BenchArgs, program: &str) -> Result<ExitCode, Failure> {
    if args.out.is_file() {
        return Err(Failure::BadInput(format!(
            "--out: {}: is a file, expected a directory",
            args.out.display()
        )));
    }
    let parts = bench::Parts::parse(&args.parts)
        .map_err(|e| Failure::BadInput(format!("keepsight: --parts: {e}")))?;
    keepsight_runtime::init_logging();
    let command = std::iter::once(program.to_owned())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let opts = BenchOptions {
        out_dir: args.out.clone(),
        quick: args.quick,
        config: args.config.clone(),
        keepsight_exe: binary("keepsight")?,
        peer_exe: binary("keepsight-bench-peer")?,
        command,
        wait_quiet: keepsight_config::duration_from_s(args.wait_quiet),
        parts,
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
                println!(
                    "target {}: {} ({} {} {}): {verdict}",
                    t.id,
                    t.measured.map_or("-".into(), |m| format!("{m:.3}")),
                    t.comparison,
                    t.threshold,
                    t.unit
                );
            }
            println!(
                "bench: {} measurements in {:.0} s; wrote {}/bench.json, BENCH.md, latency.svg",
                b.measurements.len(),
                b.duration_s,
                args.out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(BenchError::BadInput(e)) => Err(Failure::BadInput(e.to_string())),
        Err(e) => Err(Failure::Failed(anyhow::Error::new(e))),
    }
}
