//! Lossless recordings: Gray8 frames to an FFV1 video (`.mkv` / `.avi`, through OpenCV's
//! FFmpeg backend, which on this Debian OpenCV 4.6 build writes and reads FFV1 bit-exactly)
//! or to a PNG image sequence (a printf pattern such as `frames/img_%05d.png`), plus a truth
//! side-car ([`crate::truth`]). `keepsight record` wraps [`record_synthetic`].

use crate::error::CameraError;
use crate::synthetic::{FrameRequest, RobotMotion, SyntheticCamera};
use crate::truth::{TruthRow, truth_path, write_truth};
use keepsight_config::Config;
use keepsight_geometry::wrap_angle;
use keepsight_msgs::{FrameHeader, PixelFormat, Pose2};
use opencv::boxed_ref::BoxedRef;
use opencv::core::{CV_8UC1, Mat, Size};
use opencv::prelude::*;
use opencv::videoio::{self, VideoWriter};
use std::path::{Path, PathBuf};

/// Container of a recording, chosen from the path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordingFormat {
    /// FFV1 (lossless) video in a Matroska or AVI container: `.mkv` or `.avi`.
    Ffv1,
    /// One lossless PNG per frame: a path containing a printf field (`%05d`).
    PngSequence,
}

impl RecordingFormat {
    /// The format a path asks for.
    pub fn for_path(path: &Path) -> Result<Self, CameraError> {
        let name = path.to_string_lossy();
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        if name.contains('%') {
            if ext.as_deref() == Some("png") {
                return Ok(RecordingFormat::PngSequence);
            }
        } else if matches!(ext.as_deref(), Some("mkv") | Some("avi")) {
            return Ok(RecordingFormat::Ffv1);
        }
        Err(CameraError::Record {
            path: path.to_owned(),
            reason: "use a .mkv or .avi path (FFV1 video) or a PNG sequence pattern such as \
                     frames/img_%05d.png"
                .into(),
        })
    }
}

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingInfo {
    /// The recording (video file or image-sequence pattern).
    pub path: PathBuf,
    /// The truth side-car.
    pub truth_path: PathBuf,
    /// Its format.
    pub format: RecordingFormat,
    /// Frames written.
    pub frames: u64,
}

/// Writes Gray8 frames losslessly.
#[derive(Debug)]
pub struct FrameRecorder {
    writer: VideoWriter,
    path: PathBuf,
    format: RecordingFormat,
    width_px: u32,
    height_px: u32,
    truth: Vec<TruthRow>,
}

impl FrameRecorder {
    /// Starts a recording of `width_px` x `height_px` frames at `fps` (the rate players use).
    pub fn create(
        path: &Path,
        width_px: u32,
        height_px: u32,
        fps: f64,
    ) -> Result<Self, CameraError> {
        let format = RecordingFormat::for_path(path)?;
        let fail = |reason: String| CameraError::Record {
            path: path.to_owned(),
            reason,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| CameraError::Io {
                path: dir.to_owned(),
                source,
            })?;
        }
        let (api, fourcc) = match format {
            RecordingFormat::Ffv1 => (
                videoio::CAP_FFMPEG,
                VideoWriter::fourcc('F', 'F', 'V', '1')?,
            ),
            RecordingFormat::PngSequence => (videoio::CAP_IMAGES, 0),
        };
        let size = Size::new(width_px as i32, height_px as i32);
        let writer = VideoWriter::new_with_backend(path.as_os_str(), api, fourcc, fps, size, false)
            .map_err(|e| fail(format!("OpenCV cannot create the writer: {e}")))?;
        if !writer.is_opened()? {
            return Err(fail(
                "OpenCV's video writer did not open (is FFmpeg with FFV1 available? a PNG pattern \
                 such as frames/img_%05d.png needs no codec)"
                    .into(),
            ));
        }
        Ok(FrameRecorder {
            writer,
            path: path.to_owned(),
            format,
            width_px,
            height_px,
            truth: Vec::new(),
        })
    }

    /// Appends one frame (Gray8 of the recorder's size, rows `header.stride_bytes` apart).
    pub fn write(&mut self, pixels: &[u8], header: &FrameHeader) -> Result<(), CameraError> {
        if header.pixel_format != PixelFormat::Gray8
            || header.width_px != self.width_px
            || header.height_px != self.height_px
        {
            return Err(CameraError::Record {
                path: self.path.clone(),
                reason: format!(
                    "frame {} is {}x{} {}, the recording is {}x{} gray8",
                    header.seq,
                    header.width_px,
                    header.height_px,
                    header.pixel_format,
                    self.width_px,
                    self.height_px
                ),
            });
        }
        let view = gray_view(pixels, header)?;
        self.writer.write(&view)?;
        self.truth.push(TruthRow {
            seq: header.seq,
            capture_time_ns: header.capture_time_ns,
            pose: header.truth_valid.then_some(header.truth),
        });
        Ok(())
    }

    /// Closes the video and writes the truth side-car.
    pub fn finish(mut self) -> Result<RecordingInfo, CameraError> {
        self.writer.release()?;
        let truth = truth_path(&self.path);
        write_truth(&truth, &self.truth)?;
        Ok(RecordingInfo {
            path: self.path,
            truth_path: truth,
            format: self.format,
            frames: self.truth.len() as u64,
        })
    }
}

