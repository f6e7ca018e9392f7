//! The control-law interface, [`ControlLaw`]. Three laws implement it. Two share the mode
//! sequence of Fig. 5 and the switching surfaces S1-S3 (see `sequence`); they differ in what
//! they feed back:
//!
//! * [`crate::ideal`]: the state (r, theta, psi) of Sec. IV. T-curves at the constant
//!   phi = +-phi~ with the constant speed v~ (f0, f_s1, f_s2 of eqs. (10)-(12), signs as in
//!   docs/control.md §3), the radial law f_s3 (eq. (13) corrected) and rotations in place
//!   (f3, eq. (9)).
//! * [`crate::five_mode`]: the image features of Sec. V, u of the leftmost and rightmost
//!   LED, for the rotation laws (24)/(25) (corrected), and r for the drive laws (26)/(27)
//!   (corrected to v-commands), each with its epsilon floor.
//!
//! The third, [`crate::shortest_path`], plans its own path and gives its command through
//! [`ControlLaw::command`]; the controller's hold, search and stale-pose handling stay the
//! same for every law.

use crate::edge::Edge;
use crate::measurement::Measurement;
use crate::params::Params;
use keepsight_msgs::{ControlMode, Direction};

/// The command of a law that plans its own path ([`ControlLaw::command`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawCommand {
    /// Forward speed, m/s (before the controller's limits).
    pub v_mps: f64,
    /// Turn rate, rad/s, counter-clockwise positive (before the controller's limits).
    pub omega_radps: f64,
    /// The mode this command reports.
    pub mode: ControlMode,
    /// The direction of travel it reports.
    pub direction: Direction,
    /// The law cannot reach the goal from here (the planner refused): the controller holds
    /// with fault `unreachable`.
    pub unreachable: bool,
}

impl LawCommand {
    /// Zero velocity, mode `hold`, fault `unreachable`.
    pub fn unreachable(direction: Direction) -> Self {
        LawCommand {
            v_mps: 0.0,
            omega_radps: 0.0,
            mode: ControlMode::Hold,
            direction,
            unreachable: true,
        }
    }
}

/// A control law: what the mode sequence of [`crate::Controller`] feeds back in each mode.
///
/// How to add one: implement this trait in a new module next to `ideal.rs`,
/// `five_mode.rs` and `shortest_path.rs` (its gains come from [`Params`]), add a `controller.law` value to
/// `keepsight_config::ControlLaw` and map it in [`crate::control_law_for`]. Its
/// [`ControlLaw::name`] is what `summary.json`, `report.md` and the sweep plot show.
pub trait ControlLaw: std::fmt::Debug + Send + Sync {
    /// Stable name (the `controller.law` value).
    fn name(&self) -> &'static str;

    /// Called once, at the first valid measurement (the ideal law fixes phi~ there).
    fn on_first_valid(&mut self, _p: &Params, _m: &Measurement) {}

    /// phi~ of the T-curves this law holds the landmark at.
    fn phi_edge_rad(&self, p: &Params) -> f64;

    /// Signed bearing error of the feature the law regulates onto `edge`, in the phi
    /// convention (positive: the landmark is further left than its target). At rest
    /// phi' = -omega, so omega = lambda_omega * error drives it to zero.
    fn edge_error_rad(&self, p: &Params, m: &Measurement, edge: Edge) -> f64;

    /// Bearing of the landmark centre (phi convention) as the law sees it.
    fn centre_bearing_rad(&self, p: &Params, m: &Measurement) -> f64;

    /// Speed magnitude on a T-curve before braking onto a surface.
    fn drive_speed_mps(&self, p: &Params, m: &Measurement, outward: bool) -> f64;

    /// Signed forward speed of the radial mode for the radial error `e_r_m`.
    fn radial_speed_mps(&self, p: &Params, e_r_m: f64) -> f64;

    /// The command for a usable measurement when the law plans its own path; `None` (the
    /// default) runs the mode sequence of Fig. 5 with this law's feedback.
    fn command(&mut self, _p: &Params, _m: &Measurement) -> Option<LawCommand> {
        None
    }

    /// A boxed copy (the controller is `Clone`).
    fn clone_box(&self) -> Box<dyn ControlLaw>;
}

impl Clone for Box<dyn ControlLaw> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}
