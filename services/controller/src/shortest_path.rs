//! The shortest-path law (docs/control.md §8-§9): the shortest path that keeps the whole
//! LED square in view, planned at the first valid measurement and replanned from every
//! measurement after it, tracked from the landmark's image bearing.
//!
//! At the first valid pose the law fixes the planner's inner radius r_min and the cone
//! D_eff = hfov/2 - atan(L / (2 r_min)) - margin (docs/control.md §8.6) with
//! [`plan_for_square`], from the measured start; the margin is
//! `controller.shortest_path.edge_margin_deg` (1 deg by default: the tracker holds the cone
//! to within a few hundredths of a degree). From then on [`ShortestPathTracker`] maps each
//! measurement (r, theta and the image bearing phi of the landmark's centre, from the
//! extreme LEDs' columns as in the five-mode law) to (v, omega). Its phases show as the
//! modes of Fig. 5 they resemble: rotating in place as `rotate-to-edge`, driving forward as
//! `drive-in` and backward as `drive-out`, the goal heading as `final-rotation`, then `done`.

use crate::edge::Edge;
use crate::five_mode;
use crate::law::{ControlLaw, LawCommand};
use crate::measurement::Measurement;
use crate::params::Params;
use keepsight_msgs::{ControlMode, Direction};
use keepsight_planner::{
    Point, ShortestPathTracker, SquareInput, SquarePlan, TrackerGoal, TrackerMeasurement,
    TrackerParams, TrackerPhase, plan_for_square,
};

/// The shortest-path law: a [`ShortestPathTracker`] set up at the first valid measurement.
#[derive(Debug, Clone, Default)]
pub struct ShortestPathLaw {
    /// The plan from the first valid measurement (r_min, D_eff, L*, word).
    first_plan: Option<SquarePlan>,
    tracker: Option<ShortestPathTracker>,
}

/// The planner's input for a start at `start` and the goal of `p`: half the camera's
/// horizontal FOV, the landmark's side and `[controller.shortest_path]`'s edge margin and
/// zigzag ratio.
pub fn square_input(p: &Params, start: Point) -> SquareInput {
    SquareInput {
        start,
        goal: Point::from_polar(p.r_star_m, p.theta_star_rad),
        half_hfov_rad: p.intrinsics.half_hfov_rad(),
        side_m: 2.0 * p.landmark_half_side_m,
        margin_rad: p.shortest_path.edge_margin_deg.to_radians(),
        zigzag_q: p.shortest_path.zigzag_q,
    }
}

/// The tracker's parameters for `plan` under the limits of `p`: the plan's D_eff and r_min,
/// the control period, the speed, turn-rate and acceleration limits, the goal heading
/// tolerance of `[controller]` and the goal position tolerance of
/// `[controller.shortest_path]`; the tracker's own defaults for the rest (docs/control.md §9).
pub fn tracker_params(p: &Params, plan: &SquarePlan) -> TrackerParams {
    TrackerParams {
        period_s: p.period_s,
        v_max_mps: p.v_max_mps,
        omega_max_radps: p.omega_max_radps,
        accel_max_mps2: p.accel_max_mps2,
        position_tolerance_m: p.shortest_path.goal_position_tolerance_m,
        zigzag_q: p.shortest_path.zigzag_q,
        heading_tolerance_rad: p.goal_heading_tolerance_rad,
        ..TrackerParams::new(plan.d_eff_rad, plan.r_min_m)
    }
}

impl ShortestPathLaw {
    /// The plan made at the first valid measurement (`None` before it, or if the planner
    /// refused the start).
    pub fn first_plan(&self) -> Option<&SquarePlan> {
        self.first_plan.as_ref()
    }

    fn mode_of(phase: TrackerPhase, v_mps: f64) -> ControlMode {
        match phase {
            TrackerPhase::Rotating => ControlMode::RotateToEdge,
            TrackerPhase::Driving if v_mps < 0.0 => ControlMode::DriveOut,
            TrackerPhase::Driving => ControlMode::DriveIn,
            TrackerPhase::FinalHeading => ControlMode::FinalRotation,
            TrackerPhase::Done => ControlMode::Done,
        }
    }
}

impl ControlLaw for ShortestPathLaw {
    fn name(&self) -> &'static str {
        "shortest-path"
    }

    fn on_first_valid(&mut self, p: &Params, m: &Measurement) {
        let start = Point::from_polar(m.r_m, m.theta_rad);
        let Ok(plan) = plan_for_square(&square_input(p, start)) else {
            return;
        };
        self.tracker = ShortestPathTracker::new(tracker_params(p, &plan)).ok();
        self.first_plan = Some(plan);
    }

    /// D_eff of the first plan (before it: the five-mode law's phi~ at r*).
    fn phi_edge_rad(&self, p: &Params) -> f64 {
        self.first_plan
            .as_ref()
            .map_or_else(|| p.phi_edge_at_rad(p.r_min_m), |plan| plan.d_eff_rad)
    }

    fn edge_error_rad(&self, p: &Params, m: &Measurement, edge: Edge) -> f64 {
        five_mode::edge_error_rad(p, m, edge)
    }

    fn centre_bearing_rad(&self, p: &Params, m: &Measurement) -> f64 {
        five_mode::centre_bearing_rad(p, m)
    }

    fn drive_speed_mps(&self, p: &Params, _m: &Measurement, _outward: bool) -> f64 {
        p.v_max_mps
    }

    fn radial_speed_mps(&self, p: &Params, e_r_m: f64) -> f64 {
        five_mode::radial_speed_mps(p, e_r_m)
    }

    /// The tracker's command; `Some` with `fault` set and zero velocity when the planner
    /// refused the start or the measurement (the goal inside r_min, say): the robot holds.
    fn command(&mut self, p: &Params, m: &Measurement) -> Option<LawCommand> {
        let direction = if p.e_theta_rad(m.theta_rad) > 0.0 {
            Direction::Clockwise
        } else {
            Direction::CounterClockwise
        };
        let Some(tracker) = self.tracker.as_mut() else {
            return Some(LawCommand::unreachable(direction));
        };
        let measurement = TrackerMeasurement {
            r_m: m.r_m,
            theta_rad: m.theta_rad,
            phi_rad: five_mode::centre_bearing_rad(p, m),
        };
        let goal = TrackerGoal {
            r_m: p.r_star_m,
            theta_rad: p.theta_star_rad,
            psi_rad: p.psi_star_rad,
        };
        Some(match tracker.step(&measurement, &goal) {
            Ok(c) => LawCommand {
                v_mps: c.v_mps,
                omega_radps: c.omega_radps,
                mode: Self::mode_of(c.phase, c.v_mps),
                direction,
                unreachable: false,
            },
            Err(_) => LawCommand::unreachable(direction),
        })
    }

    fn clone_box(&self) -> Box<dyn ControlLaw> {
        Box::new(self.clone())
    }
}
