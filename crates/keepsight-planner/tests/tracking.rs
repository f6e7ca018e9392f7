//! The shortest-path tracker in a pure kinematic simulation (tests/common/sim.rs: exact
//! unicycle integration at 1 kHz, the tracker at 30 Hz with a zero-order hold, phi from the
//! true pose): from the reference table's starts, the paper scenario and 30 seeded random
//! starts it must reach the goal (<= 3 mm, <= 0.5 deg) with |phi| <= D and r >= r_min on
//! the whole run (to the tolerances below), drive at most 1.05 L* where the optimum needs
//! no boundary zigzag and 1.15 L* where it does, and reverse little. Run with
//! `--nocapture` to see the tables.
//!
//! Tolerances: without noise |phi| may exceed D by 0.01 deg (the hold's discretisation;
//! measured below 0.001 deg) and r may not go below r_min at all; with noise (1 mm on r,
//! 0.2 deg on phi) |phi| may exceed D by 0.3 deg (the servo follows the noisy bearing;
//! measured up to 0.18 deg) and r may fall 3 mm (3 sigma of r) below r_min. Reversals:
//! one per cusp of the optimum and two per zigzag of its boundary arc, plus 2 to spare
//! without noise and 4 with it (at r_min = 0.1 m the noise is 1 % of r and costs a zigzag).

mod common;

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3, PI};

