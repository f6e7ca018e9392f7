//! `[estimator]`: LED detection and pose estimation.

use crate::validate::Validator;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// How the planar pose is computed from the four LED centroids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PoseMethod {
    /// The paper's method: homography goal → current, Euclidean decomposition.
    Homography,
    /// `solvePnP` with `SOLVEPNP_IPPE_SQUARE` on the known landmark geometry.
    IppeSquare,
}

/// Optional temporal filtering of the pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PoseFilter {
    /// Each frame on its own.
    None,
    /// Extended Kalman filter driven by the commanded velocities.
    Ekf,
}

/// `[estimator]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// `homography` or `ippe-square`.
    pub method: PoseMethod,
    /// `none` or `ekf` (the EKF needs every velocity command: `PoseEstimator::on_command`).
    pub filter: PoseFilter,
    /// Goal-image features saved by `keepsight teach`; when absent (simulation) the goal
    /// features are computed from the camera model at the goal pose.
    pub goal_features_file: Option<PathBuf>,
    /// Pixels brighter than background + this are LED candidates, digital numbers.
    pub threshold_dn: f64,
    /// Smallest blob area accepted as an LED, pixels.
    pub min_blob_area_px: u32,
    /// Largest blob area accepted as an LED, pixels.
    pub max_blob_area_px: u32,
    /// Half size of the tracking region around each last LED position, pixels.
    pub roi_half_size_px: u32,
    /// Blobs closer than this to the image border make the frame invalid, pixels.
    pub border_margin_px: f64,
    /// The two LEDs of a vertical side must agree in flux within this ratio (or within the
    /// flux noise); a brighter one has probably merged with another light.
    pub max_led_pair_flux_ratio: f64,
    /// A pose whose planar reprojection of the LEDs is off by more than this (RMS) is
    /// reported as `implausible-pose`, pixels.
    pub max_reprojection_error_px: f64,
    /// EKF: centroid noise the measurement model assumes (scales the r, theta, phi
    /// variances), pixels.
    pub ekf_centroid_sigma_px: f64,
    /// EKF: how far the actual forward speed may differ from the command, m/s (1 sigma).
    pub ekf_speed_sigma_mps: f64,
    /// EKF: how far the actual turn rate may differ from the command, rad/s (1 sigma).
    pub ekf_turn_rate_sigma_radps: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            // Measured (`cargo run --release -p keepsight-pose-estimator --example accuracy`):
            // the homography beats IPPE_SQUARE on the radial line and near the goal, and the
            // EKF fed with the commands cuts the error 5x along driven trajectories.
            method: PoseMethod::Homography,
            filter: PoseFilter::Ekf,
            goal_features_file: None,
            threshold_dn: 40.0,
            min_blob_area_px: 2,
            max_blob_area_px: 2000,
            roi_half_size_px: 24,
            border_margin_px: 2.0,
            max_led_pair_flux_ratio: 1.2,
            max_reprojection_error_px: 2.0,
            ekf_centroid_sigma_px: 0.1,
            ekf_speed_sigma_mps: 0.02,
            ekf_turn_rate_sigma_radps: 0.05,
        }
    }
}

/// Largest blob area: a whole 8192 x 8192 image, pixels.
const MAX_AREA_PX: u64 = 8192 * 8192;

impl EstimatorConfig {
    pub(crate) fn validate(&self, v: &mut Validator) {
        v.in_range("estimator.threshold_dn", self.threshold_dn, 1.0, 254.0);
        v.count_in(
            "estimator.min_blob_area_px",
            self.min_blob_area_px.into(),
            1,
            MAX_AREA_PX,
        );
        v.count_in(
            "estimator.max_blob_area_px",
            self.max_blob_area_px.into(),
            1,
            MAX_AREA_PX,
        );
        v.check(
            self.max_blob_area_px > self.min_blob_area_px,
            "estimator.max_blob_area_px",
            || {
                format!(
                    "must be > estimator.min_blob_area_px ({}), got {}",
                    self.min_blob_area_px, self.max_blob_area_px
                )
            },
        );
        v.count_in(
            "estimator.roi_half_size_px",
            self.roi_half_size_px.into(),
            4,
            4_096,
        );
        v.non_negative_at_most(
            "estimator.border_margin_px",
            self.border_margin_px,
            1_000.0,
            "px",
        );
        v.check(
            self.max_led_pair_flux_ratio.is_finite() && self.max_led_pair_flux_ratio >= 1.0,
            "estimator.max_led_pair_flux_ratio",
            || {
                format!(
                    "must be a finite ratio >= 1, got {}",
                    self.max_led_pair_flux_ratio
                )
            },
        );
        v.positive(
            "estimator.max_reprojection_error_px",
            self.max_reprojection_error_px,
        );
        v.positive(
            "estimator.ekf_centroid_sigma_px",
            self.ekf_centroid_sigma_px,
        );
        v.positive("estimator.ekf_speed_sigma_mps", self.ekf_speed_sigma_mps);
        v.positive(
            "estimator.ekf_turn_rate_sigma_radps",
            self.ekf_turn_rate_sigma_radps,
        );
    }
}
