//! The shortest-path tracker: replan from the measured (r, theta) every period, servo the
//! landmark's image bearing onto the current segment's, rotate at cusps, keep direction
//! and word against noise, finish with the goal heading (docs/control.md §9).

use std::f64::consts::{PI, TAU};

use crate::synthesis::plan_alternatives;
use crate::tracking::params::{
    TrackerCommand, TrackerError, TrackerGoal, TrackerMeasurement, TrackerParams, TrackerPhase,
};
use crate::tracking::segment::{Segment, current_segment};
use crate::types::{Plan, PlanInput, Point};

/// The word class a plan belongs to, with its winding: what word hysteresis keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Class {
    /// No cusp (S, ST, TS, T).
    Monotone,
    /// One cusp, no arc.
    Cusp,
    /// The boundary arc at r_min.
    Arc,
    /// Through the landmark (never kept: it cannot be driven).
    Through,
}

fn class_of(plan: &Plan) -> (Class, bool) {
    let class = if plan.word == crate::THROUGH {
        Class::Through
    } else if plan.word.contains('A') {
        Class::Arc
    } else if plan.word.contains('*') {
        Class::Cusp
    } else {
        Class::Monotone
    };
    (class, plan.winding > 0.0)
}

/// Wraps an angle to (-pi, pi].
fn wrap_rad(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI { w + TAU } else { w }
}

/// Tracks the shortest path that keeps the landmark in view with image features
/// (docs/control.md §9): each [`ShortestPathTracker::step`] replans from the measured
/// (r, theta), reads the current segment's direction s_v and bearing beta (asin(d / r) on
/// S, D on T), and servos the image bearing phi onto phi_des = winding s_v beta with
///
///   omega = v (sin phi - [S] sin phi_des) / r + k_phi (phi - phi_des).
///
/// Kinematics (docs/control.md §1.2): r' = -v cos phi, theta' = (v / r) sin phi and
/// phi' = theta' - omega = v sin phi / r - omega. On a T the bearing to hold is constant,
/// so the law gives phi' = -k_phi (phi - phi_des); on an S at distance d the bearing to
/// hold is phi_des = ±asin(d / r), whose rate along the line is
/// phi_des' = ±d v cos phi / (r^2 cos beta) = v sin phi_des / r (to first order in the
/// error), and the law's extra -v sin phi_des / r term feeds it forward: again
/// (phi - phi_des)' = -k_phi (phi - phi_des), and on the line omega = 0. theta' has the
/// sign of v sin phi, so the path turns in the winding's direction iff
/// sign(phi_des) = winding s_v.
///
/// v is s_v v_max, falling linearly within the slow-down radius of the next stop (a cusp,
/// a zigzag's turn, the goal) to at least v_min, scaled by 1 - |phi - phi_des| /
/// rotate_first and zero above it (rotate first, e.g. at a cusp). Hysteresis: after a
/// reversal at radius r_rev the new direction is kept until |r - r_rev| reaches
/// `direction_hysteresis` r_rev (on the boundary arc: until the zigzag's outer radius
/// q r_min), driving the T of that direction; the word class and winding are kept while
/// their candidate is within `word_hysteresis` of the shortest. At the goal position it
/// rotates in place to the goal heading, then stays Done.
#[derive(Debug, Clone)]
pub struct ShortestPathTracker {
    params: TrackerParams,
    phase: TrackerPhase,
    /// Current direction s_v (None before the first step).
    s_v: Option<f64>,
    /// Radius at the last reversal, metres.
    r_reversal_m: f64,
    /// |r - r_rev| within which the direction is kept, metres.
    band_m: f64,
    /// Word class and winding of the plan followed.
    class: Option<(Class, bool)>,
    word: String,
    reversals: u32,
    phi_des_rad: f64,
}

