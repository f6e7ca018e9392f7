//! ROSArduinoBridge: the ASCII serial protocol of the Arduino firmware of the
//! `ros_arduino_bridge` project (github.com/hbrobotics/ros_arduino_bridge, files
//! `ROSArduinoBridge.ino` and `commands.h`; default 57 600 baud, 8N1).
//!
//! A command is one letter, optionally followed by space-separated arguments, ended by a
//! carriage return (`\r`). The firmware answers each command with one line ended by `\r\n`
//! (`Serial.println`). The letters of its default branch: `a` analog read, `b` the baud rate,
//! `c` pin mode, `d` digital read, `e` encoders (`L R`), `m L R` motor speeds, `p` ping
//! sonar, `r` reset encoders, `s`/`t` servo write/read, `u Kp:Kd:Ki:Ko` PID gains, `w`
//! digital write, `x` analog write; `e`, `m`, `r`, `u` exist only when the firmware is built
//! with `#define USE_BASE`. Anything else, an empty line included, is answered
//! `Invalid Command`.
//!
//! `m L R` sets the target of each wheel in encoder ticks per PID frame; the PID runs every
//! `PID_INTERVAL = 1000 / 30` = 33 ms (integer division: 30.3 frames a second, not 30). The
//! firmware stops the motors by itself `AUTO_STOP_INTERVAL` = 2 000 ms after the last `m`.
//!
//! The protocol has no checksum: a reply is accepted only when it parses exactly, and the
//! driver adds a plausibility bound on encoder jumps. The firmware's own parser is lenient
//! (a missing argument is 0): [`FirmwareParser`] is that parser, for the emulator.

use super::{DecodeError, LineFramer};

/// Default baud rate of the firmware (`BAUDRATE`).
pub const DEFAULT_BAUD: u32 = 57_600;
/// The firmware's `PID_RATE`, frames per second (nominal).
pub const PID_RATE_HZ: u64 = 30;
/// The firmware's `PID_INTERVAL = 1000 / PID_RATE`: 33 ms, integer division.
pub const PID_INTERVAL_MS: u64 = 1000 / PID_RATE_HZ;
/// The firmware stops the motors this long after the last motor command
/// (`AUTO_STOP_INTERVAL`), milliseconds.
pub const AUTO_STOP_MS: u64 = 2_000;
/// Longest reply line the host accepts, bytes.
pub const MAX_LINE: usize = 40;
/// Size of each of the firmware's argument buffers (`char argv1[16]`, `argv2[16]`).
pub const ARG_CAPACITY: usize = 16;

/// Encoder ticks per PID frame of a wheel speed in counts per second.
pub fn ticks_per_frame(counts_per_s: f64) -> f64 {
    counts_per_s * PID_INTERVAL_MS as f64 / 1_000.0
}

/// Counts per second of a target in ticks per PID frame.
pub fn counts_per_s(ticks_per_frame: f64) -> f64 {
    ticks_per_frame * 1_000.0 / PID_INTERVAL_MS as f64
}

/// A command from the host to the firmware (the ones keepsight and the reference host
/// send).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// `b` (`GET_BAUDRATE`): the firmware answers its baud rate.
    GetBaud,
    /// `m L R` (`MOTOR_SPEEDS`): target speed of each wheel, ticks per PID frame (0 0 stops
    /// at once).
    Motors {
        /// Left wheel target, ticks per frame.
        left: i32,
        /// Right wheel target, ticks per frame.
        right: i32,
    },
    /// `e` (`READ_ENCODERS`): both encoder counts.
    ReadEncoders,
    /// `r` (`RESET_ENCODERS`): both encoders and the PID to zero.
    ResetEncoders,
    /// `u Kp:Kd:Ki:Ko` (`UPDATE_PID`): the PID gains.
    UpdatePid {
        /// Proportional gain.
        kp: i32,
        /// Derivative gain.
        kd: i32,
        /// Integral gain.
        ki: i32,
        /// Output divisor.
        ko: i32,
    },
}

