//! keepsight's simulated plant: the kinematic unicycle of paper eq. (3) with actuator limits,
//! optional seeded actuation noise and wheel slip, a zero-order hold of the last command and
//! a command watchdog (both from the drive kit, `keepsight-drive`). Pure library: the IPC service wiring lives in `main.rs`; it and the
//! in-process engine drive the same node steps ([`LockstepPlant`], [`Plant::published_state`]).
//!
//! Each [`Plant::step`] advances `plant.step_ms`: the watchdog decides whether the held
//! command or a stop is the target, the actuator velocities slew toward it within the
//! acceleration limits (after clamping to the velocity limits), the disturbance model turns
//! them into the realized motion, and the pose is integrated exactly (circular arc) or with
//! RK4.

mod actuation;
pub mod drive;
mod integrate;
mod node;
mod recorder_gate;

pub use actuation::{Disturbance, slew};
pub use drive::SimDrive;
pub use integrate::{advance, exact_arc, rk4};
pub use keepsight_drive::{HeldCommand, Watchdog};
pub use node::LockstepPlant;
pub use recorder_gate::RecorderGate;

use keepsight_config::{Integrator, PlantConfig};
use keepsight_msgs::{DriveLink, PlantState, Pose2, PoseSource, VelocityCommand, WatchdogState};

/// The simulated unicycle.
#[derive(Debug, Clone)]
pub struct Plant {
    integrator: Integrator,
    step_ns: u64,
    v_max_mps: f64,
    omega_max_radps: f64,
    accel_max_mps2: f64,
    angular_accel_max_radps2: f64,
    pose: Pose2,
    v_mps: f64,
    omega_radps: f64,
    time_ns: u64,
    seq: u64,
    path_length_m: f64,
    command: Option<HeldCommand>,
    watchdog: Watchdog,
    emergency_stop: bool,
    disturbance: Disturbance,
}

impl Plant {
    /// A plant at rest at `start` (time 0), with noise and slip drawn from `seed`.
    pub fn new(cfg: &PlantConfig, start: Pose2, seed: u64) -> Self {
        Plant {
            integrator: cfg.integrator,
            step_ns: cfg.step_ns().max(1),
            v_max_mps: cfg.v_max_mps,
            omega_max_radps: cfg.omega_max_radps,
            accel_max_mps2: cfg.accel_max_mps2,
            angular_accel_max_radps2: cfg.angular_accel_max_radps2,
            pose: start,
            v_mps: 0.0,
            omega_radps: 0.0,
            time_ns: 0,
            seq: 0,
            path_length_m: 0.0,
            command: None,
            watchdog: Watchdog::new((cfg.watchdog_ms * 1e6).round() as u64),
            emergency_stop: cfg.watchdog_emergency_stop,
            disturbance: Disturbance::new(cfg, seed),
        }
    }

    /// Holds (v, omega) from now on; `time_ns` is the arrival time on the plant's clock and
    /// feeds the watchdog.
    pub fn apply_command(&mut self, v_mps: f64, omega_radps: f64, time_ns: u64) {
        self.apply_velocity_command(
            &VelocityCommand {
                seq: self.command.map_or(0, |c| c.seq + 1),
                source_frame_seq: u64::MAX,
                publish_time_ns: time_ns,
                v_mps,
                omega_radps,
                ..VelocityCommand::default()
            },
            time_ns,
        );
    }

    /// Holds a `control/command` message from now on (arrival at `time_ns`), keeping its
    /// provenance for [`PlantState`]. Non-finite velocities are treated as a stop.
    pub fn apply_velocity_command(&mut self, cmd: &VelocityCommand, time_ns: u64) {
        self.command = Some(HeldCommand::from_message(cmd, time_ns));
        self.watchdog.feed(time_ns);
    }

    /// Stands the robot still at once (a drive's emergency stop): both velocities zero.
    pub fn halt(&mut self) {
        self.v_mps = 0.0;
        self.omega_radps = 0.0;
    }

    /// Advances the plant by one step of `plant.step_ms`.
    pub fn step(&mut self) {
        let dt_s = self.step_ns as f64 * 1e-9;
        let moving = self.v_mps != 0.0 || self.omega_radps != 0.0;
        // The command must still be fresh at the end of this step.
        let fresh = self.watchdog.update(self.time_ns + self.step_ns, moving);
        let (v_target, omega_target) = match self.command {
            Some(c) if fresh => (
                c.v_mps.clamp(-self.v_max_mps, self.v_max_mps),
                c.omega_radps
                    .clamp(-self.omega_max_radps, self.omega_max_radps),
            ),
            _ => (0.0, 0.0),
        };
        if !fresh && self.command.is_some() && self.emergency_stop {
            // Watchdog expired: brake to standstill within this step.
            self.v_mps = 0.0;
            self.omega_radps = 0.0;
        } else {
            self.v_mps = slew(self.v_mps, v_target, self.accel_max_mps2 * dt_s);
            self.omega_radps = slew(
                self.omega_radps,
                omega_target,
                self.angular_accel_max_radps2 * dt_s,
            );
        }
        let (v_real, omega_real) = self.disturbance.realize(self.v_mps, self.omega_radps);
        self.pose = advance(self.integrator, &self.pose, v_real, omega_real, dt_s);
        self.path_length_m += v_real.abs() * dt_s;
        self.time_ns += self.step_ns;
        self.seq += 1;
        // Report the watchdog as of the new time (e.g. `stopped` once braking has finished).
        let moving = self.v_mps != 0.0 || self.omega_radps != 0.0;
        self.watchdog.update(self.time_ns, moving);
    }

    /// Steps until the plant time reaches `time_ns` (no step if it already has).
    pub fn advance_to(&mut self, time_ns: u64) {
        while self.time_ns < time_ns {
            self.step();
        }
    }

    /// The state as published on `plant/state`.
    pub fn state(&self) -> PlantState {
        let mut s = PlantState {
            seq: self.seq,
            time_ns: self.time_ns,
            pose: self.pose,
            v_mps: self.v_mps,
            omega_radps: self.omega_radps,
            watchdog: self.watchdog.state(),
            path_length_m: self.path_length_m,
            pose_source: PoseSource::Truth,
            link: DriveLink::None,
            ..PlantState::default()
        };
        HeldCommand::write_provenance(self.command.as_ref(), &mut s);
        s
    }

    /// True pose.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Plant time, nanoseconds since the start.
    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    /// Integration step, nanoseconds.
    pub fn step_ns(&self) -> u64 {
        self.step_ns
    }

    /// Watchdog state.
    pub fn watchdog(&self) -> WatchdogState {
        self.watchdog.state()
    }
}

#[cfg(test)]
mod tests;
