//! What the tracker reads off a plan at the robot's position: the direction, the bearing
//! the current piece holds and how far the next stop is.

use crate::types::{Piece, Plan};

/// The current segment of a plan (docs/control.md §9.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Segment {
    /// +1: forward (r falls), -1: backward (r grows).
    pub s_v: f64,
    /// |bearing| the piece holds at the robot: asin(d / r) on S, D on T and on the arc's
    /// zigzags.
    pub beta_rad: f64,
    /// Whether the piece is an S (its bearing changes along it: the law feeds that forward).
    pub straight: bool,
    /// Path length to the next stop (the next cusp, the arc's first turn, or the goal),
    /// metres.
    pub to_stop_m: f64,
    /// On the boundary arc: the radius of its zigzags' outer turn q r_min, metres.
    pub arc_outer_m: Option<f64>,
    /// On an S: the distance of its line from the landmark, metres (0 on a T).
    pub d_m: f64,
    /// Whether this piece is the plan's last (it ends at the goal).
    pub last: bool,
}

/// The segment of `plan` the robot at radius `r_m` is on. A first piece shorter than
/// `stop_tolerance_m` that ends in a cusp counts as driven: the segment is the one after
/// the cusp. None when the plan has no piece left (the start is the goal).
pub(crate) fn current_segment(plan: &Plan, r_m: f64, stop_tolerance_m: f64) -> Option<Segment> {
    let d_rad = plan.d_rad;
    let pieces = &plan.pieces;
    let mut i = 0;
    while i < pieces.len() {
        match pieces[i] {
            Piece::Cusp { .. } => i += 1,
            p if matches!(pieces.get(i + 1), Some(Piece::Cusp { .. }))
                && p.length_m(d_rad) <= stop_tolerance_m =>
            {
                i += 2
            }
            _ => break,
        }
    }
    let rest = pieces.get(i..)?;
    let first = rest.first()?;
    let last = rest.len() == 1;
    let to_next_cusp_m: f64 = rest
        .iter()
        .take_while(|p| !matches!(p, Piece::Cusp { .. } | Piece::BoundaryArc { .. }))
        .map(|p| p.length_m(d_rad))
        .sum();
    let segment = match *first {
        Piece::Straight { from, to, d_m } => Segment {
            s_v: if to.r_m() < from.r_m() { 1.0 } else { -1.0 },
            beta_rad: (d_m / r_m.max(d_m)).clamp(0.0, 1.0).asin().min(d_rad),
            straight: true,
            to_stop_m: to_next_cusp_m,
            arc_outer_m: None,
            d_m,
            last,
        },
        Piece::Spiral { r0_m, r_end_m, .. } => Segment {
            s_v: if r_end_m < r0_m { 1.0 } else { -1.0 },
            beta_rad: d_rad,
            straight: false,
            to_stop_m: to_next_cusp_m,
            arc_outer_m: None,
            d_m: 0.0,
            last,
        },
        Piece::BoundaryArc {
            r_min_m, zigzag_q, ..
        } => Segment {
            // The first zigzag leg: out on T from r_min to q r_min, then a turn.
            s_v: -1.0,
            beta_rad: d_rad,
            straight: false,
            to_stop_m: (zigzag_q - 1.0) * r_min_m / d_rad.cos(),
            arc_outer_m: Some(zigzag_q * r_min_m),
            d_m: 0.0,
            last,
        },
        Piece::Cusp { .. } => return None,
    };
    Some(segment)
}

impl Segment {
    /// The T of direction `s_v` at the bearing `beta_rad`, `to_stop_m` from its stop.
    pub(crate) fn spiral(s_v: f64, beta_rad: f64, to_stop_m: f64) -> Self {
        Self {
            s_v,
            beta_rad,
            straight: false,
            to_stop_m,
            arc_outer_m: None,
            d_m: 0.0,
            last: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{PlanInput, Point, plan};

    fn plan_from(r_m: f64, theta_rad: f64, r_min_m: f64) -> Plan {
        let input = PlanInput::new(
            Point::from_polar(r_m, theta_rad),
            Point::new(1.2, 0.0),
            25f64.to_radians(),
            r_min_m,
        );
        plan(&input).expect("valid")
    }

    #[test]
    fn a_t_star_t_starts_forward_at_the_edge_and_stops_at_the_cusp() {
        let p = plan_from(2.0, std::f64::consts::FRAC_PI_3, 0.0);
        assert_eq!(p.word, "T*T");
        let s = current_segment(&p, 2.0, 5e-4).expect("a segment");
        assert_eq!(s.s_v, 1.0);
        assert_eq!(s.beta_rad, p.d_rad);
        assert!(!s.straight);
        let r_cusp_m = p.r_cusp_m.expect("a cusp");
        assert!((s.to_stop_m - (2.0 - r_cusp_m) / p.d_rad.cos()).abs() < 1e-9);
    }

    #[test]
    fn a_straight_start_holds_asin_d_over_r() {
        let p = plan_from(1.5, std::f64::consts::FRAC_PI_2, 0.0);
        assert_eq!(p.word, "ST*T");
        let Piece::Straight { d_m, .. } = p.pieces[0] else {
            panic!("{p:?}")
        };
        let s = current_segment(&p, 1.5, 5e-4).expect("a segment");
        assert!(s.straight && s.s_v == 1.0);
        assert!((s.beta_rad - (d_m / 1.5).asin()).abs() < 1e-12);
    }

    #[test]
    fn at_the_inner_radius_the_arc_starts_outward() {
        // Far round the landmark with r_min: T*A*T; from r_min itself the arc comes first.
        let p = plan_from(2.2, 2.6, 0.5);
        assert_eq!(p.word, "T*A*T", "{p:?}");
        let at_rmin = plan_from(0.5, 2.0, 0.5);
        let s = current_segment(&at_rmin, 0.5, 5e-4).expect("a segment");
        assert_eq!(s.s_v, -1.0, "{at_rmin:?}");
        let q = match at_rmin.pieces[0] {
            Piece::BoundaryArc { zigzag_q, .. } => zigzag_q,
            other => panic!("{other:?}"),
        };
        assert_eq!(s.arc_outer_m, Some(q * 0.5));
    }

    #[test]
    fn a_cusp_within_the_stop_tolerance_counts_as_reached() {
        let p = plan_from(2.0, std::f64::consts::FRAC_PI_3, 0.0);
        let r_cusp_m = p.r_cusp_m.expect("a cusp");
        // Just before the cusp on the first spiral: 0.3 mm of it left.
        let Piece::Spiral {
            r0_m,
            theta0_rad,
            sign,
            ..
        } = p.pieces[0]
        else {
            panic!("{p:?}")
        };
        let r_m = r_cusp_m + 0.3e-3 * p.d_rad.cos();
        let theta_rad = theta0_rad + sign * p.d_rad.tan() * (r_m / r0_m).ln();
        let near = plan_from(r_m, theta_rad, 0.0);
        assert!(near.word.starts_with("T*"), "{near:?}");
        let s = current_segment(&near, r_m, 5e-4).expect("a segment");
        assert_eq!(s.s_v, -1.0, "{near:?}");
        let far = current_segment(&near, r_m, 1e-4).expect("a segment");
        assert_eq!(far.s_v, 1.0, "{near:?}");
    }
}
