//! Warm-up before the first real frame: the whole per-frame pipeline run on synthetic views
//! of the goal image, so that the first camera frame does not pay for cold caches, lazy
//! OpenCV initialisation and first allocations. Measured in the service on the 2-vCPU bench
//! machine: the first frame's estimate took 2.9 ms without warm-up and 1.9 ms with it (it is
//! still a full-image search, 0.8 ms when hot, on cold caches after the idle start-up).

use crate::estimator::PoseEstimator;
use crate::goal::GoalFeatures;
use keepsight_msgs::{FrameHeader, PixelFormat};

/// Background level of the warm-up image, DN.
const BACKGROUND_DN: f64 = 8.0;
/// Peak of each LED spot above the background, DN.
const SPOT_PEAK_DN: f64 = 200.0;
/// Gaussian sigma of each LED spot, pixels.
const SPOT_SIGMA_PX: f64 = 1.6;

/// The warm-up views: the goal view scaled about the landmark's centre by `.0` and shifted
/// right by `.1` pixels. The goal view itself takes the near-goal single-solution branch of
/// the homography decomposition; the farther, off-centre view takes the general one.
const VIEWS: [(f64, f64); 2] = [(1.0, 0.0), (0.7, 40.0)];

/// A Gray8 image (stride = width) of a view of the landmark: the four LEDs as Gaussian spots
/// at the goal features' pixels scaled about their centre by `scale` and shifted right by
/// `shift_px`, on a flat background.
pub fn landmark_view_image(goal: &GoalFeatures, scale: f64, shift_px: f64) -> Vec<u8> {
    let (w, h) = (goal.width_px as usize, goal.height_px as usize);
    let mut pixels = vec![BACKGROUND_DN as u8; w * h];
    let reach = (4.0 * SPOT_SIGMA_PX).ceil() as i64;
    let centre = goal
        .leds_px
        .iter()
        .fold([0.0, 0.0], |c, p| [c[0] + 0.25 * p[0], c[1] + 0.25 * p[1]]);
    for p in goal.leds_px {
        let u = centre[0] + scale * (p[0] - centre[0]) + shift_px;
        let v = centre[1] + scale * (p[1] - centre[1]);
        let (cu, cv) = (u.round() as i64, v.round() as i64);
        for y in (cv - reach).max(0)..(cv + reach + 1).min(h as i64) {
            for x in (cu - reach).max(0)..(cu + reach + 1).min(w as i64) {
                let d2 = (x as f64 - u).powi(2) + (y as f64 - v).powi(2);
                let value =
                    BACKGROUND_DN + SPOT_PEAK_DN * (-d2 / (2.0 * SPOT_SIGMA_PX.powi(2))).exp();
                pixels[y as usize * w + x as usize] = value.min(255.0) as u8;
            }
        }
    }
    pixels
}

impl PoseEstimator {
    /// Estimates twice from each warm-up view (a full-image search, then a tracked frame)
    /// and forgets everything it learnt ([`PoseEstimator::reset`]), so the estimates of real
    /// frames afterwards are exactly those of a fresh estimator. Returns whether the warm-up
    /// frames gave a valid pose (false only with thresholds the synthetic spots do not
    /// pass; the warm-up then still exercised detection).
    pub fn warm_up(&mut self) -> bool {
        let goal = self.goal_features().clone();
        let mut header = FrameHeader {
            width_px: goal.width_px,
            height_px: goal.height_px,
            stride_bytes: goal.width_px,
            pixel_format: PixelFormat::Gray8,
            ..Default::default()
        };
        let mut valid = true;
        for (scale, shift_px) in VIEWS {
            let pixels = landmark_view_image(&goal, scale, shift_px);
            for _ in 0..2 {
                valid &= self.estimate(&pixels, &header).valid;
                header.seq += 1;
            }
            self.reset();
        }
        valid
    }
}
