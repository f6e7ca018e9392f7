//! L*, the shortest path that keeps the whole landmark in view from a config's start
//! (docs/control.md §8), as `keepsight plan`, `summary.json` and `sweep.csv` report it: with
//! the planner parameters the shortest-path law would use (the camera's FOV, the landmark's
//! side and `[controller.shortest_path]`), whichever law the run drives.

use keepsight_config::Config;
use keepsight_controller::Params;
use keepsight_controller::shortest_path::square_input;
use keepsight_planner::{PlanError, Point, SquarePlan, plan_for_square};
use serde::Serialize;

/// The planner's answer for a start: `summary.json`'s `planner` object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlannedPath {
    /// The word of the shortest path ("S", "T*T", "T*A*T", ...).
    pub word: String,
    /// L*: its length, metres (the infimum: a boundary arc A is driven as zigzags).
    pub length_m: f64,
    /// Its length as drawn, with the boundary zigzags, metres (>= `length_m`).
    pub driven_length_m: f64,
    /// The cone D_eff for the landmark's centre, degrees.
    pub d_eff_deg: f64,
    /// The inner radius r_min, metres.
    pub r_min_m: f64,
    /// Whether the path has a boundary arc (driven as zigzags): the shortest-path law's
    /// target is 1.15 L* with one, 1.05 L* without.
    pub has_boundary_arc: bool,
}

impl PlannedPath {
    /// The summary of `plan`.
    pub fn of(plan: &SquarePlan) -> Self {
        PlannedPath {
            word: plan.plan.word.clone(),
            length_m: plan.plan.length_m,
            driven_length_m: plan.plan.driven_length_m,
            d_eff_deg: plan.d_eff_rad.to_degrees(),
            r_min_m: plan.r_min_m,
            has_boundary_arc: plan.plan.word.contains('A'),
        }
    }
}

/// The shortest path from `config`'s start to its goal.
pub fn square_plan(config: &Config) -> Result<SquarePlan, PlanError> {
    let start = config.scenario.start.to_pose();
    let params = Params::from_config(config);
    plan_for_square(&square_input(&params, Point::new(start.x_m, start.y_m)))
}

/// [`square_plan`]'s summary, `None` where the planner has no path (a start inside the
/// goal's r_min, say).
pub fn planned_path(config: &Config) -> Option<PlannedPath> {
    square_plan(config).ok().map(|p| PlannedPath::of(&p))
}

/// path / L*, `None` without a plan.
pub fn path_over_planned(path_length_m: f64, planned: Option<&PlannedPath>) -> Option<f64> {
    planned.map(|p| path_length_m / p.length_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_start_plans_t_a_t_inside_the_image() {
        let cfg = keepsight_config::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/paper.toml"),
            &[],
        )
        .unwrap();
        let p = planned_path(&cfg).unwrap();
        assert_eq!(p.word, "T*A*T");
        assert!(p.has_boundary_arc);
        // The 1 deg margin of [controller.shortest_path]: D_eff = 30 - atan(0.2 / r_min) - 1.
        let d_eff = 30.0 - (0.2 / p.r_min_m).atan().to_degrees() - 1.0;
        assert!((p.d_eff_deg - d_eff).abs() < 1e-9, "{p:?}");
        assert!(p.length_m > 4.0 && p.length_m < 5.0, "{p:?}");
        assert!(p.driven_length_m >= p.length_m);
        assert_eq!(path_over_planned(2.0 * p.length_m, Some(&p)), Some(2.0));
    }
}
