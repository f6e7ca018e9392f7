//! Run metrics shared by `sweep` rows and `run` summaries (docs/design.md §6.1 `summary.json`).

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

/// The plant's true state at the end of a run, which `converged` is judged on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinalState {
    /// True final pose.
    pub pose: Pose2,
    /// The robot stands still (actual linear and angular velocity zero).
    pub at_rest: bool,
}

impl FinalState {
    /// The final state a trajectory row describes.
    pub fn of_row(row: &TrajectoryRow) -> Self {
        FinalState {
            pose: Pose2 {
                x_m: row.x,
                y_m: row.y,
                psi_rad: row.psi,
            },
            at_rest: row.v == 0.0 && row.omega == 0.0,
        }
    }
}

/// The outcome of a run (`summary.json` `verdict`, `sweep.csv` `verdict`). The mission is to
/// reach the goal *with the landmark kept in view*, so reaching it is not enough.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// The goal was reached and every LED stayed in the image from the first full view on
    /// (`fov_violation_frames` = 0). The only verdict with exit code 0.
    Converged,
    /// The goal was reached, but in `fov_violation_frames` > 0 frames some LED was outside
    /// the image: the landmark was lost on the way (exit code 1).
    ReachedWithFovViolations,
    /// The goal was not reached within the thresholds (exit code 1).
    NotConverged,
    /// The run was stopped by a signal (SIGINT, SIGTERM, SIGHUP) before it ended on its own
    /// (exit code 128 + the signal).
    Stopped,
}

