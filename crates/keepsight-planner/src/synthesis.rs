//! The synthesis: the shortest of the monotone, cusp, boundary-arc and through-the-landmark
//! candidates over both windings (docs/control.md, "Shortest paths that keep the landmark
//! in view"; Bhattacharya, Murrieta-Cid & Hutchinson, IEEE T-RO 23(1) 2007; Salaris et al.,
//! IEEE T-RO 26(2) 2010).

use std::f64::consts::{FRAC_PI_2, TAU};

use crate::build::Builder;
use crate::primitives::{
    boundary_arc_length_m, cusp_angle_rad, cusp_length_m, cusp_radius_m, monotone_distance_m,
    monotone_length_m, through_angle_rad,
};
use crate::types::{Piece, Plan, PlanError, PlanInput, Point};

/// The word of a plan whose infimum goes through the landmark.
pub const THROUGH: &str = "through";

/// What a candidate path looks like; the numbers fix it completely.
#[derive(Debug, Clone, Copy)]
enum Shape {
    /// In or out without reversing, line distance d.
    Monotone { dist_m: f64 },
    /// In to r_m, cusp, out.
    Cusp { r_cusp_m: f64 },
    /// In to r_min, the arc along it, out.
    Boundary { r_min_m: f64, arc_rad: f64 },
    /// In to the landmark and out (the infimum when no path with r > 0 reaches the goal).
    Through,
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    shape: Shape,
    winding: f64,
    angle_rad: f64,
    length_m: f64,
}

/// The shortest feasible path from `input.start` to `input.goal` (its infimum L* and the
/// pieces realising it): the minimum over the monotone piece, the cusp path (bisection on
/// r_m), the arc along r_min (or the path through the landmark when r_min = 0), for both
/// windings Delta theta and 2 pi - Delta theta.
pub fn plan(input: &PlanInput) -> Result<Plan, PlanError> {
    validate(input)?;
    let best = all_candidates(input).into_iter().reduce(|b, c| {
        if c.length_m < b.length_m * (1.0 - 1e-12) {
            c
        } else {
            b
        }
    });
    // Every angle has a candidate: monotone up to k ln(b/a), cusp above f(min(r_P, r_G))
    // (which is below k ln(b/a)) up to f(r_min), the arc or the landmark beyond.
    let best = best.ok_or(PlanError::NoPath)?;
    Ok(build(input, best))
}

/// Every candidate [`plan`] chooses from (monotone, cusp, boundary arc or through, for
/// each winding), built, shortest first: the first is [`plan`]'s answer (up to ties). A
/// tracker uses the others to keep its word and winding while a different one is only
/// marginally shorter (docs/control.md §9).
pub fn plan_alternatives(input: &PlanInput) -> Result<Vec<Plan>, PlanError> {
    validate(input)?;
    let mut plans: Vec<Plan> = all_candidates(input)
        .into_iter()
        .map(|c| build(input, c))
        .collect();
    if plans.is_empty() {
        return Err(PlanError::NoPath);
    }
    plans.sort_by(|a, b| a.length_m.total_cmp(&b.length_m));
    Ok(plans)
}

/// The candidates of both windings, in the order winding +1 then -1.
fn all_candidates(input: &PlanInput) -> Vec<Candidate> {
    let (r_p, r_g) = (input.start.r_m(), input.goal.r_m());
    let delta = (input.goal.theta_rad() - input.start.theta_rad()).rem_euclid(TAU);
    let mut out = Vec::new();
    for (winding, angle_rad) in [(1.0, delta), (-1.0, TAU - delta)] {
        out.extend(
            candidates(r_p, r_g, angle_rad, input.d_rad, input.r_min_m)
                .into_iter()
                .map(|c| Candidate { winding, ..c }),
        );
    }
    out
}

fn candidates(r_p: f64, r_g: f64, angle_rad: f64, d_rad: f64, r_min_m: f64) -> Vec<Candidate> {
    let mut out = Vec::new();
    let mut push = |shape, length_m: f64| {
        if length_m.is_finite() {
            out.push(Candidate {
                shape,
                winding: 1.0,
                angle_rad,
                length_m,
            });
        }
    };
    let (a, b) = (r_p.min(r_g), r_p.max(r_g));
    if let Some(dist_m) = monotone_distance_m(a, b, angle_rad, d_rad) {
        push(
            Shape::Monotone { dist_m },
            monotone_length_m(a, b, dist_m, d_rad),
        );
    }
    if let Some(r_cusp_m) = cusp_radius_m(angle_rad, r_p, r_g, r_min_m, d_rad) {
        push(
            Shape::Cusp { r_cusp_m },
            cusp_length_m(r_cusp_m, r_p, r_g, d_rad),
        );
    }
    if r_min_m > 0.0 {
        let halves_rad = cusp_angle_rad(r_min_m, r_p, r_g, d_rad);
        if angle_rad > halves_rad {
            let arc_rad = angle_rad - halves_rad;
            push(
                Shape::Boundary { r_min_m, arc_rad },
                cusp_length_m(r_min_m, r_p, r_g, d_rad)
                    + boundary_arc_length_m(r_min_m, arc_rad, d_rad),
            );
        }
    } else if angle_rad >= through_angle_rad(d_rad) {
        push(Shape::Through, r_p + r_g);
    }
    out
}

