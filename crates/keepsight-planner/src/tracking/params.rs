//! The tracker's parameters, its inputs and outputs, and its errors.

use std::f64::consts::FRAC_PI_2;

use serde::{Deserialize, Serialize};

use crate::types::{DEFAULT_ZIGZAG_Q, PlanError};

/// Gains, limits and tolerances of [`crate::ShortestPathTracker`] (docs/control.md §9).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackerParams {
    /// FOV half-angle D the planner uses and the landmark's centre must stay within,
    /// radians in (0, pi/2) (D_eff for a square landmark, [`crate::d_eff_rad`]).
    pub d_rad: f64,
    /// Inner radius r_min of the planner, metres, > 0: the path through the landmark that
    /// is the infimum with r_min = 0 beyond Theta(D) cannot be driven.
    pub r_min_m: f64,
    /// The planner's cone is D - plan_slack while the tracker holds D on every T, radians
    /// (>= 0, < D): the slack absorbs lags and measurement noise, so that the goal never
    /// falls just outside the reachable cone and forces an extra cusp.
    pub plan_slack_rad: f64,
    /// Largest zigzag ratio q of the boundary arc (see [`crate::PlanInput::zigzag_q`]).
    pub zigzag_q: f64,
    /// Control period: each command is held this long (zero-order hold), seconds. The law
    /// evaluates the spiral's turn rate at the middle of the hold and starts a T where an S
    /// would cross its join within it.
    pub period_s: f64,
    /// k_phi of omega = v (sin phi - sin phi_des [on S]) / r + k_phi (phi - phi_des), 1/s.
    pub k_phi_per_s: f64,
    /// Gain of the final rotation to the goal heading, 1/s.
    pub k_psi_per_s: f64,
    /// Largest |v|, m/s.
    pub v_max_mps: f64,
    /// Smallest |v| while driving (so stops are reached in finite time), m/s.
    pub v_min_mps: f64,
    /// Largest |omega|, rad/s (v is scaled with omega, keeping the curvature).
    pub omega_max_radps: f64,
    /// Smallest |omega| of the final rotation, rad/s.
    pub omega_min_radps: f64,
    /// Largest rate at which |v| grows (from 0 after every stop), m/s^2.
    pub accel_max_mps2: f64,
    /// Within this path length of the next stop (a cusp, a zigzag's turn or the goal) the
    /// speed falls linearly, v = v_max s / slow_radius, metres.
    pub slow_radius_m: f64,
    /// v = 0 while |phi - phi_des| exceeds this (rotate first, e.g. at a cusp); below it
    /// the speed is scaled by 1 - |phi - phi_des| / this, radians.
    pub rotate_first_rad: f64,
    /// A stop (cusp) closer than this along the path counts as reached, metres.
    pub stop_tolerance_m: f64,
    /// When the plan is a single S or T ending at the goal and shorter than this, the
    /// tracker stops replanning and drives the chord to the goal from the position averaged
    /// since (near the goal, position noise would swing the replanned direction), metres.
    pub terminal_m: f64,
    /// The goal position is reached when the measured distance to it is below this, metres.
    pub position_tolerance_m: f64,
    /// The goal heading is reached when psi - psi_g averaged over the last
    /// `settle_periods` periods is below this in magnitude, radians.
    pub heading_tolerance_rad: f64,
    /// Periods the heading error is averaged over before Done (the measured bearing is
    /// noisy; at rest the average is not).
    pub settle_periods: u32,
    /// After a reversal at radius r the new direction is kept until r has moved by this
    /// fraction of it (0.02: 2 %), whatever the replanned path says, unless the stop the
    /// plan announced has been reached.
    pub direction_hysteresis: f64,
    /// ... and by at least this much (a few standard deviations of the noise on r), metres.
    pub hysteresis_min_m: f64,
    /// The word and winding are kept while their candidate is at most this fraction longer
    /// than the shortest one.
    pub word_hysteresis: f64,
}

impl TrackerParams {
    /// Defaults for FOV half-angle `d_rad` and inner radius `r_min_m`: period 1/30 s (a
    /// 30 Hz camera), plan slack 0.3 deg, k_phi 4/s, k_psi 2/s, v 0.3 m/s (at least
    /// 3 mm/s, accelerating at 0.5 m/s^2), omega 1 rad/s (at least 0.02 rad/s), slow-down
    /// within 0.1 m of a stop, rotate first above 3 deg, stops within 0.5 mm, the last
    /// 5 cm driven as a chord, goal within 1 mm and 0.15 deg (mean of 10 periods),
    /// direction hysteresis 2 % (at least 5 mm), word hysteresis 0.5 %, zigzag q 1.15.
    pub fn new(d_rad: f64, r_min_m: f64) -> Self {
        Self {
            d_rad,
            r_min_m,
            plan_slack_rad: 0.3f64.to_radians(),
            zigzag_q: DEFAULT_ZIGZAG_Q,
            period_s: 1.0 / 30.0,
            k_phi_per_s: 4.0,
            k_psi_per_s: 2.0,
            v_max_mps: 0.3,
            v_min_mps: 0.003,
            omega_max_radps: 1.0,
            omega_min_radps: 0.02,
            accel_max_mps2: 0.5,
            slow_radius_m: 0.1,
            rotate_first_rad: 3f64.to_radians(),
            stop_tolerance_m: 5e-4,
            terminal_m: 0.05,
            position_tolerance_m: 1e-3,
            heading_tolerance_rad: 0.15f64.to_radians(),
            settle_periods: 10,
            direction_hysteresis: 0.02,
            hysteresis_min_m: 5e-3,
            word_hysteresis: 0.005,
        }
    }

