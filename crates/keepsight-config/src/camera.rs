//! `[camera]`: intrinsics, frame rate and the backend that produces frames.

use crate::validate::Validator;
use keepsight_geometry::CameraIntrinsics;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Where frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CameraBackend {
    /// Render the LEDs from the simulated plant's true pose.
    Synthetic,
    /// A V4L2 device through OpenCV `VideoCapture`.
    Device,
    /// A video file or an image sequence.
    File,
    /// A GStreamer pipeline through OpenCV `VideoCapture` (`CAP_GSTREAMER`): a CSI camera
    /// (`nvarguscamerasrc`), an RTSP/RTP stream, or `v4l2src` with GStreamer's own formats.
    Gstreamer,
}

impl CameraBackend {
    /// The value's name in the config (`synthetic`, `device`, `file`, `gstreamer`).
    pub fn name(self) -> &'static str {
        match self {
            CameraBackend::Synthetic => "synthetic",
            CameraBackend::Device => "device",
            CameraBackend::File => "file",
            CameraBackend::Gstreamer => "gstreamer",
        }
    }
}

/// `[camera]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// `synthetic`, `device`, `file` or `gstreamer`.
    pub backend: CameraBackend,
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Horizontal field of view, degrees (0 < hfov < 180); ignored when the full intrinsics
    /// (`fx_px`, `fy_px`, `cx_px`, `cy_px`) are given.
    pub hfov_deg: f64,
    /// Focal length along u, pixels (from `keepsight calibrate`); with `fy_px`, `cx_px` and
    /// `cy_px` it overrides `hfov_deg`. Unset: square pixels, centred, from `hfov_deg`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fx_px: Option<f64>,
    /// Focal length along v, pixels (set together with `fx_px`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fy_px: Option<f64>,
    /// Principal point u, pixels (pixel centres at integers; set together with `fx_px`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cx_px: Option<f64>,
    /// Principal point v, pixels (set together with `fx_px`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cy_px: Option<f64>,
    /// Frame rate, frames per second (camera period in lockstep, too).
    pub fps: f64,
    /// Realtime, synthetic or file camera: this long before each capture the camera
    /// announces the frame, and the pose estimator and the controller rehearse their
    /// per-frame path on the last frame without effects, so that it runs warm when the
    /// frame comes (after a frame period of idling, the CPUs' caches have gone cold).
    /// Milliseconds, at most half the frame period; 0 turns rehearsals off.
    pub rehearsal_lead_ms: f64,
    /// OpenCV distortion coefficients (k1, k2, p1, p2, k3).
    pub distortion: [f64; 5],
    /// Synthetic renderer settings.
    pub synthetic: SyntheticCameraConfig,
    /// V4L2 device settings.
    pub device: DeviceCameraConfig,
    /// Video file settings.
    pub file: FileCameraConfig,
    /// GStreamer pipeline settings.
    pub gstreamer: GstreamerCameraConfig,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            backend: CameraBackend::Synthetic,
            width_px: 640,
            height_px: 480,
            hfov_deg: 60.0,
            fx_px: None,
            fy_px: None,
            cx_px: None,
            cy_px: None,
            fps: 30.0,
            rehearsal_lead_ms: 1.0,
            distortion: [0.0; 5],
            synthetic: SyntheticCameraConfig::default(),
            device: DeviceCameraConfig::default(),
            file: FileCameraConfig::default(),
            gstreamer: GstreamerCameraConfig::default(),
        }
    }
}

/// A bright light that is not part of the landmark (world coordinates, z relative to camera
/// height).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistractorConfig {
    /// World x, metres.
    pub x: f64,
    /// World y, metres.
    pub y: f64,
    /// Height relative to the camera, metres.
    pub z: f64,
    /// Peak brightness relative to an LED (1.0 = as bright as an LED).
    pub relative_intensity: f64,
}

/// `[camera.synthetic]`: how the synthetic camera renders LEDs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SyntheticCameraConfig {
    /// Background level, digital numbers (0-255).
    pub background_dn: f64,
    /// Peak level of an LED spot at 1 m, digital numbers (may exceed 255 to saturate).
    pub led_peak_dn: f64,
    /// Gaussian spot sigma of an LED seen from 1 m, pixels; scales as 1/distance.
    pub spot_sigma_px_at_1m: f64,
    /// Smallest spot sigma (optics blur floor), pixels.
    pub min_spot_sigma_px: f64,
    /// Apply Poisson shot noise.
    pub shot_noise: bool,
    /// Gaussian read noise, digital numbers (standard deviation).
    pub read_noise_dn: f64,
    /// Smear spots along their image motion during the exposure.
    pub motion_blur: bool,
    /// Exposure time used for motion blur, milliseconds.
    pub exposure_ms: f64,
    /// Bright lights that are not LEDs.
    pub distractors: Vec<DistractorConfig>,
    /// LEDs hidden from the camera (0 = TL, 1 = TR, 2 = BR, 3 = BL), to simulate a partly
    /// occluded landmark or a failed LED.
    pub hidden_leds: Vec<u32>,
}

