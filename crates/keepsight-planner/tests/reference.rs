//! The planner against the reference numbers: the six rows of the reference table (goal
//! (1.2, 0), point landmark) and the paper's Sec. VI scenario with a 0.4 m LED square.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3};

use keepsight_planner::{
    Plan, PlanError, PlanInput, Point, SquareInput, d_eff_rad, plan, plan_for_square,
};

fn plan_polar(d_deg: f64, r_m: f64, theta_rad: f64) -> Plan {
    let input = PlanInput::new(
        Point::from_polar(r_m, theta_rad),
        Point::new(1.2, 0.0),
        d_deg.to_radians(),
        0.0,
    );
    plan(&input).expect("valid input")
}

/// One row: (D deg, start r, start theta, L*, word, r_m where the table gives it).
type Row = (f64, f64, f64, f64, &'static str, Option<f64>);

const TABLE: [Row; 6] = [
    (25.0, 2.0, FRAC_PI_3, 2.4185, "T*T", Some(0.504)),
    (25.0, 1.5, FRAC_PI_2, 2.4297, "ST*T", None),
    (25.0, 2.2, 2.5, 3.4000, "through", None),
    (30.0, 2.0, FRAC_PI_3, 2.2505, "T*T", Some(0.626)),
    (30.0, 1.5, FRAC_PI_2, 2.3227, "ST*T", None),
    (30.0, 2.2, 2.5, 3.3915, "ST*TS", None),
];

#[test]
fn the_six_rows_of_the_reference_table() {
    for (d_deg, r_m, theta_rad, length_m, word, r_cusp_m) in TABLE {
        let p = plan_polar(d_deg, r_m, theta_rad);
        let row = format!("D {d_deg}, start ({r_m}, {theta_rad:.4}): {p:?}");
        assert!((p.length_m - length_m).abs() < 1e-4, "{row}");
        assert_eq!(p.word, word, "{row}");
        if let Some(r) = r_cusp_m {
            let got = p.r_cusp_m.expect("a cusp");
            assert!((got - r).abs() < 1e-3, "{row}");
        }
        if word != "through" {
            assert!((p.driven_length_m - p.length_m).abs() < 1e-9, "{row}");
        }
    }
}

#[test]
fn the_through_region_starts_at_theta() {
    // D = 25 deg: Theta = 2.479 rad. Just below it a cusp path exists and is shorter than
    // r_P + r_G; from it on the infimum is r_P + r_G.
    let below = plan_polar(25.0, 2.2, 2.47);
    assert_ne!(below.word, "through", "{below:?}");
    assert!(below.length_m < 3.4, "{below:?}");
    let above = plan_polar(25.0, 2.2, 2.49);
    assert_eq!(above.word, "through", "{above:?}");
    assert!((above.length_m - 3.4).abs() < 1e-12);
}

#[test]
fn a_straight_segment_where_one_is_feasible() {
    // Behind the goal within the wedge of half-angle D, and in the lens towards O.
    for start in [Point::from_polar(2.5, 0.1), Point::from_polar(0.6, 0.05)] {
        let p = plan(&PlanInput::new(start, Point::new(1.2, 0.0), 0.5, 0.0)).expect("valid");
        let chord = (start.x_m - 1.2).hypot(start.y_m);
        assert_eq!(p.word, "S", "{p:?}");
        assert!((p.length_m - chord).abs() < 1e-9, "{p:?}");
    }
}

#[test]
fn between_the_spirals_through_the_goal_a_monotone_piece() {
    // |Delta theta| <= k |ln(r_P / r_G)| but outside the straight wedge: ST going in, TS out.
    let d: f64 = 0.5;
    let k = d.tan();
    let angle = 0.8 * k * 2.0f64.ln();
    let outer = plan(&PlanInput::new(
        Point::from_polar(2.4, angle),
        Point::new(1.2, 0.0),
        d,
        0.0,
    ));
    assert_eq!(outer.expect("valid").word, "ST");
    let inner = plan(&PlanInput::new(
        Point::from_polar(0.6, angle),
        Point::new(1.2, 0.0),
        d,
        0.0,
    ));
    assert_eq!(inner.expect("valid").word, "TS");
}

/// The paper scenario: start (-1.375, -2.382), goal (-1.2, 0), hfov 60 deg, side 0.4 m.
fn paper(margin_deg: f64) -> keepsight_planner::SquarePlan {
    plan_for_square(&SquareInput {
        start: Point::new(-1.375, -2.382),
        goal: Point::new(-1.2, 0.0),
        half_hfov_rad: 30f64.to_radians(),
        side_m: 0.4,
        margin_rad: margin_deg.to_radians(),
        zigzag_q: 1.15,
    })
    .expect("the paper scenario plans")
}

#[test]
fn the_paper_scenario_with_the_whole_square_in_view() {
    for (margin_deg, length_m) in [(0.0, 4.06), (1.0, 4.24), (2.0, 4.44)] {
        let sq = paper(margin_deg);
        let what = format!("margin {margin_deg} deg: {sq:?}");
        assert!((sq.plan.length_m - length_m).abs() < 0.01, "{what}");
        assert!((0.93..=1.0).contains(&sq.r_min_m), "{what}");
        let d = d_eff_rad(30f64.to_radians(), 0.4, sq.r_min_m, margin_deg.to_radians());
        assert!((sq.d_eff_rad - d).abs() < 1e-15, "{what}");
        // The scan's choice is a minimum: nearby radii plan longer.
        for r_min_m in [sq.r_min_m - 0.02, sq.r_min_m + 0.02] {
            let d_rad = d_eff_rad(30f64.to_radians(), 0.4, r_min_m, margin_deg.to_radians());
            let start = Point::new(-1.375, -2.382);
            let other = plan(&PlanInput::new(
                start,
                Point::new(-1.2, 0.0),
                d_rad,
                r_min_m,
            ));
            assert!(other.expect("valid").length_m > sq.plan.length_m, "{what}");
        }
    }
}

#[test]
fn d_eff_keeps_the_whole_square_in_view() {
    // At r_min the square's half-width atan(s / 2r) plus D_eff plus the margin is the
    // half FOV, and farther out the square takes less.
    let (half, side, margin) = (30f64.to_radians(), 0.4, 1f64.to_radians());
    let d = d_eff_rad(half, side, 1.0, margin);
    assert!((d + (0.2f64).atan() + margin - half).abs() < 1e-15);
    assert!(d_eff_rad(half, side, 2.0, margin) > d);
}

#[test]
fn bad_inputs_are_errors() {
    let g = Point::new(1.2, 0.0);
    let p = Point::new(2.0, 1.0);
    let cases = [
        PlanInput::new(Point::new(f64::NAN, 0.0), g, 0.5, 0.0),
        PlanInput::new(p, g, 0.0, 0.0),
        PlanInput::new(p, g, FRAC_PI_2, 0.0),
        PlanInput::new(p, g, 0.5, -0.1),
        PlanInput::new(p, g, 0.5, 1.5),
        PlanInput::new(Point::new(0.0, 0.0), g, 0.5, 0.0),
        PlanInput {
            zigzag_q: 1.0,
            ..PlanInput::new(p, g, 0.5, 0.5)
        },
    ];
    for input in cases {
        assert!(plan(&input).is_err(), "{input:?}");
    }
    let too_big = SquareInput {
        start: p,
        goal: g,
        half_hfov_rad: 0.1,
        side_m: 2.0,
        margin_rad: 0.0,
        zigzag_q: 1.15,
    };
    assert!(matches!(
        plan_for_square(&too_big),
        Err(PlanError::NoHalfAngle { .. })
    ));
}

#[test]
fn the_start_at_the_goal_is_an_empty_plan() {
    let at = Point::new(-1.2, 0.3);
    let p = plan(&PlanInput::new(at, at, 0.5, 0.2)).expect("valid");
    assert_eq!(
        (p.length_m, p.driven_length_m, p.word.as_str()),
        (0.0, 0.0, "")
    );
    let samples = keepsight_planner::sample_path(&p, 0.01).expect("a valid step");
    assert_eq!(samples.len(), 1);
    assert_eq!(samples[0].at, at);
}
