//! `keepsight sweep CONFIG (--starts FILE.csv | --grid N) [--out DIR] [--set ...]`.

use super::CliError;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use keepsight::output::{self, OutputError, SWEEP_FILES};
use keepsight::plot::sweep_map;
use keepsight::sweep::{
    Start, SweepError, SweepPlan, SweepSummary, grid_starts, read_starts_csv, write_sweep_csv,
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
    // The config's own scenario.start is not used (each start replaces it and is checked on
    // its own), so it must not fail the sweep: validate with the goal standing in for it.
    let config = keepsight_config::load_then(&args.config, &args.set, |c| {
        c.scenario.start = c.scenario.goal;
    })?;
    let (starts, origin): (Vec<Start>, String) = match (&args.starts, args.grid) {
        (Some(path), _) => (read_starts_csv(path)?, path.display().to_string()),
        (None, Some(n)) => (grid_starts(&config, n as usize), format!("--grid {n}")),
        (None, None) => unreachable!("clap requires --starts or --grid"),
    };
    // Every start is checked before the output directory is touched.
    let plan = SweepPlan::new(&config, &starts, &origin).map_err(|e| match e {
        SweepError::BadStart(c) => CliError::BadInput(c.to_string()),
        SweepError::Engine(s) => CliError::BadInput(format!(
            "{}: controller.estimator: {s}",
            args.config.display()
        )),
    })?;
    prepare_sweep_dir(&args.out)?;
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
    let rows = plan.run(threads, &|| progress.inc(1));
    progress.finish_and_clear();
    let summary = SweepSummary::of(&rows, wall.elapsed().as_secs_f64());
    let failed = write_sweep_dir(&args.out, &config, &rows, &summary)?;
    let [json_path, csv_path, svg_path] = SWEEP_FILES.map(|f| args.out.join(f));
    outln!(
        "{} runs: {} converged ({:.1}%), {} reached the goal with FOV violations; worst final error {:.4} m / {:.3} deg; worst |phi| {:.2} deg; \
         FOV violations {} frames ({} plant steps); median path {:.2} m; wall {:.2} s",
        summary.runs,
        summary.converged,
        100.0 * summary.converged_fraction,
        summary.reached_with_fov_violations,
        summary.worst_final_position_error_m,
        summary.worst_final_heading_error_deg,
        summary.worst_max_abs_phi_deg,
        summary.fov_violation_frames,
        summary.fov_violation_steps,
        summary.median_path_length_m,
        summary.wall_time_s
    );
    if !failed.is_empty() {
        for e in &failed {
            errln!("keepsight: {e}");
        }
        return Ok(ExitCode::from(1));
    }
    outln!(
        "wrote {}, {}, {}",
        csv_path.display(),
        svg_path.display(),
        json_path.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Prepares the sweep directory before the sweep runs: a reused one is cleaned, a foreign
/// one refused (see [`keepsight::output`]).
fn prepare_sweep_dir(dir: &std::path::Path) -> Result<(), CliError> {
    let names: Vec<String> = SWEEP_FILES.iter().map(|f| f.to_string()).collect();
    output::prepare_dir(dir, &names, &output::known_outputs()).map_err(|e| match e {
        OutputError::Refused { .. } => CliError::BadInput(e.to_string()),
        OutputError::Write { .. } => CliError::Failed(anyhow::anyhow!(e)),
    })
}

/// Writes the sweep's files, each renamed into place when complete, the summary first;
/// returns the files that could not be written.
fn write_sweep_dir(
    dir: &std::path::Path,
    config: &keepsight_config::Config,
    rows: &[keepsight::sweep::SweepRow],
    summary: &SweepSummary,
) -> Result<Vec<OutputError>, CliError> {
    let json = serde_json::to_string_pretty(summary).expect("summary serializes") + "\n";
    let mut failed = Vec::new();
    for name in SWEEP_FILES {
        let path = dir.join(name);
        let result = match name {
            "sweep_summary.json" => output::write_bytes_atomic(&path, json.as_bytes()),
            "sweep.csv" => output::write_atomic(&path, |w| Ok(write_sweep_csv(w, rows)?)),
            _ => sweep_map(&path, config, rows).map_err(|e| OutputError::Write {
                path: path.clone(),
                reason: e.reason,
            }),
        };
        if let Err(e) = result {
            failed.push(e);
        }
    }
    Ok(failed)
}