impl ShortestPathTracker {
    /// A tracker with `params` (checked with [`TrackerParams::validate`]).
    pub fn new(params: TrackerParams) -> Result<Self, TrackerError> {
        params.validate()?;
        Ok(Self {
            params,
            phase: TrackerPhase::Rotating,
            s_v: None,
            r_reversal_m: 0.0,
            band_m: 0.0,
            class: None,
            word: String::new(),
            reversals: 0,
            phi_des_rad: 0.0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &TrackerParams {
        &self.params
    }

    /// The phase of the last command.
    pub fn phase(&self) -> TrackerPhase {
        self.phase
    }

    /// The word of the plan followed at the last step ("" before the first).
    pub fn word(&self) -> &str {
        &self.word
    }

    /// Direction reversals so far (changes of s_v after the first step).
    pub fn reversals(&self) -> u32 {
        self.reversals
    }

    /// The bearing phi_des the last step servoed to, radians.
    pub fn phi_des_rad(&self) -> f64 {
        self.phi_des_rad
    }

    /// One control period: the command for measurement `m` and goal `goal`.
    pub fn step(
        &mut self,
        m: &TrackerMeasurement,
        goal: &TrackerGoal,
    ) -> Result<TrackerCommand, TrackerError> {
        if ![m.r_m, m.theta_rad, m.phi_rad]
            .iter()
            .all(|x| x.is_finite())
            || m.r_m <= 0.0
        {
            return Err(TrackerError::Input("measurement"));
        }
        if ![goal.r_m, goal.theta_rad, goal.psi_rad]
            .iter()
            .all(|x| x.is_finite())
            || goal.r_m <= 0.0
        {
            return Err(TrackerError::Input("goal"));
        }
        let p = self.params;
        if self.phase == TrackerPhase::Done {
            return Ok(self.command(0.0, 0.0, TrackerPhase::Done));
        }
        let here = Point::from_polar(m.r_m, m.theta_rad);
        let there = Point::from_polar(goal.r_m, goal.theta_rad);
        let distance_m = (here.x_m - there.x_m).hypot(here.y_m - there.y_m);
        if self.phase == TrackerPhase::FinalHeading || distance_m <= p.position_tolerance_m {
            return Ok(self.final_heading(m, goal));
        }
        // Replan from the measured position (on r_min if the robot is just inside it).
        let start = Point::from_polar(m.r_m.max(p.r_min_m * (1.0 + 1e-9)), m.theta_rad);
        let input = PlanInput {
            start,
            goal: there,
            d_rad: p.d_rad,
            r_min_m: p.r_min_m,
            zigzag_q: p.zigzag_q,
        };
        let plan = self.choose(plan_alternatives(&input)?);
        let Some(planned) = current_segment(&plan, m.r_m, p.stop_tolerance_m) else {
            return Ok(self.final_heading(m, goal));
        };
        let mut seg = self.hysteresis(planned, m.r_m);
        let slow = (seg.to_stop_m / p.slow_radius_m).min(1.0);
        let speed_mps = (p.v_max_mps * slow).max(p.v_min_mps);
        // r' = -v cos(phi): where the hold ends, and where its middle is.
        let dr_hold_m = seg.s_v * speed_mps * m.phi_rad.cos() * p.period_s;
        if seg.straight && seg.s_v > 0.0 {
            // d = r sin(beta); the S meets its T where d / r = sin D: hold the T already
            // if that happens within this period.
            let r_end_m = (m.r_m - dr_hold_m).max(f64::MIN_POSITIVE);
            if m.r_m * seg.beta_rad.sin() >= r_end_m * p.d_rad.sin() {
                seg.beta_rad = p.d_rad;
                seg.straight = false;
            }
        }
        let phi_des_rad = plan.winding * seg.s_v * seg.beta_rad;
        self.phi_des_rad = phi_des_rad;
        let e_rad = wrap_rad(m.phi_rad - phi_des_rad);
        let align = (1.0 - e_rad.abs() / p.rotate_first_rad).max(0.0);
        let v_mps = seg.s_v * speed_mps * align;
        let omega_radps = if seg.straight {
            v_mps * (m.phi_rad.sin() - phi_des_rad.sin()) / m.r_m
        } else {
            let r_mid_m = (m.r_m - 0.5 * align * dr_hold_m).max(0.5 * m.r_m);
            v_mps * m.phi_rad.sin() / r_mid_m
        } + p.k_phi_per_s * e_rad;
        // Saturate omega, scaling v with it (the curvature stays).
        let scale = (p.omega_max_radps / omega_radps.abs()).min(1.0);
        let phase = if align > 0.0 {
            TrackerPhase::Driving
        } else {
            TrackerPhase::Rotating
        };
        Ok(self.command(v_mps * scale, omega_radps * scale, phase))
    }

    /// The plan to follow among the alternatives (shortest first): the one of the current
    /// word class and winding if it is within the word hysteresis of the shortest.
    fn choose(&mut self, mut plans: Vec<Plan>) -> Plan {
        let best_m = plans[0].length_m;
        let limit_m = best_m * (1.0 + self.params.word_hysteresis);
        let keep = self.class.and_then(|c| {
            plans
                .iter()
                .position(|q| class_of(q) == c && c.0 != Class::Through && q.length_m <= limit_m)
        });
        let plan = plans.swap_remove(keep.unwrap_or(0));
        self.class = Some(class_of(&plan));
        self.word.clone_from(&plan.word);
        plan
    }

    /// Direction hysteresis: the planned segment, or the T of the current direction while
    /// a reversal is held back.
    fn hysteresis(&mut self, planned: Segment, r_m: f64) -> Segment {
        let p = self.params;
        let Some(s_v) = self.s_v else {
            self.set_direction(planned, r_m);
            return planned;
        };
        if planned.s_v == s_v {
            return planned;
        }
        let moved_m = (r_m - self.r_reversal_m).abs();
        if moved_m < self.band_m {
            return Segment {
                s_v,
                beta_rad: p.d_rad,
                straight: false,
                to_stop_m: (self.band_m - moved_m) / p.d_rad.cos(),
                arc_outer_m: None,
            };
        }
        self.reversals += 1;
        self.set_direction(planned, r_m);
        planned
    }

    fn set_direction(&mut self, seg: Segment, r_m: f64) {
        self.s_v = Some(seg.s_v);
        self.r_reversal_m = r_m;
        self.band_m = match seg.arc_outer_m {
            Some(outer_m) => (outer_m - r_m).max(0.0),
            None => self.params.direction_hysteresis * r_m,
        };
    }

    /// Rotation in place to the goal heading: psi = pi + theta - phi, so
    /// psi - psi_g = phi_t - phi with phi_t = wrap(pi + theta - psi_g), and at rest
    /// phi' = -omega: omega = k_psi (phi - phi_t), at least omega_min in magnitude.
    fn final_heading(&mut self, m: &TrackerMeasurement, goal: &TrackerGoal) -> TrackerCommand {
        let p = self.params;
        let phi_target_rad = wrap_rad(PI + m.theta_rad - goal.psi_rad);
        self.phi_des_rad = phi_target_rad;
        let e_rad = wrap_rad(m.phi_rad - phi_target_rad);
        if e_rad.abs() <= p.heading_tolerance_rad {
            return self.command(0.0, 0.0, TrackerPhase::Done);
        }
        let omega_radps = e_rad.signum()
            * (p.k_psi_per_s * e_rad.abs())
                .max(p.omega_min_radps)
                .min(p.omega_max_radps);
        self.command(0.0, omega_radps, TrackerPhase::FinalHeading)
    }

    fn command(&mut self, v_mps: f64, omega_radps: f64, phase: TrackerPhase) -> TrackerCommand {
        self.phase = phase;
        TrackerCommand {
            v_mps,
            omega_radps,
            phase,
        }
    }
}

#[cfg(test)]
mod tests;