impl Verdict {
    /// The stable name in `summary.json` and `sweep.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Converged => "converged",
            Verdict::ReachedWithFovViolations => "reached-with-fov-violations",
            Verdict::NotConverged => "not-converged",
            Verdict::Stopped => "stopped",
        }
    }

    /// The verdict of a run that reached the goal (or not) with `fov_violation_frames`.
    pub fn of(reached: bool, fov_violation_frames: u64) -> Self {
        match (reached, fov_violation_frames) {
            (false, _) => Verdict::NotConverged,
            (true, 0) => Verdict::Converged,
            (true, _) => Verdict::ReachedWithFovViolations,
        }
    }
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Metrics of one run; serializes to the `summary.json` fields of docs/design.md §6.1 (the runner
/// adds `wall_time_s` and fault fields).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMetrics {
    /// The run's outcome: `converged` only when the goal was reached with the landmark kept
    /// in view ([`Verdict`]).
    pub verdict: Verdict,
    /// `verdict == "converged"`: the goal was reached with no FOV-violation frame.
    pub converged: bool,
    /// The true final pose is within the [`ConvergenceThresholds`] and the controller
    /// reported the goal reached (for `run`: or the robot stands there at rest), whatever
    /// happened to the landmark on the way.
    pub reached: bool,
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

/// Computes the metrics of `rows` against `goal`, judging convergence on the last row (an
/// in-process simulation, whose rows are the plant's every state).
pub fn evaluate(
    rows: &[TrajectoryRow],
    goal: &Pose2,
    goal_reached: bool,
    thresholds: &ConvergenceThresholds,
) -> RunMetrics {
    let final_state = rows.last().map(FinalState::of_row);
    let mut m = evaluate_final(rows, final_state.as_ref(), goal, goal_reached, thresholds);
    // Without a separate plant, "at rest" alone does not count (unchanged sweep semantics).
    m.set_reached(m.reached && goal_reached);
    m
}

impl RunMetrics {
    /// Sets whether the goal was reached, and with it the verdict and `converged`.
    pub fn set_reached(&mut self, reached: bool) {
        self.reached = reached;
        self.verdict = Verdict::of(reached, self.fov_violation_frames);
        self.converged = self.verdict == Verdict::Converged;
    }

    /// The run was stopped by a signal: verdict `stopped`, not converged (`reached` keeps
    /// where the robot stood).
    pub fn mark_stopped(&mut self) {
        self.verdict = Verdict::Stopped;
        self.converged = false;
    }
}

/// Computes the metrics of `rows` against `goal`, with the final errors and `reached` taken
/// from the plant's true `final_state` (not from the recorded rows, which may end earlier):
/// reached when the final pose is within `thresholds` and the controller reported the goal
/// reached or the robot is at rest there; converged when reached with no FOV violation.
pub fn evaluate_final(
    rows: &[TrajectoryRow],
    final_state: Option<&FinalState>,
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
    let (pos, head, rad, th) =
        final_state.map_or((f64::INFINITY, 180.0, f64::INFINITY, 180.0), |f| {
            let p = &f.pose;
            (
                (p.x_m - goal.x_m).hypot(p.y_m - goal.y_m),
                wrap_angle(p.psi_rad - goal.psi_rad).abs().to_degrees(),
                (p.x_m.hypot(p.y_m) - goal_r).abs(),
                wrap_angle(p.y_m.atan2(p.x_m) - goal_theta)
                    .abs()
                    .to_degrees(),
            )
        });
    let settled = goal_reached || final_state.is_some_and(|f| f.at_rest);
    let reached = settled && pos <= thresholds.position_m && head <= thresholds.heading_deg;
    let verdict = Verdict::of(reached, fov_violation_frames);
    RunMetrics {
        verdict,
        converged: verdict == Verdict::Converged,
        reached,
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
        let (goal, th) = paper_goal_and_thresholds();
        let m = evaluate(&rows, &goal, true, &th);
        assert_eq!(m.fov_violation_frames, 1);
        assert!((m.max_abs_phi_deg - 0.6f64.to_degrees()).abs() < 1e-9);
        assert_eq!(m.mode_sequence, vec![Search, DriveOut, Done]);
        assert_eq!(m.mode_switches, 2);
        // At the goal, but the landmark left the image once on the way: not converged.
        assert!(m.reached && !m.converged, "{m:?}");
        assert_eq!(m.verdict, Verdict::ReachedWithFovViolations);
        assert!((m.path_length_m - 0.3).abs() < 1e-12);
        assert_eq!(m.frames, 4);
        let far = evaluate(&rows[..3], &goal, true, &th);
        assert!(!far.converged && (far.final_position_error_m - 0.3).abs() < 1e-12);
        assert_eq!(far.verdict, Verdict::NotConverged);
        assert!(!evaluate(&rows, &goal, false, &th).converged);
    }

    /// The paper's goal, with a 1 cm / 1 deg convergence tolerance.
    fn paper_goal_and_thresholds() -> (Pose2, ConvergenceThresholds) {
        let goal = Pose2 {
            x_m: -1.2,
            y_m: 0.0,
            psi_rad: 0.0,
        };
        let th = ConvergenceThresholds {
            position_m: 0.01,
            heading_deg: 1.0,
        };
        (goal, th)
    }

    #[test]
    fn converged_means_reached_with_the_landmark_kept_in_view() {
        use ControlMode::*;
        let (goal, th) = paper_goal_and_thresholds();
        let in_view = [
            row(0.0, -2.0, 0.2, Search, true),
            row(1.0, -1.2, 0.1, Done, true),
        ];
        let m = evaluate(&in_view, &goal, true, &th);
        assert_eq!(
            (m.verdict, m.converged, m.reached),
            (Verdict::Converged, true, true)
        );
        assert_eq!(m.fov_violation_frames, 0);
        let json = serde_json::to_value(&m).unwrap();
        assert_eq!(json["verdict"], "converged");
        assert_eq!(json["converged"], true);
        // The same run with one frame out of view in the middle.
        let mut lost = in_view.to_vec();
        lost.insert(1, row(0.5, -1.5, 0.9, DriveOut, false));
        let mut m = evaluate(&lost, &goal, true, &th);
        assert_eq!(m.verdict, Verdict::ReachedWithFovViolations);
        let json = serde_json::to_value(&m).unwrap();
        assert_eq!(json["verdict"], "reached-with-fov-violations");
        assert_eq!(
            (
                json["converged"].clone(),
                json["fov_violation_frames"].clone()
            ),
            (false.into(), 1.into())
        );
        m.mark_stopped();
        assert_eq!((m.verdict, m.converged), (Verdict::Stopped, false));
        assert_eq!(Verdict::Stopped.to_string(), "stopped");
    }

    #[test]
    fn convergence_follows_the_plant_not_the_record() {
        use ControlMode::*;
        let (goal, th) = paper_goal_and_thresholds();
        // A record cut short far from the goal while the plant stands at the goal.
        let rows = [row(0.0, -2.0, 0.1, Search, true)];
        let at_goal = FinalState {
            pose: goal,
            at_rest: true,
        };
        let m = evaluate_final(&rows, Some(&at_goal), &goal, true, &th);
        assert!(m.converged && m.final_position_error_m < 1e-12, "{m:?}");
        assert!(evaluate_final(&rows, Some(&at_goal), &goal, false, &th).converged);
        let moving = FinalState {
            at_rest: false,
            ..at_goal
        };
        assert!(!evaluate_final(&rows, Some(&moving), &goal, false, &th).converged);
        let away = FinalState {
            pose: Pose2 { x_m: -1.5, ..goal },
            at_rest: true,
        };
        assert!(!evaluate_final(&rows, Some(&away), &goal, true, &th).converged);
        assert!(!evaluate_final(&rows, None, &goal, true, &th).converged);
    }
}
