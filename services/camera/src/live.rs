//! Live cameras: frames that come on the camera's own clock, from a V4L2 device
//! ([`crate::device`]) or a GStreamer pipeline ([`crate::gstreamer`]), both through OpenCV
//! `VideoCapture`. Both share this capture loop:
//!
//! - a capture thread owns the `VideoCapture`: it opens it (a GStreamer pipeline's open
//!   returns only once its first frame has come), then blocks on each frame, stamps it
//!   (CLOCK_MONOTONIC, right after the grab returned: the moment the frame reached
//!   keepsight) and hands it over through a short queue;
//! - the caller ([`LiveSource::read_into`]) waits on that queue in slices of at most
//!   [`WAIT_SLICE`], beating the heartbeat and watching for a stop signal, so a camera that
//!   goes silent neither looks hung nor keeps the process from stopping (OpenCV 4.6 has no
//!   read timeout for GStreamer). It takes the newest frame, counts the older ones it skips
//!   as superseded, and converts the frame to Gray8 straight into the caller's buffer.
//!
//! A camera that stops for good ends the thread with an error that names the config key.

use crate::error::CameraError;
use crate::image::convert_to_gray_into;
use keepsight_config::CameraConfig;
use keepsight_msgs::{FrameHeader, PixelFormat};
use opencv::core::Mat;
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TryRecvError, sync_channel};
use std::time::{Duration, Instant};

/// Longest single wait for a frame: bounds how late a stop signal is noticed and keeps the
/// heartbeat going while the camera is silent.
pub const WAIT_SLICE: Duration = Duration::from_millis(50);

/// A camera silent this long is reported (once per silence) in the log.
pub const SILENCE_WARNING: Duration = Duration::from_secs(1);

/// Frames the capture thread may have handed over before the caller takes them.
const QUEUE_FRAMES: usize = 2;

/// Which configured camera a live source is, for its messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LiveOrigin {
    /// `camera.device.path`.
    Device(PathBuf),
    /// `camera.gstreamer.pipeline`.
    Gstreamer(String),
}

impl LiveOrigin {
    /// The source as named in size errors: `camera.device.path = "..."` or
    /// `camera.gstreamer.pipeline`.
    pub fn source_name(&self) -> String {
        match self {
            LiveOrigin::Device(path) => format!("camera.device.path = \"{}\"", path.display()),
            LiveOrigin::Gstreamer(_) => "camera.gstreamer.pipeline".to_owned(),
        }
    }

    /// The error of this source failing for `reason`.
    pub fn failed(&self, reason: String) -> CameraError {
        match self {
            LiveOrigin::Device(path) => CameraError::DeviceFailed {
                path: path.clone(),
                reason,
            },
            LiveOrigin::Gstreamer(pipeline) => CameraError::GstreamerFailed {
                pipeline: pipeline.clone(),
                reason,
            },
        }
    }
}

/// Opens the camera's `VideoCapture` (in the capture thread) and returns it with the frame
/// rate it reports (0 when it reports none).
pub type Opener = Box<dyn FnOnce() -> Result<(VideoCapture, f64), CameraError> + Send>;

/// One frame as the capture thread handed it over.
struct Captured {
    image: Mat,
    arrival_ns: u64,
}

/// What the capture thread sends: a frame, or why it stopped.
type Delivery = Result<Captured, String>;

/// An open live camera: its capture thread's queue and the frame format.
#[derive(Debug)]
pub struct LiveSource {
    frames: Receiver<Delivery>,
    spares: SyncSender<Mat>,
    origin: LiveOrigin,
    /// [`LiveOrigin::source_name`], formatted once.
    source_name: String,
    width_px: u32,
    height_px: u32,
    fps: f64,
    seq: u64,
    superseded: u64,
    /// Why the camera stopped, when that came right after a frame (reported next time).
    pending_error: Option<String>,
    last_frame: Instant,
    silence_reported: bool,
}

