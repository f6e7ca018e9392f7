//! `keepsight calibrate`: camera intrinsics and distortion from chessboard views, from a
//! folder of images (`--images DIR`) or a live camera (`--device PATH --frames N`); prints
//! (or writes to `--out`, checked first, see `keepsight_calib::output`) the `[camera]` TOML
//! fragment. The work is `keepsight-calib`'s.

use super::CliError;
use clap::Args;
use keepsight_calib::output::OutFile;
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
    // A value like `-3x5` is taken as the value (and refused with its reason), not as flags.
    #[arg(long, allow_hyphen_values = true)]
    pub board: String,
    /// Side of one square, millimetres (0.1 to 1000).
    #[arg(long, allow_negative_numbers = true)]
    pub square_mm: f64,
    /// Write the `[camera]` fragment here instead of stdout. A file calibrate did not write
    /// is replaced only with --force, and a config holding more than the fragment never.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an --out file calibrate did not write (never a config with other keys).
    #[arg(long, requires = "out")]
    pub force: bool,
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
    // Before any view is searched: a refused or unwritable --out fails now, not after.
    let out = args
        .out
        .as_deref()
        .map(|path| OutFile::prepare(path, args.force))
        .transpose()
        .map_err(fail)?;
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
    match out {
        Some(file) => {
            let path = file.path().to_owned();
            file.commit(&fragment).map_err(fail)?;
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
