//! Camera calibration for keepsight (`keepsight calibrate`).
//!
//! Views of a planar chessboard (from a folder of images, [`images`], or a live camera,
//! [`live`]) are searched for the board's inner corners with OpenCV `findChessboardCorners`,
//! refined to sub-pixel accuracy with `cornerSubPix` ([`detect`]), and fed to OpenCV
//! `calibrateCamera` ([`solve`]). The result is written as a `[camera]` TOML fragment with
//! the full intrinsics and the distortion ([`fragment`]) that a scenario config accepts,
//! to a file checked before calibrating and never a config it would destroy ([`output`]).
//! [`render`] draws chessboard views through a known camera, so the whole chain is tested
//! against ground truth.

pub mod board;
pub mod detect;
mod error;
pub mod fragment;
pub mod images;
pub mod live;
pub mod output;
pub mod render;
pub mod solve;

pub use board::Board;
pub use error::CalibError;
pub use solve::{Calibration, View, calibrate};

/// Fewest usable views `calibrate` accepts: fewer do not pin down five distortion
/// coefficients and four intrinsics reliably.
pub const MIN_VIEWS: usize = 5;
