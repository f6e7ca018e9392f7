//! One exchange at a time with the motor controller: the [`MotorLink`] trait (what a
//! protocol must do) and its two implementations. A reply is used only when it arrives
//! whole within the timeout and decodes (CRC, exact grammar); anything else is an error and
//! the input is flushed, so a late or partial reply never pairs with the next request.

use keepsight_drive::protocol::{DecodeError, arduino, roboclaw};
use serialport::{ClearBuffer, SerialPort, TTYPort};
use std::io::{self, Read, Write};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Why an exchange failed.
#[derive(Debug, Error)]
pub enum LinkError {
    /// No (complete) reply within the timeout.
    #[error("no reply within {0:?}")]
    Timeout(Duration),
    /// The reply was corrupt or not what was asked for.
    #[error("bad reply: {0}")]
    Decode(#[from] DecodeError),
    /// The port failed (unplugged: EIO / hang-up).
    #[error("port error: {0}")]
    Io(#[from] io::Error),
    /// The link is down; the driver is reopening the port.
    #[error("link down")]
    Down,
}

impl LinkError {
    /// Whether the port itself is gone (reopen it rather than retry).
    pub fn port_lost(&self) -> bool {
        matches!(self, LinkError::Io(_) | LinkError::Down)
    }
}

/// A motor-controller protocol as the driver uses it. To add a protocol: a codec in
/// `keepsight_drive::protocol`, an implementation of this trait here, and a variant of
/// `motor.protocol`.
pub trait MotorLink: Send {
    /// Start-up on a freshly opened port (e.g. the RoboClaw serial timeout); proves the
    /// controller answers.
    fn hello(&mut self, port: &mut TTYPort) -> Result<(), LinkError>;
    /// Sets both wheels' speed, encoder counts per second (left, right).
    fn set_wheels(&mut self, port: &mut TTYPort, counts_per_s: [f64; 2]) -> Result<(), LinkError>;
    /// Reads both encoder counts (left, right), unwrapped to 64 bits.
    fn read_encoders(&mut self, port: &mut TTYPort) -> Result<[i64; 2], LinkError>;
    /// Bytes on the wire per control cycle (command + read, both directions), for the
    /// utilisation figure.
    fn bytes_per_cycle(&self) -> usize;
}

/// Sends `request` and feeds what comes back to `accept` until it yields a value or the
/// deadline passes.
fn exchange<T>(
    port: &mut TTYPort,
    request: &[u8],
    timeout: Duration,
    mut accept: impl FnMut(&[u8]) -> Option<Result<T, DecodeError>>,
) -> Result<T, LinkError> {
    // A reply that came after its exchange timed out (a busy controller, or an emulator that
    // was not scheduled in time) must not be read as the start of this one's.
    flush_input(port);
    port.write_all(request)?;
    port.flush()?;
    let deadline = Instant::now() + timeout;
    let mut buf = [0u8; 64];
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            flush_input(port);
            return Err(LinkError::Timeout(timeout));
        }
        port.set_timeout(left).map_err(io::Error::other)?;
        match port.read(&mut buf) {
            Ok(0) => return Err(LinkError::Io(io::Error::from_raw_os_error(libc::EIO))),
            Ok(n) => {
                if let Some(r) = accept(&buf[..n]) {
                    if r.is_err() {
                        flush_input(port);
                    }
                    return r.map_err(LinkError::from);
                }
            }
            Err(e) if e.kind() == io::ErrorKind::TimedOut => {}
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(LinkError::Io(e)),
        }
    }
}

fn flush_input(port: &mut TTYPort) {
    if let Err(e) = port.clear(ClearBuffer::Input) {
        tracing::debug!(error = %e, "cannot flush the port's input");
    }
}

/// ROSArduinoBridge: `m L R` in counts per PID frame, `e` for the encoders.
pub struct ArduinoLink {
    timeout: Duration,
    reader: arduino::ReplyReader,
}

impl ArduinoLink {
    /// A link waiting `timeout` for each reply.
    pub fn new(timeout: Duration) -> Self {
        ArduinoLink {
            timeout,
            reader: arduino::ReplyReader::default(),
        }
    }

