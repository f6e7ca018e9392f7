//! [`MotorDrive`]: the drive kit's [`Drive`] over a serial motor controller. Converts body
//! velocity to wheel speeds within the wheel limits, integrates odometry from the encoders,
//! and handles the link: transient failures are retried, `failures_to_down` in a row (or a
//! vanished port) take the link down; the port is then reopened at its path, the controller
//! greeted again and the odometry baseline reset, so the pose does not jump.

use crate::link::{LinkError, MotorLink};
use crate::port;
use keepsight_drive::{DiffDrive, Drive, DriveReading, Odometry, WheelLimits, WheelSpeeds};
use keepsight_msgs::{DriveLink, Pose2, PoseSource};
use serialport::TTYPort;
use std::time::Duration;

/// How often a down link tries to reopen the port, ns.
const REOPEN_EVERY_NS: u64 = 100_000_000;

/// Port settings.
#[derive(Debug, Clone)]
pub struct PortSettings {
    /// Device path.
    pub path: String,
    /// Baud rate.
    pub baud: u32,
    /// Reply timeout.
    pub reply_timeout: Duration,
    /// Failed exchanges in a row that take the link down.
    pub failures_to_down: u32,
    /// How long a reopened port is greeted before it is closed and opened again
    /// (`motor.boot_wait_ms`: an Arduino resets at every open).
    pub boot_wait: Duration,
}

/// A serial motor controller as a [`Drive`].
pub struct MotorDrive {
    settings: PortSettings,
    link: Box<dyn MotorLink>,
    port: Option<TTYPort>,
    geometry: DiffDrive,
    limits: WheelLimits,
    odometry: Odometry,
    wheel_command: WheelSpeeds,
    last_apply_ns: Option<u64>,
    /// When the last accepted encoder reading was taken, ns.
    last_read_ns: Option<u64>,
    last_reject_log_ns: u64,
    failures: u32,
    outages: u32,
    next_reopen_ns: u64,
    /// A reopened port whose controller has not answered yet, and when it was opened, ns.
    reopened: Option<(TTYPort, u64)>,
    reading: DriveReading,
}

impl MotorDrive {
    /// A drive on an open, greeted `port`.
    pub fn new(
        settings: PortSettings,
        link: Box<dyn MotorLink>,
        port: TTYPort,
        geometry: DiffDrive,
        limits: WheelLimits,
        start: Pose2,
    ) -> Self {
        MotorDrive {
            settings,
            link,
            port: Some(port),
            geometry,
            limits,
            odometry: Odometry::new(geometry, start),
            wheel_command: WheelSpeeds::ZERO,
            last_apply_ns: None,
            last_read_ns: None,
            last_reject_log_ns: 0,
            failures: 0,
            outages: 0,
            next_reopen_ns: 0,
            reopened: None,
            reading: DriveReading {
                pose: start,
                pose_source: PoseSource::Odometry,
                link: DriveLink::Up,
                ..DriveReading::default()
            },
        }
    }

    /// Link outages so far.
    pub fn outages(&self) -> u32 {
        self.outages
    }

    /// Bytes per control cycle of the protocol.
    pub fn bytes_per_cycle(&self) -> usize {
        self.link.bytes_per_cycle()
    }

    fn fail(&mut self, e: LinkError, now_ns: u64) -> LinkError {
        self.failures += 1;
        if e.port_lost() || self.failures >= self.settings.failures_to_down {
            if self.port.take().is_some() {
                self.outages += 1;
                tracing::warn!(error = %e, failures = self.failures, outages = self.outages, "motor link down");
            }
            // The reading (and so plant/state) counts the outage from its first state on.
            self.reading.link = DriveLink::Down;
            self.reading.link_outages = self.outages;
            self.next_reopen_ns = now_ns + REOPEN_EVERY_NS;
        } else {
            tracing::debug!(error = %e, "motor exchange failed; retrying next cycle");
        }
        e
    }

    fn try_reopen(&mut self, now_ns: u64) {
        if self.port.is_some() || now_ns < self.next_reopen_ns {
            return;
        }
        self.next_reopen_ns = now_ns + REOPEN_EVERY_NS;
        let s = &self.settings;
        let reopened = match self.reopened.take() {
            // An Arduino resets at every open: greet the same port through its boot wait.
            Some((p, t)) if now_ns.saturating_sub(t) <= s.boot_wait.as_nanos() as u64 => {
                Some((p, t))
            }
            _ => port::open(&s.path, s.baud, s.reply_timeout)
                .map_err(|e| tracing::debug!(error = %e, "port still gone"))
                .ok()
                .map(|p| (p, now_ns)),
        };
        if let Some((mut p, opened_ns)) = reopened {
            match self.link.hello(&mut p) {
                Ok(()) => {
                    tracing::info!(port = %s.path, "motor link up again; odometry baseline reset");
                    self.port = Some(p);
                    self.failures = 0;
                    self.odometry.rebaseline();
                    self.last_read_ns = None;
                    self.wheel_command = WheelSpeeds::ZERO;
                    self.last_apply_ns = None;
                    self.reading.link = DriveLink::Up;
                }
                Err(e) => {
                    tracing::debug!(error = %e, "port back but the controller does not answer yet");
                    if !e.port_lost() {
                        self.reopened = Some((p, opened_ns));
                    }
                }
            }
        }
    }

