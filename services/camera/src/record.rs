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
use opencv::videoio::{self, VideoCapture, VideoWriter};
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
///
/// Nothing appears under the final names until the recording is complete: frames go to a
/// temporary file (a video, `.NAME.keepsight-tmp.EXT`) or a temporary directory (an image
/// sequence) next to the destination, are read back and counted when the recording is
/// finished, and only then renamed into place together with the truth side-car. A failure
/// (full or read-only disk, no permission) names the file and removes every temporary file,
/// so no empty or partial recording is left behind.
#[derive(Debug)]
pub struct FrameRecorder {
    writer: VideoWriter,
    path: PathBuf,
    /// Where OpenCV writes: the temporary video file, or the pattern inside the temporary
    /// directory.
    staging: PathBuf,
    /// The temporary directory of an image sequence.
    staging_dir: Option<PathBuf>,
    format: RecordingFormat,
    width_px: u32,
    height_px: u32,
    truth: Vec<TruthRow>,
    /// Set once the recording is in place; until then dropping removes the temporaries.
    committed: bool,
    /// The directories `create` made for the recording, innermost first (removed again,
    /// when empty, if the recording fails).
    created_dirs: Vec<PathBuf>,
}

/// Removes the directories a failed recording created (innermost first), when empty.
fn remove_created(dirs: &[PathBuf]) {
    for d in dirs {
        // `remove_dir` leaves a directory that holds anything.
        let _ = std::fs::remove_dir(d);
    }
}

/// `dir/.NAME.keepsight-tmp` next to `path` (for a video the extension is kept last, so the
/// container is still chosen from it).
fn staging_file(path: &Path, keep_extension: bool) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(|| "recording".into(), |n| n.to_string_lossy().into_owned());
    let name = match (keep_extension, path.extension()) {
        (true, Some(ext)) => {
            let stem = path.file_stem().unwrap_or_default().to_string_lossy();
            format!(".{stem}.keepsight-tmp.{}", ext.to_string_lossy())
        }
        _ => format!(".{name}.keepsight-tmp"),
    };
    path.with_file_name(name)
}

