//! The controller's parameters, resolved once from a [`Config`]: the annulus, the goal in
//! polar form, gains, tolerances and the image-edge geometry.

use keepsight_config::{Config, ControlLaw, ShortestPathConfig};
use keepsight_geometry::{CameraIntrinsics, Polar, wrap_angle};

/// Resolved parameters (SI units, radians).
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// Which law runs.
    pub law: ControlLaw,
    /// Goal distance r* = r_min, metres.
    pub r_star_m: f64,
    /// Inner radius of the annulus (switching surface S2), metres.
    pub r_min_m: f64,
    /// Outer radius of the annulus (switching surface S1), metres.
    pub r_max_m: f64,
    /// Goal polar angle theta* (switching surface S3), radians.
    pub theta_star_rad: f64,
    /// Goal heading psi*, radians.
    pub psi_star_rad: f64,
    /// Controller period (the camera period), seconds.
    pub period_s: f64,
    /// Largest commanded |v| (the ideal law's v~): the smaller of `controller.v_max_mps` and
    /// `plant.v_max_mps`, m/s.
    pub v_max_mps: f64,
    /// Largest commanded |omega|: the smaller of the controller's and the plant's limit,
    /// rad/s.
    pub omega_max_radps: f64,
    /// lambda_v, 1/s.
    pub lambda_v_per_s: f64,
    /// lambda_omega, 1/s.
    pub lambda_omega_per_s: f64,
    /// lambda_psi, 1/s.
    pub lambda_psi_per_s: f64,
    /// epsilon_v, m/s.
    pub epsilon_v_mps: f64,
    /// epsilon_omega, rad/s.
    pub epsilon_omega_radps: f64,
    /// The plant's linear acceleration limit, used to ramp speed up and to brake onto the
    /// switching surfaces without overshoot, m/s^2.
    pub accel_max_mps2: f64,
    /// Bearing of the edge target for the landmark's extreme LED, radians from the optical
    /// axis: half field of view minus `edge_margin_deg`.
    pub edge_bearing_rad: f64,
    /// Half the side of the LED square, metres.
    pub landmark_half_side_m: f64,
    /// `edge_tolerance_deg`, radians.
    pub edge_tolerance_rad: f64,
    /// `goal_position_tolerance_m`.
    pub goal_position_tolerance_m: f64,
    /// `goal_heading_tolerance_deg`, radians.
    pub goal_heading_tolerance_rad: f64,
    /// `theta_tolerance_deg`, radians.
    pub theta_tolerance_rad: f64,
    /// `radial_align_tolerance_deg`, radians.
    pub radial_align_tolerance_rad: f64,
    /// `radial_lookahead_m`.
    pub radial_lookahead_m: f64,
    /// `radial_reacquire_theta_deg`, radians.
    pub radial_reacquire_rad: f64,
    /// `invalid_poses_before_search`.
    pub invalid_poses_before_search: u32,
    /// `search_omega_radps`.
    pub search_omega_radps: f64,
    /// `search_max_turns` as an angle, radians.
    pub search_max_rad: f64,
    /// Camera intrinsics (pixel to bearing conversion of the five-mode law).
    pub intrinsics: CameraIntrinsics,
    /// Landmark bearing seen from the configured start pose, the search's prior direction
    /// before the landmark was ever seen.
    pub start_bearing_rad: f64,
    /// `[controller.shortest_path]`: the shortest-path law's margin, goal tolerance and
    /// zigzag ratio.
    pub shortest_path: ShortestPathConfig,
}

impl Params {
    /// Resolves the parameters of `config` (which must have passed validation).
    pub fn from_config(config: &Config) -> Self {
        let c = &config.controller;
        let goal = Polar::of(&config.scenario.goal.to_pose());
        let intrinsics = config.camera.intrinsics();
        Params {
            law: c.law,
            r_star_m: config.r_star_m(),
            r_min_m: config.r_star_m(),
            r_max_m: config.r_max_m(),
            theta_star_rad: goal.theta_rad,
            psi_star_rad: goal.psi_rad,
            period_s: 1.0 / config.camera.fps,
            v_max_mps: c.v_max_mps.min(config.plant.v_max_mps),
            omega_max_radps: c.omega_max_radps.min(config.plant.omega_max_radps),
            lambda_v_per_s: c.lambda_v_per_s,
            lambda_omega_per_s: c.lambda_omega_per_s,
            lambda_psi_per_s: c.lambda_psi_per_s,
            epsilon_v_mps: c.epsilon_v_mps,
            epsilon_omega_radps: c.epsilon_omega_radps,
            accel_max_mps2: config.plant.accel_max_mps2,
            edge_bearing_rad: intrinsics.half_hfov_rad() - c.edge_margin_deg.to_radians(),
            landmark_half_side_m: config.landmark.side_m / 2.0,
            edge_tolerance_rad: c.edge_tolerance_deg.to_radians(),
            goal_position_tolerance_m: c.goal_position_tolerance_m,
            goal_heading_tolerance_rad: c.goal_heading_tolerance_deg.to_radians(),
            theta_tolerance_rad: c.theta_tolerance_deg.to_radians(),
            radial_align_tolerance_rad: c.radial_align_tolerance_deg.to_radians(),
            radial_lookahead_m: c.radial_lookahead_m,
            radial_reacquire_rad: c.radial_reacquire_theta_deg.to_radians(),
            invalid_poses_before_search: c.invalid_poses_before_search,
            search_omega_radps: c.search_omega_radps,
            search_max_rad: c.search_max_turns * std::f64::consts::TAU,
            intrinsics,
            start_bearing_rad: Polar::of(&config.scenario.start.to_pose()).phi_rad,
            shortest_path: c.shortest_path.clone(),
        }
    }

    /// Largest angle the landmark's half extent can subtend from distance `r_m`:
    /// asin((L/2) / r), reached when the line of sight is tangent to the circle the LEDs lie
    /// on (so it bounds every view angle; docs/control.md §2.9).
    pub fn landmark_half_angle_rad(&self, r_m: f64) -> f64 {
        (self.landmark_half_side_m / r_m.max(self.landmark_half_side_m)).asin()
    }

    /// phi~ for the landmark centre at distance `r_m`: the edge bearing less the landmark's
    /// half angle, so every LED stays at least `edge_margin_deg` inside the image.
    pub fn phi_edge_at_rad(&self, r_m: f64) -> f64 {
        self.edge_bearing_rad - self.landmark_half_angle_rad(r_m)
    }

    /// e_theta = wrap(theta - theta*) (eq. (15) with the wrap of docs/control.md §2.9).
    pub fn e_theta_rad(&self, theta_rad: f64) -> f64 {
        wrap_angle(theta_rad - self.theta_star_rad)
    }

    /// e_r = r - r* (eq. (16)).
    pub fn e_r_m(&self, r_m: f64) -> f64 {
        r_m - self.r_star_m
    }

    /// e_psi = wrap(psi - psi*).
    pub fn e_psi_rad(&self, psi_rad: f64) -> f64 {
        wrap_angle(psi_rad - self.psi_star_rad)
    }

    /// Speed from which the plant can still stop within `distance_m` of path and that does
    /// not cover more than `distance_m` in one period: min(d / T, sqrt(a d)) (braking at half
    /// the acceleration limit, for margin).
    pub fn landing_speed_mps(&self, distance_m: f64) -> f64 {
        let d = distance_m.max(0.0);
        (d / self.period_s).min((self.accel_max_mps2 * d).sqrt())
    }
}
