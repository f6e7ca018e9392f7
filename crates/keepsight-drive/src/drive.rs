//! The [`Drive`] trait and [`DriveNode`], the drive-service logic every drive shares: hold
//! the last command, run the watchdog, command the drive or stop it, and turn its reading
//! into a `plant/state` sample with the command's provenance.

use crate::{HeldCommand, Watchdog};
use keepsight_msgs::{DriveLink, PlantState, PoseSource, VelocityCommand, WatchdogState};

/// What a drive reports each cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveReading {
    /// Pose of the robot: the truth (simulation) or odometry (a real drive).
    pub pose: keepsight_msgs::Pose2,
    /// Which of the two `pose` is.
    pub pose_source: PoseSource,
    /// Measured forward velocity, m/s.
    pub v_mps: f64,
    /// Measured angular velocity, rad/s.
    pub omega_radps: f64,
    /// Distance travelled since the start, metres.
    pub path_length_m: f64,
    /// State of the link to the motor controller.
    pub link: DriveLink,
    /// Link outages since the start.
    pub link_outages: u32,
}

/// The link state as the drive node sees it.
pub type LinkStatus = DriveLink;

/// Something that moves the robot: the simulated plant or a motor controller.
pub trait Drive {
    /// Why an operation failed (the node keeps running; a link error is reported as down).
    type Error: std::error::Error;

    /// Commands the body velocity (v m/s, omega rad/s) from now on.
    fn apply(&mut self, v_mps: f64, omega_radps: f64, now_ns: u64) -> Result<(), Self::Error>;

    /// Stops the wheels.
    fn stop(&mut self, now_ns: u64) -> Result<(), Self::Error>;

    /// Reads odometry and status.
    fn read(&mut self, now_ns: u64) -> Result<DriveReading, Self::Error>;
}

/// The shared drive-service step: command in, `plant/state` out.
#[derive(Debug)]
pub struct DriveNode {
    watchdog: Watchdog,
    held: Option<HeldCommand>,
    /// Set when the link went down: the held command is not applied until one arrives with
    /// the link up again.
    awaiting_fresh: bool,
    last_link: DriveLink,
    seq: u64,
    /// The held command the drive was last given, `(seq, publish_time_ns)`: the first cycle
    /// that sends a command stamps its `applied_time_ns`.
    last_sent: Option<(u64, u64)>,
}

impl DriveNode {
    /// A node whose watchdog expires `watchdog_ns` after the last command.
    pub fn new(watchdog_ns: u64) -> Self {
        DriveNode {
            watchdog: Watchdog::new(watchdog_ns),
            held: None,
            awaiting_fresh: false,
            last_link: DriveLink::None,
            seq: 0,
            last_sent: None,
        }
    }

    /// A `control/command` arrived at `now_ns`. One that arrives while the link is down is
    /// held (and reported) but does not release the wheels after the link returns: only a
    /// command that arrives with the link up does.
    pub fn on_command(&mut self, cmd: &VelocityCommand, now_ns: u64) {
        self.held = Some(HeldCommand::from_message(cmd, now_ns));
        self.watchdog.feed(now_ns);
        if self.last_link != DriveLink::Down {
            self.awaiting_fresh = false;
        }
    }

    /// The (v, omega) to command at `now_ns`, or `None` to stop: the held command while the
    /// watchdog is fresh and no link loss has happened since it arrived.
    pub fn target(&mut self, now_ns: u64, moving: bool) -> Option<(f64, f64)> {
        let fresh = self.watchdog.update(now_ns, moving);
        match self.held {
            Some(h) if fresh && !self.awaiting_fresh => Some((h.v_mps, h.omega_radps)),
            _ => None,
        }
    }

    /// One cycle at `now_ns`: commands `drive` (or stops it), reads it and returns the
    /// state to publish, the reading, and the cycle's error if any. When the read fails the
    /// state repeats `last` with the link marked down.
    pub fn cycle<D: Drive>(
        &mut self,
        drive: &mut D,
        now_ns: u64,
        last: &DriveReading,
    ) -> (PlantState, DriveReading, Option<D::Error>) {
        let moving = last.v_mps != 0.0 || last.omega_radps != 0.0;
        let applied = match self.target(now_ns, moving) {
            Some((v, w)) => {
                let r = drive.apply(v, w, now_ns);
                if r.is_ok() {
                    self.stamp_sent(now_ns);
                }
                r
            }
            None => drive.stop(now_ns),
        };
        // Read even after a failed command: the drive decides whether the link is down.
        let (reading, error) = match drive.read(now_ns) {
            Ok(r) => (r, applied.err()),
            Err(e) => (
                DriveReading {
                    link: DriveLink::Down,
                    ..*last
                },
                Some(e),
            ),
        };
        self.observe_link(reading.link);
        (self.state(&reading, now_ns), reading, error)
    }

    /// The held command has just gone to the drive: the first time, its `applied_time_ns`
    /// becomes `now_ns`, so `plant/state` tells when a command reached the wheels' controller
    /// (for a serial drive: when its bytes went on the wire), not when it arrived.
    fn stamp_sent(&mut self, now_ns: u64) {
        if let Some(h) = self.held.as_mut() {
            let key = (h.seq, h.publish_time_ns);
            if self.last_sent != Some(key) {
                self.last_sent = Some(key);
                h.applied_time_ns = now_ns;
            }
        }
    }

    /// Notes the link state: after a loss the held command is no longer applied.
    pub fn observe_link(&mut self, link: DriveLink) {
        if link == DriveLink::Down && self.last_link != DriveLink::Down {
            self.awaiting_fresh = true;
        }
        self.last_link = link;
    }

    /// The `plant/state` sample of `reading` at `now_ns`.
    pub fn state(&mut self, reading: &DriveReading, now_ns: u64) -> PlantState {
        let mut s = PlantState {
            seq: self.seq,
            time_ns: now_ns,
            pose: reading.pose,
            v_mps: reading.v_mps,
            omega_radps: reading.omega_radps,
            watchdog: self.watchdog.state(),
            path_length_m: reading.path_length_m,
            pose_source: reading.pose_source,
            link: reading.link,
            link_outages: reading.link_outages,
            ..PlantState::default()
        };
        HeldCommand::write_provenance(self.held.as_ref(), &mut s);
        self.seq += 1;
        s
    }

    /// The watchdog's state.
    pub fn watchdog(&self) -> WatchdogState {
        self.watchdog.state()
    }
}

#[cfg(test)]
mod tests;
