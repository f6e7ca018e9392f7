//! A planned path as points, every so many centimetres (for drawing, and for checking that
//! a plan is feasible).

use crate::types::{Piece, Plan, PlanError, Point};

/// Most samples [`sample_path`] will make.
const MAX_SAMPLES: f64 = 1e7;

/// One point of a sampled path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    /// Position, metres.
    pub at: Point,
    /// Direction of travel along the piece, radians CCW from x (the analytic tangent).
    pub tangent_rad: f64,
    /// Index of the piece in [`Plan::pieces`] (a zigzag's legs share their arc's index).
    pub piece: usize,
}

/// The plan's pieces sampled at most `step_m` apart along each piece, each piece's two
/// ends included (so a join appears twice, once per piece, and cusps have no sample of
/// their own). The first sample is the start, the last the goal; a plan without pieces (the
/// start is the goal) is the start alone, with tangent 0.
pub fn sample_path(plan: &Plan, step_m: f64) -> Result<Vec<PathSample>, PlanError> {
    if !(step_m > 0.0 && step_m.is_finite() && plan.driven_length_m / step_m <= MAX_SAMPLES) {
        return Err(PlanError::SampleStep {
            step_m,
            length_m: plan.driven_length_m,
        });
    }
    let k = plan.d_rad.tan();
    let mut out = Vec::new();
    for (piece, p) in plan.pieces.iter().enumerate() {
        match *p {
            Piece::Straight { from, to, .. } => {
                let (dx, dy) = (to.x_m - from.x_m, to.y_m - from.y_m);
                let tangent_rad = dy.atan2(dx);
                let n = steps(dx.hypot(dy), step_m);
                out.extend((0..=n).map(|i| {
                    let t = i as f64 / n as f64;
                    PathSample {
                        at: Point::new(from.x_m + t * dx, from.y_m + t * dy),
                        tangent_rad,
                        piece,
                    }
                }));
            }
            Piece::Spiral {
                r0_m,
                theta0_rad,
                sign,
                r_end_m,
            } => spiral(
                &mut out,
                piece,
                k,
                step_m,
                (r0_m, theta0_rad, sign, r_end_m),
            ),
            Piece::Cusp { .. } => {}
            Piece::BoundaryArc {
                r_min_m,
                theta_from_rad,
                theta_to_rad,
                zigzag_q,
                zigzags,
            } => {
                let w = (theta_to_rad - theta_from_rad).signum();
                let leg_rad = k * zigzag_q.ln();
                let r_out_m = zigzag_q * r_min_m;
                for j in 0..zigzags {
                    let theta_rad = theta_from_rad + w * 2.0 * f64::from(j) * leg_rad;
                    spiral(&mut out, piece, k, step_m, (r_min_m, theta_rad, w, r_out_m));
                    let theta_rad = theta_rad + w * leg_rad;
                    spiral(
                        &mut out,
                        piece,
                        k,
                        step_m,
                        (r_out_m, theta_rad, -w, r_min_m),
                    );
                }
            }
        }
    }
    if out.is_empty() {
        out.push(PathSample {
            at: plan.start,
            tangent_rad: 0.0,
            piece: 0,
        });
    }
    Ok(out)
}

/// Samples of r(theta) = r0 exp(sign (theta - theta0) / k) from r0 to r_end, evenly in r
/// (evenly in arc length, which is |dr| / cos D).
fn spiral(
    out: &mut Vec<PathSample>,
    piece: usize,
    k: f64,
    step_m: f64,
    (r0_m, theta0_rad, sign, r_end_m): (f64, f64, f64, f64),
) {
    let cos_d = k.atan().cos();
    let n = steps((r_end_m - r0_m).abs() / cos_d, step_m);
    // Travel direction in theta: +1 when theta grows along the piece.
    let dir = sign * (r_end_m - r0_m).signum();
    out.extend((0..=n).map(|i| {
        let r_m = r0_m + (r_end_m - r0_m) * i as f64 / n as f64;
        let theta_rad = theta0_rad + sign * k * (r_m / r0_m).ln();
        // d(position)/d(theta) = r (sign / k e_r + e_theta), times the travel direction.
        let (er, et) = (dir * sign / k, dir);
        let (c, s) = (theta_rad.cos(), theta_rad.sin());
        PathSample {
            at: Point::from_polar(r_m, theta_rad),
            tangent_rad: (er * s + et * c).atan2(er * c - et * s),
            piece,
        }
    }));
}

fn steps(length_m: f64, step_m: f64) -> usize {
    ((length_m / step_m).ceil() as usize).max(1)
}
