//! The shortest-path tracker: replan from the measured (r, theta) every period, servo the
//! landmark's image bearing onto the current segment's, rotate at cusps, keep direction
//! and word against noise, finish with the goal heading (docs/control.md §9).

use crate::synthesis::{plan, plan_alternatives};
use crate::tracking::average::PositionAverage;
use crate::tracking::law::servo;
use crate::tracking::params::{
    TrackerCommand, TrackerError, TrackerGoal, TrackerMeasurement, TrackerParams, TrackerPhase,
};
use crate::tracking::segment::{Segment, current_segment};
use crate::tracking::words::{Class, choose};
use crate::types::{PlanInput, Point};

/// Measurements the position average runs over (half a second at 30 Hz).
const AVERAGE_WINDOW: usize = 15;

/// Tracks the shortest path that keeps the landmark in view with image features
/// (docs/control.md §9). Each [`ShortestPathTracker::step`] replans from the measured
/// (r, theta) with the cone D - slack, reads the current segment's direction s_v and
/// bearing beta (asin(d / r) on S, D on T) and servos the image bearing phi onto
/// phi_des = winding s_v beta with
///
/// ```text
/// omega = v (sin phi - [on S] sin phi_des) / r + k_phi (phi - phi_des)
/// ```
///
/// from phi' = v sin(phi) / r - omega (the derivation is at the servo law,
/// docs/control.md §9.3). Hysteresis: after a reversal at radius r_rev the new direction
/// is kept until |r - r_rev| (at most the distance driven) reaches `direction_hysteresis`
/// r_rev, at least `hysteresis_min_m` (on the boundary arc: the zigzag's outer radius;
/// once the plan's announced stop is reached: `hysteresis_min_m`), never inside r_min; a
/// reversal is taken only if the plan with the full cone D asks for it too; the word class
/// and winding are kept while within `word_hysteresis` of the shortest. Within
/// `terminal_m` of the goal, on its last S or T, it drives the chord to the goal from its
/// position averaged over half a second (dead reckoning between the measurements); at the
/// goal (by that average) it rotates in place to the goal heading, then stays Done.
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
    /// Path length driven since the last reversal (dead reckoning on the commands): r
    /// cannot have moved by more, whatever the noise says, metres.
    driven_since_reversal_m: f64,
    class: Option<Class>,
    word: String,
    reversals: u32,
    phi_des_rad: f64,
    v_prev_mps: f64,
    /// The position averaged over the last measurements (dead reckoning between them).
    average: PositionAverage,
    /// Winding of the path when the direction was last set (a held segment keeps it).
    winding_at_reversal: f64,
    /// Path length to the stop the last plan agreeing with s_v announced, less what was
    /// driven since (dead reckoning), metres.
    to_planned_stop_m: f64,
    /// On the terminal chord: the direction it drives in.
    terminal_s_v: Option<f64>,
    /// The last heading errors of the final rotation, radians.
    heading_errors: std::collections::VecDeque<f64>,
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
            driven_since_reversal_m: 0.0,
            class: None,
            word: String::new(),
            reversals: 0,
            phi_des_rad: 0.0,
            v_prev_mps: 0.0,
            average: PositionAverage::new(AVERAGE_WINDOW),
            winding_at_reversal: 1.0,
            to_planned_stop_m: f64::INFINITY,
            terminal_s_v: None,
            heading_errors: std::collections::VecDeque::new(),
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

    /// The word of the plan followed at the last replanning ("" before the first).
    pub fn word(&self) -> &str {
        &self.word
    }

    /// Direction reversals so far (changes of s_v after the first step).
    pub fn reversals(&self) -> u32 {
        self.reversals
    }

    /// The bearing the last step servoed to (phi_t in the final rotation), radians.
    pub fn phi_des_rad(&self) -> f64 {
        self.phi_des_rad
    }

    /// One control period: the command for measurement `m` and goal `goal`.
    pub fn step(
        &mut self,
        m: &TrackerMeasurement,
        goal: &TrackerGoal,
    ) -> Result<TrackerCommand, TrackerError> {
        let finite = |xs: [f64; 3]| xs.iter().all(|x| x.is_finite());
        if !finite([m.r_m, m.theta_rad, m.phi_rad]) || m.r_m <= 0.0 {
            return Err(TrackerError::Input("measurement"));
        }
        if !finite([goal.r_m, goal.theta_rad, goal.psi_rad]) || goal.r_m <= 0.0 {
            return Err(TrackerError::Input("goal"));
        }
        let p = self.params;
        if self.phase == TrackerPhase::Done {
            return Ok(self.command(0.0, 0.0, TrackerPhase::Done));
        }
        if self.phase == TrackerPhase::FinalHeading {
            return Ok(self.final_heading(m, goal));
        }
        let averaged = self.average.push(m, self.v_prev_mps * p.period_s);
        let there = Point::from_polar(goal.r_m, goal.theta_rad);
        let distance_m = (averaged.x_m - there.x_m).hypot(averaged.y_m - there.y_m);
        if let Some(s_v) = self.terminal_s_v {
            return Ok(self.drive_terminal(s_v, averaged, m, goal));
        }
        if distance_m <= p.position_tolerance_m {
            return Ok(self.final_heading(m, goal));
        }
        let input = |d_rad| PlanInput {
            // On r_min if the robot is just inside it.
            start: Point::from_polar(m.r_m.max(p.r_min_m * (1.0 + 1e-9)), m.theta_rad),
            goal: there,
            d_rad,
            r_min_m: p.r_min_m,
            zigzag_q: p.zigzag_q,
        };
        let chosen = choose(
            plan_alternatives(&input(p.d_rad - p.plan_slack_rad))?,
            self.class,
            p.word_hysteresis,
        );
        self.class = Some(Class::of(&chosen));
        self.word.clone_from(&chosen.word);
        let Some(planned) = current_segment(&chosen, m.r_m, p.stop_tolerance_m) else {
            return Ok(self.final_heading(m, goal));
        };
        let (mut seg, mut winding, mut d_plan_rad) = (planned, chosen.winding, chosen.d_rad);
        let driven_m = self.v_prev_mps.abs() * p.period_s;
        self.to_planned_stop_m -= driven_m;
        self.driven_since_reversal_m += driven_m;
        match self.s_v {
            None => self.set_direction(planned, chosen.winding, m.r_m),
            Some(s_v) if s_v == planned.s_v => self.to_planned_stop_m = planned.to_stop_m,
            Some(s_v) => {
                let moved_m = (m.r_m - self.r_reversal_m)
                    .abs()
                    .min(self.driven_since_reversal_m);
                let at_inner = s_v > 0.0 && m.r_m <= p.r_min_m + p.stop_tolerance_m;
                // Once the announced stop is reached, only the noise floor holds.
                let band_m = if self.to_planned_stop_m <= p.stop_tolerance_m {
                    self.band_m.min(p.hysteresis_min_m)
                } else {
                    self.band_m
                };
                if moved_m < band_m && !at_inner {
                    // Held: the T of the current direction, up to the band's end.
                    let left_m = (band_m - moved_m) / p.d_rad.cos();
                    seg = Segment::spiral(s_v, p.d_rad, left_m);
                    winding = self.winding_at_reversal;
                } else {
                    // A reversal is asked for; if the plan with the full cone D goes on,
                    // the slack covers the lag: follow that plan.
                    let full = plan(&input(p.d_rad))?;
                    match current_segment(&full, m.r_m, p.stop_tolerance_m)
                        .filter(|fs| fs.s_v == s_v && !at_inner)
                    {
                        Some(fs) => (seg, winding, d_plan_rad) = (fs, full.winding, full.d_rad),
                        None => {
                            self.reversals += 1;
                            self.set_direction(planned, chosen.winding, m.r_m);
                        }
                    }
                }
            }
        }
        if !seg.straight {
            seg.beta_rad = p.d_rad;
        }
        if seg.last
            && seg.arc_outer_m.is_none()
            && seg.to_stop_m <= p.terminal_m
            && seg.s_v == planned.s_v
        {
            self.terminal_s_v = Some(seg.s_v);
            return Ok(self.drive_terminal(seg.s_v, averaged, m, goal));
        }
        Ok(self.drive(seg, winding, d_plan_rad, m))
    }

    fn set_direction(&mut self, seg: Segment, winding: f64, r_m: f64) {
        self.s_v = Some(seg.s_v);
        self.winding_at_reversal = winding;
        self.to_planned_stop_m = seg.to_stop_m;
        self.driven_since_reversal_m = 0.0;
        self.r_reversal_m = r_m;
        // A zigzag leg of the arc runs out to q r_min, but never less than the hysteresis
        // (the plan's last zigzags shrink with the angle left; below the noise they would
        // only rotate in place; the surplus angle is harmless).
        let hysteresis_m =
            (self.params.direction_hysteresis * r_m).max(self.params.hysteresis_min_m);
        self.band_m = match seg.arc_outer_m {
            Some(outer_m) => (outer_m - r_m).max(hysteresis_m),
            None => hysteresis_m,
        };
        if seg.arc_outer_m.is_some() {
            self.to_planned_stop_m = self.band_m / self.params.d_rad.cos();
        }
    }

    pub(super) fn drive(
        &mut self,
        seg: Segment,
        winding: f64,
        d_plan_rad: f64,
        m: &TrackerMeasurement,
    ) -> TrackerCommand {
        let s = servo(&self.params, seg, winding, d_plan_rad, m, self.v_prev_mps);
        self.phi_des_rad = s.phi_des_rad;
        let phase = if s.rotating {
            TrackerPhase::Rotating
        } else {
            TrackerPhase::Driving
        };
        self.command(s.v_mps, s.omega_radps, phase)
    }

    pub(super) fn command(
        &mut self,
        v_mps: f64,
        omega_radps: f64,
        phase: TrackerPhase,
    ) -> TrackerCommand {
        self.phase = phase;
        self.v_prev_mps = v_mps;
        TrackerCommand {
            v_mps,
            omega_radps,
            phase,
        }
    }
}

mod finish;
#[cfg(test)]
mod tests;
