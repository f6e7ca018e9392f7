//! The per-frame pipeline the service and the in-process sweep call: frame checks, LED
//! detection, pose (homography or IPPE_SQUARE), plausibility, optional EKF, image features.

use crate::camera_model::CvCamera;
use crate::detect::blobs::GrayImage;
use crate::detect::{LedDetection, LedDetector};
use crate::ekf::{PoseEkf, polar_measurement};
use crate::error::EstimatorError;
use crate::goal::GoalFeatures;
use crate::homography::HomographySolver;
use crate::ippe::IppeSolver;
use crate::planar::{bearing_of_column, landmark_centre_px, reprojection_rms_px};
use crate::rehearsal::RehearsalFrame;
use keepsight_config::{Config, PoseFilter, PoseMethod};
use keepsight_geometry::{Landmark, Polar};
use keepsight_msgs::{FrameHeader, PixelFormat, Pose2, PoseEstimate, PoseInvalidReason};
use nalgebra::Point3;

/// How the pose is computed from the four centroids.
#[derive(Debug)]
enum Solver {
    Homography(HomographySolver),
    Ippe(IppeSolver),
}

/// LED detection and pose estimation for one camera.
#[derive(Debug)]
pub struct PoseEstimator {
    camera: CvCamera,
    landmark: Landmark,
    goal: GoalFeatures,
    pub(crate) detector: LedDetector,
    solver: Solver,
    pub(crate) ekf: Option<PoseEkf>,
    max_reprojection_error_px: f64,
    pub(crate) last_detection: Option<LedDetection>,
    pub(crate) rehearsal: RehearsalFrame,
}

impl PoseEstimator {
    /// An estimator for `config`: camera intrinsics, landmark, `[estimator]` (method, filter,
    /// thresholds) and the goal features (`estimator.goal_features_file`, or the camera model
    /// at `scenario.goal` when unset).
    pub fn new(config: &Config) -> Result<Self, EstimatorError> {
        Self::with_goal_features(config, GoalFeatures::for_config(config)?)
    }

    /// An estimator for `config` with the given goal features.
    pub fn with_goal_features(config: &Config, goal: GoalFeatures) -> Result<Self, EstimatorError> {
        let intrinsics = config.camera.intrinsics();
        goal.check_matches(&intrinsics, config.landmark.side_m)?;
        let camera = CvCamera::new(intrinsics)?;
        let landmark = config.landmark();
        let solver = match config.estimator.method {
            PoseMethod::Homography => Solver::Homography(HomographySolver::new(
                &goal,
                &camera,
                &landmark,
                &landmark.goal_image_pose(&config.scenario.goal.to_pose()),
            )?),
            PoseMethod::IppeSquare => Solver::Ippe(IppeSolver::new(&landmark)),
        };
        let ekf = (config.estimator.filter == PoseFilter::Ekf).then(|| {
            PoseEkf::new(
                &config.estimator,
                &intrinsics,
                landmark.side_m,
                landmark.facing_rad,
            )
        });
        Ok(PoseEstimator {
            detector: LedDetector::new(&config.estimator, goal.horizon_v_px),
            camera,
            landmark,
            goal,
            solver,
            ekf,
            max_reprojection_error_px: config.estimator.max_reprojection_error_px,
            last_detection: None,
            rehearsal: RehearsalFrame::default(),
        })
    }