    fn ask(
        &mut self,
        port: &mut TTYPort,
        cmd: arduino::Command,
    ) -> Result<arduino::Reply, LinkError> {
        self.reader.reset();
        let reader = &mut self.reader;
        exchange(port, &cmd.encode(), self.timeout, |bytes| {
            let mut got = None;
            reader.push(bytes, |r| {
                got.get_or_insert(r);
            });
            got
        })
    }
}

impl MotorLink for ArduinoLink {
    fn hello(&mut self, port: &mut TTYPort) -> Result<(), LinkError> {
        self.read_encoders(port).map(|_| ())
    }

    fn set_wheels(&mut self, port: &mut TTYPort, counts_per_s: [f64; 2]) -> Result<(), LinkError> {
        let [left, right] = counts_per_s.map(|c| (c / arduino::PID_RATE_HZ).round() as i32);
        match self.ask(port, arduino::Command::Motors { left, right })? {
            arduino::Reply::Ok => Ok(()),
            other => Err(DecodeError::Malformed(format!("expected OK, got {other:?}")).into()),
        }
    }

    fn read_encoders(&mut self, port: &mut TTYPort) -> Result<[i64; 2], LinkError> {
        match self.ask(port, arduino::Command::ReadEncoders)? {
            arduino::Reply::Counts { left, right } => Ok([left, right]),
            other => Err(DecodeError::Malformed(format!("expected counts, got {other:?}")).into()),
        }
    }

    fn bytes_per_cycle(&self) -> usize {
        // "m -123 -123\r" + "OK\r\n" + "e\r" + "-1234567 -1234567\r\n" at typical widths.
        12 + 4 + 2 + 19
    }
}

/// RoboClaw packet serial: 37 (signed speeds), 78 (both encoders), 14 at start-up.
pub struct RoboclawLink {
    address: u8,
    timeout: Duration,
    serial_timeout_tenths: u8,
    unwrap: [keepsight_drive::EncoderUnwrap; 2],
}

impl RoboclawLink {
    /// A link to the controller at `address`; `serial_timeout_ms` is set at start-up.
    pub fn new(address: u8, timeout: Duration, serial_timeout_ms: u32) -> Self {
        RoboclawLink {
            address,
            timeout,
            serial_timeout_tenths: (serial_timeout_ms / 100).clamp(1, 255) as u8,
            unwrap: Default::default(),
        }
    }

    fn ask(
        &mut self,
        port: &mut TTYPort,
        request: roboclaw::Request,
    ) -> Result<roboclaw::Reply, LinkError> {
        let want = request.reply_len();
        let address = self.address;
        let mut got = Vec::with_capacity(want);
        exchange(port, &request.encode(address), self.timeout, |bytes| {
            got.extend_from_slice(bytes);
            (got.len() >= want).then(|| roboclaw::Reply::decode(address, &request, &got))
        })
    }
}

impl MotorLink for RoboclawLink {
    fn hello(&mut self, port: &mut TTYPort) -> Result<(), LinkError> {
        let tenths = self.serial_timeout_tenths;
        self.ask(port, roboclaw::Request::SetSerialTimeout { tenths })?;
        self.unwrap = Default::default();
        self.read_encoders(port).map(|_| ())
    }

    fn set_wheels(&mut self, port: &mut TTYPort, counts_per_s: [f64; 2]) -> Result<(), LinkError> {
        let [m1, m2] =
            counts_per_s.map(|c| c.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32);
        self.ask(port, roboclaw::Request::SpeedM1M2 { m1, m2 })
            .map(|_| ())
    }

    fn read_encoders(&mut self, port: &mut TTYPort) -> Result<[i64; 2], LinkError> {
        match self.ask(port, roboclaw::Request::ReadEncoders)? {
            roboclaw::Reply::Encoders { m1, m2 } => {
                Ok([self.unwrap[0].update(m1), self.unwrap[1].update(m2)])
            }
            other => {
                Err(DecodeError::Malformed(format!("expected encoders, got {other:?}")).into())
            }
        }
    }

    fn bytes_per_cycle(&self) -> usize {
        // 37: 12 out + ack; 78: 4 out + 10 back.
        12 + 1 + 4 + 10
    }
}