/// A read-only Gray8 `Mat` over a frame buffer.
fn gray_view<'a>(pixels: &'a [u8], header: &FrameHeader) -> Result<BoxedRef<'a, Mat>, CameraError> {
    crate::image::check_gray_buffer(
        pixels.len(),
        header.width_px,
        header.height_px,
        header.stride_bytes,
    )?;
    // SAFETY: checked above that `pixels` holds the image; the view is read-only and borrows
    // `pixels`.
    let m = unsafe {
        Mat::new_rows_cols_with_data_unsafe(
            header.height_px as i32,
            header.width_px as i32,
            CV_8UC1,
            pixels.as_ptr().cast::<core::ffi::c_void>().cast_mut(),
            header.stride_bytes as usize,
        )
    }?;
    Ok(BoxedRef::from(m))
}

/// Frame requests for a trajectory sampled at `fps` (frame k at k / fps seconds), with the
/// motion for blur taken from the neighbouring poses.
pub fn requests_for_trajectory(poses: &[Pose2], fps: f64) -> Vec<FrameRequest> {
    let dt = 1.0 / fps;
    (0..poses.len())
        .map(|k| {
            let (a, b) = if k + 1 < poses.len() {
                (poses[k], poses[k + 1])
            } else if k > 0 {
                (poses[k - 1], poses[k])
            } else {
                (poses[k], poses[k])
            };
            let heading = a.psi_rad + 0.5 * wrap_angle(b.psi_rad - a.psi_rad);
            let forward = (b.x_m - a.x_m) * heading.cos() + (b.y_m - a.y_m) * heading.sin();
            FrameRequest {
                seq: k as u64,
                capture_time_ns: (k as f64 * dt * 1e9).round() as u64,
                pose: poses[k],
                motion: RobotMotion {
                    v_mps: forward / dt,
                    omega_radps: wrap_angle(b.psi_rad - a.psi_rad) / dt,
                },
            }
        })
        .collect()
}

/// Renders `requests` with the synthetic camera of `config` and records them losslessly to
/// `path` (format from the extension, see [`RecordingFormat`]) at `camera.fps`.
pub fn record_synthetic(
    config: &Config,
    requests: &[FrameRequest],
    path: &Path,
) -> Result<RecordingInfo, CameraError> {
    let mut camera = SyntheticCamera::new(config);
    let mut recorder = FrameRecorder::create(
        path,
        config.camera.width_px,
        config.camera.height_px,
        config.camera.fps,
    )?;
    for request in requests {
        let (frame, pixels) = camera.render_owned(request);
        recorder.write(pixels, &frame.header)?;
    }
    recorder.finish()
}
