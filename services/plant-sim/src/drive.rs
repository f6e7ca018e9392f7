//! The simulated plant as a [`Drive`] of the drive kit, so the realtime plant service runs
//! the same drive loop ([`keepsight_drive::drive::DriveNode`]: held command, watchdog,
//! provenance) as the motor driver. The node decides what to command; the plant integrates
//! it on its own clock (`now_ns - t0_ns`).

use crate::Plant;
use keepsight_drive::{Drive, DriveReading};
use keepsight_msgs::{DriveLink, PoseSource};
use std::convert::Infallible;

/// The simulated unicycle behind the drive-kit interface, its clock started at `t0_ns`.
#[derive(Debug, Clone)]
pub struct SimDrive {
    plant: Plant,
    t0_ns: u64,
    emergency_stop: bool,
}

impl SimDrive {
    /// `plant` at plant time 0 = drive time `t0_ns`; `emergency_stop` as
    /// `plant.watchdog_emergency_stop` (a stop zeroes the velocities at once instead of
    /// decelerating at the limits).
    pub fn new(plant: Plant, t0_ns: u64, emergency_stop: bool) -> Self {
        SimDrive {
            plant,
            t0_ns,
            emergency_stop,
        }
    }

    /// Integrates up to drive time `now_ns`.
    fn advance(&mut self, now_ns: u64) {
        self.plant.advance_to(now_ns.saturating_sub(self.t0_ns));
    }

    /// The simulated plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }
}

impl Drive for SimDrive {
    type Error = Infallible;

    fn apply(&mut self, v_mps: f64, omega_radps: f64, now_ns: u64) -> Result<(), Infallible> {
        self.advance(now_ns);
        let t = self.plant.time_ns();
        self.plant.apply_command(v_mps, omega_radps, t);
        Ok(())
    }

    fn stop(&mut self, now_ns: u64) -> Result<(), Infallible> {
        self.advance(now_ns);
        let t = self.plant.time_ns();
        self.plant.apply_command(0.0, 0.0, t);
        if self.emergency_stop {
            self.plant.halt();
        }
        Ok(())
    }

    fn read(&mut self, now_ns: u64) -> Result<DriveReading, Infallible> {
        self.advance(now_ns);
        let s = self.plant.state();
        Ok(DriveReading {
            pose: s.pose,
            pose_source: PoseSource::Truth,
            v_mps: s.v_mps,
            omega_radps: s.omega_radps,
            path_length_m: s.path_length_m,
            link: DriveLink::None,
            link_outages: 0,
        })
    }
}
