//! Start-up: open the port and prove the motor controller answers, else say why not in
//! terms a user can act on (the port, its permissions, the baud rate or protocol). The
//! driver runs it before it starts; `keepsight doctor` runs it to check a robot.

use crate::link::{LinkError, MotorLink};
use crate::port::{self, OpenError};
use keepsight_config::MotorConfig;
use serialport::TTYPort;
use std::time::Duration;
use thiserror::Error;

/// Greetings tried before giving up on a silent controller.
pub const HELLO_ATTEMPTS: u32 = 5;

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
        "the {protocol} controller on {path} does not answer at {baud} baud ({attempts} tries, last: {last}); \
         check motor.baud, motor.protocol and the wiring"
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
        /// The last failure.
        last: String,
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

/// Greets the controller on an open `port` with `link` until it answers.
pub fn greet(
    link: &mut dyn MotorLink,
    port: &mut TTYPort,
    m: &MotorConfig,
) -> Result<(), ProbeError> {
    let mut last_error = None;
    for _ in 0..HELLO_ATTEMPTS {
        match link.hello(port) {
            Ok(()) => return Ok(()),
            Err(e) if e.port_lost() => {
                return Err(ProbeError::Lost {
                    path: m.port.clone(),
                    source: e,
                });
            }
            Err(e) => last_error = Some(e),
        }
        // A RoboClaw drops a packet after a 10 ms pause: the next try starts clean.
        std::thread::sleep(Duration::from_millis(20));
    }
    Err(ProbeError::Silent {
        protocol: m.protocol.name(),
        path: m.port.clone(),
        baud: m.baud,
        attempts: HELLO_ATTEMPTS,
        last: last_error.map_or_else(|| "nothing".into(), |e| e.to_string()),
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
