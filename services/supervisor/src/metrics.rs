//! Run metrics shared by `sweep` rows and `run` summaries (DESIGN.md `summary.json`).

use crate::trajectory::TrajectoryRow;
use keepsight_config::Config;
use keepsight_geometry::wrap_angle;
use keepsight_msgs::{ControlMode, Pose2};
use serde::Serialize;

/// How close the true final pose must be for a run to count as converged. The defaults
/// ([`ConvergenceThresholds::for_config`]) allow twice the controller's own tolerances, plus
/// the lateral offset that the S3 tolerance permits (r* times twice `theta_tolerance_deg`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergenceThresholds {
    /// Largest true distance to the goal position, metres.
    pub position_m: f64,
    /// Largest true heading error, degrees.
    pub heading_deg: f64,
}

impl ConvergenceThresholds {
    /// Thresholds derived from `config`'s controller tolerances.
    pub fn for_config(config: &Config) -> Self {
        let c = &config.controller;
        ConvergenceThresholds {
            position_m: 2.0 * c.goal_position_tolerance_m
                + 2.0 * config.r_star_m() * c.theta_tolerance_deg.to_radians(),
            heading_deg: 2.0 * c.goal_heading_tolerance_deg,
        }
    }
}

/// Metrics of one run; serializes to the `summary.json` fields DESIGN.md fixes (the runner
/// adds `wall_time_s` and fault fields).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMetrics {
    /// The controller reported the goal reached and the true final pose is within the
    /// [`ConvergenceThresholds`].
    pub converged: bool,
    /// The controller reported the goal reached (mode `done`).
    pub goal_reached: bool,
    /// Distance from the true final position to the goal position, metres.
    pub final_position_error_m: f64,
    /// |wrap(psi - psi*)| at the end, degrees.
    pub final_heading_error_deg: f64,
    /// Final |r - r*|, metres.
    pub final_radial_error_m: f64,
    /// Final |wrap(theta - theta*)|, degrees.
    pub final_theta_error_deg: f64,
    /// Largest true |phi| from the first frame with every LED in view on, degrees.
    pub max_abs_phi_deg: f64,
    /// Frames after the first frame with every LED in view in which some LED's true
    /// projection is outside the image.
    pub fov_violation_frames: u64,
    /// Distance travelled, metres.
    pub path_length_m: f64,
    /// Scenario time simulated (last frame), seconds.
    pub sim_time_s: f64,
    /// Frames processed.
    pub frames: u64,
    /// Changes of the controller's mode.
    pub mode_switches: u64,
    /// The modes in the order they were entered (consecutive repeats collapsed).
    #[serde(skip)]
    pub mode_sequence: Vec<ControlMode>,
}

/// Computes the metrics of `rows` against `goal`.
pub fn evaluate(
    rows: &[TrajectoryRow],
    goal: &Pose2,
    goal_reached: bool,
    thresholds: &ConvergenceThresholds,
) -> RunMetrics {
    let first_in_view = rows.iter().position(|r| r.leds_in_view);
    let after = first_in_view.map_or(&rows[rows.len()..], |i| &rows[i..]);
    let max_abs_phi_deg = after
        .iter()
        .map(|r| r.phi.abs().to_degrees())
        .fold(0.0, f64::max);
    let fov_violation_frames = after.iter().filter(|r| !r.leds_in_view).count() as u64;
    let mut mode_sequence: Vec<ControlMode> = Vec::new();
    for r in rows {
        if mode_sequence.last() != Some(&r.mode) {
            mode_sequence.push(r.mode);
        }
    }
    let last = rows.last().copied();
    let goal_r = goal.x_m.hypot(goal.y_m);
    let goal_theta = goal.y_m.atan2(goal.x_m);
    let (pos, head, rad, th) = last.map_or((f64::INFINITY, 180.0, f64::INFINITY, 180.0), |l| {
        (
            (l.x - goal.x_m).hypot(l.y - goal.y_m),
            wrap_angle(l.psi - goal.psi_rad).abs().to_degrees(),
            (l.r - goal_r).abs(),
            wrap_angle(l.theta - goal_theta).abs().to_degrees(),
        )
    });
    RunMetrics {
        converged: goal_reached && pos <= thresholds.position_m && head <= thresholds.heading_deg,
        goal_reached,
        final_position_error_m: pos,
        final_heading_error_deg: head,
        final_radial_error_m: rad,
        final_theta_error_deg: th,
        max_abs_phi_deg,
        fov_violation_frames,
        path_length_m: last.map_or(0.0, |l| l.path_length_m),
        sim_time_s: last.map_or(0.0, |l| l.t_s),
        frames: rows.len() as u64,
        mode_switches: mode_sequence.len().saturating_sub(1) as u64,
        mode_sequence,
    }
}

/// Runs `config` with its configured sensor and evaluates it.
pub fn evaluate_run(config: &Config, run: &crate::closed_loop::SimRun) -> RunMetrics {
    evaluate(
        &run.rows,
        &config.scenario.goal.to_pose(),
        run.goal_reached,
        &ConvergenceThresholds::for_config(config),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use keepsight_msgs::Direction;

    fn row(t_s: f64, x: f64, phi: f64, mode: ControlMode, in_view: bool) -> TrajectoryRow {
        TrajectoryRow {
            t_s,
            x,
            y: 0.0,
            psi: 0.0,
            r: x.abs(),
            theta: std::f64::consts::PI,
            phi,
            mode,
            v: 0.0,
            omega: 0.0,
            direction: Direction::Clockwise,
            v_cmd: 0.0,
            omega_cmd: 0.0,
            e_r: 0.0,
            e_theta: 0.0,
            e_psi: 0.0,
            measurement_valid: in_view,
            leds_in_view: in_view,
            leds_in_view_all_steps: in_view,
            u_left: 0.0,
            u_right: 0.0,
            path_length_m: t_s * 0.1,
        }
    }

    #[test]
    fn violations_count_only_after_first_acquisition() {
        use ControlMode::*;
        let rows = [
            row(0.0, -2.0, 1.5, Search, false),
            row(1.0, -2.0, 0.2, Search, true),
            row(2.0, -1.5, 0.6, DriveOut, false),
            row(3.0, -1.2, 0.1, Done, true),
        ];
        let goal = Pose2 {
            x_m: -1.2,
            y_m: 0.0,
            psi_rad: 0.0,
        };
        let th = ConvergenceThresholds {
            position_m: 0.01,
            heading_deg: 1.0,
        };
        let m = evaluate(&rows, &goal, true, &th);
        assert_eq!(m.fov_violation_frames, 1);
        assert!((m.max_abs_phi_deg - 0.6f64.to_degrees()).abs() < 1e-9);
        assert_eq!(m.mode_sequence, vec![Search, DriveOut, Done]);
        assert_eq!(m.mode_switches, 2);
        assert!(m.converged);
        assert!((m.path_length_m - 0.3).abs() < 1e-12);
        assert_eq!(m.frames, 4);
        let far = evaluate(&rows[..3], &goal, true, &th);
        assert!(!far.converged && (far.final_position_error_m - 0.3).abs() < 1e-12);
        assert!(!evaluate(&rows, &goal, false, &th).converged);
    }
}
