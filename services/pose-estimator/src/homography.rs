//! The paper's pose reconstruction: homography goal → current image of the planar LED square,
//! Euclidean decomposition, choice of the physical solution, planar pose
//! (docs/control.md §5.1–§5.4).
//!
//! With image 1 = goal and image 2 = current, the homography goal → current of the four
//! LEDs is G ~ K (R + t n*ᵀ / d*) K⁻¹ ([`decompose::homography_of_four`], what OpenCV's
//! `findHomography` gives for four points), and its Euclidean decomposition
//! ([`decompose::decompose`], the one of OpenCV's `decomposeHomographyMat`) gives
//! (R, t/d*, n*) candidates, R = R_1to2. Those with every LED in front of both cameras are
//! kept ([`decompose::visible`]), and of these the one whose normal is closest to the known
//! goal-frame normal n* is taken (§5.2). Near the goal the decomposition is a single
//! pure rotation with t = 0 and n = 0 that the visibility filter would reject: that case is
//! taken as "at the goal position, rotated by R" (§5.2 item 3).
//!
//! The solver works in normalized coordinates (K = I) of a goal camera rolled by
//! [`VIRTUAL_ROLL_RAD`] about its optical axis (see there for why); the roll is undone exactly.

use crate::camera_model::{CvCamera, VIRTUAL_ROLL_RAD, roll_matrix, rotate_normalized};
use crate::detect::LedDetection;
use crate::goal::GoalFeatures;
use crate::planar::robot_pose_of_camera;
use keepsight_geometry::{CameraPose, Landmark};
use keepsight_msgs::{Pose2, PoseInvalidReason};
use nalgebra::{Matrix3, Vector3};

/// Pose from the homography between the goal image and the current image.
#[derive(Debug)]
pub struct HomographySolver {
    /// Goal LEDs in normalized coordinates of the virtually rolled goal camera.
    goal_rolled: [[f64; 2]; 4],
    roll: Matrix3<f64>,
    d_star_m: f64,
    goal_camera: CameraPose,
    /// Unit plane normal in the rolled goal camera frame, pointing from camera to plane.
    n_star_rolled: Vector3<f64>,
}

/// Which branch of the decomposition produced a pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HomographyCase {
    /// Several candidates; the visible one closest to n* was taken.
    Decomposed,
    /// OpenCV's pure-rotation case (current position = goal position).
    PureRotation,
}

impl HomographySolver {
    /// A solver for goal features taken from `goal_image_pose` (the goal position, facing
    /// the landmark).
    pub fn new(
        goal: &GoalFeatures,
        camera: &CvCamera,
        landmark: &Landmark,
        goal_image_pose: &Pose2,
    ) -> opencv::Result<Self> {
        let roll = roll_matrix(VIRTUAL_ROLL_RAD);
        let goal_camera = CameraPose::of_robot(goal_image_pose);
        let n_star = goal_camera.r_cw.inverse() * (-landmark.normal_w());
        let g = rotate_normalized(&roll, &camera.normalize_px(&goal.leds_px)?);
        Ok(HomographySolver {
            goal_rolled: [g[0], g[1], g[2], g[3]],
            roll,
            d_star_m: goal.d_star_m,
            goal_camera,
            n_star_rolled: roll * n_star,
        })
    }

    /// The robot pose for the current detection.
    pub fn solve(
        &self,
        det: &LedDetection,
        camera: &CvCamera,
    ) -> Result<(Pose2, HomographyCase), PoseInvalidReason> {
        self.solve_cv(det, camera)
            .map_err(|_| PoseInvalidReason::HomographyFailed)?
            .ok_or(PoseInvalidReason::HomographyFailed)
    }

    fn solve_cv(
        &self,
        det: &LedDetection,
        camera: &CvCamera,
    ) -> opencv::Result<Option<(Pose2, HomographyCase)>> {
        // Normalized coordinates throughout, so K = I: G = H' = H R_zᵀ for the rolled goal
        // frame, i.e. R' = R R_zᵀ, t' = t, n' = R_z n.
        let current = camera.normalize_px(&det.leds_px)?;
        let current = [current[0], current[1], current[2], current[3]];
        let Some(g) = decompose::homography_of_four(&self.goal_rolled, &current) else {
            return Ok(None);
        };
        let motions = decompose::decompose(&g);
        if let [only] = motions.as_slice() {
            let r = only.r * self.roll;
            return Ok(Some((
                self.pose(&r, &Vector3::zeros()),
                HomographyCase::PureRotation,
            )));
        }
        let mut best: Option<(f64, usize)> = None;
        for i in decompose::visible(&motions, &self.goal_rolled, &current) {
            let score = motions[i].n.dot(&self.n_star_rolled);
            if score.is_finite() && best.is_none_or(|(s, _)| score > s) {
                best = Some((score, i));
            }
        }
        let Some((_, i)) = best else {
            return Ok(None);
        };
        let r = motions[i].r * self.roll;
        Ok(Some((
            self.pose(&r, &motions[i].t),
            HomographyCase::Decomposed,
        )))
    }

    fn pose(&self, r: &Matrix3<f64>, t_over_d: &Vector3<f64>) -> Pose2 {
        robot_pose_of_motion(&self.goal_camera, self.d_star_m, r, t_over_d)
    }
}

/// Robot pose from the goal camera's pose, d* and a decomposed motion R = R_1to2, t/d*
/// (docs/control.md §5.4): the current camera centre in the goal camera frame is
/// p = -Rᵀ (d* t̂), and R_cw = R_cw* Rᵀ.
pub fn robot_pose_of_motion(
    goal_camera: &CameraPose,
    d_star_m: f64,
    r: &Matrix3<f64>,
    t_over_d: &Vector3<f64>,
) -> Pose2 {
    let p_goal_cam = -(r.transpose() * (t_over_d * d_star_m));
    let r_cw_star = goal_camera.r_cw.matrix();
    let centre_w = goal_camera.centre_w.coords + r_cw_star * p_goal_cam;
    robot_pose_of_camera(&(r_cw_star * r.transpose()), &centre_w)
}

pub mod decompose;

#[cfg(test)]
mod tests;
