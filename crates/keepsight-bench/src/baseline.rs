//! The `opencv-baseline` compute case: the pose pipeline a user would write with OpenCV,
//! run on the same frames as keepsight's estimator, for speed and accuracy next to it.
//!
//! Per frame: `threshold` the whole frame at the background level + `estimator.threshold_dn`,
//! `connectedComponentsWithStats` (8-connected), the centroids of the components whose area
//! passes `estimator.min_blob_area_px..=max_blob_area_px` (exactly four, else no pose),
//! ordered TL, TR, BR, BL (top two by v, each pair by u), `findHomography` from the goal
//! image's LEDs to these in pixels, `decomposeHomographyMat` with K, the candidate whose
//! plane normal is closest to the known one (the landmark faces the goal camera), and the
//! robot pose from (R, t · d*). No tracking, no sub-pixel refinement, no filter.

use keepsight_config::Config;
use keepsight_geometry::CameraPose;
use keepsight_msgs::Pose2;
use keepsight_pose_estimator::GoalFeatures;
use keepsight_pose_estimator::camera_model::{CvCamera, mat3, vec3};
use keepsight_pose_estimator::homography::robot_pose_of_motion;
use nalgebra::Vector3;
use opencv::calib3d;
use opencv::core::{CV_32S, Mat, Point2d, Vector, no_array};
use opencv::imgproc;
use opencv::prelude::*;

/// The plain OpenCV pipeline, set up once per run.
#[derive(Debug)]
pub struct OpenCvBaseline {
    k: Mat,
    width_px: i32,
    height_px: i32,
    threshold_dn: f64,
    area_px: std::ops::RangeInclusive<i32>,
    goal_px: Vector<Point2d>,
    d_star_m: f64,
    goal_camera: CameraPose,
    /// Landmark normal in the goal camera frame, pointing from the camera to the plane.
    n_star: Vector3<f64>,
}

impl OpenCvBaseline {
    /// The pipeline for `config`'s camera, landmark, goal and thresholds.
    pub fn new(config: &Config) -> Result<Self, keepsight_pose_estimator::EstimatorError> {
        let intrinsics = config.camera.intrinsics();
        let goal = GoalFeatures::for_config(config)?;
        let landmark = config.landmark();
        let goal_camera =
            CameraPose::of_robot(&landmark.goal_image_pose(&config.scenario.goal.to_pose()));
        let n_star = goal_camera.r_cw.inverse() * (-landmark.normal_w());
        let e = &config.estimator;
        Ok(OpenCvBaseline {
            k: CvCamera::new(intrinsics)?.k,
            width_px: intrinsics.width_px as i32,
            height_px: intrinsics.height_px as i32,
            threshold_dn: config.camera.synthetic.background_dn + e.threshold_dn,
            area_px: e.min_blob_area_px as i32..=e.max_blob_area_px as i32,
            goal_px: goal
                .leds_px
                .iter()
                .map(|p| Point2d::new(p[0], p[1]))
                .collect(),
            d_star_m: goal.d_star_m,
            goal_camera,
            n_star,
        })
    }

    /// The robot pose from one Gray8 frame (rows `stride_bytes` apart), or `None` when the
    /// pipeline finds no pose (not exactly four blobs, no homography, no candidate).
    pub fn estimate(&self, pixels: &[u8], stride_bytes: usize) -> opencv::Result<Option<Pose2>> {
        // SAFETY: the caller's frame holds `height_px` rows of `width_px` bytes
        // `stride_bytes` apart (checked); the Mat only reads it, within this call.
        assert!(
            pixels.len() >= stride_bytes * (self.height_px as usize - 1) + self.width_px as usize
        );
        let frame = unsafe {
            Mat::new_rows_cols_with_data_unsafe(
                self.height_px,
                self.width_px,
                opencv::core::CV_8UC1,
                pixels.as_ptr().cast_mut().cast(),
                stride_bytes,
            )
        }?;
        let mut binary = Mat::default();
        imgproc::threshold(
            &frame,
            &mut binary,
            self.threshold_dn,
            255.0,
            imgproc::THRESH_BINARY,
        )?;
        let (mut labels, mut stats, mut centroids) =
            (Mat::default(), Mat::default(), Mat::default());
        let n = imgproc::connected_components_with_stats(
            &binary,
            &mut labels,
            &mut stats,
            &mut centroids,
            8,
            CV_32S,
        )?;
        let mut leds = Vec::new();
        for label in 1..n {
            if self
                .area_px
                .contains(stats.at_2d::<i32>(label, imgproc::CC_STAT_AREA)?)
            {
                let (u, v) = (
                    *centroids.at_2d::<f64>(label, 0)?,
                    *centroids.at_2d::<f64>(label, 1)?,
                );
                leds.push(Point2d::new(u, v));
            }
        }
        if leds.len() != 4 {
            return Ok(None);
        }
        leds.sort_by(|a, b| a.y.total_cmp(&b.y));
        let (top, bottom) = leds.split_at_mut(2);
        top.sort_by(|a, b| a.x.total_cmp(&b.x));
        bottom.sort_by(|a, b| a.x.total_cmp(&b.x));
        let current: Vector<Point2d> = [top[0], top[1], bottom[1], bottom[0]].into_iter().collect();
        let h = calib3d::find_homography(&self.goal_px, &current, &mut no_array(), 0, 3.0)?;
        if h.empty() {
            return Ok(None);
        }
        let (mut rs, mut ts, mut ns) = (
            Vector::<Mat>::new(),
            Vector::<Mat>::new(),
            Vector::<Mat>::new(),
        );
        let count = calib3d::decompose_homography_mat(&h, &self.k, &mut rs, &mut ts, &mut ns)?;
        let mut best: Option<(f64, usize)> = None;
        for i in 0..count as usize {
            let score = vec3(&ns.get(i)?)?.dot(&self.n_star);
            if score.is_finite() && best.is_none_or(|(s, _)| score > s) {
                best = Some((score, i));
            }
        }
        let Some((_, i)) = best.or((count == 1).then_some((0.0, 0))) else {
            return Ok(None);
        };
        let r = mat3(&rs.get(i)?)?;
        let t = vec3(&ts.get(i)?)?;
        Ok(Some(robot_pose_of_motion(
            &self.goal_camera,
            self.d_star_m,
            &r,
            &t,
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use keepsight_camera::{FrameRequest, SyntheticCamera};
    use keepsight_pose_estimator::eval::PoseError;

    #[test]
    fn the_baseline_finds_the_pose_of_a_rendered_frame() {
        let config =
            keepsight_config::parse("paper.toml", crate::pipeline::PAPER_CONFIG, &[]).unwrap();
        let baseline = OpenCvBaseline::new(&config).unwrap();
        let mut camera = SyntheticCamera::new(&config);
        let truth = Pose2 {
            x_m: -1.6,
            y_m: -0.5,
            psi_rad: 0.25,
        };
        let (frame, pixels) = camera.render_owned(&FrameRequest {
            pose: truth,
            ..Default::default()
        });
        let pose = baseline
            .estimate(pixels, frame.header.stride_bytes as usize)
            .unwrap()
            .expect("four LEDs in view");
        let e = PoseError::of(&pose, &truth);
        assert!(
            e.position_m < 0.1 && e.heading_rad < 0.05,
            "{e:?} at {pose:?}"
        );
        // A dark frame has no LEDs: no pose.
        let dark = vec![0u8; pixels.len()];
        assert_eq!(baseline.estimate(&dark, 640).unwrap(), None);
    }
}