    /// Checks every field: finite, D in (0, pi/2), r_min, period, gains, limits and tolerances
    /// positive, v_min <= v_max, omega_min <= omega_max, zigzag q > 1, hysteresis >= 0.
    pub fn validate(&self) -> Result<(), TrackerError> {
        let positive = [
            ("r_min_m", self.r_min_m),
            ("period_s", self.period_s),
            ("k_phi_per_s", self.k_phi_per_s),
            ("k_psi_per_s", self.k_psi_per_s),
            ("v_max_mps", self.v_max_mps),
            ("v_min_mps", self.v_min_mps),
            ("omega_max_radps", self.omega_max_radps),
            ("omega_min_radps", self.omega_min_radps),
            ("accel_max_mps2", self.accel_max_mps2),
            ("terminal_m", self.terminal_m),
            ("slow_radius_m", self.slow_radius_m),
            ("rotate_first_rad", self.rotate_first_rad),
            ("stop_tolerance_m", self.stop_tolerance_m),
            ("position_tolerance_m", self.position_tolerance_m),
            ("heading_tolerance_rad", self.heading_tolerance_rad),
        ];
        let non_negative = [
            ("plan_slack_rad", self.plan_slack_rad),
            ("direction_hysteresis", self.direction_hysteresis),
            ("hysteresis_min_m", self.hysteresis_min_m),
            ("word_hysteresis", self.word_hysteresis),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(TrackerError::Parameter { name, value });
            }
        }
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(TrackerError::Parameter { name, value });
            }
        }
        if !(self.d_rad > 0.0 && self.d_rad < FRAC_PI_2) {
            return Err(TrackerError::Parameter {
                name: "d_rad",
                value: self.d_rad,
            });
        }
        if self.plan_slack_rad >= self.d_rad {
            return Err(TrackerError::Parameter {
                name: "plan_slack_rad (not below d_rad)",
                value: self.plan_slack_rad,
            });
        }
        if !(self.zigzag_q.is_finite() && self.zigzag_q > 1.0) {
            return Err(TrackerError::Parameter {
                name: "zigzag_q",
                value: self.zigzag_q,
            });
        }
        if self.v_min_mps > self.v_max_mps {
            return Err(TrackerError::Parameter {
                name: "v_min_mps (above v_max_mps)",
                value: self.v_min_mps,
            });
        }
        if self.omega_min_radps > self.omega_max_radps {
            return Err(TrackerError::Parameter {
                name: "omega_min_radps (above omega_max_radps)",
                value: self.omega_min_radps,
            });
        }
        Ok(())
    }
}

/// What the tracker is told each period: the robot's polar coordinates about the landmark
/// and the landmark's image bearing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackerMeasurement {
    /// Distance from the landmark r, metres.
    pub r_m: f64,
    /// Polar angle theta = atan2(y, x) of the robot, radians.
    pub theta_rad: f64,
    /// Bearing of the landmark in the image phi = wrap(pi + theta - psi) (eq. (1) of Gans
    /// & Hutchinson, ICRA 2007), radians, positive when it is left of the optical axis.
    pub phi_rad: f64,
}

/// Where to go: polar coordinates of the goal position and the goal heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackerGoal {
    /// Goal distance from the landmark r_g, metres.
    pub r_m: f64,
    /// Goal polar angle theta_g, radians.
    pub theta_rad: f64,
    /// Goal heading psi_g, radians counter-clockwise from world x.
    pub psi_rad: f64,
}

/// What the tracker is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrackerPhase {
    /// Driving along the current segment (v != 0).
    Driving,
    /// Rotating in place onto the segment's bearing (at the start or at a cusp, v = 0).
    Rotating,
    /// At the goal position, rotating to the goal heading.
    FinalHeading,
    /// At the goal position and heading: v = omega = 0 from now on.
    Done,
}

/// One command of the tracker.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackerCommand {
    /// Forward speed v (negative: backward), m/s.
    pub v_mps: f64,
    /// Turn rate omega, counter-clockwise positive, rad/s.
    pub omega_radps: f64,
    /// The phase this command belongs to.
    pub phase: TrackerPhase,
}

/// Why the tracker gave no command.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackerError {
    /// A parameter is not finite or out of range.
    #[error("tracker parameter {name} = {value} is out of range")]
    Parameter {
        /// The field's name.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The measurement or the goal has a NaN or infinite field, or r <= 0.
    #[error("the {0} is not finite or is at the landmark")]
    Input(&'static str),
    /// The planner refused (for example the goal is inside r_min).
    #[error("no plan: {0}")]
    Plan(#[from] PlanError),
}
