//! `[controller]`: the switched controller's law, sensing, gains and tolerances.
//!
//! The laws are the paper's (Gans & Hutchinson, Sec. IV and V) with the sign corrections of
//! `docs/control.md` §2; each key names the equation it tunes.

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
    /// The shortest path that keeps the whole landmark in view, tracked from the image
    /// (docs/control.md §8-§9).
    ShortestPath,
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
    /// `ideal`, `five-mode` or `shortest-path`.
    pub law: ControlLaw,
    /// `vision` or `ground-truth`.
    pub estimator: EstimatorKind,
    /// Largest commanded |v|, m/s; the ideal law's constant T-curve speed v~ (eq. (10), (11)).
    pub v_max_mps: f64,
    /// Largest commanded |omega|, rad/s.
    pub omega_max_radps: f64,
    /// Radial gain lambda_v: f_s3 (eq. (13) corrected to r' = -lambda (r - r*)) and the
    /// five-mode drive laws (26)/(27) corrected to v-commands, 1/s.
    pub lambda_v_per_s: f64,
    /// Rotation gain lambda_omega of the edge laws (24)/(25) (corrected) and of the phi
    /// regulation of the ideal law, per second, on bearing errors in radians.
    pub lambda_omega_per_s: f64,
    /// Rotation gain of the final rotation f3 (eq. (9)) to psi*, 1/s.
    pub lambda_psi_per_s: f64,
    /// epsilon_v: speed floor so the r and theta switching surfaces are reached in finite
    /// time (Sec. V), m/s.
    pub epsilon_v_mps: f64,
    /// epsilon_omega: rate floor so the edge and heading targets are reached in finite time
    /// (Sec. V), rad/s.
    pub epsilon_omega_radps: f64,
    /// The edge target (the paper's alpha, Fig. 4) sits this far inside the image border,
    /// degrees (docs/control.md §4.6 recommends at least 1-2 degrees).
    pub edge_margin_deg: f64,
    /// A rotation mode (1 or 3) ends when the landmark's extreme LED is this close to its edge
    /// target, degrees.
    pub edge_tolerance_deg: f64,
    /// r_max = r_max_factor * r* (r_min = r*).
    pub r_max_factor: f64,
    /// Goal reached when |r - r*| is below this, metres.
    pub goal_position_tolerance_m: f64,
    /// Goal reached when |psi - psi*| is below this, degrees.
    pub goal_heading_tolerance_deg: f64,
    /// Switching surface S3 counts as reached when |theta - theta*| is below this (or when
    /// theta has crossed theta*), degrees.
    pub theta_tolerance_deg: f64,
    /// Mode 5 first rotates in place until the landmark's bearing is within this of its
    /// target, then drives, degrees.
    pub radial_align_tolerance_deg: f64,
    /// Look-ahead distance of mode 5's theta-disturbance rejection (the paper's suggested
    /// improvement, end of Sec. V): the robot steers back to the radial line theta = theta*
    /// over about this distance, metres.
    pub radial_lookahead_m: f64,
    /// In mode 5, a theta error above this restarts the S-curve (modes 1/3); below it the
    /// radial law rejects the disturbance itself, so there is no chattering, degrees.
    pub radial_reacquire_theta_deg: f64,
    /// A pose older than this makes the controller hold (zero velocity), milliseconds.
    pub pose_timeout_ms: f64,
    /// After this many consecutive invalid poses the controller starts searching.
    pub invalid_poses_before_search: u32,
    /// Rotation rate while searching for the landmark, rad/s.
    pub search_omega_radps: f64,
    /// The search gives up (holds, fault `pose-invalid`) after rotating this many full turns.
    pub search_max_turns: f64,
    /// `[controller.shortest_path]`: the shortest-path law's own keys (read by that law,
    /// by `keepsight plan` and for `summary.json`'s `planned_length_m`).
    pub shortest_path: ShortestPathConfig,
}

/// `[controller.shortest_path]`: the planner and tracker of `law = "shortest-path"`
/// (docs/control.md §8-§9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShortestPathConfig {
    /// Every LED is kept at least this far inside the image border: the planner's cone is
    /// D_eff = hfov/2 - atan(L / (2 r_min)) - margin, degrees.
    pub edge_margin_deg: f64,
    /// The goal position counts as reached when the averaged measured distance to it is
    /// below this, metres.
    pub goal_position_tolerance_m: f64,
    /// Largest zigzag ratio q of a boundary arc (path length of a zigzag over the arc's):
    /// closer to 1 is shorter, with more reversals.
    pub zigzag_q: f64,
}

impl Default for ShortestPathConfig {
    fn default() -> Self {
        ShortestPathConfig {
            edge_margin_deg: 1.0,
            goal_position_tolerance_m: 0.001,
            zigzag_q: 1.15,
        }
    }
}

