//! Shared helpers: render a synthetic frame and estimate from it.

#![allow(dead_code)]

use keepsight_camera::{FrameRequest, RenderedFrame, SyntheticCamera};
use keepsight_config::Config;
use keepsight_msgs::{Pose2, PoseEstimate};
use keepsight_pose_estimator::PoseEstimator;

/// Renders `pose` as frame `seq` (captured at `seq` frame periods of 30 fps).
pub fn render(camera: &mut SyntheticCamera, pose: Pose2, seq: u64) -> (RenderedFrame, &[u8]) {
    let request = FrameRequest {
        seq,
        capture_time_ns: seq * 33_333_333,
        pose,
        ..Default::default()
    };
    camera.render_owned(&request)
}

/// Renders `pose` as frame `seq` and estimates from it.
pub fn render_and_estimate(
    camera: &mut SyntheticCamera,
    estimator: &mut PoseEstimator,
    pose: Pose2,
    seq: u64,
) -> (RenderedFrame, PoseEstimate) {
    let (frame, pixels) = render(camera, pose, seq);
    let estimate = estimator.estimate(pixels, &frame.header);
    (frame, estimate)
}

/// Camera and estimator for `config`.
pub fn pipeline(config: &Config) -> (SyntheticCamera, PoseEstimator) {
    (
        SyntheticCamera::new(config),
        PoseEstimator::new(config).expect("estimator for config"),
    )
}

/// The goal pose of the default scenario (facing the landmark from r* = 1.2 m).
pub fn goal() -> Pose2 {
    Config::default().scenario.goal.to_pose()
}

/// RMS distance between detected and true LED pixels.
pub fn centroid_rms_px(estimate: &PoseEstimate, frame: &RenderedFrame) -> f64 {
    let mut sq = 0.0;
    for (d, t) in estimate.leds_px.iter().zip(frame.leds_px) {
        let t = t.expect("LED visible");
        sq += (d[0] as f64 - t[0]).powi(2) + (d[1] as f64 - t[1]).powi(2);
    }
    (sq / 4.0).sqrt()
}
