//! The [`Controller`]: the mode sequence of Fig. 5 driven by either law, plus what the paper
//! leaves open: hold on stale or invalid poses, search for a lost landmark (the short way),
//! resume, a mode 5 that rejects theta disturbances, and a final rotation that dead-reckons
//! psi if the goal heading turns the landmark out of view.

use crate::edge::Edge;
use crate::five_mode::FiveModeLaw;
use crate::ideal::IdealLaw;
use crate::law::ControlLaw;
use crate::measurement::Measurement;
use crate::output::ControlOutput;
use crate::params::Params;
use crate::sequence::{direction_sign, edge_for, initial_mode, theta_surface_reached};
use crate::shortest_path::ShortestPathLaw;
use keepsight_config::{Config, ControlLaw as LawKind};
use keepsight_msgs::{ControlMode, ControllerFault, Direction};

/// The law `p.law` names.
fn law_for(p: &Params) -> Box<dyn ControlLaw> {
    match p.law {
        LawKind::Ideal => Box::new(IdealLaw::new(p)),
        LawKind::FiveMode => Box::new(FiveModeLaw),
        LawKind::ShortestPath => Box::new(ShortestPathLaw::default()),
    }
}

/// The control law `config.controller.law` names (e.g. for its [`ControlLaw::name`]).
pub fn control_law_for(config: &Config) -> Box<dyn ControlLaw> {
    law_for(&Params::from_config(config))
}

/// The switched controller. Pure: no clocks, no I/O; call [`Controller::update`] once per
/// measurement (camera period) and [`Controller::hold`] when no fresh pose arrived in time.
#[derive(Debug, Clone)]
pub struct Controller {
    p: Params,
    law: Box<dyn ControlLaw>,
    mode: ControlMode,
    direction: Direction,
    resume_mode: ControlMode,
    radial_aligned: bool,
    invalid_in_row: u32,
    search_turn_sign: f64,
    search_rotated_rad: f64,
    search_exhausted: bool,
    fault: ControllerFault,
    ever_valid: bool,
    last_bearing_rad: Option<f64>,
    psi_estimate_rad: Option<f64>,
    last_v_mps: f64,
    last_omega_radps: f64,
    last_time_s: Option<f64>,
    mode_switches: u64,
    e_r_m: f64,
    e_theta_rad: f64,
    e_psi_rad: f64,
}

impl Controller {
    /// A controller for `config` (validated), in mode `idle` until the first valid pose.
    pub fn new(config: &Config) -> Self {
        Self::from_params(Params::from_config(config))
    }

    /// A controller with explicit parameters.
    pub fn from_params(p: Params) -> Self {
        let law = law_for(&p);
        Controller {
            p,
            law,
            mode: ControlMode::Idle,
            direction: Direction::Undecided,
            resume_mode: ControlMode::Idle,
            radial_aligned: false,
            invalid_in_row: 0,
            search_turn_sign: 1.0,
            search_rotated_rad: 0.0,
            search_exhausted: false,
            fault: ControllerFault::None,
            ever_valid: false,
            last_bearing_rad: None,
            psi_estimate_rad: None,
            last_v_mps: 0.0,
            last_omega_radps: 0.0,
            last_time_s: None,
            mode_switches: 0,
            e_r_m: 0.0,
            e_theta_rad: 0.0,
            e_psi_rad: 0.0,
        }
    }

    /// Resolved parameters.
    pub fn params(&self) -> &Params {
        &self.p
    }

    /// Current mode.
    pub fn mode(&self) -> ControlMode {
        self.mode
    }

    /// Current direction of travel.
    pub fn direction(&self) -> Direction {
        self.direction
    }

    /// phi~ of the T-curves: the ideal law's fixed value, or for the five-mode law the
    /// value its edge target implies at r_min.
    pub fn phi_edge_rad(&self) -> f64 {
        self.law.phi_edge_rad(&self.p)
    }

    /// Processes one measurement taken at `time_s` and returns the command to hold until
    /// the next one. An invalid (or unusable, see [`Measurement::is_usable`]) measurement
    /// makes the controller hold, and after
    /// `invalid_poses_before_search` in a row search; a valid one resumes the sequence.
    pub fn update(&mut self, m: &Measurement, time_s: f64) -> ControlOutput {
        let dt_s = self.elapsed_s(time_s);
        let (v, omega) = if m.is_usable() {
            self.on_valid(m)
        } else {
            self.on_invalid(m, dt_s)
        };
        self.emit(v, omega)
    }

