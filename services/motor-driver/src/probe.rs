//! Start-up: open the port and prove the motor controller answers, else say why not in
//! terms a user can act on (the port, its permissions, the baud rate or protocol). The
//! greeting is retried for `motor.boot_wait_ms`: an Arduino resets when its port opens and
//! its bootloader drops what comes in for a second or two. The driver runs it before it
//! starts; `keepsight doctor` runs it to check a robot.

use crate::link::{LinkError, MotorLink};
use crate::port::{self, OpenError};
use keepsight_config::MotorConfig;
use serialport::TTYPort;
use std::time::{Duration, Instant};
use thiserror::Error;

/// A greeting starts at most this often (gentle on a bootloader; a RoboClaw drops a
/// partial packet after 10 ms, so the next try starts clean).
pub const GREET_EVERY: Duration = Duration::from_millis(50);

/// Why the controller is not usable.
#[derive(Debug, Error)]
pub enum ProbeError {
    /// The port did not open (absent, no permission, busy).
    #[error(transparent)]
    Open(#[from] OpenError),
    /// The port went away while greeting.
    #[error("{path}: {source}")]
    Lost {
        /// The port.
        path: String,
        /// What failed.
        source: LinkError,
    },
    /// The port opened but nothing answered in the protocol at that rate.
    #[error(
        "the {protocol} controller on {path} does not answer at {baud} baud 8N1: {attempts} greetings in \
         {waited_ms} ms (motor.boot_wait_ms = {boot_wait_ms}), each {greeting}; last: {last}; likely causes: {causes}"
    )]
    Silent {
        /// `motor.protocol`.
        protocol: &'static str,
        /// The port.
        path: String,
        /// `motor.baud`.
        baud: u32,
        /// Greetings tried.
        attempts: u32,
        /// Time spent greeting, ms.
        waited_ms: u64,
        /// `motor.boot_wait_ms`.
        boot_wait_ms: f64,
        /// What each greeting sent.
        greeting: &'static str,
        /// The last failure.
        last: String,
        /// What usually causes it.
        causes: &'static str,
    },
}

impl ProbeError {
    /// The config key to blame: `motor.port` for the port, `motor.baud` for a silent line.
    pub fn key(&self) -> &'static str {
        match self {
            ProbeError::Silent { .. } => "motor.baud",
            _ => "motor.port",
        }
    }
}

/// Greets the controller on an open `port` with `link` until it answers, for at least
/// `motor.boot_wait_ms` (at least once).
pub fn greet(
    link: &mut dyn MotorLink,
    port: &mut TTYPort,
    m: &MotorConfig,
) -> Result<(), ProbeError> {
    let started = Instant::now();
    let wait = Duration::from_secs_f64(m.boot_wait_ms * 1e-3);
    let mut attempts = 0;
    let last = loop {
        let attempt = Instant::now();
        attempts += 1;
        let e = match link.hello(port) {
            Ok(()) => {
                if attempts > 1 {
                    tracing::info!(
                        attempts,
                        waited_ms = started.elapsed().as_millis() as u64,
                        "the controller answered"
                    );
                }
                return Ok(());
            }
            Err(e) if e.port_lost() => {
                return Err(ProbeError::Lost {
                    path: m.port.clone(),
                    source: e,
                });
            }
            Err(e) => e,
        };
        tracing::debug!(attempts, error = %e, "no answer to the greeting yet");
        if started.elapsed() >= wait {
            break e;
        }
        let pause = GREET_EVERY.saturating_sub(attempt.elapsed());
        std::thread::sleep(pause.max(Duration::from_millis(20)));
    };
    Err(ProbeError::Silent {
        protocol: m.protocol.name(),
        path: m.port.clone(),
        baud: m.baud,
        attempts,
        waited_ms: started.elapsed().as_millis() as u64,
        boot_wait_ms: m.boot_wait_ms,
        greeting: link.greeting(),
        last: last.to_string(),
        causes: link.silent_causes(),
    })
}

/// Opens `motor.port` and greets the controller: the open port and its link, ready.
pub fn connect(m: &MotorConfig) -> Result<(TTYPort, Box<dyn MotorLink>), ProbeError> {
    let timeout = Duration::from_secs_f64(m.reply_timeout_ms * 1e-3);
    let mut port = port::open(&m.port, m.baud, timeout)?;
    let mut link = crate::link(m);
    greet(link.as_mut(), &mut port, m)?;
    Ok((port, link))
}

/// What a probe found: the encoder counts the controller reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProbeReport {
    /// Left and right encoder counts.
    pub encoders: [i64; 2],
}

/// Connects and reads the encoders once, moving nothing (`keepsight doctor`).
pub fn probe(m: &MotorConfig) -> Result<ProbeReport, ProbeError> {
    let (mut port, mut link) = connect(m)?;
    let encoders = link
        .read_encoders(&mut port)
        .map_err(|source| ProbeError::Lost {
            path: m.port.clone(),
            source,
        })?;
    Ok(ProbeReport { encoders })
}