    fn send(&mut self, wheels: WheelSpeeds, now_ns: u64) -> Result<(), LinkError> {
        let Some(port) = self.port.as_mut() else {
            return Err(LinkError::Down);
        };
        let cpr = self.geometry.counts_per_rad();
        let r = self
            .link
            .set_wheels(port, [wheels.left_radps * cpr, wheels.right_radps * cpr]);
        match r {
            Ok(()) => {
                self.wheel_command = wheels;
                self.failures = 0;
                Ok(())
            }
            Err(e) => Err(self.fail(e, now_ns)),
        }
    }

    /// Largest plausible encoder change over `dt_s` (twice the top wheel speed plus a margin):
    /// the ASCII protocol has no checksum, so a corrupted digit is caught here.
    fn max_counts(&self, dt_s: f64) -> u64 {
        let counts =
            2.0 * self.limits.speed_max_radps * self.geometry.counts_per_rad() * dt_s.max(0.05);
        // A float beyond u64 saturates; NaN (no geometry) bounds at the margin.
        (counts.ceil() as u64).saturating_add(50)
    }

    /// An encoder reading the odometry rejected: counted (the odometry's own count, logged
    /// on the first and then at most once a second) and treated as a failed exchange, so
    /// that a controller that keeps answering nonsense takes the link down.
    fn reject(
        &mut self,
        implausible: keepsight_drive::Implausible,
        now_ns: u64,
    ) -> Result<DriveReading, LinkError> {
        let rejected = self.odometry.rejected();
        if rejected == 1 || now_ns.saturating_sub(self.last_reject_log_ns) >= 1_000_000_000 {
            self.last_reject_log_ns = now_ns;
            tracing::warn!(reason = %implausible, rejected, "encoder reading rejected; odometry not updated");
        }
        let e = LinkError::Decode(keepsight_drive::protocol::DecodeError::Malformed(
            implausible.to_string(),
        ));
        self.fail(e, now_ns);
        Ok(self.reading)
    }
}

impl Drive for MotorDrive {
    type Error = LinkError;

    fn apply(&mut self, v_mps: f64, omega_radps: f64, now_ns: u64) -> Result<(), LinkError> {
        let dt_s = self
            .last_apply_ns
            .map_or(0.0, |t| now_ns.saturating_sub(t) as f64 * 1e-9);
        self.last_apply_ns = Some(now_ns);
        let target = self.geometry.wheel_speeds(v_mps, omega_radps);
        let next = self.limits.step(self.wheel_command, target, dt_s);
        self.send(next, now_ns)
    }

    fn stop(&mut self, now_ns: u64) -> Result<(), LinkError> {
        self.last_apply_ns = Some(now_ns);
        self.send(WheelSpeeds::ZERO, now_ns)
    }

    /// A down link is a reading too (link down, the outage counted, the last pose), not an
    /// error: plant/state then counts every outage from its first state on, as the log does
    /// (the drive node's fallback for an error repeats the last reading's count).
    fn read(&mut self, now_ns: u64) -> Result<DriveReading, LinkError> {
        self.try_reopen(now_ns);
        let Some(port) = self.port.as_mut() else {
            return Ok(self.reading);
        };
        let counts = match self.link.read_encoders(port) {
            Ok(c) => c,
            Err(e) => {
                self.fail(e, now_ns);
                return Ok(self.reading);
            }
        };
        let dt_s = self
            .last_read_ns
            .map_or(0.0, |t| now_ns.saturating_sub(t) as f64 * 1e-9);
        let (dl, dr) = match self
            .odometry
            .update(counts[0], counts[1], self.max_counts(dt_s))
        {
            Ok(step) => step,
            Err(implausible) => return self.reject(implausible, now_ns),
        };
        if self.last_read_ns.is_some() && dt_s > 0.0 {
            self.reading.v_mps = 0.5 * (dl + dr) / dt_s;
            self.reading.omega_radps = (dr - dl) / self.geometry.wheel_base_m / dt_s;
        }
        self.last_read_ns = Some(now_ns);
        self.failures = 0;
        self.reading.pose = self.odometry.pose();
        self.reading.path_length_m = self.odometry.path_length_m();
        self.reading.link = DriveLink::Up;
        self.reading.link_outages = self.outages;
        Ok(self.reading)
    }
}
