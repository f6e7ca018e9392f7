//! Errors of the camera library. Each message says what to change.

use std::path::PathBuf;

/// Anything that stops a frame source from producing frames.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// The destination buffer cannot hold a frame of the configured size.
    #[error(
        "frame buffer too small: {width_px}x{height_px} with stride {stride_bytes} needs {needed} bytes, got {got}; \
         size the buffer as stride_bytes * height_px with stride_bytes >= width_px"
    )]
    BufferTooSmall {
        /// Image width, pixels.
        width_px: u32,
        /// Image height, pixels.
        height_px: u32,
        /// Row stride requested, bytes.
        stride_bytes: u32,
        /// Bytes needed.
        needed: usize,
        /// Bytes provided.
        got: usize,
    },
    /// No V4L2 device at the configured path.
    #[error(
        "camera.device.path = \"{}\": no such video device ({reason}); connect a V4L2 camera, set \
         camera.device.path to an existing /dev/videoN, or use camera.backend = \"synthetic\" or \"file\"",
        path.display()
    )]
    DeviceNotFound {
        /// The configured device path.
        path: PathBuf,
        /// What the check found.
        reason: String,
    },
    /// The device exists but OpenCV could not open or read it.
    #[error(
        "camera.device.path = \"{}\": {reason}; check that no other program uses the camera and that it \
         supports camera.width_px x camera.height_px at camera.fps",
        path.display()
    )]
    DeviceFailed {
        /// The configured device path.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// The GStreamer pipeline could not be opened or stopped delivering frames.
    #[error(
        "camera.gstreamer.pipeline = \"{pipeline}\": {reason}; check that its source is running and \
         that it delivers camera.width_px x camera.height_px frames"
    )]
    GstreamerFailed {
        /// The configured pipeline.
        pipeline: String,
        /// What went wrong.
        reason: String,
    },
    /// A stop signal arrived while the camera was still opening.
    #[error("stopped while opening the camera")]
    Stopped,
    /// The recording ended before all the frames it announces: cut short or damaged.
    #[error(
        "camera.file.path = \"{}\": truncated or damaged: it ends after {frames_read} of the {frames_expected} \
         frames {announced_by} announces; copy or record it again",
        path.display()
    )]
    FileTruncated {
        /// The configured file path.
        path: PathBuf,
        /// Frames decoded before the end.
        frames_read: u64,
        /// Frames the container (or the truth side-car) announces.
        frames_expected: u64,
        /// `its container` or `its truth side-car`.
        announced_by: &'static str,
    },
    /// The video file or image sequence could not be opened.
    #[error(
        "camera.file.path = \"{}\": {reason}; point camera.file.path at a video (e.g. an FFV1 .mkv written by \
         `keepsight record`) or an image-sequence pattern such as frames/img_%05d.png",
        path.display()
    )]
    FileOpen {
        /// The configured file path.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A frame from the device or file does not match the configured image size.
    #[error(
        "{source_name} delivers {got_width}x{got_height} frames but camera.width_px x camera.height_px is \
         {width_px}x{height_px}; set camera.width_px and camera.height_px to the source's size"
    )]
    SizeMismatch {
        /// Which source (device path or file path).
        source_name: String,
        /// Configured width, pixels.
        width_px: u32,
        /// Configured height, pixels.
        height_px: u32,
        /// Delivered width, pixels.
        got_width: i32,
        /// Delivered height, pixels.
        got_height: i32,
    },
    /// A recording could not be written.
    #[error("cannot record to \"{}\": {reason}", path.display())]
    Record {
        /// The output path.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// The truth side-car file of a recording is malformed.
    #[error("truth file \"{}\" line {line}: {reason}; re-record or delete it", path.display())]
    TruthFile {
        /// The side-car path.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// This camera binary does not serve the configured backend (`keepsight-camera` serves
    /// only the synthetic one and hands the others to `keepsight-camera-video`).
    #[error("{0}")]
    Unsupported(String),
    /// An OpenCV call failed.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
    /// File system error.
    #[error("I/O on \"{}\": {source}", path.display())]
    Io {
        /// The path involved.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}
