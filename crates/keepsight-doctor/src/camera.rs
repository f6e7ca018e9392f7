//! The camera (opens, size, measured rate), the landmark's LEDs in a live frame, and the
//! goal-features file.

use crate::{Check, Status};
use keepsight_camera::{CameraError, FrameInput, open_frame_source};
use keepsight_config::{CameraBackend, Config};
use keepsight_msgs::PlantState;
use keepsight_pose_estimator::camera_model::CvCamera;
use keepsight_pose_estimator::detect::blobs::GrayImage;
use keepsight_pose_estimator::{GoalFeatures, LedDetector};
use std::time::Instant;

/// Frames read from a live camera to measure its rate.
pub const RATE_FRAMES: u64 = 30;

/// A frame from the camera check, for the LED check.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Gray8 pixels, `width_px` per row.
    pub pixels: Vec<u8>,
    /// Where it came from, for messages.
    pub origin: String,
}

/// Opens the configured camera, reads frames (measuring the rate of a device) and pushes the
/// camera check; returns the last frame when there is one.
pub fn check_camera(config: &Config, checks: &mut Vec<Check>) -> Option<Frame> {
    let cam = &config.camera;
    let (w, h) = (cam.width_px, cam.height_px);
    let mut source = match open_frame_source(config) {
        Ok(s) => s,
        Err(e) => {
            checks.push(camera_open_failure(config, &e));
            return None;
        }
    };
    let start = PlantState {
        pose: config.scenario.start.to_pose(),
        ..PlantState::default()
    };
    let mut pixels = vec![0u8; w as usize * h as usize];
    let live = matches!(
        cam.backend,
        CameraBackend::Device | CameraBackend::Gstreamer
    );
    let frames = if live { RATE_FRAMES } else { 1 };
    let mut first_at = None;
    let mut read = 0u64;
    for seq in 0..frames {
        let input = FrameInput {
            seq,
            capture_time_ns: seq,
            state: Some(&start),
        };
        match source.next_frame(input, &mut pixels, w) {
            Ok(Some(_)) => {
                read += 1;
                first_at.get_or_insert_with(Instant::now);
            }
            Ok(None) => break,
            Err(e) => {
                checks.push(Check::new(
                    "camera",
                    Status::Fail,
                    format!("opened, but reading frame {seq} failed: {e}"),
                    "check the cable and that no other program holds the camera",
                ));
                return None;
            }
        }
    }
    let elapsed_s = first_at.map_or(0.0, |t| t.elapsed().as_secs_f64());
    let origin = match cam.backend {
        CameraBackend::Synthetic => "the synthetic camera at scenario.start".to_owned(),
        CameraBackend::Device => format!("{}", cam.device.path.display()),
        CameraBackend::File => format!("{}", cam.file.path.display()),
        CameraBackend::Gstreamer => "camera.gstreamer.pipeline".to_owned(),
    };
    if read == 0 {
        checks.push(Check::new(
            "camera",
            Status::Fail,
            format!("{origin} delivered no frame"),
            "check camera.file.path holds frames",
        ));
        return None;
    }
    checks.push(match cam.backend {
        CameraBackend::Device | CameraBackend::Gstreamer => {
            rate_check(&origin, w, h, cam.fps, read, elapsed_s)
        }
        CameraBackend::Synthetic => Check::ok(
            "camera",
            format!(
                "synthetic camera (no device needed): renders {w}x{h} at {} fps",
                cam.fps
            ),
        ),
        CameraBackend::File => Check::ok(
            "camera",
            format!("file {origin}: frames of {w}x{h} px are readable"),
        ),
    });
    Some(Frame { pixels, origin })
}

/// The verdict on a device's measured rate: `read` frames, the last `read - 1` of them in
/// `elapsed_s` seconds.
pub fn rate_check(origin: &str, w: u32, h: u32, fps: f64, read: u64, elapsed_s: f64) -> Check {
    let measured = if elapsed_s > 0.0 && read > 1 {
        (read - 1) as f64 / elapsed_s
    } else {
        0.0
    };
    let detail = format!(
        "{origin} delivers {w}x{h} px at {measured:.1} fps measured over {read} frames (camera.fps = {fps})"
    );
    if measured >= 0.9 * fps {
        Check::ok("camera", detail)
    } else {
        Check::new(
            "camera",
            if measured >= 0.5 * fps {
                Status::Warn
            } else {
                Status::Fail
            },
            detail,
            "shorten camera.device.exposure (auto exposure lowers the rate in dim light), lower camera.fps, or use a USB port of its own",
        )
    }
}

fn camera_open_failure(config: &Config, e: &CameraError) -> Check {
    match e {
        CameraError::DeviceNotFound { .. } => Check::new(
            "camera",
            Status::Fail,
            format!("no camera on this machine: {e}"),
            format!(
                "connect the camera and set camera.device.path (now \"{}\") to its /dev/videoN \
                 (`v4l2-ctl --list-devices` lists them)",
                config.camera.device.path.display()
            ),
        ),
        _ => Check::new(
            "camera",
            Status::Fail,
            format!("cannot open: {e}"),
            "check that no other program uses the camera and that it supports the configured size and rate",
        ),
    }
}