    /// Estimates the pose from one Gray8 frame. Fills every field of the estimate except
    /// `publish_time_ns`; `truth` is copied from the header; `reprojection_error_px` is that
    /// of the published (with the EKF: filtered) pose. When the LEDs were found but the
    /// pose was not, `leds_px`, `u_left_px` and `u_right_px` are still filled (image
    /// features) while `valid` is false.
    pub fn estimate(&mut self, pixels: &[u8], header: &FrameHeader) -> PoseEstimate {
        let mut out = PoseEstimate {
            frame_seq: header.seq,
            capture_time_ns: header.capture_time_ns,
            truth: header.truth,
            truth_valid: header.truth_valid,
            ..Default::default()
        };
        self.last_detection = None;
        let Some(image) = self.check_frame(pixels, header) else {
            out.reason = PoseInvalidReason::BadFrame;
            return out;
        };
        let det = match self.detector.detect(&image, &self.camera) {
            Ok(det) => det,
            Err(failure) => {
                out.reason = failure.reason;
                out.leds_found = failure.blobs_found;
                return out;
            }
        };
        self.last_detection = Some(det);
        out.leds_found = 4;
        out.leds_px = det.leds_px.map(|p| [p[0] as f32, p[1] as f32]);
        out.u_left_px = det
            .leds_px
            .iter()
            .map(|p| p[0])
            .fold(f64::INFINITY, f64::min);
        out.u_right_px = det
            .leds_px
            .iter()
            .map(|p| p[0])
            .fold(f64::NEG_INFINITY, f64::max);

        let pose = match self.solve(&det) {
            Ok(p) => p,
            Err(reason) => {
                out.reason = reason;
                return out;
            }
        };
        let reprojection =
            reprojection_rms_px(&self.camera.intrinsics, &self.landmark, &pose, &det.leds_px);
        let in_front = self
            .landmark
            .plane_distance_m(&Point3::new(pose.x_m, pose.y_m, 0.0))
            > 0.0;
        let finite = pose.x_m.is_finite() && pose.y_m.is_finite() && pose.psi_rad.is_finite();
        if !finite || !in_front || reprojection > self.max_reprojection_error_px {
            out.reason = PoseInvalidReason::ImplausiblePose;
            out.reprojection_error_px = reprojection;
            return out;
        }
        // The landmark centre's bearing straight from the pixels is far more precise than the
        // heading of the solved pose (docs/control.md §5.7), so phi is measured in the image.
        let phi = landmark_centre_px(&det.undistorted_px)
            .map(|c| bearing_of_column(&self.camera.intrinsics, c[0]))
            .unwrap_or_else(|| Polar::of(&pose).phi_rad);
        let (pose, reprojection) = match &mut self.ekf {
            Some(ekf) => {
                let filtered = ekf.update(&polar_measurement(&pose, phi), header.capture_time_ns);
                let k = &self.camera.intrinsics;
                (
                    filtered,
                    reprojection_rms_px(k, &self.landmark, &filtered, &det.leds_px),
                )
            }
            None => (pose, reprojection),
        };
        let polar = Polar::of(&pose);
        out.valid = true;
        out.reason = PoseInvalidReason::Valid;
        out.pose = pose;
        out.r_m = polar.r_m;
        out.theta_rad = polar.theta_rad;
        out.phi_rad = if self.ekf.is_some() {
            polar.phi_rad
        } else {
            phi
        };
        out.reprojection_error_px = reprojection;
        out
    }

    /// Feeds a velocity command (robot frame, from `time_ns` on) to the temporal filter; a
    /// no-op without `estimator.filter = "ekf"`.
    pub fn on_command(&mut self, v_mps: f64, omega_radps: f64, time_ns: u64) {
        if let Some(ekf) = &mut self.ekf {
            ekf.on_command(v_mps, omega_radps, time_ns);
        }
    }

    /// Forgets tracking and filter state (e.g. after the camera restarted).
    pub fn reset(&mut self) {
        self.detector.reset_tracking();
        self.rehearsal = RehearsalFrame::default();
        if let Some(ekf) = &mut self.ekf {
            ekf.reset();
        }
    }

    /// The goal features in use.
    pub fn goal_features(&self) -> &GoalFeatures {
        &self.goal
    }

    /// The LED detection of the last frame, if the four LEDs were found.
    pub fn last_detection(&self) -> Option<&LedDetection> {
        self.last_detection.as_ref()
    }

    pub(crate) fn check_frame<'a>(
        &self,
        pixels: &'a [u8],
        header: &FrameHeader,
    ) -> Option<GrayImage<'a>> {
        let k = &self.camera.intrinsics;
        if header.pixel_format != PixelFormat::Gray8
            || header.width_px != k.width_px
            || header.height_px != k.height_px
        {
            return None;
        }
        GrayImage::new(
            pixels,
            header.width_px,
            header.height_px,
            header.stride_bytes,
        )
    }

    fn solve(&self, det: &LedDetection) -> Result<Pose2, PoseInvalidReason> {
        match &self.solver {
            Solver::Homography(h) => h.solve(det, &self.camera).map(|(p, _)| p),
            Solver::Ippe(i) => i.solve(det, &self.camera),
        }
    }
}
