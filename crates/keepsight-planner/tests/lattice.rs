//! The planner against an independent numerical optimum: a Dijkstra search over a
//! log-polar lattice of feasible moves (tests/common/lattice.rs), on 20 seeded random cases
//! and the paper scenario.
//!
//! Every lattice path is feasible, so a lattice length below the planner's L* would show
//! a shorter path than the planner's: it must never happen (to rounding). The lattice is
//! longer than the true optimum by its discretisation error, estimated as
//!
//!   eps(h) = h_rho (5 r_c / cos D + A / 2),
//!
//! with r_c the cusp radius (r_min on a boundary arc, min(r_P, r_G) without a cusp) and A
//! the arc's infimum length r_min |arc| / sin D: (i) the lattice's cusp must be a node
//! inside both ends' cones, up to 1.5 rho-steps deeper than the exact one, which costs
//! 2 (1.5 h_rho r_c) / cos D; (ii) each end joins the lattice through a node up to one
//! theta-step h_theta = h_rho tan D off its spiral, and making up that angle costs
//! dL/d(Delta theta) = r_c / sin D per radian: 2 h_rho r_c / cos D for both; (iii) the
//! lattice zigzags along r_min with q = e^{h_rho}, (q - 1) / ln q - 1 ~ h_rho / 2 of the
//! arc. So the planner is within eps(h) of the optimum; the lattice must be within eps(h)
//! of the planner (on these cases it stays within half of it), and refining the lattice
//! must close the gap (the total over the cases at least halves from 360 to 1440 nodes
//! per turn).

mod common;

use common::lattice::{Lattice, LatticeResult, shortest};
use keepsight_planner::{Piece, Plan, PlanInput, Point, d_eff_rad, plan};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn random_case(rng: &mut StdRng) -> PlanInput {
    let r_g = rng.random_range(0.5..2.0);
    let r_p = r_g * rng.random_range(0.3f64..3.0);
    let r_min_frac = rng.random_range(0.02f64.ln()..0.9f64.ln()).exp();
    PlanInput::new(
        Point::from_polar(r_p, rng.random_range(-3.2..3.2)),
        Point::from_polar(r_g, rng.random_range(-3.2..3.2)),
        rng.random_range(15f64..40.0).to_radians(),
        r_min_frac * r_p.min(r_g),
    )
}

/// The 20 seeded random cases and the paper scenario (D_eff and r_min = 0.95 m).
fn cases() -> Vec<PlanInput> {
    let mut rng = StdRng::seed_from_u64(29);
    let mut out: Vec<PlanInput> = (0..20).map(|_| random_case(&mut rng)).collect();
    let d_rad = d_eff_rad(30f64.to_radians(), 0.4, 0.95, 0.0);
    let (start, goal) = (Point::new(-1.375, -2.382), Point::new(-1.2, 0.0));
    out.push(PlanInput::new(start, goal, d_rad, 0.95));
    out
}

fn search(input: &PlanInput, n_theta: usize) -> LatticeResult {
    let r_hi_m = 1.1 * input.start.r_m().max(input.goal.r_m());
    let lattice = Lattice { n_theta, reach: 6 };
    shortest(
        lattice,
        input.start,
        input.goal,
        input.d_rad,
        input.r_min_m,
        r_hi_m,
    )
}

/// eps(h) of the module doc.
fn discretisation_m(input: &PlanInput, p: &Plan, h_rho: f64) -> f64 {
    let r_c = p
        .r_cusp_m
        .unwrap_or(input.start.r_m().min(input.goal.r_m()));
    let arc_inf_m: f64 = p
        .pieces
        .iter()
        .map(|piece| match *piece {
            Piece::BoundaryArc {
                r_min_m,
                theta_from_rad,
                theta_to_rad,
                ..
            } => r_min_m * (theta_to_rad - theta_from_rad).abs() / p.d_rad.sin(),
            _ => 0.0,
        })
        .sum();
    h_rho * (5.0 * r_c / p.d_rad.cos() + arc_inf_m / 2.0)
}

#[test]
fn the_lattice_never_beats_the_planner_and_comes_within_its_discretisation() {
    let mut words = Vec::new();
    for input in cases() {
        let p = plan(&input).expect("valid");
        let lat = search(&input, 720);
        let eps_m = discretisation_m(&input, &p, lat.h_rho);
        let gap_m = lat.length_m - p.length_m;
        eprintln!(
            "D {:5.1} deg r_P {:.3} r_G {:.3} r_min {:.3} {:8} L* {:.4} lattice {:.4} gap {:+.5} ({:+.2} %) eps {:.4} gap/eps {:.3} nodes {}",
            input.d_rad.to_degrees(),
            input.start.r_m(),
            input.goal.r_m(),
            input.r_min_m,
            p.word,
            p.length_m,
            lat.length_m,
            gap_m,
            100.0 * gap_m / p.length_m,
            eps_m,
            gap_m / eps_m,
            lat.nodes
        );
        let what = format!("{input:?}: {p:?}, lattice {lat:?}, eps {eps_m}");
        assert!(
            gap_m >= -1e-9 * p.length_m,
            "the lattice beats the planner: {what}"
        );
        assert!(
            gap_m <= eps_m,
            "the lattice stays farther than its error: {what}"
        );
        words.push(p.word);
    }
    // The cases cover the words that matter.
    for word in ["S", "T*T", "ST*T", "ST*TS", "T*A*T", "ST*A*TS"] {
        assert!(words.iter().any(|w| w == word), "no {word} among {words:?}");
    }
}

#[test]
fn refining_the_lattice_closes_the_gap_to_the_planner() {
    let (mut coarse_m, mut fine_m) = (0.0, 0.0);
    for input in cases() {
        let p = plan(&input).expect("valid");
        let (coarse, fine) = (search(&input, 360), search(&input, 1440));
        assert!(fine.length_m >= p.length_m * (1.0 - 1e-9), "{input:?}");
        coarse_m += coarse.length_m - p.length_m;
        fine_m += fine.length_m - p.length_m;
    }
    eprintln!("total gap: {coarse_m:.5} m at 360 nodes per turn, {fine_m:.5} m at 1440");
    assert!(fine_m < 0.5 * coarse_m, "{coarse_m} -> {fine_m}");
}