/// `what: the OS error`.
fn io_reason(what: &str, e: &std::io::Error) -> String {
    format!("{what}: {e}")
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
        // The directories this recording creates, removed again if it fails.
        let mut created_dirs = Vec::new();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            created_dirs = dir
                .ancestors()
                .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
                .map(Path::to_path_buf)
                .collect();
            std::fs::create_dir_all(dir).map_err(|e| {
                fail(io_reason(
                    &format!("cannot create the directory {}", dir.display()),
                    &e,
                ))
            })?;
        }
        if format == RecordingFormat::Ffv1 && path.is_dir() {
            return Err(fail("is a directory".into()));
        }
        // Create the staging place ourselves first: OpenCV only says "did not open" when the
        // directory is read-only or not writable.
        let (staging, staging_dir) = match format {
            RecordingFormat::Ffv1 => {
                let tmp = staging_file(path, true);
                if let Err(e) = std::fs::File::create(&tmp) {
                    remove_created(&created_dirs);
                    return Err(fail(io_reason("cannot create a file there", &e)));
                }
                (tmp, None)
            }
            RecordingFormat::PngSequence => {
                let dir = staging_file(path, false)
                    .with_file_name(format!(".keepsight-tmp-{}", std::process::id()));
                let _ = std::fs::remove_dir_all(&dir);
                if let Err(e) = std::fs::create_dir(&dir) {
                    remove_created(&created_dirs);
                    return Err(fail(io_reason("cannot create a directory there", &e)));
                }
                let pattern = dir.join(path.file_name().unwrap_or_default());
                (pattern, Some(dir))
            }
        };
        let mut recorder = FrameRecorder {
            writer: VideoWriter::default()?,
            path: path.to_owned(),
            staging,
            staging_dir,
            format,
            width_px,
            height_px,
            truth: Vec::new(),
            committed: false,
            created_dirs,
        };
        let (api, fourcc) = match format {
            RecordingFormat::Ffv1 => (
                videoio::CAP_FFMPEG,
                VideoWriter::fourcc('F', 'F', 'V', '1')?,
            ),
            RecordingFormat::PngSequence => (videoio::CAP_IMAGES, 0),
        };
        let size = Size::new(width_px as i32, height_px as i32);
        recorder.writer = VideoWriter::new_with_backend(
            recorder.staging.as_os_str(),
            api,
            fourcc,
            fps,
            size,
            false,
        )
        .map_err(|e| fail(format!("OpenCV cannot create the writer: {e}")))?;
        if !recorder.writer.is_opened()? {
            return Err(fail(
                "OpenCV's video writer did not open (is FFmpeg with FFV1 available? a PNG pattern \
                 such as frames/img_%05d.png needs no codec)"
                    .into(),
            ));
        }
        Ok(recorder)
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
        // Stop at once when the disk is full (the writer itself does not report it), instead
        // of rendering the rest of the recording for nothing.
        if let Some(full) = disk_full(self.staging.parent().unwrap_or(Path::new("."))) {
            return Err(CameraError::Record {
                path: self.path.clone(),
                reason: format!(
                    "stopped after {} frames: the file system holding {} is full: No space left on device",
                    self.truth.len(),
                    full.display()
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

    /// Closes the video, checks that every frame reads back, writes the truth side-car and
    /// moves both into place (the truth file first, the recording last).
    pub fn finish(mut self) -> Result<RecordingInfo, CameraError> {
        self.writer.release()?;
        let fail = |reason: String| CameraError::Record {
            path: self.path.clone(),
            reason,
        };
        let frames = self.truth.len() as u64;
        let read_back = self.frames_readable()?;
        if read_back != frames {
            let mut reason = format!(
                "the recording is incomplete: {read_back} of {frames} frames could be read back"
            );
            if let Some(dir) = self.staging.parent() {
                reason.push_str(&disk_full_hint(dir));
            }
            return Err(fail(reason));
        }
        // Make the frames durable before they get their final names.
        let sync = |p: &Path| std::fs::File::open(p).and_then(|f| f.sync_all());
        match &self.staging_dir {
            None => sync(&self.staging).map_err(|e| fail(io_reason("cannot sync", &e)))?,
            Some(dir) => {
                for entry in std::fs::read_dir(dir)
                    .map_err(|e| fail(io_reason("cannot list the frames", &e)))?
                    .flatten()
                {
                    sync(&entry.path()).map_err(|e| fail(io_reason("cannot sync", &e)))?;
                }
            }
        }
        let truth = truth_path(&self.path);
        let truth_tmp = staging_file(&truth, false);
        let written = write_truth(&truth_tmp, &self.truth)
            .and_then(|()| {
                sync(&truth_tmp).map_err(|source| CameraError::Io {
                    path: truth.clone(),
                    source,
                })
            })
            .and_then(|()| {
                std::fs::rename(&truth_tmp, &truth).map_err(|source| CameraError::Io {
                    path: truth.clone(),
                    source,
                })
            });
        if let Err(e) = written {
            let _ = std::fs::remove_file(&truth_tmp);
            return Err(match e {
                CameraError::Io { source, .. } => CameraError::Record {
                    path: truth,
                    reason: io_reason("cannot write the truth side-car", &source),
                },
                other => other,
            });
        }
        let placed = match &self.staging_dir {
            None => std::fs::rename(&self.staging, &self.path),
            Some(dir) => std::fs::read_dir(dir).and_then(|entries| {
                let target = self.path.parent().unwrap_or(Path::new("."));
                for entry in entries.flatten() {
                    std::fs::rename(entry.path(), target.join(entry.file_name()))?;
                }
                Ok(())
            }),
        };
        if let Err(e) = placed {
            let _ = std::fs::remove_file(&truth);
            return Err(fail(io_reason("cannot move the recording into place", &e)));
        }
        self.committed = true;
        self.remove_staging();
        if let Some(dir) = self.path.parent().and_then(|d| std::fs::File::open(d).ok()) {
            let _ = dir.sync_all();
        }
        Ok(RecordingInfo {
            path: self.path.clone(),
            truth_path: truth,
            format: self.format,
            frames,
        })
    }

    /// Frames of the staged recording that decode.
    fn frames_readable(&self) -> Result<u64, CameraError> {
        match &self.staging_dir {
            None => {
                let mut capture =
                    VideoCapture::from_file(self.staging.as_os_str(), videoio::CAP_FFMPEG)?;
                if !capture.is_opened()? {
                    return Ok(0);
                }
                let mut frame = Mat::default();
                let mut n = 0;
                while capture.read(&mut frame)? && !frame.empty() {
                    n += 1;
                }
                Ok(n)
            }
            Some(dir) => {
                let mut n = 0;
                for entry in std::fs::read_dir(dir)
                    .map_err(|source| CameraError::Io {
                        path: self.path.clone(),
                        source,
                    })?
                    .flatten()
                {
                    let img = opencv::imgcodecs::imread(
                        entry.path().as_os_str(),
                        opencv::imgcodecs::IMREAD_UNCHANGED,
                    )?;
                    if !img.empty() {
                        n += 1;
                    }
                }
                Ok(n)
            }
        }
    }

    /// Removes the temporary file or directory (nothing under a final name).
    fn remove_staging(&self) {
        match &self.staging_dir {
            None => {
                let _ = std::fs::remove_file(&self.staging);
            }
            Some(dir) => {
                let _ = std::fs::remove_dir_all(dir);
            }
        }
    }
}

impl Drop for FrameRecorder {
    fn drop(&mut self) {
        if !self.committed {
            let _ = self.writer.release();
            self.remove_staging();
            remove_created(&self.created_dirs);
        }
    }
}

/// " (the file system ... is full ...)" when `dir`'s file system has less than 1 MiB left
/// (a frame may need more than what is left).
fn disk_full_hint(dir: &Path) -> String {
    match free_bytes(dir) {
        Some(free) if free < 1 << 20 => format!(
            " (the file system holding {} is full, {free} bytes left: No space left on device)",
            dir.display()
        ),
        _ => String::new(),
    }
}

/// Bytes an unprivileged writer may still use on the file system holding `dir`.
fn free_bytes(dir: &Path) -> Option<u64> {
    let c = std::ffi::CString::new(dir.as_os_str().as_encoded_bytes()).ok()?;
    // SAFETY: statvfs writes into the zeroed struct; the path is a valid C string.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return None;
    }
    Some(st.f_bavail as u64 * st.f_frsize as u64)
}

/// `Some(dir)` when the file system holding `dir` has no space left.
fn disk_full(dir: &Path) -> Option<PathBuf> {
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    (free_bytes(dir)? == 0).then(|| dir.to_owned())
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
