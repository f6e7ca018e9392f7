//! The `device` backend: a V4L2 camera through OpenCV `VideoCapture`, converted to Gray8
//! straight into the caller's buffer (one `cvtColor` into a `Mat` that wraps the slice).

use crate::error::CameraError;
use crate::image::convert_to_gray_into;
use keepsight_config::CameraConfig;
use keepsight_msgs::{FrameHeader, PixelFormat};
use opencv::core::Mat;
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};
use std::path::{Path, PathBuf};

/// An open V4L2 camera.
#[derive(Debug)]
pub struct DeviceSource {
    capture: VideoCapture,
    path: PathBuf,
    /// `camera.device.path = "..."`, named in conversion errors (formatted once, not per frame).
    source_name: String,
    width_px: u32,
    height_px: u32,
    fps: f64,
    decoded: Mat,
    seq: u64,
}

/// V4L2's value of `CAP_PROP_AUTO_EXPOSURE` for manual exposure (OpenCV passes it through).
const V4L2_EXPOSURE_MANUAL: f64 = 1.0;

impl DeviceSource {
    /// Opens `camera.device.path` with the configured resolution, frame rate and exposure
    /// (`camera.device.exposure` < 0 keeps the driver's automatic exposure).
    pub fn open(camera: &CameraConfig) -> Result<Self, CameraError> {
        let path = camera.device.path.clone();
        check_device_node(&path)?;
        let failed = |reason: String| CameraError::DeviceFailed {
            path: path.clone(),
            reason,
        };
        let mut capture = VideoCapture::from_file(path.as_os_str(), videoio::CAP_V4L2)
            .map_err(|e| failed(format!("OpenCV V4L2 backend: {e}")))?;
        if !capture.is_opened()? {
            return Err(failed(
                "OpenCV's V4L2 backend cannot open it as a capture device".into(),
            ));
        }
        capture.set(videoio::CAP_PROP_FRAME_WIDTH, camera.width_px as f64)?;
        capture.set(videoio::CAP_PROP_FRAME_HEIGHT, camera.height_px as f64)?;
        capture.set(videoio::CAP_PROP_FPS, camera.fps)?;
        if camera.device.exposure >= 0.0 {
            capture.set(videoio::CAP_PROP_AUTO_EXPOSURE, V4L2_EXPOSURE_MANUAL)?;
            capture.set(videoio::CAP_PROP_EXPOSURE, camera.device.exposure)?;
        }
        let got_width = capture.get(videoio::CAP_PROP_FRAME_WIDTH)? as i32;
        let got_height = capture.get(videoio::CAP_PROP_FRAME_HEIGHT)? as i32;
        if got_width != camera.width_px as i32 || got_height != camera.height_px as i32 {
            return Err(CameraError::SizeMismatch {
                source_name: format!("camera.device.path = \"{}\"", path.display()),
                width_px: camera.width_px,
                height_px: camera.height_px,
                got_width,
                got_height,
            });
        }
        let fps = capture.get(videoio::CAP_PROP_FPS)?;
        Ok(DeviceSource {
            capture,
            source_name: format!("camera.device.path = \"{}\"", path.display()),
            path,
            width_px: camera.width_px,
            height_px: camera.height_px,
            fps: if fps > 0.0 { fps } else { camera.fps },
            decoded: Mat::default(),
            seq: 0,
        })
    }

    /// Frame rate the driver reports (or `camera.fps` if it reports none).
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// Blocks for the next frame and writes it as Gray8 into `dst` (rows `stride_bytes`
    /// apart). `capture_time_ns` is the caller's clock reading at capture. `truth_valid` is
    /// false.
    pub fn read_into(
        &mut self,
        dst: &mut [u8],
        stride_bytes: u32,
        capture_time_ns: u64,
    ) -> Result<FrameHeader, CameraError> {
        if !self.capture.read(&mut self.decoded)? || self.decoded.empty() {
            return Err(CameraError::DeviceFailed {
                path: self.path.clone(),
                reason: "the device stopped delivering frames".into(),
            });
        }
        convert_to_gray_into(
            &self.decoded,
            dst,
            self.width_px,
            self.height_px,
            stride_bytes,
            &self.source_name,
        )?;
        let header = gray8_header(
            self.seq,
            capture_time_ns,
            self.width_px,
            self.height_px,
            stride_bytes,
        );
        self.seq += 1;
        Ok(header)
    }
}

/// A Gray8 header without truth.
pub(crate) fn gray8_header(
    seq: u64,
    capture_time_ns: u64,
    width_px: u32,
    height_px: u32,
    stride_bytes: u32,
) -> FrameHeader {
    FrameHeader {
        seq,
        capture_time_ns,
        publish_time_ns: 0,
        width_px,
        height_px,
        stride_bytes,
        pixel_format: PixelFormat::Gray8,
        truth: Default::default(),
        truth_valid: false,
        plant_state_seq: u64::MAX,
    }
}

/// Errors with [`CameraError::DeviceNotFound`] unless `path` exists and is a character
/// device (what V4L2 nodes are).
fn check_device_node(path: &Path) -> Result<(), CameraError> {
    use std::os::unix::fs::FileTypeExt;
    let not_found = |reason: String| CameraError::DeviceNotFound {
        path: path.to_owned(),
        reason,
    };
    let meta = std::fs::metadata(path).map_err(|e| not_found(e.to_string()))?;
    if !meta.file_type().is_char_device() {
        return Err(not_found("it exists but is not a character device".into()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_device_names_the_config_key() {
        let mut camera = CameraConfig::default();
        camera.device.path = PathBuf::from("/dev/video-keepsight-does-not-exist");
        let e = DeviceSource::open(&camera).unwrap_err();
        assert!(matches!(e, CameraError::DeviceNotFound { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(msg.contains("camera.device.path"), "{msg}");
        assert!(msg.contains("/dev/video-keepsight-does-not-exist"), "{msg}");
    }

    #[test]
    fn a_character_device_that_is_no_camera_is_reported() {
        let mut camera = CameraConfig::default();
        camera.device.path = PathBuf::from("/dev/null");
        let e = DeviceSource::open(&camera).unwrap_err();
        assert!(matches!(e, CameraError::DeviceFailed { .. }), "{e:?}");
        assert!(e.to_string().contains("camera.device.path"), "{e}");
    }

    #[test]
    fn a_regular_file_is_not_a_device() {
        let file = tempfile::NamedTempFile::new().unwrap();
        let mut camera = CameraConfig::default();
        camera.device.path = file.path().to_owned();
        let e = DeviceSource::open(&camera).unwrap_err();
        assert!(matches!(e, CameraError::DeviceNotFound { .. }), "{e:?}");
    }
}
