//! The plant as a node of the closed loop: command in, state out. The plant service
//! (`main.rs`) and the in-process engine (`keepsight-engine`) both drive these steps; only
//! the transport around them differs.

use crate::Plant;
use keepsight_config::Config;
use keepsight_msgs::{PlantState, Pose2, VelocityCommand};

impl Plant {
    /// The state as published on `plant/state`: sequence `seq` (the frame in lockstep, the
    /// step count in realtime) and every time shifted by `t0_ns` (the wall-clock start in
    /// realtime, 0 in lockstep).
    pub fn published_state(&self, seq: u64, t0_ns: u64) -> PlantState {
        let mut s = self.state();
        s.seq = seq;
        s.time_ns += t0_ns;
        if s.applied_command_seq != u64::MAX {
            s.applied_time_ns += t0_ns;
        }
        s
    }
}

/// The lockstep plant: publishes state k, takes the command computed from frame k (or none,
/// when it did not come), advances one camera period and publishes state k + 1.
#[derive(Debug, Clone)]
pub struct LockstepPlant {
    plant: Plant,
    period_ns: u64,
    frame: u64,
}

impl LockstepPlant {
    /// The plant of `config`'s scenario at its start pose, frame 0.
    pub fn new(config: &Config) -> Self {
        LockstepPlant {
            plant: Plant::new(
                &config.plant,
                config.scenario.start.to_pose(),
                config.scenario.seed,
            ),
            period_ns: config.camera.period_ns(),
            frame: 0,
        }
    }

    /// The current frame k (the `seq` of [`Self::state`]).
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// State k as published on `plant/state` (seq = frame, time = plant time).
    pub fn state(&self) -> PlantState {
        self.plant.published_state(self.frame, 0)
    }

    /// The plant node's step: applies frame k's command `cmd` (the plant holds the previous
    /// one when it is `None`), advances one camera period and returns state k + 1.
    /// `on_plant_step` sees the pose after every integration step of the period.
    pub fn step(
        &mut self,
        cmd: Option<&VelocityCommand>,
        mut on_plant_step: impl FnMut(&Pose2),
    ) -> PlantState {
        if let Some(c) = cmd {
            self.plant.apply_velocity_command(c, self.plant.time_ns());
        }
        self.frame += 1;
        let until_ns = self.frame * self.period_ns;
        while self.plant.time_ns() < until_ns {
            self.plant.step();
            on_plant_step(&self.plant.pose());
        }
        self.state()
    }

    /// The simulated plant itself.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }
}
