//! The goal (reference) image's LED features and d*, the distance of the goal camera from the
//! LED plane: computed through the camera model in simulation, or averaged over frames by
//! `keepsight teach` on a real robot standing at the goal facing the landmark, and saved to
//! the file `estimator.goal_features_file` names.

use crate::camera_model::CvCamera;
use crate::detect::blobs::GrayImage;
use crate::detect::{DetectionFailure, LedDetection, LedDetector};
use crate::error::EstimatorError;
use keepsight_config::Config;
use keepsight_geometry::{CameraIntrinsics, LED_COUNT, Landmark, LedProjection};
use keepsight_msgs::{FrameHeader, PixelFormat, Pose2, PoseInvalidReason};
use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Goal-image features, saved as JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalFeatures {
    /// LED pixels in the goal image as detected (distorted), TL, TR, BR, BL.
    pub leds_px: [[f64; 2]; LED_COUNT],
    /// Distance of the goal camera from the LED plane, metres (d* of H = R + t n*ᵀ/d*).
    pub d_star_m: f64,
    /// Row of the horizon (camera height) in undistorted pixels: the mean midpoint of the two
    /// vertical sides in the goal image.
    pub horizon_v_px: f64,
    /// Image width the features were taken at, pixels.
    pub width_px: u32,
    /// Image height the features were taken at, pixels.
    pub height_px: u32,
    /// Landmark side the features were taken with, metres.
    pub landmark_side_m: f64,
    /// Number of frames averaged (0 = computed from the camera model).
    pub frames_averaged: u32,
    /// RMS spread of the per-frame LED centroids about their mean, pixels.
    pub spread_px: f64,
}

impl GoalFeatures {
    /// Features of an ideal goal image: the LEDs projected through the camera model from the
    /// goal position facing the landmark; d* from the geometry.
    pub fn from_camera_model(
        intrinsics: &CameraIntrinsics,
        landmark: &Landmark,
        goal: &Pose2,
    ) -> Result<Self, EstimatorError> {
        let pose = landmark.goal_image_pose(goal);
        let proj = LedProjection::of(intrinsics, landmark, &pose);
        if !proj.all_in_image {
            return Err(EstimatorError::GoalNotVisible);
        }
        let leds_px = proj.pixels.map(|p| p.expect("all in image"));
        let und = CvCamera::new(*intrinsics)?.undistort_px(&leds_px)?;
        let und = [und[0], und[1], und[2], und[3]];
        Ok(GoalFeatures {
            leds_px,
            d_star_m: landmark.plane_distance_m(&Point3::new(goal.x_m, goal.y_m, 0.0)),
            horizon_v_px: horizon_of(&und),
            width_px: intrinsics.width_px,
            height_px: intrinsics.height_px,
            landmark_side_m: landmark.side_m,
            frames_averaged: 0,
            spread_px: 0.0,
        })
    }

    /// Features for `config`: loaded from `estimator.goal_features_file` if set, else from
    /// the camera model at `scenario.goal`. Checked against the configured camera.
    pub fn for_config(config: &Config) -> Result<Self, EstimatorError> {
        let intrinsics = config.camera.intrinsics();
        let features = match &config.estimator.goal_features_file {
            Some(path) => {
                let features = Self::load(path)?;
                features.check_matches(&intrinsics, config.landmark.side_m)?;
                features.check_consistent(&intrinsics).map_err(|reason| {
                    EstimatorError::GoalFeaturesInconsistent {
                        path: path.clone(),
                        reason,
                    }
                })?;
                features
            }
            None => Self::from_camera_model(
                &intrinsics,
                &config.landmark(),
                &config.scenario.goal.to_pose(),
            )?,
        };
        Ok(features)
    }

