//! `keepsight record CONFIG --out FILE [--trajectory trajectory.csv]`: renders the synthetic
//! camera along a trajectory and records it losslessly (FFV1 `.mkv`/`.avi`, or a PNG
//! sequence `frames/img_%05d.png`), with the true poses in a side-car file. Play it back
//! with `camera.backend = "file"`. Without `--trajectory` the scenario is simulated in
//! process (ground-truth measurements) to get one.

use super::CliError;
use clap::Args;
use keepsight_camera::{RecordingFormat, record_synthetic, requests_for_trajectory};
use keepsight_config::ConfigError;
use keepsight_msgs::Pose2;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `record`.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// The scenario config (TOML).
    pub config: PathBuf,
    /// Override a config key (repeatable).
    #[arg(long = "set", value_name = "KEY=TOML_VALUE")]
    pub set: Vec<String>,
    /// The recording to write (.mkv / .avi for FFV1 video, or a %0Nd .png pattern).
    #[arg(long)]
    pub out: PathBuf,
    /// Record along this run's trajectory.csv instead of simulating the scenario.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
}

fn read_trajectory(path: &Path) -> Result<Vec<Pose2>, CliError> {
    let file = path.display().to_string();
    let mut reader = csv::Reader::from_path(path)
        .map_err(|e| CliError::BadInput(format!("{file}: (file): cannot read: {e}")))?;
    let headers = reader
        .headers()
        .map_err(|e| CliError::BadInput(format!("{file}: (header): {e}")))?
        .clone();
    let column = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| CliError::BadInput(format!("{file}: (header): no `{name}` column")))
    };
    let (x, y, psi) = (column("x")?, column("y")?, column("psi")?);
    let mut poses = Vec::new();
    for (i, row) in reader.records().enumerate() {
        let row = row.map_err(|e| CliError::BadInput(format!("{file}: row {}: {e}", i + 2)))?;
        let num = |c: usize| {
            row[c].parse::<f64>().map_err(|_| {
                CliError::BadInput(format!(
                    "{file}: row {}: `{}` is not a number",
                    i + 2,
                    &row[c]
                ))
            })
        };
        poses.push(Pose2 {
            x_m: num(x)?,
            y_m: num(y)?,
            psi_rad: num(psi)?,
        });
    }
    Ok(poses)
}

/// Renders and records.
pub fn run(args: &RecordArgs) -> Result<ExitCode, CliError> {
    let config = keepsight_config::load(&args.config, &args.set)?;
    // A path that cannot name a recording is bad input (exit 2), found before any rendering.
    RecordingFormat::for_path(&args.out).map_err(|e| CliError::BadInput(format!("--out: {e}")))?;
    if args.out.is_dir() {
        return Err(CliError::BadInput(format!(
            "--out: {}: is a directory, expected a .mkv/.avi file or a .png pattern",
            args.out.display()
        )));
    }
    let poses = match &args.trajectory {
        Some(path) => read_trajectory(path)?,
        None => {
            let mut truth = config.clone();
            truth.controller.estimator = keepsight_config::EstimatorKind::GroundTruth;
            let run = keepsight_sweep::simulate(&truth).map_err(|e| CliError::Failed(e.into()))?;
            run.rows
                .iter()
                .map(|r| Pose2 {
                    x_m: r.x,
                    y_m: r.y,
                    psi_rad: r.psi,
                })
                .collect()
        }
    };
    if poses.is_empty() {
        return Err(ConfigError::new(
            args.config.display().to_string(),
            "--trajectory",
            "no poses to record",
        )
        .into());
    }
    let requests = requests_for_trajectory(&poses, config.camera.fps);
    // An I/O failure (read-only or full disk) names the file; nothing partial is left.
    let info = record_synthetic(&config, &requests, &args.out)
        .map_err(|e| CliError::Failed(anyhow::anyhow!(e)))?;
    outln!(
        "recorded {} frames to {} ({info:?})",
        requests.len(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