impl ShortestPathConfig {
    fn validate(&self, v: &mut Validator) {
        v.in_range(
            "controller.shortest_path.edge_margin_deg",
            self.edge_margin_deg,
            0.0,
            20.0,
        );
        v.positive_at_most(
            "controller.shortest_path.goal_position_tolerance_m",
            self.goal_position_tolerance_m,
            0.1,
            "m",
        );
        v.check(
            self.zigzag_q.is_finite() && self.zigzag_q > 1.0 && self.zigzag_q <= 2.0,
            "controller.shortest_path.zigzag_q",
            || format!("must be within (1, 2], got {}", self.zigzag_q),
        );
    }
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
            edge_tolerance_deg: 0.25,
            r_max_factor: 2.0,
            goal_position_tolerance_m: 0.002,
            goal_heading_tolerance_deg: 0.3,
            theta_tolerance_deg: 0.1,
            radial_align_tolerance_deg: 1.0,
            radial_lookahead_m: 0.5,
            radial_reacquire_theta_deg: 3.0,
            pose_timeout_ms: 150.0,
            invalid_poses_before_search: 5,
            search_omega_radps: 0.4,
            search_max_turns: 1.5,
            shortest_path: ShortestPathConfig::default(),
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
        v.check(
            self.epsilon_v_mps < self.v_max_mps,
            "controller.epsilon_v_mps",
            || {
                format!(
                    "must be < controller.v_max_mps ({}), got {}",
                    self.v_max_mps, self.epsilon_v_mps
                )
            },
        );
        v.check(
            self.epsilon_omega_radps < self.omega_max_radps,
            "controller.epsilon_omega_radps",
            || {
                format!(
                    "must be < controller.omega_max_radps ({}), got {}",
                    self.omega_max_radps, self.epsilon_omega_radps
                )
            },
        );
        v.in_range(
            "controller.edge_margin_deg",
            self.edge_margin_deg,
            0.0,
            45.0,
        );
        v.check(
            self.edge_tolerance_deg.is_finite()
                && self.edge_tolerance_deg > 0.0
                && self.edge_tolerance_deg <= 5.0,
            "controller.edge_tolerance_deg",
            || {
                format!(
                    "must be within (0, 5] degrees, got {}",
                    self.edge_tolerance_deg
                )
            },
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
        v.check(
            self.goal_heading_tolerance_deg.is_finite()
                && self.goal_heading_tolerance_deg > 0.0
                && self.goal_heading_tolerance_deg < 180.0,
            "controller.goal_heading_tolerance_deg",
            || {
                format!(
                    "must be within (0, 180) degrees, got {}",
                    self.goal_heading_tolerance_deg
                )
            },
        );
        v.positive("controller.theta_tolerance_deg", self.theta_tolerance_deg);
        v.positive(
            "controller.radial_align_tolerance_deg",
            self.radial_align_tolerance_deg,
        );
        v.positive("controller.radial_lookahead_m", self.radial_lookahead_m);
        v.check(
            self.radial_reacquire_theta_deg.is_finite()
                && self.radial_reacquire_theta_deg > self.theta_tolerance_deg,
            "controller.radial_reacquire_theta_deg",
            || {
                format!(
                    "must be > controller.theta_tolerance_deg ({}) so mode 5 does not chatter, got {}",
                    self.theta_tolerance_deg, self.radial_reacquire_theta_deg
                )
            },
        );
        v.positive_at_most(
            "controller.pose_timeout_ms",
            self.pose_timeout_ms,
            60_000.0,
            "ms",
        );
        v.count_in(
            "controller.invalid_poses_before_search",
            self.invalid_poses_before_search.into(),
            1,
            1_000_000,
        );
        v.positive("controller.search_omega_radps", self.search_omega_radps);
        v.check(
            self.search_omega_radps <= self.omega_max_radps,
            "controller.search_omega_radps",
            || {
                format!(
                    "must be <= controller.omega_max_radps ({}), got {}",
                    self.omega_max_radps, self.search_omega_radps
                )
            },
        );
        v.positive_at_most(
            "controller.search_max_turns",
            self.search_max_turns,
            1_000.0,
            "turns",
        );
        self.shortest_path.validate(v);
    }
}

#[cfg(test)]
mod tests {
    use crate::{ConfigError, parse};

    fn err(overrides: &[&str]) -> ConfigError {
        let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        parse("t.toml", "", &ov).expect_err("config should be rejected")
    }

    #[test]
    fn shortest_path_keys_are_checked_by_name() {
        let e = err(&["controller.shortest_path.zigzag_q=1.0"]);
        assert_eq!(e.key, "controller.shortest_path.zigzag_q");
        let e = err(&["controller.shortest_path.edge_margin_deg=-1.0"]);
        assert_eq!(e.key, "controller.shortest_path.edge_margin_deg");
    }

    #[test]
    fn defaults_are_valid() {
        parse("t.toml", "", &[]).unwrap();
    }

    #[test]
    fn epsilon_above_the_speed_limit_is_rejected() {
        let e = err(&["controller.epsilon_v_mps=0.5"]);
        assert_eq!(e.key, "controller.epsilon_v_mps");
        assert!(e.reason.contains("v_max_mps"), "{e}");
        let e = err(&["controller.epsilon_omega_radps=2.0"]);
        assert_eq!(e.key, "controller.epsilon_omega_radps");
    }

    #[test]
    fn reacquire_threshold_must_exceed_theta_tolerance() {
        let e = err(&["controller.radial_reacquire_theta_deg=0.05"]);
        assert_eq!(e.key, "controller.radial_reacquire_theta_deg");
        assert!(e.reason.contains("chatter"), "{e}");
    }

    #[test]
    fn search_rules_are_checked() {
        let e = err(&["controller.invalid_poses_before_search=0"]);
        assert_eq!(e.key, "controller.invalid_poses_before_search");
        let e = err(&["controller.search_omega_radps=1.5"]);
        assert_eq!(e.key, "controller.search_omega_radps");
    }

    #[test]
    fn tolerances_must_be_positive_and_bounded() {
        assert_eq!(
            err(&["controller.edge_tolerance_deg=0.0"]).key,
            "controller.edge_tolerance_deg"
        );
        assert_eq!(
            err(&["controller.goal_heading_tolerance_deg=180.0"]).key,
            "controller.goal_heading_tolerance_deg"
        );
        assert_eq!(
            err(&["controller.radial_lookahead_m=-1.0"]).key,
            "controller.radial_lookahead_m"
        );
        assert_eq!(
            err(&["controller.r_max_factor=1.0"]).key,
            "controller.r_max_factor"
        );
    }
}
