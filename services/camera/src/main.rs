//! `keepsight-camera`: the camera service with the synthetic source only ([`serve`]); for a
//! device, a GStreamer pipeline or a video file it replaces itself with `keepsight-camera-video`, which has every
//! backend, so a synthetic run never loads OpenCV's video I/O.

use keepsight_camera::service::{VIDEO_BINARY, serve};
use keepsight_camera::{CameraError, FrameSource, SyntheticCamera};
use keepsight_config::{CameraBackend, Config};
use std::process::ExitCode;

fn main() -> ExitCode {
    let video = keepsight_runtime::peek_config()
        .is_some_and(|c| c.camera.backend != CameraBackend::Synthetic);
    if video {
        let e = keepsight_runtime::exec_sibling(VIDEO_BINARY);
        eprintln!("keepsight-camera: cannot start {VIDEO_BINARY}: {e}");
        return ExitCode::from(keepsight_runtime::EXIT_FAILURE);
    }
    keepsight_runtime::service_main(
        "keepsight-camera",
        "camera",
        "Camera service: synthetic, V4L2 device, GStreamer pipeline or video file",
        |ctx| serve(ctx, open_synthetic),
    )
}

/// The synthetic source (the other backends are `keepsight-camera-video`'s).
fn open_synthetic(config: &Config) -> Result<Box<dyn FrameSource>, CameraError> {
    match config.camera.backend {
        CameraBackend::Synthetic => Ok(Box::new(SyntheticCamera::new(config))),
        other => Err(CameraError::Unsupported(format!(
            "camera.backend {other:?} is served by {VIDEO_BINARY}"
        ))),
    }
}
