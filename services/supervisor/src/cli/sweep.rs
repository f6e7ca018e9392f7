//! `keepsight sweep CONFIG (--starts FILE.csv | --grid N) [--out DIR] [--set ...]`.

use super::CliError;
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use keepsight::plot::sweep_map;
use keepsight::sweep::{
    Start, SweepError, SweepSummary, grid_starts, read_starts_csv, run_sweep, write_sweep_csv,
};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Arguments of `sweep`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("starts_from").required(true).args(["starts", "grid"])))]
pub struct SweepArgs {
    /// The scenario config (TOML); its scenario.start is replaced by each start pose.
    pub config: PathBuf,
    /// Start poses, a CSV file with header `x,y,psi_deg`.
    #[arg(long, value_name = "FILE.csv")]
    pub starts: Option<PathBuf>,
    /// An N x N grid of starts (radii 0.75 r_min .. 1.25 r_max, angles across the side the
    /// landmark is seen from), each facing the landmark.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=200))]
    pub grid: Option<u32>,
    /// Output directory for sweep.csv, sweep.svg and sweep_summary.json.
    #[arg(long, value_name = "DIR", default_value = "sweep-out")]
    pub out: PathBuf,
    /// Override a config key, e.g. --set controller.law="ideal".
    #[arg(long = "set", value_name = "KEY=TOML_VALUE")]
    pub set: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Runs the sweep and writes its files.
pub fn run(args: &SweepArgs) -> Result<ExitCode, CliError> {
    let config = keepsight_config::load(&args.config, &args.set)?;
    let (starts, origin): (Vec<Start>, String) = match (&args.starts, args.grid) {
        (Some(path), _) => (read_starts_csv(path)?, path.display().to_string()),
        (None, Some(n)) => (grid_starts(&config, n as usize), format!("--grid {n}")),
        (None, None) => unreachable!("clap requires --starts or --grid"),
    };
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let progress = if starts.len() >= 8 {
        let bar = ProgressBar::new(starts.len() as u64);
        bar.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {elapsed} (eta {eta})")
                .expect("valid template"),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let wall = Instant::now();
    let rows =
        run_sweep(&config, &starts, &origin, threads, &|| progress.inc(1)).map_err(
            |e| match e {
                SweepError::BadStart(c) => CliError::BadInput(c.to_string()),
                SweepError::Engine(s) => CliError::BadInput(format!(
                    "{}: controller.estimator: {s}",
                    args.config.display()
                )),
            },
        )?;
    progress.finish_and_clear();
    let summary = SweepSummary::of(&rows, wall.elapsed().as_secs_f64());
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let csv_path = args.out.join("sweep.csv");
    let file = std::fs::File::create(&csv_path)
        .with_context(|| format!("cannot create {}", csv_path.display()))?;
    write_sweep_csv(file, &rows).with_context(|| format!("writing {}", csv_path.display()))?;
    let svg_path = args.out.join("sweep.svg");
    sweep_map(&svg_path, &config, &rows).map_err(anyhow::Error::from)?;
    let json_path = args.out.join("sweep_summary.json");
    std::fs::write(
        &json_path,
        serde_json::to_string_pretty(&summary).expect("summary serializes") + "\n",
    )
    .with_context(|| format!("cannot write {}", json_path.display()))?;
    println!(
        "{} runs: {} converged ({:.1}%); worst final error {:.4} m / {:.3} deg; worst |phi| {:.2} deg; \
         FOV violations {} frames ({} plant steps); median path {:.2} m; wall {:.2} s",
        summary.runs,
        summary.converged,
        100.0 * summary.converged_fraction,
        summary.worst_final_position_error_m,
        summary.worst_final_heading_error_deg,
        summary.worst_max_abs_phi_deg,
        summary.fov_violation_frames,
        summary.fov_violation_steps,
        summary.median_path_length_m,
        summary.wall_time_s
    );
    println!(
        "wrote {}, {}, {}",
        csv_path.display(),
        svg_path.display(),
        json_path.display()
    );
    Ok(ExitCode::SUCCESS)
}
