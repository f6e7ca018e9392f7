//! The shortest-path tracker in a pure kinematic simulation (tests/common/sim.rs).

mod common;

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3, PI};

use common::sim::{Noise, Pose, Run, run};
use keepsight_planner::{
    PlanInput, Point, SquareInput, TrackerGoal, TrackerParams, plan, plan_for_square,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

struct Case {
    name: String,
    params: TrackerParams,
    start: Pose,
    goal: TrackerGoal,
}

struct Outcome {
    l_star_m: f64,
    word: String,
    run: Run,
}

fn goal_point(g: &TrackerGoal) -> Point {
    Point::from_polar(g.r_m, g.theta_rad)
}

fn simulate(c: &Case, noise: Option<Noise>) -> Outcome {
    let p = plan(&PlanInput {
        start: Point::new(c.start.x_m, c.start.y_m),
        goal: goal_point(&c.goal),
        d_rad: c.params.d_rad,
        r_min_m: c.params.r_min_m,
        zigzag_q: c.params.zigzag_q,
    })
    .expect("a plan");
    Outcome {
        l_star_m: p.length_m,
        word: p.word,
        run: run(c.params, c.start, c.goal, noise),
    }
}

fn print_table(title: &str, cases: &[Case], outcomes: &[Outcome]) {
    println!("{title}");
    println!(
        "| start | D deg | r_min m | word | L* m | driven m | ratio | reversals | pos err mm | head err deg | max|phi|-D deg | time s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (c, o) in cases.iter().zip(outcomes) {
        let r = &o.run;
        println!(
            "| {} | {:.2} | {:.3} | {} | {:.4} | {:.4} | {:.4} | {} | {:.3} | {:.3} | {:+.3} | {:.1} |",
            c.name,
            c.params.d_rad.to_degrees(),
            c.params.r_min_m,
            o.word,
            o.l_star_m,
            r.driven_m,
            r.driven_m / o.l_star_m,
            r.reversals,
            r.position_error_m * 1e3,
            r.heading_error_rad.to_degrees(),
            (r.max_abs_phi_rad - c.params.d_rad).to_degrees(),
            r.time_s,
        );
        println!("   at max phi {:?}", r.at_max_phi);
    }
}

fn paper_case(name: String, start: Pose, margin_deg: f64) -> Case {
    let goal = TrackerGoal {
        r_m: 1.2,
        theta_rad: PI,
        psi_rad: 0.0,
    };
    let sq = plan_for_square(&SquareInput {
        start: Point::new(start.x_m, start.y_m),
        goal: goal_point(&goal),
        half_hfov_rad: 30f64.to_radians(),
        side_m: 0.4,
        margin_rad: margin_deg.to_radians(),
        zigzag_q: 1.15,
    })
    .expect("a square plan");
    Case {
        name,
        params: TrackerParams::new(sq.d_eff_rad, sq.r_min_m),
        start,
        goal,
    }
}

fn table_cases() -> Vec<Case> {
    let goal = TrackerGoal {
        r_m: 1.2,
        theta_rad: 0.0,
        psi_rad: PI,
    };
    let rows = [
        (25.0, 2.0, FRAC_PI_3),
        (25.0, 1.5, FRAC_PI_2),
        (25.0, 2.2, 2.5),
        (30.0, 2.0, FRAC_PI_3),
        (30.0, 1.5, FRAC_PI_2),
        (30.0, 2.2, 2.5),
    ];
    rows.iter()
        .map(|&(d_deg, r_m, theta_rad): &(f64, f64, f64)| {
            let start = Pose {
                x_m: r_m * theta_rad.cos(),
                y_m: r_m * theta_rad.sin(),
                psi_rad: theta_rad + PI,
            };
            Case {
                name: format!("({r_m}, {theta_rad:.3})"),
                params: TrackerParams::new(f64::to_radians(d_deg), 0.1),
                start,
                goal,
            }
        })
        .collect()
}

fn random_cases(n: usize, seed: u64) -> Vec<Case> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let r_m: f64 = rng.random_range(1.0..3.0);
            let theta_rad = PI + rng.random_range(-80f64..80.0).to_radians();
            let phi_rad = rng.random_range(-8f64..8.0).to_radians();
            let start = Pose {
                x_m: r_m * theta_rad.cos(),
                y_m: r_m * theta_rad.sin(),
                psi_rad: PI + theta_rad - phi_rad,
            };
            paper_case(format!("({:.3}, {:.3})", start.x_m, start.y_m), start, 2.0)
        })
        .collect()
}

#[test]
fn explore() {
    let mut cases = table_cases();
    cases.push(paper_case(
        "paper".into(),
        Pose {
            x_m: -1.375,
            y_m: -2.382,
            psi_rad: 60f64.to_radians(),
        },
        2.0,
    ));
    cases.extend(random_cases(30, 29));
    let outcomes: Vec<Outcome> = cases.iter().map(|c| simulate(c, None)).collect();
    print_table("noiseless", &cases, &outcomes);
}