    /// Checks that the features can be the goal image of the landmark seen head-on through
    /// this camera (`keepsight teach` takes them so): finite numbers, d* > 0, four distinct
    /// LEDs inside the image in the order TL, TR, BR, BL, forming a square (after
    /// undistortion: equal sides and diagonals), whose size is the one the landmark has at
    /// d* (f_y L / d*, the landmark re-projected from the stated distance). Returns which
    /// rule is broken.
    pub fn check_consistent(&self, intrinsics: &CameraIntrinsics) -> Result<(), String> {
        /// Relative tolerance on side lengths and on the size at d* (teaching noise and lens
        /// residuals are far below it; a wrong file is far above).
        const TOLERANCE: f64 = 0.1;
        /// Relative tolerance on the square's sides, aspect and diagonals.
        const SQUARE_TOLERANCE: f64 = 0.05;
        let all = self.leds_px.iter().flatten().copied();
        if !all
            .chain([self.d_star_m, self.horizon_v_px, self.spread_px])
            .all(f64::is_finite)
        {
            return Err("a value is not a finite number".into());
        }
        if self.d_star_m <= 0.0 {
            return Err(format!("d_star_m must be > 0, got {}", self.d_star_m));
        }
        let (w, h) = (intrinsics.width_px as f64, intrinsics.height_px as f64);
        if let Some((i, p)) = self
            .leds_px
            .iter()
            .enumerate()
            .find(|(_, p)| !(0.0..w).contains(&p[0]) || !(0.0..h).contains(&p[1]))
        {
            return Err(format!(
                "LED {} at ({:.1}, {:.1}) px is outside the {}x{} image",
                LED_NAMES[i], p[0], p[1], intrinsics.width_px, intrinsics.height_px
            ));
        }
        let und = CvCamera::new(*intrinsics)
            .and_then(|c| c.undistort_px(&self.leds_px))
            .map_err(|e| format!("cannot undistort the LEDs: {e}"))?;
        let p = [und[0], und[1], und[2], und[3]];
        let dist = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
        for i in 0..LED_COUNT {
            for j in i + 1..LED_COUNT {
                if dist(p[i], p[j]) < 1.0 {
                    return Err(format!(
                        "LEDs {} and {} are at the same pixel",
                        LED_NAMES[i], LED_NAMES[j]
                    ));
                }
            }
        }
        let [tl, tr, br, bl] = p;
        if !(tl[0] < tr[0] && bl[0] < br[0] && tl[1] < bl[1] && tr[1] < br[1]) {
            return Err(
                "the LEDs are not in the order TL, TR, BR, BL (left before right, top above bottom)"
                    .into(),
            );
        }
        let sides = [dist(tl, tr), dist(tr, br), dist(br, bl), dist(bl, tl)];
        let mean_side = sides.iter().sum::<f64>() / 4.0;
        let diagonals = [dist(tl, br), dist(tr, bl)];
        let width = 0.5 * (sides[0] + sides[2]);
        let height = 0.5 * (sides[1] + sides[3]);
        let square = (width / height - 1.0).abs() <= SQUARE_TOLERANCE
            && sides
                .iter()
                .all(|s| (s / mean_side - 1.0).abs() <= SQUARE_TOLERANCE)
            && diagonals.iter().all(|d| {
                (d / (mean_side * std::f64::consts::SQRT_2) - 1.0).abs() <= SQUARE_TOLERANCE
            });
        if !square {
            return Err(format!(
                "the LEDs do not form a square seen head-on: sides {:.1}, {:.1}, {:.1}, {:.1} px, \
                 diagonals {:.1}, {:.1} px",
                sides[0], sides[1], sides[2], sides[3], diagonals[0], diagonals[1]
            ));
        }
        let expected_side_px = intrinsics.fy_px * self.landmark_side_m / self.d_star_m;
        if (mean_side / expected_side_px - 1.0).abs() > TOLERANCE {
            return Err(format!(
                "a {} m landmark at d_star_m = {} m would span {expected_side_px:.1} px, the LEDs \
                 span {mean_side:.1} px",
                self.landmark_side_m, self.d_star_m
            ));
        }
        Ok(())
    }