impl Default for SyntheticCameraConfig {
    fn default() -> Self {
        SyntheticCameraConfig {
            background_dn: 12.0,
            led_peak_dn: 220.0,
            spot_sigma_px_at_1m: 2.0,
            min_spot_sigma_px: 1.0,
            shot_noise: true,
            read_noise_dn: 2.0,
            motion_blur: false,
            exposure_ms: 8.0,
            distractors: Vec::new(),
            hidden_leds: Vec::new(),
        }
    }
}

/// `[camera.device]`: a V4L2 camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeviceCameraConfig {
    /// Device path, e.g. `/dev/video0`.
    pub path: PathBuf,
    /// Exposure in the driver's units (V4L2: 100 us steps); negative keeps the driver's auto.
    pub exposure: f64,
}

impl Default for DeviceCameraConfig {
    fn default() -> Self {
        DeviceCameraConfig {
            path: PathBuf::from("/dev/video0"),
            exposure: -1.0,
        }
    }
}

/// Pace at which the `file` backend plays frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FilePlayback {
    /// At the file's own frame rate (or `camera.fps` for image sequences).
    Native,
    /// The next frame as soon as the estimator has consumed the previous one.
    AsFastAsConsumed,
}

/// `[camera.file]`: a video file or an image sequence (printf pattern such as `img_%04d.png`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FileCameraConfig {
    /// Path of the video or image-sequence pattern.
    pub path: PathBuf,
    /// `native` or `as-fast-as-consumed`.
    pub playback: FilePlayback,
}

impl Default for FileCameraConfig {
    fn default() -> Self {
        FileCameraConfig {
            path: PathBuf::from("recording.avi"),
            playback: FilePlayback::Native,
        }
    }
}

/// `[camera.gstreamer]`: a GStreamer pipeline opened with OpenCV's `CAP_GSTREAMER`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GstreamerCameraConfig {
    /// A `gst-launch-1.0` pipeline description whose last element is an `appsink`, which
    /// OpenCV reads; it should deliver `video/x-raw,format=GRAY8` (or BGR) frames of
    /// `camera.width_px` x `camera.height_px`. `appsink drop=true max-buffers=1 sync=false`
    /// keeps only the newest frame and hands it over at once.
    pub pipeline: String,
}

/// Longest `camera.gstreamer.pipeline` accepted, bytes.
pub const MAX_GSTREAMER_PIPELINE_BYTES: usize = 4096;

impl Default for GstreamerCameraConfig {
    fn default() -> Self {
        GstreamerCameraConfig {
            pipeline: "v4l2src device=/dev/video0 ! videoconvert ! video/x-raw,format=GRAY8 ! \
                       appsink drop=true max-buffers=1 sync=false"
                .into(),
        }
    }
}

impl GstreamerCameraConfig {
    /// Why `pipeline` cannot be opened as a camera, if it cannot: empty, too long, or its
    /// last element is not an `appsink` (OpenCV reads frames from one).
    pub fn problem(&self) -> Option<String> {
        let text = self.pipeline.trim();
        if text.is_empty() {
            return Some("is empty; give a GStreamer pipeline ending in appsink".into());
        }
        if text.len() > MAX_GSTREAMER_PIPELINE_BYTES {
            return Some(format!(
                "is {} bytes long, more than {MAX_GSTREAMER_PIPELINE_BYTES}",
                text.len()
            ));
        }
        let last = last_element(text);
        let factory = last.split_whitespace().next().unwrap_or("");
        (factory != "appsink").then(|| {
            format!(
                "must end in an appsink element (OpenCV reads frames from it), but its last \
                 element is `{}`; append `! appsink drop=true max-buffers=1 sync=false`",
                last.trim()
            )
        })
    }
}

/// The last element of a pipeline description: the text after its last `!` outside quotes.
fn last_element(pipeline: &str) -> &str {
    let mut quoted = false;
    let mut start = 0;
    for (i, c) in pipeline.char_indices() {
        match c {
            '"' => quoted = !quoted,
            '!' if !quoted => start = i + 1,
            _ => {}
        }
    }
    &pipeline[start..]
}