    /// No fresh pose arrived within `pose_timeout_ms`: stand still (mode `hold`, fault
    /// `pose-stale`) and resume the sequence with the next valid pose. Does not count towards
    /// the search.
    pub fn hold(&mut self, time_s: f64) -> ControlOutput {
        self.elapsed_s(time_s);
        if self.mode != ControlMode::Done {
            self.enter_hold();
            self.fault = ControllerFault::PoseStale;
        }
        self.emit(0.0, 0.0)
    }

    fn elapsed_s(&mut self, time_s: f64) -> f64 {
        let dt = match self.last_time_s {
            Some(t) if time_s > t => time_s - t,
            _ => self.p.period_s,
        };
        self.last_time_s = Some(time_s);
        dt
    }

    fn set_mode(&mut self, mode: ControlMode) {
        if mode != self.mode {
            self.mode_switches += 1;
            self.mode = mode;
            if mode == ControlMode::Radial {
                self.radial_aligned = false;
            }
        }
    }

    fn enter_hold(&mut self) {
        if !matches!(self.mode, ControlMode::Hold | ControlMode::Search) {
            self.resume_mode = self.mode;
        }
        self.set_mode(ControlMode::Hold);
    }

    fn start_sequence(&mut self, m: &Measurement) {
        let (mode, direction) = initial_mode(&self.p, m);
        self.direction = direction;
        self.set_mode(mode);
    }

    fn on_valid(&mut self, m: &Measurement) -> (f64, f64) {
        if !self.ever_valid {
            self.ever_valid = true;
            self.law.on_first_valid(&self.p, m);
        }
        self.invalid_in_row = 0;
        self.search_rotated_rad = 0.0;
        self.search_exhausted = false;
        self.fault = ControllerFault::None;
        self.last_bearing_rad = Some(self.law.centre_bearing_rad(&self.p, m));
        self.psi_estimate_rad = Some(m.psi_rad);
        self.e_r_m = self.p.e_r_m(m.r_m);
        self.e_theta_rad = self.p.e_theta_rad(m.theta_rad);
        self.e_psi_rad = self.p.e_psi_rad(m.psi_rad);
        if let Some(c) = self.law.command(&self.p, m) {
            self.direction = c.direction;
            if c.unreachable {
                self.fault = ControllerFault::Unreachable;
            }
            self.set_mode(c.mode);
            return (c.v_mps, c.omega_radps);
        }
        if matches!(self.mode, ControlMode::Hold | ControlMode::Search) {
            self.set_mode(self.resume_mode);
        }
        if self.mode == ControlMode::Idle {
            self.start_sequence(m);
        }
        // A switch can make the next surface due at once (e.g. S3 right after a rotation).
        for _ in 0..8 {
            let next = self.next_mode(m);
            if next == self.mode {
                break;
            }
            if next == ControlMode::Idle {
                self.start_sequence(m);
            } else {
                self.set_mode(next);
            }
        }
        self.command(m)
    }

    fn on_invalid(&mut self, m: &Measurement, dt_s: f64) -> (f64, f64) {
        match self.mode {
            ControlMode::Done => return (0.0, 0.0),
            ControlMode::FinalRotation if self.psi_estimate_rad.is_some() => {
                // The goal heading may turn the landmark out of view (Sec. III, last
                // paragraph): finish the rotation on dead-reckoned psi.
                let psi = self.psi_estimate_rad.unwrap_or_default() + self.last_omega_radps * dt_s;
                self.psi_estimate_rad = Some(psi);
                self.e_psi_rad = self.p.e_psi_rad(psi);
                if self.e_psi_rad.abs() <= self.p.goal_heading_tolerance_rad {
                    self.set_mode(ControlMode::Done);
                    return (0.0, 0.0);
                }
                return (0.0, self.final_rotation_omega());
            }
            _ => {}
        }
        self.invalid_in_row = self.invalid_in_row.saturating_add(1);
        self.fault = if self.search_exhausted {
            ControllerFault::Unreachable
        } else {
            ControllerFault::PoseInvalid
        };
        if self.invalid_in_row < self.p.invalid_poses_before_search || self.search_exhausted {
            self.enter_hold();
            return (0.0, 0.0);
        }
        if self.mode != ControlMode::Search {
            if self.mode != ControlMode::Hold {
                self.resume_mode = self.mode;
            }
            let hint = m
                .bearing_hint_rad
                .or(self.last_bearing_rad)
                .unwrap_or(self.p.start_bearing_rad);
            // phi > 0 (landmark to the left) shrinks with omega > 0: turn towards it.
            self.search_turn_sign = if hint >= 0.0 { 1.0 } else { -1.0 };
            self.search_rotated_rad = 0.0;
            self.set_mode(ControlMode::Search);
        } else {
            self.search_rotated_rad += self.last_omega_radps.abs() * dt_s;
        }
        if self.search_rotated_rad > self.p.search_max_rad {
            self.search_exhausted = true;
            self.fault = ControllerFault::Unreachable;
            self.enter_hold();
            return (0.0, 0.0);
        }
        (0.0, self.search_turn_sign * self.p.search_omega_radps)
    }