    /// Averages per-frame detections taken at the goal (the robot standing still, facing the
    /// landmark). d* = f_y L / h with h the mean height of the two vertical sides
    /// (docs/control.md §5.5).
    pub fn from_detections(
        detections: &[LedDetection],
        intrinsics: &CameraIntrinsics,
        side_m: f64,
    ) -> Result<Self, EstimatorError> {
        if detections.is_empty() {
            return Err(EstimatorError::NoGoalDetections { attempted: 0 });
        }
        let n = detections.len() as f64;
        let mean = |f: fn(&LedDetection) -> [[f64; 2]; LED_COUNT]| {
            let mut m = [[0.0; 2]; LED_COUNT];
            for d in detections {
                for (acc, p) in m.iter_mut().zip(f(d)) {
                    acc[0] += p[0] / n;
                    acc[1] += p[1] / n;
                }
            }
            m
        };
        let leds_px = mean(|d| d.leds_px);
        let und = mean(|d| d.undistorted_px);
        let spread_sq = detections
            .iter()
            .flat_map(|d| d.leds_px.iter().zip(&leds_px))
            .map(|(p, m)| (p[0] - m[0]).powi(2) + (p[1] - m[1]).powi(2))
            .sum::<f64>()
            / (n * LED_COUNT as f64);
        let side_px = 0.5 * ((und[3][1] - und[0][1]) + (und[2][1] - und[1][1]));
        Ok(GoalFeatures {
            leds_px,
            d_star_m: intrinsics.fy_px * side_m / side_px,
            horizon_v_px: horizon_of(&und),
            width_px: intrinsics.width_px,
            height_px: intrinsics.height_px,
            landmark_side_m: side_m,
            frames_averaged: detections.len() as u32,
            spread_px: spread_sq.sqrt(),
        })
    }

    /// Writes the features as pretty JSON.
    pub fn save(&self, path: &Path) -> Result<(), EstimatorError> {
        let text = serde_json::to_string_pretty(self).expect("features serialize");
        std::fs::write(path, text + "\n").map_err(|source| EstimatorError::GoalFeaturesIo {
            path: path.to_owned(),
            source,
        })
    }

    /// Reads features written by [`GoalFeatures::save`].
    pub fn load(path: &Path) -> Result<Self, EstimatorError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| EstimatorError::GoalFeaturesIo {
                path: path.to_owned(),
                source,
            })?;
        serde_json::from_str(&text).map_err(|e| EstimatorError::GoalFeaturesFormat {
            path: path.to_owned(),
            reason: e.to_string(),
        })
    }

    /// Errors unless the features were taken with this image size and landmark side.
    pub fn check_matches(
        &self,
        intrinsics: &CameraIntrinsics,
        side_m: f64,
    ) -> Result<(), EstimatorError> {
        if self.width_px != intrinsics.width_px
            || self.height_px != intrinsics.height_px
            || (self.landmark_side_m - side_m).abs() > 1e-9
        {
            return Err(EstimatorError::GoalFeaturesMismatch {
                features: format!(
                    "{}x{} px, side {} m",
                    self.width_px, self.height_px, self.landmark_side_m
                ),
                config: format!(
                    "{}x{} px, side {} m",
                    intrinsics.width_px, intrinsics.height_px, side_m
                ),
            });
        }
        Ok(())
    }
}

/// LED names in file order, for messages.
const LED_NAMES: [&str; LED_COUNT] = ["TL", "TR", "BR", "BL"];

fn horizon_of(und: &[[f64; 2]; LED_COUNT]) -> f64 {
    0.25 * (und[0][1] + und[1][1] + und[2][1] + und[3][1])
}

/// Collects goal detections frame by frame for `keepsight teach`.
#[derive(Debug)]
pub struct GoalTeacher {
    detector: LedDetector,
    camera: CvCamera,
    side_m: f64,
    detections: Vec<LedDetection>,
    failures: Vec<PoseInvalidReason>,
}