impl LiveSource {
    /// Starts the capture thread, which runs `open` and checks the frame size against
    /// `camera`; returns once it is open, or with its error. Waits at most `open_timeout`
    /// (a GStreamer pipeline opens at its first frame), and returns
    /// [`CameraError::Stopped`] when a stop signal arrives meanwhile.
    pub fn start(
        camera: &CameraConfig,
        origin: LiveOrigin,
        open: Opener,
        open_timeout: Duration,
    ) -> Result<Self, CameraError> {
        let (opened_tx, opened_rx) = sync_channel::<Result<f64, CameraError>>(1);
        let (frames_tx, frames) = sync_channel::<Delivery>(QUEUE_FRAMES);
        let (spares, spares_rx) = sync_channel::<Mat>(QUEUE_FRAMES + 2);
        let (width_px, height_px) = (camera.width_px, camera.height_px);
        let source_name = origin.source_name();
        let name = source_name.clone();
        std::thread::Builder::new()
            .name("camera-capture".into())
            .spawn(move || {
                let capture = open().and_then(|(capture, fps)| {
                    check_size(&capture, width_px, height_px, &name).map(|()| (capture, fps))
                });
                match capture {
                    Ok((capture, fps)) => {
                        if opened_tx.send(Ok(fps)).is_ok() {
                            capture_loop(capture, &frames_tx, &spares_rx);
                        }
                    }
                    Err(e) => {
                        let _ = opened_tx.send(Err(e));
                    }
                }
            })
            .map_err(|e| origin.failed(format!("cannot start the capture thread: {e}")))?;
        let reported_fps = wait_open(&opened_rx, &origin, open_timeout)?;
        Ok(LiveSource {
            frames,
            spares,
            origin,
            source_name,
            width_px,
            height_px,
            fps: if reported_fps > 0.0 {
                reported_fps
            } else {
                camera.fps
            },
            seq: 0,
            superseded: 0,
            pending_error: None,
            last_frame: Instant::now(),
            silence_reported: false,
        })
    }

    /// Frame rate the camera reports (or `camera.fps` if it reports none).
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// Frames captured but skipped because a newer one had come before the caller asked.
    pub fn superseded(&self) -> u64 {
        self.superseded
    }

    /// Waits for the next frame and writes it as Gray8 into `dst` (rows `stride_bytes`
    /// apart), stamped with its arrival (CLOCK_MONOTONIC); `None` when a stop signal came
    /// first. The header's `truth_valid` is false.
    pub fn read_into(
        &mut self,
        dst: &mut [u8],
        stride_bytes: u32,
    ) -> Result<Option<FrameHeader>, CameraError> {
        let Some(frame) = self.next_captured()? else {
            return Ok(None);
        };
        let converted = convert_to_gray_into(
            &frame.image,
            dst,
            self.width_px,
            self.height_px,
            stride_bytes,
            &self.source_name,
        );
        let _ = self.spares.try_send(frame.image);
        converted?;
        let header = gray8_header(
            self.seq,
            frame.arrival_ns,
            self.width_px,
            self.height_px,
            stride_bytes,
        );
        self.seq += 1;
        Ok(Some(header))
    }

    /// The newest frame the capture thread has handed over, waiting for one if none has;
    /// `None` on a stop signal.
    fn next_captured(&mut self) -> Result<Option<Captured>, CameraError> {
        if let Some(reason) = self.pending_error.take() {
            return Err(self.origin.failed(reason));
        }
        let mut frame = loop {
            match self.frames.recv_timeout(WAIT_SLICE) {
                Ok(delivery) => break delivery.map_err(|reason| self.origin.failed(reason))?,
                Err(RecvTimeoutError::Timeout) => {
                    keepsight_ipc::heartbeat::beat();
                    if keepsight_ipc::signals::stop_requested() {
                        return Ok(None);
                    }
                    self.report_silence();
                }
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(self.origin.failed("the capture thread ended".into()));
                }
            }
        };
        loop {
            match self.frames.try_recv() {
                Ok(Ok(newer)) => {
                    self.superseded += 1;
                    let _ = self
                        .spares
                        .try_send(std::mem::replace(&mut frame, newer).image);
                }
                // An error after a frame: deliver the frame, the error comes next time.
                Ok(Err(reason)) => {
                    self.pending_error = Some(reason);
                    break;
                }
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => break,
            }
        }
        if self.silence_reported {
            tracing::info!(
                silent_s = self.last_frame.elapsed().as_secs_f64(),
                "{}: frames again",
                self.source_name
            );
        }
        self.last_frame = Instant::now();
        self.silence_reported = false;
        Ok(Some(frame))
    }

    fn report_silence(&mut self) {
        if !self.silence_reported && self.last_frame.elapsed() >= SILENCE_WARNING {
            self.silence_reported = true;
            tracing::warn!(
                "{}: no frame for {:?}; waiting for the camera",
                self.source_name,
                SILENCE_WARNING
            );
        }
    }
}

