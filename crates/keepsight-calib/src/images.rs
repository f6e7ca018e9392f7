//! `keepsight calibrate --images DIR`: every image of a folder, checked (readable, one size),
//! searched for the board, then calibrated.

use crate::detect::find_corners;
use crate::{Board, CalibError, Calibration, View, calibrate};
use opencv::core::Mat;
use opencv::imgcodecs;
use opencv::prelude::*;
use std::path::{Path, PathBuf};

/// File extensions read as images (case-insensitive).
pub const IMAGE_EXTENSIONS: [&str; 8] = ["png", "jpg", "jpeg", "bmp", "tif", "tiff", "pgm", "ppm"];

/// The image files of `dir`, sorted by name.
pub fn list_images(dir: &Path) -> Result<Vec<PathBuf>, CalibError> {
    let no_images = |reason: String| CalibError::NoImages {
        dir: dir.to_owned(),
        reason,
    };
    let entries = std::fs::read_dir(dir).map_err(|e| no_images(format!("cannot list it: {e}")))?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(no_images(format!(
            "holds no image files ({})",
            IMAGE_EXTENSIONS.join(", ")
        )));
    }
    Ok(files)
}

/// Most pixels an image may have: decoding allocates them (a byte each in grayscale, more
/// while a colour file is converted) and the board search takes time in proportion. 40 Mpx
/// is above every camera a robot carries (a 4K frame is 8.3 Mpx).
pub const MAX_IMAGE_PIXELS: u64 = 40_000_000;
/// Longest side an image may have, pixels.
pub const MAX_IMAGE_SIDE_PX: u64 = 16_384;

/// The size (width, height) in pixels that `file`'s header announces, read without decoding
/// the image (the `imagesize` crate reads the first bytes of its format's header); refused
/// beyond [`MAX_IMAGE_PIXELS`] or [`MAX_IMAGE_SIDE_PX`].
pub fn header_size(file: &Path) -> Result<(u32, u32), CalibError> {
    let dims = imagesize::size(file).map_err(|e| CalibError::Unreadable {
        file: file.to_owned(),
        reason: match e {
            imagesize::ImageError::IoError(e) => e.to_string(),
            other => format!("no readable image header: {other}"),
        },
    })?;
    let (width, height) = (dims.width as u64, dims.height as u64);
    let too_large = width > MAX_IMAGE_SIDE_PX
        || height > MAX_IMAGE_SIDE_PX
        || width * height > MAX_IMAGE_PIXELS;
    if too_large {
        return Err(CalibError::ImageTooLarge {
            file: file.to_owned(),
            width,
            height,
        });
    }
    if width == 0 || height == 0 {
        return Err(CalibError::Unreadable {
            file: file.to_owned(),
            reason: format!("its header announces {width}x{height} px"),
        });
    }
    Ok((width as u32, height as u32))
}

/// Reads `file` as 8-bit grayscale, after checking its header's size ([`header_size`]); the
/// decoded image must have the size its header announced.
pub fn read_gray(file: &Path) -> Result<Mat, CalibError> {
    let unreadable = |reason: String| CalibError::Unreadable {
        file: file.to_owned(),
        reason,
    };
    let (width, height) = header_size(file)?;
    let name = file
        .to_str()
        .ok_or_else(|| unreadable("the path is not UTF-8".into()))?;
    let img = imgcodecs::imread(name, imgcodecs::IMREAD_GRAYSCALE)?;
    if img.empty() {
        return Err(unreadable("OpenCV cannot decode it".into()));
    }
    if (img.cols() as u32, img.rows() as u32) != (width, height) {
        return Err(unreadable(format!(
            "its header announces {width}x{height} px but it decodes to {}x{} px",
            img.cols(),
            img.rows()
        )));
    }
    Ok(img)
}

/// The common size of `files` from their headers: every one within the size bound and all
/// of one size, checked before any is decoded.
fn common_size(files: &[PathBuf]) -> Result<(u32, u32), CalibError> {
    let mut first: Option<(&PathBuf, (u32, u32))> = None;
    for file in files {
        let size = header_size(file)?;
        match first {
            None => first = Some((file, size)),
            Some((f, s)) if s != size => {
                return Err(CalibError::SizeMismatch {
                    file: file.clone(),
                    size,
                    first: f.clone(),
                    first_size: s,
                });
            }
            Some(_) => {}
        }
    }
    Ok(first.map(|f| f.1).unwrap_or_default())
}

/// Calibrates from every image in `dir`: all must be readable, within the size bound and of
/// one size (checked on their headers first); those that show the whole board are used.
pub fn calibrate_folder(dir: &Path, board: &Board) -> Result<Calibration, CalibError> {
    let files = list_images(dir)?;
    let size = common_size(&files)?;
    let mut views = Vec::new();
    for file in &files {
        let img = read_gray(file)?;
        match find_corners(&img, board)? {
            Some(corners) => views.push(View {
                name: file.display().to_string(),
                corners,
            }),
            None => tracing::info!(file = %file.display(), "no board found"),
        }
    }
    calibrate(board, &views, size, files.len(), dir)
}