impl GoalTeacher {
    /// A teacher for the camera and landmark of `config`; the square test is centred on the
    /// ideal horizon row c_y.
    pub fn new(config: &Config) -> Result<Self, EstimatorError> {
        let intrinsics = config.camera.intrinsics();
        let camera = CvCamera::new(intrinsics)?;
        let horizon = camera.undistort_px(&[[intrinsics.cx_px, intrinsics.cy_px]])?[0][1];
        Ok(GoalTeacher {
            detector: LedDetector::new(&config.estimator, horizon),
            camera,
            side_m: config.landmark.side_m,
            detections: Vec::new(),
            failures: Vec::new(),
        })
    }

    /// Detects the LEDs in one frame and keeps the result.
    pub fn add_frame(
        &mut self,
        pixels: &[u8],
        header: &FrameHeader,
    ) -> Result<(), DetectionFailure> {
        let bad = DetectionFailure {
            reason: PoseInvalidReason::BadFrame,
            blobs_found: 0,
        };
        let k = &self.camera.intrinsics;
        let image = (header.pixel_format == PixelFormat::Gray8
            && header.width_px == k.width_px
            && header.height_px == k.height_px)
            .then(|| {
                GrayImage::new(
                    pixels,
                    header.width_px,
                    header.height_px,
                    header.stride_bytes,
                )
            })
            .flatten()
            .ok_or(bad)?;
        match self.detector.detect(&image, &self.camera) {
            Ok(d) => {
                self.detections.push(d);
                Ok(())
            }
            Err(e) => {
                self.failures.push(e.reason);
                Err(e)
            }
        }
    }

    /// Number of frames with four LEDs so far.
    pub fn frames_detected(&self) -> usize {
        self.detections.len()
    }

    /// The averaged features; fails if no frame showed the four LEDs.
    pub fn finish(self) -> Result<GoalFeatures, EstimatorError> {
        if self.detections.is_empty() {
            return Err(EstimatorError::NoGoalDetections {
                attempted: self.failures.len(),
            });
        }
        GoalFeatures::from_detections(&self.detections, &self.camera.intrinsics, self.side_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ideal() -> (GoalFeatures, CameraIntrinsics) {
        let config = Config::default();
        let k = config.camera.intrinsics();
        let f = GoalFeatures::from_camera_model(
            &k,
            &config.landmark(),
            &config.scenario.goal.to_pose(),
        )
        .unwrap();
        (f, k)
    }

    fn broken(change: impl FnOnce(&mut GoalFeatures)) -> String {
        let (mut f, k) = ideal();
        change(&mut f);
        f.check_consistent(&k).expect_err("nonsense accepted")
    }

    #[test]
    fn the_camera_models_goal_image_is_consistent() {
        let (f, k) = ideal();
        f.check_consistent(&k).unwrap();
    }

    #[test]
    fn nonsense_goal_features_are_rejected_with_the_rule() {
        let e = broken(|f| f.leds_px[1] = f.leds_px[0]);
        assert!(e.contains("same pixel"), "{e}");
        let e = broken(|f| f.leds_px.swap(0, 1));
        assert!(e.contains("order"), "{e}");
        let e = broken(|f| f.leds_px.swap(1, 3));
        assert!(e.contains("order"), "{e}");
        let e = broken(|f| f.d_star_m = -f.d_star_m);
        assert!(e.contains("d_star_m must be > 0"), "{e}");
        let e = broken(|f| f.d_star_m *= 2.0);
        assert!(e.contains("would span"), "{e}");
        let e = broken(|f| {
            f.leds_px[1][0] += 40.0;
            f.leds_px[2][0] += 40.0;
        });
        assert!(e.contains("square"), "{e}");
        let e = broken(|f| f.leds_px[2][1] += 30.0);
        assert!(e.contains("square"), "{e}");
        let e = broken(|f| f.leds_px[0] = [-5.0, 10.0]);
        assert!(e.contains("outside"), "{e}");
        let e = broken(|f| f.d_star_m = f64::NAN);
        assert!(e.contains("finite"), "{e}");
    }
}