impl CameraConfig {
    /// The pinhole intrinsics these settings describe: the full intrinsics when given
    /// (calibrated), else a square-pixel centred camera of `hfov_deg`.
    pub fn intrinsics(&self) -> CameraIntrinsics {
        match self.full_intrinsics() {
            Some([fx_px, fy_px, cx_px, cy_px]) => CameraIntrinsics {
                width_px: self.width_px,
                height_px: self.height_px,
                fx_px,
                fy_px,
                cx_px,
                cy_px,
                distortion: self.distortion,
            },
            None => CameraIntrinsics::from_hfov(
                self.width_px,
                self.height_px,
                self.hfov_deg,
                self.distortion,
            ),
        }
    }

    /// `[fx_px, fy_px, cx_px, cy_px]` when all four are set.
    pub fn full_intrinsics(&self) -> Option<[f64; 4]> {
        Some([self.fx_px?, self.fy_px?, self.cx_px?, self.cy_px?])
    }

    fn validate_intrinsics(&self, v: &mut Validator) {
        let keys = [
            ("camera.fx_px", self.fx_px),
            ("camera.fy_px", self.fy_px),
            ("camera.cx_px", self.cx_px),
            ("camera.cy_px", self.cy_px),
        ];
        let given: Vec<&str> = keys.iter().filter(|k| k.1.is_some()).map(|k| k.0).collect();
        if given.is_empty() {
            return;
        }
        for (key, value) in keys {
            v.check(value.is_some(), key, || {
                format!(
                    "missing: the full intrinsics are fx_px, fy_px, cx_px and cy_px together \
                     (given: {}); set all four (keepsight calibrate writes them) or none to use hfov_deg",
                    given.join(", ")
                )
            });
        }
        let Some([fx, fy, cx, cy]) = self.full_intrinsics() else {
            return;
        };
        v.positive("camera.fx_px", fx);
        v.positive("camera.fy_px", fy);
        // A focal length that puts the image border at or past 90 degrees is no pinhole.
        v.check(
            fx >= self.width_px as f64 / 2.0 / 89f64.to_radians().tan(),
            "camera.fx_px",
            || {
                format!(
                    "{fx} is too short for a {} px wide pinhole image",
                    self.width_px
                )
            },
        );
        // Only the first failed rule is reported, so these assume positive focal lengths.
        v.check(
            (0.5..=2.0).contains(&(fy / fx)),
            "camera.fy_px",
            || {
                format!(
                    "{fy} is inconsistent with fx_px = {fx}: pixel aspect fy/fx = {:.3} is outside [0.5, 2]",
                    fy / fx
                )
            },
        );
        let (w, h) = (self.width_px as f64, self.height_px as f64);
        v.check(
            cx.is_finite() && cx > -0.5 && cx < w - 0.5,
            "camera.cx_px",
            || {
                format!(
                    "principal point u = {} must lie inside the image (-0.5, {})",
                    crate::validate::num(cx),
                    w - 0.5
                )
            },
        );
        v.check(
            cy.is_finite() && cy > -0.5 && cy < h - 0.5,
            "camera.cy_px",
            || {
                format!(
                    "principal point v = {} must lie inside the image (-0.5, {})",
                    crate::validate::num(cy),
                    h - 0.5
                )
            },
        );
    }

