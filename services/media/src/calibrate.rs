//! `keepsight calibrate`: camera intrinsics and distortion from chessboard views, from a
//! folder of images (`--images DIR`) or a live camera (`--device PATH --frames N`); prints
//! (or writes to `--out`) the `[camera]` TOML fragment. The work is `keepsight-calib`'s.

use super::CliError;
use clap::Args;
use keepsight_calib::{Board, CalibError};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `calibrate`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("views").required(true).args(["images", "device"])))]
pub struct CalibrateArgs {
    /// Folder of chessboard images (one camera, one resolution).
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// Live camera (V4L2 device) to take the views from.
    #[arg(long)]
    pub device: Option<PathBuf>,
    /// Views to keep from the live camera (sharp and well spread).
    #[arg(long, default_value_t = 20, requires = "device")]
    pub frames: usize,
    /// The chessboard's inner corners, COLSxROWS (squares minus one each way), e.g. 9x6.
    #[arg(long)]
    pub board: String,
    /// Side of one square, millimetres.
    #[arg(long)]
    pub square_mm: f64,
    /// Write the `[camera]` fragment here instead of stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Live views are searched in at most this many frames per view wanted.
const FRAMES_PER_VIEW: usize = 60;

/// Calibrates and writes the fragment.
pub fn run(args: &CalibrateArgs) -> Result<ExitCode, CliError> {
    let fail = |e: CalibError| {
        if e.is_bad_input() {
            CliError::BadInput(e.to_string())
        } else {
            CliError::Failed(anyhow::anyhow!(e))
        }
    };
    let board = Board::parse(&args.board, args.square_mm).map_err(fail)?;
    let (calibration, source) = match (&args.images, &args.device) {
        (Some(dir), _) => (
            keepsight_calib::images::calibrate_folder(dir, &board).map_err(fail)?,
            format!("the images in {}", dir.display()),
        ),
        (None, Some(device)) => {
            if !(keepsight_calib::MIN_VIEWS..=500).contains(&args.frames) {
                return Err(CliError::BadInput(format!(
                    "--frames: must be within [{}, 500], got {}",
                    keepsight_calib::MIN_VIEWS,
                    args.frames
                )));
            }
            let c = keepsight_calib::live::calibrate_device(
                device,
                &board,
                args.frames,
                args.frames * FRAMES_PER_VIEW,
            )
            .map_err(fail)?;
            (c, format!("live views of {}", device.display()))
        }
        (None, None) => unreachable!("clap requires --images or --device"),
    };
    let fragment = keepsight_calib::fragment::toml_fragment(&calibration, &board, &source);
    match &args.out {
        Some(path) => {
            std::fs::write(path, &fragment).map_err(|e| {
                CliError::Failed(anyhow::anyhow!("{}: cannot write: {e}", path.display()))
            })?;
            errln!(
                "keepsight calibrate: {} views, RMS {:.3} px, HFOV {:.2} deg; wrote {}",
                calibration.views,
                calibration.rms_px,
                calibration.hfov_deg(),
                path.display()
            );
        }
        None => out!("{fragment}"),
    }
    Ok(ExitCode::SUCCESS)
}
