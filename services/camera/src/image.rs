//! Gray8 frame buffers as caller-owned `[u8]` slices with a row stride, and OpenCV `Mat`
//! views over them (no copies).

use crate::error::CameraError;
use core::ffi::c_void;
use opencv::boxed_ref::BoxedRefMut;
use opencv::core::{CV_8UC1, Mat};
use opencv::imgproc;
use opencv::prelude::*;

/// Checks that `len` bytes hold a `width_px` x `height_px` Gray8 image with `stride_bytes`
/// per row; returns the minimum length needed.
pub fn check_gray_buffer(
    len: usize,
    width_px: u32,
    height_px: u32,
    stride_bytes: u32,
) -> Result<usize, CameraError> {
    let needed = if height_px == 0 {
        0
    } else {
        stride_bytes as usize * (height_px as usize - 1) + width_px as usize
    };
    if stride_bytes < width_px || len < needed {
        return Err(CameraError::BufferTooSmall {
            width_px,
            height_px,
            stride_bytes,
            needed: stride_bytes.max(width_px) as usize * height_px as usize,
            got: len,
        });
    }
    Ok(needed)
}

/// A mutable single-channel 8-bit `Mat` header over `dst` (rows `stride_bytes` apart), so
/// OpenCV writes straight into the caller's buffer.
pub fn gray_mat_view_mut(
    dst: &mut [u8],
    width_px: u32,
    height_px: u32,
    stride_bytes: u32,
) -> Result<BoxedRefMut<'_, Mat>, CameraError> {
    check_gray_buffer(dst.len(), width_px, height_px, stride_bytes)?;
    // SAFETY: the buffer holds `height_px` rows of `width_px` bytes `stride_bytes` apart
    // (checked above) and the returned view borrows `dst` mutably for its whole life.
    let mat = unsafe {
        Mat::new_rows_cols_with_data_unsafe(
            height_px as i32,
            width_px as i32,
            CV_8UC1,
            dst.as_mut_ptr().cast::<c_void>(),
            stride_bytes as usize,
        )
    }?;
    Ok(BoxedRefMut::from(mat))
}

/// Converts a decoded frame (BGR, BGRA or gray) into Gray8 directly inside `dst`; the
/// conversion writes into a `Mat` that wraps `dst`, so there is no intermediate copy.
/// `source_name` names the source in errors.
pub fn convert_to_gray_into(
    src: &Mat,
    dst: &mut [u8],
    width_px: u32,
    height_px: u32,
    stride_bytes: u32,
    source_name: &str,
) -> Result<(), CameraError> {
    if src.cols() != width_px as i32 || src.rows() != height_px as i32 {
        return Err(CameraError::SizeMismatch {
            source_name: source_name.to_owned(),
            width_px,
            height_px,
            got_width: src.cols(),
            got_height: src.rows(),
        });
    }
    let mut view = gray_mat_view_mut(dst, width_px, height_px, stride_bytes)?;
    let before = view.data();
    match src.channels() {
        1 => src.copy_to(&mut view)?,
        3 => imgproc::cvt_color(src, &mut view, imgproc::COLOR_BGR2GRAY, 0)?,
        4 => imgproc::cvt_color(src, &mut view, imgproc::COLOR_BGRA2GRAY, 0)?,
        n => {
            return Err(CameraError::OpenCv(opencv::Error::new(
                opencv::core::StsUnsupportedFormat,
                format!("{source_name}: unsupported {n}-channel frame"),
            )));
        }
    }
    // OpenCV reallocates an output whose size or type differs; the checks above rule that
    // out, and this guards the zero-copy promise.
    debug_assert_eq!(
        before,
        view.data(),
        "conversion must write into the caller's buffer"
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{CV_8UC3, Scalar};

    #[test]
    fn conversion_writes_into_a_strided_caller_buffer() {
        let bgr =
            Mat::new_rows_cols_with_default(3, 4, CV_8UC3, Scalar::new(30.0, 60.0, 90.0, 0.0))
                .unwrap();
        let mut buf = vec![7u8; 6 * 3];
        convert_to_gray_into(&bgr, &mut buf, 4, 3, 6, "test").unwrap();
        // BT.601 luma of (B, G, R) = (30, 60, 90): 0.114*30 + 0.587*60 + 0.299*90 = 65.5.
        for row in buf.chunks(6) {
            assert!(row[..4].iter().all(|&p| p == 65 || p == 66), "{row:?}");
            assert_eq!(&row[4..], &[7, 7], "padding untouched");
        }
    }

    #[test]
    fn wrong_size_frames_are_reported() {
        let bgr = Mat::new_rows_cols_with_default(3, 4, CV_8UC3, Scalar::all(0.0)).unwrap();
        let mut buf = vec![0u8; 100];
        let e = convert_to_gray_into(&bgr, &mut buf, 5, 3, 5, "cam").unwrap_err();
        assert!(e.to_string().contains("camera.width_px"), "{e}");
    }

    #[test]
    fn short_buffers_are_rejected() {
        assert!(check_gray_buffer(100, 10, 10, 10).is_ok());
        assert!(check_gray_buffer(99, 10, 10, 10).is_err());
        assert!(check_gray_buffer(1000, 10, 10, 8).is_err());
    }
}
