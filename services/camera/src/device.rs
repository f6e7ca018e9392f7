//! The `device` backend: a V4L2 camera through OpenCV `VideoCapture` (`CAP_V4L2`), read by
//! the live cameras' capture loop ([`crate::live`]).

use crate::error::CameraError;
use crate::live::{LiveOrigin, LiveSource, Opener, open_timeout};
use keepsight_config::Config;
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};
use std::path::Path;

/// V4L2's value of `CAP_PROP_AUTO_EXPOSURE` for manual exposure (OpenCV passes it through).
const V4L2_EXPOSURE_MANUAL: f64 = 1.0;

/// Opens `camera.device.path` with the configured resolution, frame rate and exposure
/// (`camera.device.exposure` < 0 keeps the driver's automatic exposure).
pub fn open_device(config: &Config) -> Result<LiveSource, CameraError> {
    let camera = &config.camera;
    let path = camera.device.path.clone();
    check_device_node(&path)?;
    let origin = LiveOrigin::Device(path.clone());
    let failed = origin.clone();
    let (width_px, height_px, fps) = (camera.width_px, camera.height_px, camera.fps);
    let exposure = camera.device.exposure;
    let open: Opener = Box::new(move || {
        let mut capture = VideoCapture::from_file(path.as_os_str(), videoio::CAP_V4L2)
            .map_err(|e| failed.failed(format!("OpenCV V4L2 backend: {e}")))?;
        if !capture.is_opened()? {
            return Err(
                failed.failed("OpenCV's V4L2 backend cannot open it as a capture device".into())
            );
        }
        capture.set(videoio::CAP_PROP_FRAME_WIDTH, width_px as f64)?;
        capture.set(videoio::CAP_PROP_FRAME_HEIGHT, height_px as f64)?;
        capture.set(videoio::CAP_PROP_FPS, fps)?;
        if exposure >= 0.0 {
            capture.set(videoio::CAP_PROP_AUTO_EXPOSURE, V4L2_EXPOSURE_MANUAL)?;
            capture.set(videoio::CAP_PROP_EXPOSURE, exposure)?;
        }
        let reported_fps = capture.get(videoio::CAP_PROP_FPS)?;
        Ok((capture, reported_fps))
    });
    LiveSource::start(camera, origin, open, open_timeout(config))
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

    use std::path::PathBuf;

    fn open_path(path: &Path) -> Result<LiveSource, CameraError> {
        let mut config = Config::default();
        config.camera.device.path = path.to_owned();
        open_device(&config)
    }

    #[test]
    fn a_missing_device_names_the_config_key() {
        let e = open_path(&PathBuf::from("/dev/video-keepsight-does-not-exist")).unwrap_err();
        assert!(matches!(e, CameraError::DeviceNotFound { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(msg.contains("camera.device.path"), "{msg}");
        assert!(msg.contains("/dev/video-keepsight-does-not-exist"), "{msg}");
    }

    #[test]
    fn a_character_device_that_is_no_camera_is_reported() {
        let e = open_path(Path::new("/dev/null")).unwrap_err();
        assert!(matches!(e, CameraError::DeviceFailed { .. }), "{e:?}");
        assert!(e.to_string().contains("camera.device.path"), "{e}");
    }

    #[test]
    fn a_regular_file_is_not_a_device() {
        let file = tempfile::NamedTempFile::new().unwrap();
        let e = open_path(file.path()).unwrap_err();
        assert!(matches!(e, CameraError::DeviceNotFound { .. }), "{e:?}");
    }
}