    /// The mode after checking the current mode's switching condition (`Idle` means:
    /// restart the sequence from the current state).
    fn next_mode(&self, m: &Measurement) -> ControlMode {
        use ControlMode::*;
        let p = &self.p;
        let edge_reached = |mode| {
            let edge = edge_for(mode, self.direction).unwrap_or(Edge::Left);
            self.law.edge_error_rad(p, m, edge).abs() <= p.edge_tolerance_rad
        };
        let surface_tolerance_m = p.epsilon_v_mps * p.period_s;
        let on_s3 = theta_surface_reached(p, self.e_theta_rad, self.direction);
        match self.mode {
            RotateToEdge if edge_reached(RotateToEdge) => DriveOut,
            DriveOut if on_s3 => Radial,
            DriveOut if m.r_m >= p.r_max_m - surface_tolerance_m => RotateToOtherEdge,
            RotateToOtherEdge if edge_reached(RotateToOtherEdge) => DriveIn,
            DriveIn if on_s3 => Radial,
            DriveIn if m.r_m <= p.r_min_m + surface_tolerance_m => RotateToEdge,
            Radial if self.e_theta_rad.abs() > p.radial_reacquire_rad => Idle,
            Radial if self.radial_aligned && self.e_r_m.abs() <= p.goal_position_tolerance_m => {
                FinalRotation
            }
            FinalRotation if self.e_psi_rad.abs() <= p.goal_heading_tolerance_rad => Done,
            Done if self.e_theta_rad.abs() > p.radial_reacquire_rad => Idle,
            Done if self.e_r_m.abs() > 10.0 * p.goal_position_tolerance_m => Radial,
            mode => mode,
        }
    }

    fn command(&mut self, m: &Measurement) -> (f64, f64) {
        use ControlMode::*;
        match self.mode {
            RotateToEdge | RotateToOtherEdge => {
                let edge = edge_for(self.mode, self.direction).unwrap_or(Edge::Left);
                (0.0, self.rotate(self.law.edge_error_rad(&self.p, m, edge)))
            }
            DriveOut | DriveIn => self.drive(m),
            Radial => self.radial(m),
            FinalRotation => (0.0, self.final_rotation_omega()),
            Idle | Done | Hold | Search => (0.0, 0.0),
        }
    }

    /// Rotation in place onto a bearing target: omega = lambda_omega e + epsilon_omega sgn(e)
    /// (phi' = -omega at rest, so e shrinks and is reached in finite time).
    fn rotate(&self, error_rad: f64) -> f64 {
        self.p.lambda_omega_per_s * error_rad + self.p.epsilon_omega_radps * error_rad.signum()
    }

