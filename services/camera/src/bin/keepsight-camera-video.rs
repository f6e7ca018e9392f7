//! `keepsight-camera-video`: the camera service with every backend (synthetic, V4L2 device,
//! GStreamer pipeline, video file). `keepsight-camera` replaces itself with it for a device, a
//! pipeline or a file.

use std::process::ExitCode;

fn main() -> ExitCode {
    keepsight_runtime::service_main(
        "keepsight-camera",
        "camera",
        "Camera service: synthetic, V4L2 device, GStreamer pipeline or video file",
        |ctx| keepsight_camera::service::serve(ctx, keepsight_camera::open_frame_source),
    )
}
