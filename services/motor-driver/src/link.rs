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
    /// controller answers. Retried until `motor.boot_wait_ms` has passed.
    fn hello(&mut self, port: &mut TTYPort) -> Result<(), LinkError>;
    /// What [`MotorLink::hello`] sends, in the manual's or the firmware's words (for the
    /// error when the controller never answers).
    fn greeting(&self) -> &'static str;
    /// The likely causes of a controller that never answers the greeting, with the keys
    /// to change.
    fn silent_causes(&self) -> &'static str;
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

/// ROSArduinoBridge: `b` (the baud rate) and `e` to greet, `m L R` in ticks per 33 ms PID
/// frame, `e` for the encoders (the firmware's `long`, 32 bits, unwrapped here).
pub struct ArduinoLink {
    timeout: Duration,
    baud: u32,
    reader: arduino::ReplyReader,
    unwrap: [keepsight_drive::EncoderUnwrap; 2],
}

impl ArduinoLink {
    /// The encoder counts of `e`'s reply: the firmware's `long readEncoder()`, 32 bits,
    /// unwrapped; anything wider is not a reading.
    fn counts(&mut self, reply: arduino::Reply) -> Result<[i64; 2], LinkError> {
        let arduino::Reply::Counts { left, right } = reply else {
            return Err(malformed(format!("expected counts, got {reply:?}")));
        };
        match [left, right].map(|c| i32::try_from(c).map(|c| c as u32)) {
            [Ok(l), Ok(r)] => Ok([self.unwrap[0].update(l), self.unwrap[1].update(r)]),
            _ => Err(malformed(format!(
                "encoder counts {left} {right} beyond 32 bits"
            ))),
        }
    }

    /// A link waiting `timeout` for each reply, to a firmware built for `baud`.
    pub fn new(timeout: Duration, baud: u32) -> Self {
        ArduinoLink {
            timeout,
            baud,
            reader: arduino::ReplyReader::default(),
            unwrap: Default::default(),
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

fn malformed(what: String) -> LinkError {
    LinkError::Decode(DecodeError::Malformed(what))
}

impl MotorLink for ArduinoLink {
    fn hello(&mut self, port: &mut TTYPort) -> Result<(), LinkError> {
        // The reference host's handshake: `b` must answer the baud rate.
        match self.ask(port, arduino::Command::GetBaud)? {
            arduino::Reply::Value(v) if v == i64::from(self.baud) => {}
            arduino::Reply::Value(v) => {
                return Err(malformed(format!(
                    "`b` answered {v}: the firmware's BAUDRATE is {v}, set motor.baud = {v}"
                )));
            }
            other => {
                return Err(malformed(format!(
                    "`b` answered {other:?}, not the baud rate"
                )));
            }
        }
        self.unwrap = Default::default();
        match self.ask(port, arduino::Command::ReadEncoders)? {
            arduino::Reply::Invalid => Err(malformed(format!(
                "`b` answered {} but `e` answered Invalid Command: the firmware was built without #define USE_BASE",
                self.baud
            ))),
            reply => self.counts(reply).map(|_| ()),
        }
    }

    fn greeting(&self) -> &'static str {
        "ROSArduinoBridge `b` (GET_BAUDRATE), then `e` (READ_ENCODERS)"
    }

    fn silent_causes(&self) -> &'static str {
        "the board was still resetting after the port opened (raise motor.boot_wait_ms), the firmware \
         runs at another baud rate (its BAUDRATE; motor.baud), it is not ROSArduinoBridge \
         (motor.protocol), it was built without #define USE_BASE, or TX/RX are not wired"
    }

    fn set_wheels(&mut self, port: &mut TTYPort, counts_per_s: [f64; 2]) -> Result<(), LinkError> {
        let [left, right] = counts_per_s.map(|c| {
            arduino::ticks_per_frame(c)
                .round()
                .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i32
        });
        match self.ask(port, arduino::Command::Motors { left, right })? {
            arduino::Reply::Ok => Ok(()),
            other => Err(malformed(format!("expected OK, got {other:?}"))),
        }
    }

    fn read_encoders(&mut self, port: &mut TTYPort) -> Result<[i64; 2], LinkError> {
        let reply = self.ask(port, arduino::Command::ReadEncoders)?;
        self.counts(reply)
    }

    fn bytes_per_cycle(&self) -> usize {
        // "m -123 -123\r" + "OK\r\n" + "e\r" + "-1234567 -1234567\r\n" at typical widths.
        12 + 4 + 2 + 19
    }
}

/// RoboClaw packet serial: 21 (firmware version) and 14 (serial timeout) at start-up, 37
/// (signed speeds of both motors), 78 (both encoder counters).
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
        let address = self.address;
        let mut got = Vec::with_capacity(16);
        exchange(port, &request.encode(address), self.timeout, |bytes| {
            got.extend_from_slice(bytes);
            let want = request.reply_len(&got)?;
            (got.len() >= want).then(|| roboclaw::Reply::decode(address, &request, &got))
        })
    }
}

impl MotorLink for RoboclawLink {
    fn hello(&mut self, port: &mut TTYPort) -> Result<(), LinkError> {
        match self.ask(port, roboclaw::Request::ReadVersion)? {
            roboclaw::Reply::Version(v) => {
                tracing::info!(address = self.address, firmware = %v.trim_end(), "RoboClaw answers");
            }
            other => return Err(malformed(format!("expected the version, got {other:?}"))),
        }
        let tenths = self.serial_timeout_tenths;
        self.ask(port, roboclaw::Request::SetSerialTimeout { tenths })?;
        self.unwrap = Default::default();
        self.read_encoders(port).map(|_| ())
    }

    fn greeting(&self) -> &'static str {
        "RoboClaw 21 (Read Firmware Version), 14 (Set Serial Timeout), 78 (Read Encoder Counters)"
    }

    fn silent_causes(&self) -> &'static str {
        "the controller runs at another baud rate (set in Motion Studio; motor.baud), it is not in \
         packet serial mode or has another address (motor.roboclaw_address), it is not a RoboClaw \
         (motor.protocol), it is still starting (motor.boot_wait_ms), or S1/S2 are not wired to TX/RX"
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
            other => Err(malformed(format!("expected encoders, got {other:?}"))),
        }
    }

    fn bytes_per_cycle(&self) -> usize {
        // 37: 12 out + ack; 78: 2 out (a read has no CRC) + 8 data and 2 CRC back.
        12 + 1 + 2 + 10
    }
}