    /// Modes 2 and 4 / f0, f_s1, f_s2: drive on a T-curve holding the landmark on its edge,
    /// braking so S1/S2 (r) and S3 (theta) are met without overshoot.
    fn drive(&mut self, m: &Measurement) -> (f64, f64) {
        let p = &self.p;
        let outward = self.mode == ControlMode::DriveOut;
        let edge = edge_for(self.mode, self.direction).unwrap_or(Edge::Left);
        // The five-mode law takes phi from the image (centre of the extreme LEDs).
        let phi = self.law.centre_bearing_rad(p, m);
        let to_r_surface_m = if outward {
            p.r_max_m - m.r_m
        } else {
            m.r_m - p.r_min_m
        };
        // Path length to each surface along the T-curve: |dr| / cos phi and r dtheta / sin phi.
        let path_to_r_m = to_r_surface_m.max(0.0) / phi.cos().abs().max(0.2);
        let theta_left_rad = (self.e_theta_rad * direction_sign(self.direction)).max(0.0);
        let path_to_theta_m = m.r_m * theta_left_rad / phi.sin().abs().max(0.035);
        let speed = self
            .law
            .drive_speed_mps(p, m, outward)
            .min(p.v_max_mps)
            .min(p.landing_speed_mps(path_to_r_m))
            .min(p.landing_speed_mps(path_to_theta_m))
            .max(p.epsilon_v_mps);
        let v = self.ramp(if outward { -speed } else { speed });
        // psi' = theta' on a T-curve (eq. (6) corrected) plus feedback on the edge error.
        let feedforward = v * phi.sin() / m.r_m;
        let omega =
            feedforward + self.p.lambda_omega_per_s * self.law.edge_error_rad(&self.p, m, edge);
        (v, omega)
    }

    /// Mode 5 / f_s3: rotate until the landmark is at its bearing target, then drive
    /// radially. The target is not phi = 0 but steers back to theta* over
    /// `radial_lookahead_m` (the paper's suggested disturbance rejection): with
    /// theta' = v sin(phi) / r, phi_ref = -sgn(v) atan(r sin(e_theta) / lookahead).
    fn radial(&mut self, m: &Measurement) -> (f64, f64) {
        let p = &self.p;
        let limit = 0.5 * p.phi_edge_at_rad(p.r_min_m);
        let phi_ref = (-self.e_r_m.signum()
            * (m.r_m * self.e_theta_rad.sin() / p.radial_lookahead_m).atan())
        .clamp(-limit, limit);
        let phi = self.law.centre_bearing_rad(p, m);
        let error = phi - phi_ref;
        if error.abs() <= p.radial_align_tolerance_rad {
            self.radial_aligned = true;
        } else if error.abs() > 3.0 * p.radial_align_tolerance_rad {
            self.radial_aligned = false;
        }
        if !self.radial_aligned {
            return (0.0, self.rotate(error));
        }
        let v_des = self
            .law
            .radial_speed_mps(p, self.e_r_m)
            .clamp(-p.v_max_mps, p.v_max_mps);
        let v = self.ramp(v_des);
        let omega = v * phi.sin() / m.r_m + self.p.lambda_omega_per_s * error;
        (v, omega)
    }

    /// f3 (eq. (9)) to psi*: omega = -(lambda_psi e_psi + epsilon_omega sgn(e_psi)).
    fn final_rotation_omega(&self) -> f64 {
        -(self.p.lambda_psi_per_s * self.e_psi_rad
            + self.p.epsilon_omega_radps * self.e_psi_rad.signum())
    }

    /// Limits speed-ups to what the plant can follow in one period (braking is left to the
    /// plant, so a stop is never delayed).
    fn ramp(&self, v_mps: f64) -> f64 {
        let step = self.p.accel_max_mps2 * self.p.period_s;
        if v_mps.abs() > self.last_v_mps.abs() && v_mps * self.last_v_mps >= 0.0 {
            self.last_v_mps + (v_mps - self.last_v_mps).clamp(-step, step)
        } else {
            v_mps
        }
    }

    fn emit(&mut self, v_mps: f64, omega_radps: f64) -> ControlOutput {
        let v = v_mps.clamp(-self.p.v_max_mps, self.p.v_max_mps);
        let omega = omega_radps.clamp(-self.p.omega_max_radps, self.p.omega_max_radps);
        self.last_v_mps = v;
        self.last_omega_radps = omega;
        ControlOutput {
            v_mps: v,
            omega_radps: omega,
            mode: self.mode,
            direction: self.direction,
            goal_reached: self.mode == ControlMode::Done,
            fault: self.fault,
            e_r_m: self.e_r_m,
            e_theta_rad: self.e_theta_rad,
            e_psi_rad: self.e_psi_rad,
            mode_switches: self.mode_switches,
        }
    }
}
