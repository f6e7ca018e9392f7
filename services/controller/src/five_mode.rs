//! The five-mode image-feedback law of Sec. V, signs corrected (docs/control.md §2.5-§2.7).
//!
//! Rotation laws: the printed (24) omega = lambda_omega (-alpha - u_1) and (25)
//! omega = lambda_omega (alpha - u_2) send the features to the wrong edges under eq. (1)/(3).
//! Corrected (centred pixels, omega counter-clockwise): hold the leftmost LED on the left edge
//! with omega = lambda_omega (-alpha - u_L) and the rightmost on the right edge with
//! omega = lambda_omega (alpha - u_R). Here the pixel errors are taken as bearing errors
//! (atan(u / f)), so lambda_omega is a rate in 1/s. alpha is a margin inside the image border.
//!
//! Drive laws: the printed (26) v = lambda_v (2 r* - r) and (27) v = lambda_v (r* - r) are
//! r'-commands; as v-commands they are mode 2 (backward, toward r_max)
//! v = -(lambda_v (r_max - r) + epsilon_v) and mode 4 (forward, toward r_min)
//! v = lambda_v (r - r_min) + epsilon_v; mode 5 is v = lambda_v (r - r*) + epsilon_v sgn.

use crate::edge::Edge;
use crate::law::ControlLaw;
use crate::measurement::{Measurement, bearing_of_u};
use crate::params::Params;

/// Bearing error (phi convention) of the extreme LED on `edge`: the leftmost LED against
/// the left target +edge_bearing, the rightmost against the right target -edge_bearing.
pub fn edge_error_rad(p: &Params, m: &Measurement, edge: Edge) -> f64 {
    let u = match edge {
        Edge::Left => m.u_left_px,
        Edge::Right => m.u_right_px,
    };
    bearing_of_u(u, &p.intrinsics) - edge.sign() * p.edge_bearing_rad
}

/// Bearing of the landmark centre from the image: the midpoint of the extreme LEDs.
pub fn centre_bearing_rad(p: &Params, m: &Measurement) -> f64 {
    bearing_of_u(0.5 * (m.u_left_px + m.u_right_px), &p.intrinsics)
}

/// |v| of modes 2 (`outward`) and 4, eqs. (26)/(27) corrected, with the epsilon_v floor.
pub fn drive_speed_mps(p: &Params, m: &Measurement, outward: bool) -> f64 {
    let distance_m = if outward {
        p.r_max_m - m.r_m
    } else {
        m.r_m - p.r_min_m
    };
    p.lambda_v_per_s * distance_m.max(0.0) + p.epsilon_v_mps
}

/// Mode 5: v = lambda_v (r - r*) + epsilon_v sgn(r - r*) (forward when outside r*).
pub fn radial_speed_mps(p: &Params, e_r_m: f64) -> f64 {
    p.lambda_v_per_s * e_r_m + p.epsilon_v_mps * e_r_m.signum()
}

/// The Sec. V five-mode image-feedback law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FiveModeLaw;

impl ControlLaw for FiveModeLaw {
    fn name(&self) -> &'static str {
        "five-mode"
    }

    fn phi_edge_rad(&self, p: &Params) -> f64 {
        p.phi_edge_at_rad(p.r_min_m)
    }

    fn edge_error_rad(&self, p: &Params, m: &Measurement, edge: Edge) -> f64 {
        edge_error_rad(p, m, edge)
    }

    fn centre_bearing_rad(&self, p: &Params, m: &Measurement) -> f64 {
        centre_bearing_rad(p, m)
    }

    fn drive_speed_mps(&self, p: &Params, m: &Measurement, outward: bool) -> f64 {
        drive_speed_mps(p, m, outward)
    }

    fn radial_speed_mps(&self, p: &Params, e_r_m: f64) -> f64 {
        radial_speed_mps(p, e_r_m)
    }

    fn clone_box(&self) -> Box<dyn ControlLaw> {
        Box::new(*self)
    }
}
