//! The two control laws behind one interface. Both share the mode sequence of Fig. 5 and
//! the switching surfaces S1-S3 (see `sequence`); they differ in what they feed back:
//!
//! * [`crate::ideal`]: the state (r, theta, psi) of Sec. IV. T-curves at the constant
//!   phi = +-phi~ with the constant speed v~ (f0, f_s1, f_s2 of eqs. (10)-(12), signs as in
//!   §1.6), the radial law f_s3 (eq. (13) corrected) and rotations in place (f3, eq. (9)).
//! * [`crate::five_mode`]: the image features of Sec. V, u of the leftmost and rightmost
//!   LED, for the rotation laws (24)/(25) (corrected), and r for the drive laws (26)/(27)
//!   (corrected to v-commands), each with its epsilon floor.

use crate::edge::Edge;
use crate::measurement::Measurement;
use crate::params::Params;
use crate::{five_mode, ideal};

/// The running law with its own state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// Sec. IV ideal law; `phi_edge_rad` is phi~, fixed at the first valid measurement from
    /// min(r(0), r_min) so the T-curves are exact log spirals (eq. (2)).
    Ideal {
        /// phi~ of every T-curve, radians.
        phi_edge_rad: f64,
    },
    /// Sec. V five-mode image-feedback law.
    FiveMode,
}

impl Law {
    /// Signed bearing error of the feature the law regulates onto `edge`, in the phi
    /// convention (positive: the landmark is further left than its target). At rest
    /// phi' = -omega, so omega = lambda_omega * error drives it to zero.
    pub fn edge_error_rad(&self, p: &Params, m: &Measurement, edge: Edge) -> f64 {
        match *self {
            Law::Ideal { phi_edge_rad } => ideal::edge_error_rad(m, edge, phi_edge_rad),
            Law::FiveMode => five_mode::edge_error_rad(p, m, edge),
        }
    }

    /// Bearing of the landmark centre (phi convention) as the law sees it.
    pub fn centre_bearing_rad(&self, p: &Params, m: &Measurement) -> f64 {
        match self {
            Law::Ideal { .. } => m.phi_rad,
            Law::FiveMode => five_mode::centre_bearing_rad(p, m),
        }
    }

    /// Speed magnitude on a T-curve before braking onto a surface: the ideal law's constant
    /// v~, or the five-mode drive laws (26)/(27) corrected.
    pub fn drive_speed_mps(&self, p: &Params, m: &Measurement, outward: bool) -> f64 {
        match self {
            Law::Ideal { .. } => p.v_max_mps,
            Law::FiveMode => five_mode::drive_speed_mps(p, m, outward),
        }
    }

    /// Signed forward speed of the radial mode for the radial error `e_r_m`.
    pub fn radial_speed_mps(&self, p: &Params, e_r_m: f64) -> f64 {
        match self {
            Law::Ideal { .. } => ideal::radial_speed_mps(p, e_r_m),
            Law::FiveMode => five_mode::radial_speed_mps(p, e_r_m),
        }
    }
}