/// Finds the landmark's four LEDs in `frame` and says how bright they are.
pub fn check_leds(config: &Config, frame: Option<&Frame>) -> Check {
    let Some(frame) = frame else {
        return Check::new(
            "leds",
            Status::Fail,
            "not checked: no live frame (see the camera check)",
            "fix the camera first, then point it at the landmark",
        );
    };
    let camera = match CvCamera::new(config.camera.intrinsics()) {
        Ok(c) => c,
        Err(e) => return Check::new("leds", Status::Fail, format!("OpenCV: {e}"), ""),
    };
    let horizon = GoalFeatures::for_config(config)
        .map_or(config.camera.intrinsics().cy_px, |g| g.horizon_v_px);
    let mut detector = LedDetector::new(&config.estimator, horizon);
    let image = GrayImage {
        data: &frame.pixels,
        width: config.camera.width_px,
        height: config.camera.height_px,
        stride: config.camera.width_px,
    };
    match detector.detect(&image, &camera) {
        Ok(det) => {
            let flux: Vec<String> = det
                .spots
                .iter()
                .map(|s| format!("{:.0}", s.flux_dn))
                .collect();
            let noise = det.spots.iter().map(|s| s.noise_dn).fold(0.0, f64::max);
            let saturated = det.spots.iter().filter(|s| s.saturated).count();
            let detail = format!(
                "4 LEDs in {} at {:?} px, flux {} DN (TL, TR, BR, BL) over noise {noise:.1} DN",
                frame.origin,
                det.leds_px.map(|p| [p[0].round(), p[1].round()]),
                flux.join("/")
            );
            if saturated > 0 {
                Check::new(
                    "leds",
                    Status::Warn,
                    format!("{detail}; {saturated} saturated"),
                    "shorten camera.device.exposure so the LED centres stay below 255",
                )
            } else {
                Check::ok("leds", detail)
            }
        }
        Err(f) => Check::new(
            "leds",
            Status::Fail,
            format!(
                "the four LEDs are not found in {}: {} ({} blobs)",
                frame.origin,
                f.reason.name(),
                f.blobs_found
            ),
            "point the camera at the landmark, switch its LEDs on, and shorten the exposure if the background is bright",
        ),
    }
}

/// The goal-features file `estimator.goal_features_file`: present and made for this camera
/// and landmark.
pub fn check_goal_features(config: &Config) -> Check {
    let Some(path) = &config.estimator.goal_features_file else {
        return Check::ok(
            "goal-features",
            "estimator.goal_features_file unset: the goal image is computed from the camera model",
        );
    };
    if !path.exists() {
        return Check::new(
            "goal-features",
            Status::Fail,
            format!("{} does not exist", path.display()),
            "stand the robot at the goal facing the landmark and run `keepsight teach CONFIG`",
        );
    }
    match GoalFeatures::for_config(config) {
        Ok(g) => Check::ok(
            "goal-features",
            format!(
                "{}: d* = {:.3} m, consistent with the camera and landmark",
                path.display(),
                g.d_star_m
            ),
        ),
        Err(e) => Check::new(
            "goal-features",
            Status::Fail,
            format!("{}: {e}", path.display()),
            "teach it again with this camera and landmark: `keepsight teach CONFIG --force`",
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_synthetic_camera_shows_the_leds() {
        let config = Config::default();
        let mut checks = Vec::new();
        let frame = check_camera(&config, &mut checks);
        assert_eq!(checks[0].status, Status::Ok, "{:?}", checks[0]);
        let leds = check_leds(&config, frame.as_ref());
        assert_eq!(leds.status, Status::Ok, "{leds:?}");
        assert!(leds.detail.starts_with("4 LEDs"), "{}", leds.detail);
    }

    #[test]
    fn a_missing_device_says_no_camera_and_skips_the_leds() {
        let mut config = Config::default();
        config.camera.backend = CameraBackend::Device;
        config.camera.device.path = "/dev/video-keepsight-none".into();
        let mut checks = Vec::new();
        let frame = check_camera(&config, &mut checks);
        assert!(frame.is_none());
        assert_eq!(checks[0].status, Status::Fail);
        assert!(
            checks[0].detail.starts_with("no camera on this machine"),
            "{}",
            checks[0].detail
        );
        assert!(checks[0].fix.contains("/dev/video-keepsight-none"));
        let leds = check_leds(&config, None);
        assert_eq!(leds.status, Status::Fail);
        assert!(leds.detail.contains("no live frame"));
    }

    #[test]
    fn the_measured_rate_is_judged_against_the_config() {
        assert_eq!(
            rate_check("cam", 640, 480, 30.0, 30, 29.0 / 30.0).status,
            Status::Ok
        );
        assert_eq!(
            rate_check("cam", 640, 480, 30.0, 30, 29.0 / 20.0).status,
            Status::Warn
        );
        let slow = rate_check("cam", 640, 480, 30.0, 30, 29.0 / 5.0);
        assert_eq!(slow.status, Status::Fail);
        assert!(
            slow.detail.contains("5.0 fps measured over 30 frames"),
            "{}",
            slow.detail
        );
    }

    #[test]
    fn a_missing_goal_features_file_names_teach() {
        let mut config = Config::default();
        config.estimator.goal_features_file = Some("/nonexistent/goal.json".into());
        let c = check_goal_features(&config);
        assert_eq!(c.status, Status::Fail);
        assert!(c.fix.contains("keepsight teach"));
        assert_eq!(check_goal_features(&Config::default()).status, Status::Ok);
    }
}