fn build(input: &PlanInput, c: Candidate) -> Plan {
    let (r_p, r_g) = (input.start.r_m(), input.goal.r_m());
    let d_rad = input.d_rad;
    let mut b = Builder::new(input.start.theta_rad(), c.winding, d_rad, r_p.max(r_g));
    let mut r_cusp_m = None;
    let pieces = match c.shape {
        Shape::Monotone { dist_m } => {
            b.monotone(r_p, r_g, dist_m);
            b.finish()
        }
        Shape::Cusp { r_cusp_m: r } => {
            r_cusp_m = Some(r);
            b.half_in(r_p, r);
            b.cusp(r);
            b.half_out(r, r_g);
            b.finish()
        }
        Shape::Boundary { r_min_m, arc_rad } => {
            r_cusp_m = Some(r_min_m);
            b.half_in(r_p, r_min_m);
            b.cusp(r_min_m);
            b.arc(r_min_m, arc_rad, input.zigzag_q);
            b.half_out(r_min_m, r_g);
            b.finish()
        }
        Shape::Through => {
            let origin = Point::new(0.0, 0.0);
            vec![
                Piece::Straight {
                    from: input.start,
                    to: origin,
                    d_m: 0.0,
                },
                Piece::Cusp { at: origin },
                Piece::Straight {
                    from: origin,
                    to: input.goal,
                    d_m: 0.0,
                },
            ]
        }
    };
    debug_assert!(
        matches!(c.shape, Shape::Through)
            || (pieces_angle_rad(&pieces, d_rad) - c.angle_rad).abs() < 1e-6,
        "pieces cover {} rad, wanted {}",
        pieces_angle_rad(&pieces, d_rad),
        c.angle_rad
    );
    let word = match c.shape {
        Shape::Through => THROUGH.to_string(),
        _ => pieces.iter().map(Piece::letter).collect(),
    };
    Plan {
        length_m: c.length_m,
        driven_length_m: pieces.iter().map(|p| p.length_m(d_rad)).sum(),
        word,
        start: input.start,
        goal: input.goal,
        winding: c.winding,
        angle_rad: c.angle_rad,
        r_cusp_m,
        d_rad,
        r_min_m: input.r_min_m,
        pieces,
    }
}

/// Polar angle the pieces cover (a check of the builder against the candidate).
fn pieces_angle_rad(pieces: &[Piece], d_rad: f64) -> f64 {
    pieces
        .iter()
        .map(|p| match *p {
            Piece::Straight { from, to, .. } => {
                let cross = from.x_m * to.y_m - from.y_m * to.x_m;
                let dot = from.x_m * to.x_m + from.y_m * to.y_m;
                cross.atan2(dot).abs()
            }
            Piece::Spiral { r0_m, r_end_m, .. } => {
                crate::primitives::spiral_angle_rad(r0_m, r_end_m, d_rad)
            }
            Piece::Cusp { .. } => 0.0,
            Piece::BoundaryArc {
                theta_from_rad,
                theta_to_rad,
                ..
            } => (theta_to_rad - theta_from_rad).abs(),
        })
        .sum()
}

fn validate(input: &PlanInput) -> Result<(), PlanError> {
    let finite = [
        (
            "the start",
            input.start.x_m.is_finite() && input.start.y_m.is_finite(),
        ),
        (
            "the goal",
            input.goal.x_m.is_finite() && input.goal.y_m.is_finite(),
        ),
        ("the FOV half-angle", input.d_rad.is_finite()),
        ("the inner radius", input.r_min_m.is_finite()),
        ("the zigzag ratio", input.zigzag_q.is_finite()),
    ];
    if let Some((what, _)) = finite.iter().find(|(_, ok)| !ok) {
        return Err(PlanError::NotFinite(what));
    }
    if !(input.d_rad > 0.0 && input.d_rad < FRAC_PI_2) {
        return Err(PlanError::HalfAngle(input.d_rad));
    }
    if input.r_min_m < 0.0 {
        return Err(PlanError::InnerRadius(input.r_min_m));
    }
    if input.zigzag_q <= 1.0 {
        return Err(PlanError::ZigzagRatio(input.zigzag_q));
    }
    for (which, p) in [("start", input.start), ("goal", input.goal)] {
        let r_m = p.r_m();
        if r_m <= 0.0 || r_m < input.r_min_m {
            return Err(PlanError::InsideInnerRadius {
                which,
                r_m,
                r_min_m: input.r_min_m,
            });
        }
    }
    Ok(())
}