impl Command {
    /// The bytes on the wire, `\r` included.
    pub fn encode(&self) -> Vec<u8> {
        match self {
            Command::GetBaud => "b\r".to_owned(),
            Command::Motors { left, right } => format!("m {left} {right}\r"),
            Command::ReadEncoders => "e\r".to_owned(),
            Command::ResetEncoders => "r\r".to_owned(),
            Command::UpdatePid { kp, kd, ki, ko } => format!("u {kp}:{kd}:{ki}:{ko}\r"),
        }
        .into_bytes()
    }
}

/// A reply line from the firmware.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reply {
    /// `OK`.
    Ok,
    /// One integer (`b`, `a`, `d`, `p`, `t`).
    Value(i64),
    /// `L R`: the encoder counts.
    Counts {
        /// Left encoder, counts.
        left: i64,
        /// Right encoder, counts.
        right: i64,
    },
    /// `Invalid Command`.
    Invalid,
}

impl Reply {
    /// The bytes on the wire, `\r\n` included (firmware side).
    pub fn encode(&self) -> Vec<u8> {
        match self {
            Reply::Ok => "OK\r\n".to_owned(),
            Reply::Value(v) => format!("{v}\r\n"),
            Reply::Counts { left, right } => format!("{left} {right}\r\n"),
            Reply::Invalid => "Invalid Command\r\n".to_owned(),
        }
        .into_bytes()
    }

    /// Parses one reply line (without its `\n`; a trailing `\r` is dropped), host side.
    /// Exact: `OK`, `Invalid Command`, one integer (a leading space allowed: later branches
    /// print `b`'s answer as ` 57600`) or two integers separated by one space.
    pub fn parse(line: &[u8]) -> Result<Reply, DecodeError> {
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        match line {
            b"OK" => return Ok(Reply::Ok),
            b"Invalid Command" => return Ok(Reply::Invalid),
            _ => {}
        }
        let text =
            std::str::from_utf8(line).map_err(|_| DecodeError::Malformed("not ASCII".into()))?;
        match text.split(' ').collect::<Vec<_>>()[..] {
            [v] | ["", v] => Ok(Reply::Value(parse_int(v)?)),
            [l, r] => Ok(Reply::Counts {
                left: parse_int(l)?,
                right: parse_int(r)?,
            }),
            _ => Err(DecodeError::Malformed(format!("unexpected reply `{text}`"))),
        }
    }
}

/// A decimal integer with an optional leading `-`, nothing else (no `+`, no spaces).
fn parse_int<T: std::str::FromStr>(s: &str) -> Result<T, DecodeError> {
    let digits = s.strip_prefix('-').unwrap_or(s);
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return Err(DecodeError::Malformed(format!("`{s}` is not an integer")));
    }
    s.parse()
        .map_err(|_| DecodeError::Malformed(format!("`{s}` is out of range")))
}

/// Host side: splits the firmware's byte stream into replies (`\n`-terminated).
#[derive(Debug, Clone)]
pub struct ReplyReader {
    lines: LineFramer,
}

impl Default for ReplyReader {
    fn default() -> Self {
        ReplyReader {
            lines: LineFramer::new(b'\n', MAX_LINE),
        }
    }
}

impl ReplyReader {
    /// Feeds bytes; `on_reply` gets each complete line's parse result.
    pub fn push(&mut self, bytes: &[u8], mut on_reply: impl FnMut(Result<Reply, DecodeError>)) {
        self.lines.push(bytes, |line| on_reply(Reply::parse(line)));
    }

    /// Drops a partial reply.
    pub fn reset(&mut self) {
        self.lines.reset();
    }
}

mod firmware_parser;

pub use firmware_parser::{CommandLine, FirmwareParser, atoi, split_pid_args};

#[cfg(test)]
mod tests;
