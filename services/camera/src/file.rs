//! The `file` backend: a video file or an image sequence through OpenCV `VideoCapture`,
//! converted to Gray8 straight into the caller's buffer. The library hands out frames and the
//! file's frame rate; pacing (`camera.file.playback`) is the wiring's job.

use crate::error::CameraError;
use crate::image::convert_to_gray_into;
use crate::live::gray8_header;
use crate::truth::{TruthRow, read_truth, truth_path};
use keepsight_config::CameraConfig;
use keepsight_msgs::FrameHeader;
use opencv::core::Mat;
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};
use std::path::Path;

/// An open recording.
#[derive(Debug)]
pub struct FileSource {
    capture: VideoCapture,
    /// `camera.file.path = "..."`, named in conversion errors (formatted once, not per frame).
    source_name: String,
    /// The file (or pattern), named when it turns out truncated.
    path: std::path::PathBuf,
    width_px: u32,
    height_px: u32,
    fps: f64,
    frame_count: Option<u64>,
    decoded: Mat,
    seq: u64,
    truth: Option<Vec<TruthRow>>,
}

impl FileSource {
    /// Opens `camera.file.path` for frames of `camera.width_px` x `camera.height_px`; image
    /// sequences play at `camera.fps`.
    pub fn open(camera: &CameraConfig) -> Result<Self, CameraError> {
        Self::open_path(
            &camera.file.path,
            camera.width_px,
            camera.height_px,
            camera.fps,
        )
    }

    /// Opens a video (FFmpeg backend) or, if `path` contains a printf field such as `%05d`,
    /// an image sequence (which has no rate of its own and plays at `sequence_fps`). A truth
    /// side-car next to it ([`truth_path`]) is read if present.
    pub fn open_path(
        path: &Path,
        width_px: u32,
        height_px: u32,
        sequence_fps: f64,
    ) -> Result<Self, CameraError> {
        let fail = |reason: String| CameraError::FileOpen {
            path: path.to_owned(),
            reason,
        };
        let is_sequence = path.to_string_lossy().contains('%');
        if !is_sequence && !path.exists() {
            return Err(fail("no such file".into()));
        }
        let api = if is_sequence {
            videoio::CAP_IMAGES
        } else {
            videoio::CAP_FFMPEG
        };
        let capture = VideoCapture::from_file(path.as_os_str(), api)
            .map_err(|e| fail(format!("OpenCV: {e}")))?;
        if !capture.is_opened()? {
            return Err(fail(if is_sequence {
                "no image matches the pattern (numbering must start at 0-4)".into()
            } else {
                "OpenCV's FFmpeg backend cannot decode it".into()
            }));
        }
        let fps = if is_sequence {
            sequence_fps
        } else {
            let f = capture.get(videoio::CAP_PROP_FPS)?;
            if f > 0.0 { f } else { sequence_fps }
        };
        let count = capture.get(videoio::CAP_PROP_FRAME_COUNT)?;
        let truth_file = truth_path(path);
        let truth = truth_file
            .exists()
            .then(|| read_truth(&truth_file))
            .transpose()?;
        Ok(FileSource {
            capture,
            source_name: format!("camera.file.path = \"{}\"", path.display()),
            path: path.to_owned(),
            width_px,
            height_px,
            fps,
            frame_count: (count > 0.0).then_some(count as u64),
            decoded: Mat::default(),
            seq: 0,
            truth,
        })
    }

    /// The file's own frame rate (for image sequences, the configured one).
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// Number of frames, if the container says.
    pub fn frame_count(&self) -> Option<u64> {
        self.frame_count
    }

    /// At the end of the decodable frames: the frame count announced and by what, if more
    /// were announced than decoded. The truth side-car has one row per frame written; the
    /// container's count is an estimate (duration x rate) that may be one frame high.
    fn missing_frames(&self) -> Option<(u64, &'static str)> {
        match (&self.truth, self.frame_count) {
            (Some(rows), _) if (rows.len() as u64) > self.seq => {
                Some((rows.len() as u64, "its truth side-car"))
            }
            (None, Some(count)) if count > self.seq + 1 => Some((count, "its container")),
            _ => None,
        }
    }

    /// Whether a truth side-car was found.
    pub fn has_truth(&self) -> bool {
        self.truth.is_some()
    }

    /// Decodes the next frame into `dst` as Gray8 (rows `stride_bytes` apart); `None` at the
    /// end. The header's capture time and truth come from the side-car when present, else
    /// the time is seq / fps and there is no truth. An end before the frames the truth
    /// side-car (or, less exactly, the container) announces is
    /// [`CameraError::FileTruncated`], not the end.
    pub fn read_into(
        &mut self,
        dst: &mut [u8],
        stride_bytes: u32,
    ) -> Result<Option<FrameHeader>, CameraError> {
        if !self.capture.read(&mut self.decoded)? || self.decoded.empty() {
            return match self.missing_frames() {
                Some((frames_expected, announced_by)) => Err(CameraError::FileTruncated {
                    path: self.path.clone(),
                    frames_read: self.seq,
                    frames_expected,
                    announced_by,
                }),
                None => Ok(None),
            };
        }
        convert_to_gray_into(
            &self.decoded,
            dst,
            self.width_px,
            self.height_px,
            stride_bytes,
            &self.source_name,
        )?;
        let row = self
            .truth
            .as_ref()
            .and_then(|t| t.get(self.seq as usize))
            .copied();
        let time_ns = row.map_or_else(
            || (self.seq as f64 * 1e9 / self.fps).round() as u64,
            |r| r.capture_time_ns,
        );
        let mut header = gray8_header(
            row.map_or(self.seq, |r| r.seq),
            time_ns,
            self.width_px,
            self.height_px,
            stride_bytes,
        );
        if let Some(pose) = row.and_then(|r| r.pose) {
            header.truth = pose;
            header.truth_valid = true;
        }
        self.seq += 1;
        Ok(Some(header))
    }
}

#[cfg(test)]
mod tests;
