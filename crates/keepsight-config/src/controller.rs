//! `[controller]`: the switched controller's law, sensing and gains.

use crate::validate::Validator;
use serde::{Deserialize, Serialize};

/// Which switched control law runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControlLaw {
    /// Paper Sec. IV: ideal T-curve switching on the state (r, theta, psi).
    Ideal,
    /// Paper Sec. V: five-mode image-feedback law.
    FiveMode,
}

/// Where the controller's measurements come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorKind {
    /// Camera frames through LED detection and homography (the real sensing chain).
    Vision,
    /// The simulated plant's true pose projected through the camera model (simulation only).
    GroundTruth,
}

/// `[controller]` section. Gains are per second; every velocity is also limited by the plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// `ideal` or `five-mode`.
    pub law: ControlLaw,
    /// `vision` or `ground-truth`.
    pub estimator: EstimatorKind,
    /// Largest commanded |v|, m/s (the T-curve speed v~).
    pub v_max_mps: f64,
    /// Largest commanded |omega|, rad/s.
    pub omega_max_radps: f64,
    /// Radial gain lambda of f_s3 / mode 5 (eq. (13) corrected, (26)/(27) corrected), 1/s.
    pub lambda_v_per_s: f64,
    /// Rotation gain lambda_omega of the edge laws (24)/(25) corrected, 1/s.
    pub lambda_omega_per_s: f64,
    /// Rotation gain of the final rotation to psi*, 1/s.
    pub lambda_psi_per_s: f64,
    /// epsilon_v: speed floor so the r switching surfaces are reached in finite time, m/s.
    pub epsilon_v_mps: f64,
    /// epsilon_omega: rate floor so the edge targets are reached in finite time, rad/s.
    pub epsilon_omega_radps: f64,
    /// Edge target placed this far inside the image border, degrees.
    pub edge_margin_deg: f64,
    /// r_max = r_max_factor * r* (r_min = r*).
    pub r_max_factor: f64,
    /// Goal reached when |r - r*| is below this, metres.
    pub goal_position_tolerance_m: f64,
    /// Goal reached when |psi - psi*| is below this, degrees.
    pub goal_heading_tolerance_deg: f64,
    /// Tolerance on |theta - theta*| for the switch to mode 5, degrees.
    pub theta_tolerance_deg: f64,
    /// A pose older than this makes the controller hold (zero velocity), milliseconds.
    pub pose_timeout_ms: f64,
    /// After this many consecutive invalid poses the controller starts searching.
    pub invalid_poses_before_search: u32,
    /// Rotation rate while searching for the landmark, rad/s.
    pub search_omega_radps: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            law: ControlLaw::FiveMode,
            estimator: EstimatorKind::Vision,
            v_max_mps: 0.3,
            omega_max_radps: 1.0,
            lambda_v_per_s: 0.8,
            lambda_omega_per_s: 3.0,
            lambda_psi_per_s: 2.0,
            epsilon_v_mps: 0.01,
            epsilon_omega_radps: 0.02,
            edge_margin_deg: 3.0,
            r_max_factor: 2.0,
            goal_position_tolerance_m: 0.005,
            goal_heading_tolerance_deg: 0.3,
            theta_tolerance_deg: 0.1,
            pose_timeout_ms: 150.0,
            invalid_poses_before_search: 5,
            search_omega_radps: 0.4,
        }
    }
}

impl ControllerConfig {
    pub(crate) fn validate(&self, v: &mut Validator) {
        v.positive("controller.v_max_mps", self.v_max_mps);
        v.positive("controller.omega_max_radps", self.omega_max_radps);
        v.positive("controller.lambda_v_per_s", self.lambda_v_per_s);
        v.positive("controller.lambda_omega_per_s", self.lambda_omega_per_s);
        v.positive("controller.lambda_psi_per_s", self.lambda_psi_per_s);
        v.positive("controller.epsilon_v_mps", self.epsilon_v_mps);
        v.positive("controller.epsilon_omega_radps", self.epsilon_omega_radps);
        v.in_range(
            "controller.edge_margin_deg",
            self.edge_margin_deg,
            0.0,
            45.0,
        );
        v.check(
            self.r_max_factor.is_finite() && self.r_max_factor > 1.05,
            "controller.r_max_factor",
            || {
                format!(
                    "must be > 1.05 (r_max > r_min = r*), got {}",
                    self.r_max_factor
                )
            },
        );
        v.positive(
            "controller.goal_position_tolerance_m",
            self.goal_position_tolerance_m,
        );
        v.positive(
            "controller.goal_heading_tolerance_deg",
            self.goal_heading_tolerance_deg,
        );
        v.positive("controller.theta_tolerance_deg", self.theta_tolerance_deg);
        v.positive("controller.pose_timeout_ms", self.pose_timeout_ms);
        v.positive("controller.search_omega_radps", self.search_omega_radps);
    }
}
