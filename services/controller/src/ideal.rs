//! The ideal switched law of Sec. IV on the state (r, theta, psi), signs corrected
//! (docs/control.md §2.1, §2.3, §2.4 and §3).
//!
//! On a T-curve phi is held at +-phi~: omega = theta' + lambda_omega (phi - phi_target),
//! which with phi' = theta' - omega (docs/control.md §1.2) gives
//! phi' = -lambda_omega (phi - phi_target), and the speed is the constant v~. Backward on the
//! left edge is f0 = f_s2 (r' = v~ cos phi~ > 0, theta' = -v~ sin phi~ / r); forward on the
//! right edge is f_s1 (r' < 0, theta' < 0); the counter-clockwise laws mirror them.

use crate::edge::Edge;
use crate::law::ControlLaw;
use crate::measurement::Measurement;
use crate::params::Params;

/// phi - phi_target for the landmark centre on `edge` (phi_target = +-phi~).
pub fn edge_error_rad(m: &Measurement, edge: Edge, phi_edge_rad: f64) -> f64 {
    m.phi_rad - edge.sign() * phi_edge_rad
}

/// f_s3 of eq. (13), corrected: r' = -lambda (r - r*), i.e. v = +lambda (r - r*) forward
/// (the print has r' = +lambda (r - r*), which diverges).
pub fn radial_speed_mps(p: &Params, e_r_m: f64) -> f64 {
    p.lambda_v_per_s * e_r_m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edge_error_sign_follows_phi() {
        let m = Measurement {
            phi_rad: 0.1,
            ..Measurement::default()
        };
        // Target +0.3 (left edge): the landmark is right of it, error negative, so
        // omega < 0 (turn right) moves it left.
        assert!((edge_error_rad(&m, Edge::Left, 0.3) + 0.2).abs() < 1e-12);
        assert!((edge_error_rad(&m, Edge::Right, 0.3) - 0.4).abs() < 1e-12);
    }
}

/// The Sec. IV ideal law; phi~ is fixed at the first valid measurement from
/// min(r(0), r_min) so the T-curves are exact log spirals (eq. (2)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealLaw {
    /// phi~ of every T-curve, radians.
    pub phi_edge_rad: f64,
}

impl IdealLaw {
    /// The law before its first measurement (phi~ at r_min).
    pub fn new(p: &Params) -> Self {
        IdealLaw {
            phi_edge_rad: p.phi_edge_at_rad(p.r_min_m),
        }
    }
}

impl ControlLaw for IdealLaw {
    fn name(&self) -> &'static str {
        "ideal"
    }

    fn on_first_valid(&mut self, p: &Params, m: &Measurement) {
        self.phi_edge_rad = p.phi_edge_at_rad(m.r_m.min(p.r_min_m));
    }

    fn phi_edge_rad(&self, _p: &Params) -> f64 {
        self.phi_edge_rad
    }

    fn edge_error_rad(&self, _p: &Params, m: &Measurement, edge: Edge) -> f64 {
        edge_error_rad(m, edge, self.phi_edge_rad)
    }

    fn centre_bearing_rad(&self, _p: &Params, m: &Measurement) -> f64 {
        m.phi_rad
    }

    fn drive_speed_mps(&self, p: &Params, _m: &Measurement, _outward: bool) -> f64 {
        p.v_max_mps
    }

    fn radial_speed_mps(&self, p: &Params, e_r_m: f64) -> f64 {
        radial_speed_mps(p, e_r_m)
    }

    fn clone_box(&self) -> Box<dyn ControlLaw> {
        Box::new(*self)
    }
}
