//! Properties of every plan: feasible when sampled, invariant under scaling and rotation
//! about the landmark, and the same length when mirrored.

mod common;

use std::f64::consts::{PI, TAU};

use keepsight_planner::{Plan, PlanInput, Point, plan};
use proptest::prelude::*;

fn input_strategy() -> impl Strategy<Value = PlanInput> {
    (
        0.2f64..4.0,
        -4.0f64..4.0,
        0.2f64..4.0,
        -4.0f64..4.0,
        5f64..60.0,
        prop_oneof![Just(0.0), 0.02f64..1.0],
        1.02f64..1.5,
    )
        .prop_map(
            |(r_p, t_p, r_g, t_g, d_deg, r_min_frac, zigzag_q)| PlanInput {
                start: Point::from_polar(r_p, t_p),
                goal: Point::from_polar(r_g, t_g),
                d_rad: d_deg.to_radians(),
                r_min_m: r_min_frac * r_p.min(r_g),
                zigzag_q,
            },
        )
}

fn transformed(input: &PlanInput, f: impl Fn(Point) -> Point, scale: f64) -> PlanInput {
    PlanInput {
        start: f(input.start),
        goal: f(input.goal),
        r_min_m: input.r_min_m * scale,
        ..*input
    }
}

fn planned(input: &PlanInput) -> Plan {
    plan(input).expect("a valid input plans")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn every_plan_is_feasible_from_start_to_goal(input in input_strategy()) {
        let p = planned(&input);
        let step_m = 0.01 * input.start.r_m().max(input.goal.r_m());
        common::check_feasible(&input, &p, step_m);
    }

    #[test]
    fn scaling_scales_and_rotating_keeps_the_length(
        input in input_strategy(),
        scale in 0.05f64..20.0,
        turn_rad in -3.2f64..3.2,
    ) {
        let p = planned(&input);
        let stretch = |q: Point| Point::new(scale * q.x_m, scale * q.y_m);
        let scaled = planned(&transformed(&input, stretch, scale));
        let tol_m = 1e-9 * scale * p.length_m.max(1.0);
        prop_assert!((scaled.length_m - scale * p.length_m).abs() <= tol_m);
        let (c, s) = (turn_rad.cos(), turn_rad.sin());
        let rotate = |q: Point| Point::new(c * q.x_m - s * q.y_m, s * q.x_m + c * q.y_m);
        let rotated = planned(&transformed(&input, rotate, 1.0));
        prop_assert!((rotated.length_m - p.length_m).abs() <= 1e-9 * p.length_m.max(1.0));
    }

    #[test]
    fn mirroring_theta_gives_the_same_length(input in input_strategy()) {
        let p = planned(&input);
        let mirrored = planned(&transformed(&input, |q| Point::new(q.x_m, -q.y_m), 1.0));
        prop_assert!((mirrored.length_m - p.length_m).abs() <= 1e-9 * p.length_m.max(1.0));
        // Away from a tie between the windings the mirror image turns the other way.
        let delta = (input.goal.theta_rad() - input.start.theta_rad()).rem_euclid(TAU);
        let tie = (delta - PI).abs() <= 0.3 || p.word == "through" || p.angle_rad <= 1e-6;
        if !tie {
            prop_assert_eq!(mirrored.winding, -p.winding);
        }
    }

    #[test]
    fn no_plan_is_shorter_than_the_chord_or_longer_than_through_the_landmark(
        input in input_strategy(),
    ) {
        let p = planned(&input);
        let chord = (input.start.x_m - input.goal.x_m).hypot(input.start.y_m - input.goal.y_m);
        prop_assert!(p.length_m >= chord * (1.0 - 1e-12));
        if input.r_min_m == 0.0 {
            prop_assert!(p.length_m <= (input.start.r_m() + input.goal.r_m()) * (1.0 + 1e-12));
        }
    }
}

#[test]
fn the_named_cases_are_feasible_whatever_their_word() {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_3};
    let goal = Point::new(1.2, 0.0);
    let mut words = Vec::new();
    let mut inputs = Vec::new();
    for d_deg in [25.0f64, 30.0] {
        for (r_m, theta_rad) in [(2.0, FRAC_PI_3), (1.5, FRAC_PI_2), (2.2, 2.5)] {
            let start = Point::from_polar(r_m, theta_rad);
            inputs.push(PlanInput::new(start, goal, d_deg.to_radians(), 0.0));
            inputs.push(PlanInput::new(start, goal, d_deg.to_radians(), 0.3));
        }
    }
    let d_rad = keepsight_planner::d_eff_rad(30f64.to_radians(), 0.4, 0.95, 0.0);
    let (start, paper_goal) = (Point::new(-1.375, -2.382), Point::new(-1.2, 0.0));
    inputs.push(PlanInput::new(start, paper_goal, d_rad, 0.95));
    for input in inputs {
        let p = planned(&input);
        common::check_feasible(&input, &p, 0.005);
        words.push(p.word);
    }
    for word in ["T*T", "ST*T", "ST*TS", "through", "T*A*T", "ST*A*T"] {
        assert!(words.iter().any(|w| w == word), "no {word} among {words:?}");
    }
}
