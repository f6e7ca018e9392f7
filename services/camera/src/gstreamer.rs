//! The `gstreamer` backend: `camera.gstreamer.pipeline`, a GStreamer pipeline description
//! ending in an `appsink`, opened by OpenCV's `CAP_GSTREAMER` backend (how a Jetson's CSI
//! camera, an RTSP/RTP IP camera or a `v4l2src` pipeline is opened on a robot) and read by
//! the live cameras' capture loop ([`crate::live`]), as the `device` backend is.
//!
//! OpenCV opens a live pipeline by setting it to PLAYING and waiting until its first frame
//! has reached the appsink, so the open returns with the frame size known (checked against
//! `camera.width_px` x `camera.height_px`) or does not return while nothing is sent; the
//! capture loop bounds that wait.

use crate::error::CameraError;
use crate::live::{LiveOrigin, LiveSource, Opener, open_timeout};
use keepsight_config::Config;
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};

/// Whether this OpenCV was built with its GStreamer backend (`cv::getBuildInformation()`
/// lists `GStreamer: YES`; Debian's `libopencv-videoio406` is).
pub fn opencv_has_gstreamer() -> bool {
    opencv::videoio::has_backend(videoio::VideoCaptureAPIs::CAP_GSTREAMER).unwrap_or(false)
}

/// Opens `camera.gstreamer.pipeline`; returns once its first frame has come.
pub fn open_gstreamer(config: &Config) -> Result<LiveSource, CameraError> {
    let pipeline = config.camera.gstreamer.pipeline.clone();
    let origin = LiveOrigin::Gstreamer(pipeline.clone());
    if let Some(problem) = config.camera.gstreamer.problem() {
        return Err(origin.failed(problem));
    }
    if !opencv_has_gstreamer() {
        return Err(origin.failed(
            "this OpenCV was built without GStreamer (cv::getBuildInformation() says \
             `GStreamer: NO`); use Debian's libopencv-videoio406 or build OpenCV with \
             -DWITH_GSTREAMER=ON"
                .into(),
        ));
    }
    let failed = origin.clone();
    let open: Opener = Box::new(move || {
        let capture = VideoCapture::from_file(&pipeline, videoio::CAP_GSTREAMER)
            .map_err(|e| failed.failed(format!("OpenCV's GStreamer backend: {e}")))?;
        if !capture.is_opened()? {
            return Err(failed.failed(
                "OpenCV's GStreamer backend cannot open it: a syntax error, an element whose \
                 plugin is not installed (scripts/setup installs gstreamer1.0-plugins-base and \
                 -good), or a source that failed to start; GStreamer's own warning is in the \
                 camera's log, and `gst-launch-1.0` with the pipeline (appsink replaced by \
                 fakesink) shows it too"
                    .into(),
            ));
        }
        let reported_fps = capture.get(videoio::CAP_PROP_FPS)?;
        Ok((capture, reported_fps))
    });
    LiveSource::start(&config.camera, origin, open, open_timeout(config))
}

#[cfg(test)]
mod tests;
