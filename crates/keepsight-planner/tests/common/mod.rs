//! Helpers shared by the integration tests: the feasibility check of a sampled plan.

#![allow(dead_code)]

pub mod lattice;
pub mod sim;

use keepsight_planner::{Plan, PlanInput, Point, THROUGH, sample_path, zigzag_factor};

/// Angle between the line of direction `dir_rad` at `at` and the line to the landmark.
pub fn cone_angle_rad(at: Point, dir_rad: f64) -> f64 {
    (dir_rad - at.theta_rad()).cos().abs().min(1.0).acos()
}

fn close(a: Point, b: Point, tol_m: f64) -> bool {
    (a.x_m - b.x_m).hypot(a.y_m - b.y_m) <= tol_m
}

/// Samples `plan` every `step_m` and checks that it is a feasible path from the input's
/// start to its goal: at every sample the analytic tangent makes at most D with the radial
/// line and r >= r_min; consecutive samples of a piece are at most a step apart and the
/// chord between them leaves the radial line by at most D (to the chord's curvature error)
/// and follows the tangent; each piece starts where the previous one ended; the chords add
/// up to the plan's driven length. Returns the chords' total length.
pub fn check_feasible(input: &PlanInput, plan: &Plan, step_m: f64) -> f64 {
    let scale_m = input.start.r_m().max(input.goal.r_m());
    let eps_m = 1e-9 * scale_m;
    let samples = sample_path(plan, step_m).expect("a valid step");
    let what = format!("{input:?} -> {plan:?}");
    assert!(close(samples[0].at, input.start, eps_m), "start: {what}");
    let last = samples.last().expect("samples");
    assert!(
        close(last.at, input.goal, 1e-8 * scale_m),
        "goal {last:?}: {what}"
    );
    let mut total_m = 0.0;
    for s in &samples {
        let r_m = s.at.r_m();
        assert!(
            r_m >= input.r_min_m - eps_m,
            "r {r_m} < r_min at {s:?}: {what}"
        );
        if r_m > eps_m {
            let cone = cone_angle_rad(s.at, s.tangent_rad);
            assert!(
                cone <= plan.d_rad + 1e-9,
                "tangent {cone} > D at {s:?}: {what}"
            );
        }
    }
    for w in samples.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b.at.x_m - a.at.x_m, b.at.y_m - a.at.y_m);
        let chord_m = dx.hypot(dy);
        if a.piece != b.piece {
            assert!(
                close(a.at, b.at, 1e-8 * scale_m),
                "gap {a:?} -> {b:?}: {what}"
            );
            continue;
        }
        total_m += chord_m;
        assert!(chord_m <= step_m * (1.0 + 1e-9), "step {chord_m}: {what}");
        if chord_m < eps_m {
            continue;
        }
        let mid = Point::new(0.5 * (a.at.x_m + b.at.x_m), 0.5 * (a.at.y_m + b.at.y_m));
        let r_mid = mid.r_m();
        if r_mid > eps_m && plan.word != THROUGH {
            let bend_rad = 2.0 * chord_m / r_mid;
            let cone = cone_angle_rad(mid, dy.atan2(dx));
            assert!(
                cone <= plan.d_rad + bend_rad,
                "chord {cone} > D at {a:?}: {what}"
            );
            let turn = (dy.atan2(dx) - a.tangent_rad).sin().abs();
            let along = (dy.atan2(dx) - a.tangent_rad).cos();
            assert!(
                turn <= bend_rad && along > 0.0,
                "chord off tangent at {a:?}: {what}"
            );
        }
    }
    let rel = (total_m - plan.driven_length_m).abs() / plan.driven_length_m.max(1e-12);
    assert!(
        rel < 1e-3,
        "sampled {total_m} vs driven {}: {what}",
        plan.driven_length_m
    );
    assert!(
        plan.driven_length_m >= plan.length_m * (1.0 - 1e-12),
        "{what}"
    );
    assert!(
        plan.driven_length_m <= plan.length_m * zigzag_factor(input.zigzag_q) * (1.0 + 1e-9),
        "{what}"
    );
    total_m
}