use common::sim::{Noise, Pose, Run, run};
use keepsight_planner::{
    Piece, Plan, PlanInput, Point, SquareInput, TrackerGoal, TrackerParams, plan, plan_for_square,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// The brief's measurement noise: 1 mm on r, 0.2 deg on phi.
const NOISE: Noise = Noise {
    r_m: 1e-3,
    tangential_m: 0.0,
    phi_rad: 0.2 * PI / 180.0,
    seed: 1,
};

struct Case {
    name: String,
    params: TrackerParams,
    start: Pose,
    goal: TrackerGoal,
}

struct Outcome {
    /// The optimum from the start with the tracker's D and r_min.
    optimum: Plan,
    run: Run,
}

impl Outcome {
    fn ratio(&self) -> f64 {
        self.run.driven_m / self.optimum.length_m
    }

    fn zigzags(&self) -> u32 {
        self.optimum
            .pieces
            .iter()
            .map(|p| match p {
                Piece::BoundaryArc { zigzags, .. } => *zigzags,
                _ => 0,
            })
            .sum()
    }
}

fn goal_point(g: &TrackerGoal) -> Point {
    Point::from_polar(g.r_m, g.theta_rad)
}

fn simulate(c: &Case, noise: Option<Noise>) -> Outcome {
    let optimum = plan(&PlanInput {
        start: Point::new(c.start.x_m, c.start.y_m),
        goal: goal_point(&c.goal),
        d_rad: c.params.d_rad,
        r_min_m: c.params.r_min_m,
        zigzag_q: c.params.zigzag_q,
    })
    .expect("a plan");
    Outcome {
        optimum,
        run: run(c.params, c.start, c.goal, noise),
    }
}

fn print_table(title: &str, cases: &[Case], outcomes: &[Outcome]) {
    println!("\n{title}");
    println!(
        "| start (x, y) m | D deg | r_min m | word | L* m | driven m | ratio | reversals | zigzags in L* | pos err mm | heading err deg | max abs(phi) - D deg | min r - r_min mm | time s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (c, o) in cases.iter().zip(outcomes) {
        let r = &o.run;
        println!(
            "| {} | {:.2} | {:.3} | {} | {:.4} | {:.4} | {:.4} | {} | {} | {:.2} | {:.3} | {:+.4} | {:+.2} | {:.1} |",
            c.name,
            c.params.d_rad.to_degrees(),
            c.params.r_min_m,
            o.optimum.word,
            o.optimum.length_m,
            r.driven_m,
            o.ratio(),
            r.reversals,
            o.zigzags(),
            r.position_error_m * 1e3,
            r.heading_error_rad.to_degrees(),
            (r.max_abs_phi_rad - c.params.d_rad).to_degrees(),
            (r.min_r_m - c.params.r_min_m) * 1e3,
            r.time_s,
        );
    }
    let worst = |f: &dyn Fn(&Outcome) -> f64| outcomes.iter().map(f).fold(f64::MIN, f64::max);
    let zig = |o: &&Outcome| o.zigzags() > 0;
    let ratio_of = |pick: bool| {
        outcomes
            .iter()
            .filter(|o| zig(o) == pick)
            .map(Outcome::ratio)
            .fold(f64::NAN, f64::max)
    };
    println!(
        "worst: ratio {:.4} without zigzag, {:.4} with; position {:.2} mm; heading {:.3} deg; |phi| - D {:+.4} deg; deepest inside r_min {:.2} mm; reversals {} in total",
        ratio_of(false),
        ratio_of(true),
        worst(&|o| o.run.position_error_m) * 1e3,
        worst(&|o| o.run.heading_error_rad).to_degrees(),
        worst(&|o| o.run.max_abs_phi_rad - o.optimum.d_rad).to_degrees(),
        worst(&|o| o.optimum.r_min_m - o.run.min_r_m).max(0.0) * 1e3,
        outcomes.iter().map(|o| o.run.reversals).sum::<u32>(),
    );
}

/// Checks every outcome; `phi_tol_deg`, `r_tol_m` and `spare` (reversals beyond those of
/// the optimum) as in the module comment.
fn check(cases: &[Case], outcomes: &[Outcome], phi_tol_deg: f64, r_tol_m: f64, spare: u32) {
    for (c, o) in cases.iter().zip(outcomes) {
        let r = &o.run;
        let what = format!("{} ({}): {r:?}", c.name, o.optimum.word);
        assert!(r.done, "not done: {what}");
        assert!(r.position_error_m <= 3e-3, "position: {what}");
        assert!(
            r.heading_error_rad <= 0.5f64.to_radians(),
            "heading: {what}"
        );
        assert!(
            r.max_abs_phi_rad <= c.params.d_rad + phi_tol_deg.to_radians(),
            "out of the cone: {what}"
        );
        assert!(
            r.min_r_m >= c.params.r_min_m - r_tol_m,
            "inside r_min: {what}"
        );
        let limit = if o.zigzags() > 0 { 1.15 } else { 1.05 };
        assert!(o.ratio() <= limit, "ratio {}: {what}", o.ratio());
        // One reversal per cusp of the optimum, two per zigzag of its arc, and spare.
        let cusps = o.optimum.word.matches('*').count() as u32;
        assert!(
            r.reversals <= cusps + 2 * o.zigzags() + spare,
            "{} reversals: {what}",
            r.reversals
        );
        // The tracker's own count: the same, or one more when its last reversal falls on
        // the goal (no motion follows it).
        assert!(
            (r.reversals..=r.reversals + 1).contains(&r.tracker_reversals),
            "{what}"
        );
    }
}

fn paper_goal() -> TrackerGoal {
    // configs/paper.toml: goal (x, y, psi) = (-1.2, 0, 0 deg), facing the landmark.
    TrackerGoal {
        r_m: 1.2,
        theta_rad: PI,
        psi_rad: 0.0,
    }
}

/// A start in the paper's geometry: D_eff and r_min of the shortest plan for the 0.4 m LED
/// square in a 60 deg camera with a 2 deg margin.
fn paper_case(name: String, start: Pose) -> Case {
    let goal = paper_goal();
    let sq = plan_for_square(&SquareInput {
        start: Point::new(start.x_m, start.y_m),
        goal: goal_point(&goal),
        half_hfov_rad: 30f64.to_radians(),
        side_m: 0.4,
        margin_rad: 2f64.to_radians(),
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

fn paper_scenario() -> Case {
    paper_case(
        "paper (-1.375, -2.382)".into(),
        Pose {
            x_m: -1.375,
            y_m: -2.382,
            psi_rad: 60f64.to_radians(),
        },
    )
}

/// The reference table's six starts (goal (1.2, 0) facing the landmark, point landmark),
/// with r_min = 0.1 m: the tracker needs r_min > 0, and below the rows' cusp radii it only
/// changes the "through" row (into [S]T*A*T[S]).
fn table_cases() -> Vec<Case> {
    let goal = TrackerGoal {
        r_m: 1.2,
        theta_rad: 0.0,
        psi_rad: PI,
    };
    let rows: [(f64, f64, f64); 6] = [
        (25.0, 2.0, FRAC_PI_3),
        (25.0, 1.5, FRAC_PI_2),
        (25.0, 2.2, 2.5),
        (30.0, 2.0, FRAC_PI_3),
        (30.0, 1.5, FRAC_PI_2),
        (30.0, 2.2, 2.5),
    ];
    rows.iter()
        .map(|&(d_deg, r_m, theta_rad)| Case {
            name: format!("r {r_m}, theta {theta_rad:.3}"),
            params: TrackerParams::new(d_deg.to_radians(), 0.1),
            // Facing the landmark.
            start: Pose {
                x_m: r_m * theta_rad.cos(),
                y_m: r_m * theta_rad.sin(),
                psi_rad: theta_rad + PI,
            },
            goal,
        })
        .collect()
}

/// Seeded starts on the LEDs' side of the paper's landmark: r in [1, 3] m, theta within
/// 80 deg of the goal's, the landmark within 8 deg of the optical axis.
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
            paper_case(format!("({:.3}, {:.3})", start.x_m, start.y_m), start)
        })
        .collect()
}

/// Seeded starts around a point landmark: D in [20, 35] deg, r_min = 0.1 m, goal (1.2, 0)
/// facing the landmark, start r in [0.5, 3] m at any polar angle, the landmark within D / 2
/// of the optical axis: every kind of word (S, ST, TS, T*T, ST*T, T*TS, ST*TS, arcs).
fn point_landmark_cases(n: usize, seed: u64) -> Vec<Case> {
    let mut rng = StdRng::seed_from_u64(seed);
    let goal = TrackerGoal {
        r_m: 1.2,
        theta_rad: 0.0,
        psi_rad: PI,
    };
    (0..n)
        .map(|_| {
            let d_rad = rng.random_range(20f64..35.0).to_radians();
            let r_m: f64 = rng.random_range(0.5..3.0);
            let theta_rad: f64 = rng.random_range(-PI..PI);
            let phi_rad = rng.random_range(-0.5..0.5) * d_rad;
            Case {
                name: format!("r {r_m:.3}, theta {theta_rad:.3}"),
                params: TrackerParams::new(d_rad, 0.1),
                start: Pose {
                    x_m: r_m * theta_rad.cos(),
                    y_m: r_m * theta_rad.sin(),
                    psi_rad: PI + theta_rad - phi_rad,
                },
                goal,
            }
        })
        .collect()
}

fn run_all(title: &str, cases: &[Case], noise: Option<Noise>) -> Vec<Outcome> {
    let outcomes: Vec<Outcome> = cases.iter().map(|c| simulate(c, noise)).collect();
    print_table(title, cases, &outcomes);
    outcomes
}

#[test]
fn from_the_reference_table_starts_it_drives_within_5_percent_of_l_star() {
    let cases = table_cases();
    let outcomes = run_all("reference table starts, no noise", &cases, None);
    check(&cases, &outcomes, 0.01, 0.0, 2);
    // The rows whose optimum is T*T or ST*T take exactly their one cusp.
    for o in &outcomes {
        if !o.optimum.word.contains('A') {
            assert_eq!(o.run.reversals, 1, "{:?}", o.run);
        }
    }
}

#[test]
fn the_paper_scenario_reaches_the_goal_near_l_star() {
    let cases = [paper_scenario()];
    // D_eff 16.45 deg at r_min 0.979 m (docs/control.md §8.6).
    assert!((cases[0].params.d_rad.to_degrees() - 16.45).abs() < 0.01);
    assert!((cases[0].params.r_min_m - 0.979).abs() < 1e-3);
    let outcomes = run_all("paper scenario, no noise", &cases, None);
    check(&cases, &outcomes, 0.01, 0.0, 2);
    assert_eq!(outcomes[0].optimum.word, "T*A*T");
    // L* 4.435 m with the 2 deg margin (docs/control.md §8.6), against 5.82 m for the
    // five-mode law.
    assert!((outcomes[0].optimum.length_m - 4.435).abs() < 2e-3);
}

#[test]
fn thirty_seeded_random_starts_reach_the_goal_near_l_star() {
    let cases = random_cases(30, 29);
    let outcomes = run_all("30 seeded random starts, no noise", &cases, None);
    check(&cases, &outcomes, 0.01, 0.0, 2);
    // The set exercises both kinds of optimum.
    assert!(outcomes.iter().any(|o| o.zigzags() == 0));
    assert!(outcomes.iter().any(|o| o.zigzags() > 0));
}

#[test]
fn thirty_seeded_random_point_landmark_starts_reach_the_goal_near_l_star() {
    let cases = point_landmark_cases(30, 3);
    let outcomes = run_all("30 seeded point-landmark starts, no noise", &cases, None);
    check(&cases, &outcomes, 0.01, 0.0, 2);
    assert!(outcomes.iter().filter(|o| o.zigzags() == 0).count() >= 10);
}

#[test]
fn with_noise_on_r_and_phi_every_start_still_converges_in_view() {
    let mut cases = table_cases();
    cases.push(paper_scenario());
    cases.extend(random_cases(30, 29));
    cases.extend(point_landmark_cases(30, 3));
    for seed in 1..=4 {
        let outcomes = run_all(
            &format!("with noise (1 mm on r, 0.2 deg on phi, seed {seed})"),
            &cases,
            Some(Noise { seed, ..NOISE }),
        );
        check(&cases, &outcomes, 0.3, 3e-3, 4);
    }
}
