//! `controller.law = "shortest-path"` in the closed loop (in process, lockstep): from the
//! paper scenario and starts around it, with ground truth and with the vision chain, it
//! reaches the goal with the whole landmark in view all the way, near the planned length L*
//! and far shorter than the five-mode law.

mod common;

use common::{load, run};
use keepsight_sweep::planned::{PlannedPath, square_plan};

/// Runs `cfg` with the shortest-path law; asserts convergence with the landmark in view,
/// the final error and the length against L*; returns (driven, L*).
fn check(cfg: &keepsight_config::Config, what: &str) -> (f64, f64) {
    let plan = square_plan(cfg).expect("a plan");
    let (sim, m) = run(cfg);
    assert!(m.converged, "{what}: {m:?}");
    assert_eq!(m.fov_violation_frames, 0, "{what}");
    assert_eq!(sim.fov_violation_steps, 0, "{what}");
    assert!(m.final_position_error_m <= 3e-3, "{what}: {m:?}");
    assert!(m.final_heading_error_deg <= 0.5, "{what}: {m:?}");
    let bound = if PlannedPath::of(&plan).has_boundary_arc {
        1.15
    } else {
        1.05
    };
    let ratio = m.path_length_m / plan.plan.length_m;
    println!(
        "{what}: word {} L* {:.3} m driven {:.3} m ratio {ratio:.3}",
        plan.plan.word, plan.plan.length_m, m.path_length_m
    );
    assert!(ratio <= bound, "{what}: {ratio:.3} L* > {bound} L*");
    (m.path_length_m, plan.plan.length_m)
}

#[test]
fn the_paper_scenario_converges_near_l_star_and_shorter_than_five_mode() {
    for estimator in ["ground-truth", "vision"] {
        let extra = [format!("controller.estimator=\"{estimator}\"")];
        let cfg = load("paper.toml", "shortest-path", &extra);
        let (driven, _) = check(&cfg, estimator);
        let (_, five) = run(&load("paper.toml", "five-mode", &extra));
        assert!(
            driven <= 0.9 * five.path_length_m,
            "{estimator}: {driven:.3} m against five-mode {:.3} m",
            five.path_length_m
        );
    }
}

#[test]
fn starts_around_the_landmark_converge_with_the_vision_chain() {
    for (x, y, psi_deg) in [(-2.2, 1.2, -40.0), (-1.8, -1.0, 20.0), (-2.6, 0.3, 0.0)] {
        let extra = [
            "controller.estimator=\"vision\"".to_owned(),
            format!("scenario.start={{x={x},y={y},psi_deg={psi_deg}}}"),
            "scenario.time_limit_s=200.0".to_owned(),
        ];
        let cfg = load("paper.toml", "shortest-path", &extra);
        check(&cfg, &format!("start ({x}, {y}, {psi_deg} deg)"));
    }
}
