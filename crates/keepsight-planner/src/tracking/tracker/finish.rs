//! The end of the path: the terminal chord and the final rotation (docs/control.md §9.5,
//! §9.6).

use super::ShortestPathTracker;
use crate::tracking::law::final_rotation;
use crate::tracking::params::{TrackerCommand, TrackerGoal, TrackerMeasurement, TrackerPhase};
use crate::tracking::segment::Segment;
use crate::types::Point;

impl ShortestPathTracker {
    /// The terminal approach: the S from the averaged position p to the goal g (its line at
    /// distance d = |p x (g - p)| / |g - p|, bearing asin(d / |p|) at most D, winding the
    /// sign of p x g), until the remaining distance along the direction of travel is below
    /// the position tolerance. Over the last few centimetres the chord is within a fraction
    /// of a millimetre of the planned S or T.
    pub(super) fn drive_terminal(
        &mut self,
        s_v: f64,
        averaged: Point,
        m: &TrackerMeasurement,
        goal: &TrackerGoal,
    ) -> TrackerCommand {
        let p = self.params;
        let psi_rad = std::f64::consts::PI + m.theta_rad - m.phi_rad;
        let (x, y) = (averaged.x_m, averaged.y_m);
        let g = Point::from_polar(goal.r_m, goal.theta_rad);
        let (dx, dy) = (g.x_m - x, g.y_m - y);
        // Remaining distance along the direction of travel s_v (cos psi, sin psi).
        let along_m = s_v * (dx * psi_rad.cos() + dy * psi_rad.sin());
        let chord_m = dx.hypot(dy);
        if along_m <= p.position_tolerance_m || chord_m <= p.position_tolerance_m {
            return self.final_heading(m, goal);
        }
        let d_m = (x * dy - y * dx).abs() / chord_m;
        let r_m = x.hypot(y);
        let seg = Segment {
            straight: true,
            d_m,
            ..Segment::spiral(s_v, (d_m / r_m.max(d_m)).asin().min(p.d_rad), chord_m)
        };
        let winding = if x * g.y_m - y * g.x_m >= 0.0 {
            1.0
        } else {
            -1.0
        };
        // No S-to-T switch on the last piece: it ends at the goal.
        self.drive(seg, winding, std::f64::consts::FRAC_PI_2, m)
    }

    /// Rotation in place to the goal heading; Done once the heading error averaged over the
    /// last `settle_periods` periods is within the tolerance.
    pub(super) fn final_heading(
        &mut self,
        m: &TrackerMeasurement,
        goal: &TrackerGoal,
    ) -> TrackerCommand {
        let (omega_radps, phi_target_rad, e_rad) = final_rotation(&self.params, m, goal.psi_rad);
        self.phi_des_rad = phi_target_rad;
        let window = self.params.settle_periods.max(1) as usize;
        if self.heading_errors.len() == window {
            self.heading_errors.pop_front();
        }
        self.heading_errors.push_back(e_rad);
        let mean_rad = self.heading_errors.iter().sum::<f64>() / self.heading_errors.len() as f64;
        if self.heading_errors.len() == window
            && mean_rad.abs() <= self.params.heading_tolerance_rad
        {
            return self.command(0.0, 0.0, TrackerPhase::Done);
        }
        self.command(0.0, omega_radps, TrackerPhase::FinalHeading)
    }
}
