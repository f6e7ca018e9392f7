//! Why a calibration could not be made.

use std::path::PathBuf;

/// Why a calibration could not be made. Every variant but [`CalibError::OpenCv`] and
/// [`CalibError::OutWrite`] is bad input; `Display` is one line `FILE: KEY: REASON`.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// `--board` is not `COLSxROWS` inner corners, or `--square-mm` is not positive.
    #[error("{arg}: {reason}")]
    BadArgument {
        /// The argument (`--board`, `--square-mm`, `--frames`).
        arg: &'static str,
        /// Why.
        reason: String,
    },
    /// The folder cannot be listed or holds no image files.
    #[error("{}: --images: {reason}", dir.display())]
    NoImages {
        /// The folder.
        dir: PathBuf,
        /// Why.
        reason: String,
    },
    /// An image file cannot be read or decoded.
    #[error("{}: --images: cannot read this image ({reason})", file.display())]
    Unreadable {
        /// The file.
        file: PathBuf,
        /// Why.
        reason: String,
    },
    /// An image's header announces more pixels than calibrate decodes
    /// ([`crate::images::MAX_IMAGE_PIXELS`], [`crate::images::MAX_IMAGE_SIDE_PX`]).
    #[error(
        "{}: --images: this image is {width}x{height} px, more than calibrate reads ({} Mpx, {} px a \
         side); scale the views down to the camera's resolution",
        file.display(),
        crate::images::MAX_IMAGE_PIXELS / 1_000_000,
        crate::images::MAX_IMAGE_SIDE_PX
    )]
    ImageTooLarge {
        /// The file.
        file: PathBuf,
        /// Width from its header, pixels.
        width: u64,
        /// Height from its header, pixels.
        height: u64,
    },
    /// `--out` names a file calibrate must not replace (bad input, exit code 2).
    #[error("{}: --out: {reason}", path.display())]
    OutRefused {
        /// The `--out` path.
        path: PathBuf,
        /// Why it is left alone.
        reason: String,
    },
    /// `--out` cannot be written (not bad input: exit code 1).
    #[error("{}: --out: cannot write: {reason}", path.display())]
    OutWrite {
        /// The `--out` path.
        path: PathBuf,
        /// The operating system's reason.
        reason: String,
    },
    /// The images do not all have the same size.
    #[error(
        "{}: --images: this image is {}x{} px but {} is {}x{} px; calibrate one camera at one resolution",
        file.display(), size.0, size.1, first.display(), first_size.0, first_size.1
    )]
    SizeMismatch {
        /// The odd image.
        file: PathBuf,
        /// Its size (width, height), pixels.
        size: (u32, u32),
        /// The first image.
        first: PathBuf,
        /// Its size, pixels.
        first_size: (u32, u32),
    },
    /// No view shows the board.
    #[error(
        "{}: --board: no {board} chessboard (inner corners) found in any of the {images} views; \
         check --board counts inner corners (squares - 1) per row x per column and that the \
         whole board is in the image",
        origin.display()
    )]
    NoBoard {
        /// The folder or device.
        origin: PathBuf,
        /// The board, `COLSxROWS`.
        board: String,
        /// How many views were searched.
        images: usize,
    },
    /// Some views show the board, but too few to calibrate.
    #[error(
        "{}: --images: only {usable} of {images} views show the whole {board} board; \
         calibration needs at least {needed}: add views from more positions and tilts",
        origin.display()
    )]
    TooFewViews {
        /// The folder or device.
        origin: PathBuf,
        /// The board, `COLSxROWS`.
        board: String,
        /// Views with the board.
        usable: usize,
        /// Views searched.
        images: usize,
        /// Views needed.
        needed: usize,
    },
    /// The camera cannot be opened or stopped delivering frames.
    #[error("{}: --device: {reason}", device.display())]
    Device {
        /// The device path.
        device: PathBuf,
        /// Why.
        reason: String,
    },
    /// OpenCV failed (not bad input).
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

impl CalibError {
    /// Whether the error is bad input (exit code 2) rather than a failure (exit code 1).
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, CalibError::OpenCv(_) | CalibError::OutWrite { .. })
    }
}
