//! Turns a chosen shape (monotone, cusp, boundary arc) into pieces at their positions.

use crate::primitives::{cusp_join_m, monotone_join_m, spiral_angle_rad, straight_angle_rad};
use crate::types::{Piece, Point};

/// Lays pieces end to end from the start, advancing the polar angle in the winding's
/// direction: the point at radius r is at theta_start + winding * phi.
pub(crate) struct Builder {
    theta_start_rad: f64,
    winding: f64,
    phi_rad: f64,
    d_rad: f64,
    /// Radii closer than this are the same (no zero-length pieces).
    tol_m: f64,
    pieces: Vec<Piece>,
}

impl Builder {
    pub(crate) fn new(theta_start_rad: f64, winding: f64, d_rad: f64, scale_m: f64) -> Self {
        Self {
            theta_start_rad,
            winding,
            phi_rad: 0.0,
            d_rad,
            tol_m: 1e-12 * scale_m,
            pieces: Vec::new(),
        }
    }

    fn theta_rad(&self) -> f64 {
        self.theta_start_rad + self.winding * self.phi_rad
    }

    fn point(&self, r_m: f64) -> Point {
        Point::from_polar(r_m, self.theta_rad())
    }

    /// S from radius `from_m` to `to_m` on the line at distance `dist_m`, turning in the
    /// winding's direction (towards the foot of the perpendicular when going in).
    pub(crate) fn straight(&mut self, from_m: f64, to_m: f64, dist_m: f64) {
        if (from_m - to_m).abs() <= self.tol_m {
            return;
        }
        let from = self.point(from_m);
        self.phi_rad += straight_angle_rad(dist_m, from_m.min(to_m), from_m.max(to_m));
        let to = self.point(to_m);
        self.pieces.push(Piece::Straight {
            from,
            to,
            d_m: dist_m,
        });
    }

    /// T from radius `from_m` to `to_m`, turning in the winding's direction.
    pub(crate) fn spiral(&mut self, from_m: f64, to_m: f64) {
        if (from_m - to_m).abs() <= self.tol_m {
            return;
        }
        let theta0_rad = self.theta_rad();
        self.phi_rad += spiral_angle_rad(from_m, to_m, self.d_rad);
        let outward = if to_m > from_m { 1.0 } else { -1.0 };
        self.pieces.push(Piece::Spiral {
            r0_m: from_m,
            theta0_rad,
            sign: self.winding * outward,
            r_end_m: to_m,
        });
    }

    /// A cusp at radius `r_m` (none at the very start, none twice in a row).
    pub(crate) fn cusp(&mut self, r_m: f64) {
        if matches!(self.pieces.last(), None | Some(Piece::Cusp { .. })) {
            return;
        }
        let at = self.point(r_m);
        self.pieces.push(Piece::Cusp { at });
    }

    /// The arc along r = r_min over `angle_rad`, as n zigzags of ratio
    /// q = exp(angle / (2 n k)) <= `q_max`, n the fewest that allow it.
    pub(crate) fn arc(&mut self, r_min_m: f64, angle_rad: f64, q_max: f64) {
        if angle_rad <= 1e-15 {
            return;
        }
        let k = self.d_rad.tan();
        let per_zigzag_rad = 2.0 * k * q_max.ln();
        let zigzags = (angle_rad / per_zigzag_rad).ceil().max(1.0);
        let zigzag_q = (angle_rad / (2.0 * zigzags * k)).exp();
        let theta_from_rad = self.theta_rad();
        self.phi_rad += angle_rad;
        self.pieces.push(Piece::BoundaryArc {
            r_min_m,
            theta_from_rad,
            theta_to_rad: self.theta_rad(),
            zigzag_q,
            zigzags: zigzags as u32,
        });
        self.cusp(r_min_m);
    }

    /// A monotone piece between `r_start_m` and `r_goal_m` with line distance `dist_m`:
    /// T on the inner part, S on the outer part, joined at r_j = d / sin D.
    pub(crate) fn monotone(&mut self, r_start_m: f64, r_goal_m: f64, dist_m: f64) {
        let (a, b) = (r_start_m.min(r_goal_m), r_start_m.max(r_goal_m));
        let r_j = monotone_join_m(dist_m, self.d_rad).clamp(a, b);
        if r_start_m >= r_goal_m {
            self.straight(b, r_j, dist_m);
            self.spiral(r_j, a);
        } else {
            self.spiral(a, r_j);
            self.straight(r_j, b, dist_m);
        }
    }

    /// The half of a cusp path from radius `r_m` in to the cusp at `r_cusp_m`: S down to
    /// r_m / sin^2 D on the line at distance r_cusp / sin D, then T.
    pub(crate) fn half_in(&mut self, r_m: f64, r_cusp_m: f64) {
        let r_j = cusp_join_m(r_cusp_m, self.d_rad).min(r_m);
        self.straight(r_m, r_j, r_cusp_m / self.d_rad.sin());
        self.spiral(r_j, r_cusp_m);
    }

    /// The half of a cusp path from the cusp at `r_cusp_m` out to radius `r_m`.
    pub(crate) fn half_out(&mut self, r_cusp_m: f64, r_m: f64) {
        let r_j = cusp_join_m(r_cusp_m, self.d_rad).min(r_m);
        self.spiral(r_cusp_m, r_j);
        self.straight(r_j, r_m, r_cusp_m / self.d_rad.sin());
    }

    /// The pieces laid so far (a trailing cusp dropped).
    pub(crate) fn finish(mut self) -> Vec<Piece> {
        if matches!(self.pieces.last(), Some(Piece::Cusp { .. })) {
            self.pieces.pop();
        }
        self.pieces
    }
}