/// Waits for the capture thread's open, at most `timeout`, in [`WAIT_SLICE`]s.
fn wait_open(
    opened: &Receiver<Result<f64, CameraError>>,
    origin: &LiveOrigin,
    timeout: Duration,
) -> Result<f64, CameraError> {
    let deadline = Instant::now() + timeout;
    loop {
        match opened.recv_timeout(WAIT_SLICE) {
            Ok(result) => return result,
            Err(RecvTimeoutError::Timeout) => {
                keepsight_ipc::heartbeat::beat();
                if keepsight_ipc::signals::stop_requested() {
                    return Err(CameraError::Stopped);
                }
                if Instant::now() >= deadline {
                    return Err(origin.failed(format!(
                        "no frame within {:.1} s of opening it (3/4 of \
                         supervisor.ready_timeout_ms): is its source running and sending?",
                        timeout.as_secs_f64()
                    )));
                }
            }
            Err(RecvTimeoutError::Disconnected) => {
                return Err(origin.failed("the capture thread ended while opening".into()));
            }
        }
    }
}

/// How long a live camera may take to open: 3/4 of `supervisor.ready_timeout_ms`, so that
/// the camera's own message (naming its config key) comes before the supervisor gives up.
pub fn open_timeout(config: &keepsight_config::Config) -> Duration {
    keepsight_config::duration_from_ms(config.supervisor.ready_timeout_ms * 0.75)
}

/// The capture thread's loop: grab, stamp, retrieve, hand over; until the camera fails or
/// ends (reported through `frames`) or the receiver is gone.
fn capture_loop(mut capture: VideoCapture, frames: &SyncSender<Delivery>, spares: &Receiver<Mat>) {
    loop {
        let mut image = spares.try_recv().unwrap_or_default();
        let delivery = match capture.grab() {
            Ok(true) => {
                let arrival_ns = keepsight_ipc::monotonic_ns();
                match capture.retrieve(&mut image, 0) {
                    Ok(true) if !image.empty() => Ok(Captured { image, arrival_ns }),
                    Ok(_) => Err("it delivered an empty frame".to_owned()),
                    Err(e) => Err(format!("decoding a frame: {e}")),
                }
            }
            Ok(false) => Err("it stopped delivering frames (end of stream)".to_owned()),
            Err(e) => Err(format!("reading a frame: {e}")),
        };
        let failed = delivery.is_err();
        if frames.send(delivery).is_err() || failed {
            return;
        }
    }
}

/// Errors with [`CameraError::SizeMismatch`] unless the open capture reports
/// `width_px` x `height_px`.
fn check_size(
    capture: &VideoCapture,
    width_px: u32,
    height_px: u32,
    source_name: &str,
) -> Result<(), CameraError> {
    let got_width = capture.get(videoio::CAP_PROP_FRAME_WIDTH)? as i32;
    let got_height = capture.get(videoio::CAP_PROP_FRAME_HEIGHT)? as i32;
    if got_width != width_px as i32 || got_height != height_px as i32 {
        return Err(CameraError::SizeMismatch {
            source_name: source_name.to_owned(),
            width_px,
            height_px,
            got_width,
            got_height,
        });
    }
    Ok(())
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