    /// Camera period, nanoseconds.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.fps).round() as u64
    }

    /// How long before each capture the camera announces a frame ([`Self::rehearsal_lead_ms`]);
    /// `None` when rehearsals are off.
    pub fn rehearsal_lead(&self) -> Option<std::time::Duration> {
        (self.rehearsal_lead_ms > 0.0)
            .then(|| std::time::Duration::from_nanos((self.rehearsal_lead_ms * 1e6).round() as u64))
    }

    pub(crate) fn validate(&self, v: &mut Validator) {
        v.check(
            (16..=8192).contains(&self.width_px),
            "camera.width_px",
            || format!("must be within [16, 8192], got {}", self.width_px),
        );
        v.check(
            (16..=8192).contains(&self.height_px),
            "camera.height_px",
            || format!("must be within [16, 8192], got {}", self.height_px),
        );
        v.check(
            self.hfov_deg.is_finite() && self.hfov_deg > 1.0 && self.hfov_deg < 180.0,
            "camera.hfov_deg",
            || format!("must be within (1, 180) degrees, got {}", self.hfov_deg),
        );
        self.validate_intrinsics(v);
        v.in_range("camera.fps", self.fps, 0.1, 1000.0);
        let half_period_ms = 500.0 / self.fps;
        v.check(
            self.rehearsal_lead_ms.is_finite()
                && self.rehearsal_lead_ms >= 0.0
                && self.rehearsal_lead_ms <= half_period_ms,
            "camera.rehearsal_lead_ms",
            || {
                format!(
                    "must be within [0, {}] ms (half the frame period at camera.fps = {}), got {}",
                    crate::validate::num(half_period_ms),
                    crate::validate::num(self.fps),
                    crate::validate::num(self.rehearsal_lead_ms)
                )
            },
        );
        for (i, c) in self.distortion.iter().enumerate() {
            v.finite(&format!("camera.distortion[{i}]"), *c);
        }
        if self.backend == CameraBackend::Gstreamer {
            let problem = self.gstreamer.problem();
            v.check(problem.is_none(), "camera.gstreamer.pipeline", || {
                problem.clone().unwrap_or_default()
            });
        }
        let s = &self.synthetic;
        v.in_range(
            "camera.synthetic.background_dn",
            s.background_dn,
            0.0,
            255.0,
        );
        v.positive("camera.synthetic.led_peak_dn", s.led_peak_dn);
        v.positive(
            "camera.synthetic.spot_sigma_px_at_1m",
            s.spot_sigma_px_at_1m,
        );
        v.positive("camera.synthetic.min_spot_sigma_px", s.min_spot_sigma_px);
        v.non_negative("camera.synthetic.read_noise_dn", s.read_noise_dn);
        v.non_negative_at_most("camera.synthetic.exposure_ms", s.exposure_ms, 1_000.0, "ms");
        for (i, d) in s.distractors.iter().enumerate() {
            let key = format!("camera.synthetic.distractors[{i}]");
            v.finite(&format!("{key}.x"), d.x);
            v.finite(&format!("{key}.y"), d.y);
            v.finite(&format!("{key}.z"), d.z);
            v.positive(&format!("{key}.relative_intensity"), d.relative_intensity);
        }
        for (i, &led) in s.hidden_leds.iter().enumerate() {
            v.check(
                led < 4,
                &format!("camera.synthetic.hidden_leds[{i}]"),
                || format!("must be an LED index 0-3 (TL, TR, BR, BL), got {led}"),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::{ConfigError, parse};

    const REALTIME: &str = "scenario.timing=\"realtime\"";
    const GSTREAMER: &str = "camera.backend=\"gstreamer\"";

    fn with(overrides: &[&str]) -> Result<crate::Config, ConfigError> {
        let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        parse("t.toml", "", &ov)
    }

    #[test]
    fn a_gstreamer_camera_takes_its_pipeline_from_the_config() {
        let pipeline = "udpsrc port=5600 ! rtpvrawdepay ! videoconvert ! appsink name=cam";
        let c = with(&[
            GSTREAMER,
            REALTIME,
            &format!("camera.gstreamer.pipeline='{pipeline}'"),
        ])
        .unwrap();
        assert_eq!(c.camera.backend, super::CameraBackend::Gstreamer);
        assert_eq!(c.camera.gstreamer.pipeline, pipeline);
        // The default pipeline is a valid one.
        with(&[GSTREAMER, REALTIME]).unwrap();
    }

    #[test]
    fn a_gstreamer_camera_is_rejected_in_lockstep() {
        let e = with(&[GSTREAMER]).unwrap_err();
        assert_eq!(e.key, "camera.backend");
        assert!(e.reason.contains("realtime"), "{e}");
    }

    #[test]
    fn a_pipeline_without_an_appsink_at_its_end_is_named() {
        for (pipeline, needle) in [
            ("videotestsrc ! autovideosink", "`autovideosink`"),
            ("appsink ! fakesink", "`fakesink`"),
            ("   ", "empty"),
        ] {
            let e = with(&[
                GSTREAMER,
                REALTIME,
                &format!("camera.gstreamer.pipeline='{pipeline}'"),
            ])
            .unwrap_err();
            assert_eq!(e.key, "camera.gstreamer.pipeline", "{pipeline}: {e}");
            assert!(e.reason.contains(needle), "{pipeline}: {e}");
        }
        // A `!` inside quotes (a caps string) does not end an element.
        let quoted = r#"videotestsrc ! capsfilter caps="video/x-raw ! x" ! appsink"#;
        let c = super::GstreamerCameraConfig {
            pipeline: quoted.into(),
        };
        assert_eq!(c.problem(), None);
        let long = super::GstreamerCameraConfig {
            pipeline: format!("{} ! appsink", "a".repeat(5000)),
        };
        assert!(long.problem().unwrap().contains("4096"));
    }

    #[test]
    fn backend_names_are_the_config_values() {
        for backend in ["synthetic", "device", "file", "gstreamer"] {
            let c: super::CameraBackend = toml::Value::String(backend.into()).try_into().unwrap();
            assert_eq!(c.name(), backend);
        }
    }

    #[test]
    fn another_backend_ignores_the_pipeline() {
        with(&["camera.gstreamer.pipeline=''"]).unwrap();
    }
}
