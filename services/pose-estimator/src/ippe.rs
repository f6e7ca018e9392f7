//! Pose from the known landmark geometry: `solvePnPGeneric` with `SOLVEPNP_IPPE_SQUARE`
//! (Collins & Bartoli 2014; docs/control.md §5.6). No goal image is needed.
//!
//! IPPE returns the two poses of the planar-ambiguity pair. Each is reduced to a planar robot
//! pose, and the one whose planar pose reprojects the detected LEDs best is kept: that uses
//! the prior that the camera is level at LED height, which the 6-DoF reprojection error that
//! IPPE sorts by does not.

use crate::camera_model::{CvCamera, mat3, vec3};
use crate::detect::LedDetection;
use crate::planar::{reprojection_rms_px, robot_pose_of_camera};
use keepsight_geometry::Landmark;
use keepsight_msgs::{Pose2, PoseInvalidReason};
use nalgebra::Matrix3;
use opencv::calib3d::{self, SolvePnPMethod};
use opencv::core::{Mat, Point2d, Point3d, Vector, no_array};

/// Pose by IPPE_SQUARE on the landmark's four LEDs.
#[derive(Debug)]
pub struct IppeSolver {
    landmark: Landmark,
    object_points: Vector<Point3d>,
    object_to_world: Matrix3<f64>,
}

/// Nudge applied to two corners when IPPE fails on exact points, pixels.
const NUDGE_PX: f64 = 1e-4;
/// A planar reprojection error above this triggers the nudged retry, pixels.
const RETRY_ABOVE_PX: f64 = 0.5;

impl IppeSolver {
    /// A solver for `landmark` (its LEDs in IPPE_SQUARE order, TL, TR, BR, BL).
    pub fn new(landmark: &Landmark) -> Self {
        IppeSolver {
            landmark: *landmark,
            object_points: landmark
                .led_points_object()
                .iter()
                .map(|p| Point3d::new(p[0], p[1], p[2]))
                .collect(),
            object_to_world: *landmark.object_to_world().matrix(),
        }
    }

    /// The robot pose for the current detection.
    pub fn solve(&self, det: &LedDetection, camera: &CvCamera) -> Result<Pose2, PoseInvalidReason> {
        self.solve_cv(det, camera)
            .map_err(|_| PoseInvalidReason::HomographyFailed)?
            .ok_or(PoseInvalidReason::HomographyFailed)
    }

    fn solve_cv(&self, det: &LedDetection, camera: &CvCamera) -> opencv::Result<Option<Pose2>> {
        let first = self.solve_points(&det.leds_px, camera)?;
        if first.is_some_and(|(err, _)| err <= RETRY_ABOVE_PX) {
            return Ok(first.map(|(_, p)| p));
        }
        // OpenCV's IPPE::computeRotations takes sqrt(1 - |column|²) without clamping. A level
        // camera at LED height sees the square's vertical axis square-on, so for noise-free
        // points that column has norm exactly 1 and rounding gives NaN or a wrong pair. Real
        // centroids are never exact; a 1e-4 px nudge reproduces that and moves the pose by
        // micrometres. The better of the two attempts is kept.
        let mut nudged = det.leds_px;
        nudged[0][1] += NUDGE_PX;
        nudged[2][1] -= NUDGE_PX;
        let second = self.solve_points(&nudged, camera)?;
        let best = match (first, second) {
            (Some(a), Some(b)) => Some(if b.0 < a.0 { b } else { a }),
            (a, b) => a.or(b),
        };
        Ok(best.map(|(_, p)| p))
    }

    fn solve_points(
        &self,
        leds_px: &[[f64; 2]; 4],
        camera: &CvCamera,
    ) -> opencv::Result<Option<(f64, Pose2)>> {
        let image: Vector<Point2d> = leds_px.iter().map(|p| Point2d::new(p[0], p[1])).collect();
        let (mut rvecs, mut tvecs) = (Vector::<Mat>::new(), Vector::<Mat>::new());
        let n = calib3d::solve_pnp_generic(
            &self.object_points,
            &image,
            &camera.k,
            &camera.dist,
            &mut rvecs,
            &mut tvecs,
            false,
            SolvePnPMethod::SOLVEPNP_IPPE_SQUARE,
            &no_array(),
            &no_array(),
            &mut no_array(),
        )?;
        let mut best: Option<(f64, Pose2)> = None;
        for i in 0..n as usize {
            let mut r = Mat::default();
            calib3d::rodrigues_def(&rvecs.get(i)?, &mut r)?;
            let r_co = mat3(&r)?;
            let t = vec3(&tvecs.get(i)?)?;
            if !(r_co.iter().all(|v| v.is_finite()) && t.iter().all(|v| v.is_finite())) {
                continue;
            }
            // X_cam = R_co X_obj + t: the camera centre is -R_coᵀ t in the object frame.
            let centre_w = self.object_to_world * (-(r_co.transpose() * t));
            let r_cw = self.object_to_world * r_co.transpose();
            let pose = robot_pose_of_camera(&r_cw, &centre_w);
            let err = reprojection_rms_px(&camera.intrinsics, &self.landmark, &pose, leds_px);
            if err.is_finite() && best.is_none_or(|(e, _)| err < e) {
                best = Some((err, pose));
            }
        }
        Ok(best)
    }
}
