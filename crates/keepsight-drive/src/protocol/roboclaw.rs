//! RoboClaw packet serial (BasicMicro *RoboClaw Series User Manual*, chapter "Packet
//! Serial"; BasicMicro's Python library `basicmicro` 2.0.10 speaks the same bytes).
//!
//! - A **write** command is `[address, command, data..., crc_hi, crc_lo]`; the controller
//!   acknowledges it with the single byte 0xFF.
//! - A **read** command is `[address, command]` with **no** CRC; the controller answers
//!   `[data..., crc_hi, crc_lo]`, the CRC covering the address and command sent plus the data.
//!
//! The address is 0x80..=0x87. The CRC is CRC16-CCITT (polynomial 0x1021, initial value 0, no
//! reflection: the XMODEM variant; 0x31C3 for `123456789`). Multi-byte values are big-endian.
//! A pause of more than 10 ms between the bytes of a packet makes the controller discard it;
//! a write with a bad CRC is not executed and gets no answer. The commands of this codec
//! (the manual's names):
//!
//! | # | manual name | data sent | reply |
//! |---|---|---|---|
//! | 14 | Set Serial Timeout | value (u8, x 100 ms, 0 = off) | ack |
//! | 15 | Read Serial Timeout | - | value (u8) |
//! | 16 / 17 | Read Encoder Count/Value M1 / M2 | - | count (u32), status (u8) |
//! | 18 / 19 | Read Encoder Speed M1 / M2 | - | counts/s (i32, signed), status (u8, 1 = backward) |
//! | 20 | Reset Quadrature Encoder Counters | - | ack |
//! | 21 | Read Firmware Version | - | text ending `\n`, NUL (at most 48 bytes) |
//! | 24 | Read Main Battery Voltage Level | - | tenths of a volt (u16) |
//! | 34 | Drive M1 / M2 With Signed Duty Cycle | M1, M2 duty (i16, +-32767) | ack |
//! | 35 / 36 | Drive M1 / M2 With Signed Speed | counts/s (i32) | ack |
//! | 37 | Drive M1 / M2 With Signed Speed (both) | M1, M2 counts/s (i32) | ack |
//! | 38 / 39 | Drive M1 / M2 With Signed Speed And Acceleration | accel (u32, counts/s^2), counts/s (i32) | ack |
//! | 40 | Drive M1 / M2 With Signed Speed And Acceleration (both) | accel (u32), M1, M2 counts/s (i32) | ack |
//! | 47 | Read Buffer Length | - | M1, M2 (u8 each; 0x80 = empty) |
//! | 78 | Read Encoder Counters | - | M1, M2 (u32 each) |
//! | 79 | Read ISpeeds Counters | - | M1, M2 counts/s (i32 each) |
//! | 82 | Read Temperature | - | tenths of a degree C (u16) |
//! | 90 | Read Status | - | status bits (u32) |

mod parser;
mod reply;

pub use parser::{Packet, PacketParser};
pub use reply::Reply;

use crc::{CRC_16_XMODEM, Crc};

/// CRC16-CCITT as RoboClaw computes it (poly 0x1021, init 0).
pub const CRC: Crc<u16> = Crc::<u16>::new(&CRC_16_XMODEM);
/// The acknowledgement byte of a write command.
pub const ACK: u8 = 0xFF;
/// Lowest packet-serial address.
pub const ADDRESS_MIN: u8 = 0x80;
/// Highest packet-serial address.
pub const ADDRESS_MAX: u8 = 0x87;
/// The controller discards a packet whose bytes are further apart than this, milliseconds.
pub const INTER_BYTE_TIMEOUT_MS: u64 = 10;
/// Longest reply of command 21 (Read Firmware Version), its NUL included, bytes.
pub const VERSION_MAX_LEN: usize = 48;
/// Full scale of a duty cycle (command 34): +-32767 is +-100 %.
pub const DUTY_FULL_SCALE: i16 = 32_767;
/// Buffer-length value (command 47) of an empty command buffer.
pub const BUFFER_EMPTY: u8 = 0x80;

/// CRC of `bytes`.
pub fn crc16(bytes: &[u8]) -> u16 {
    CRC.checksum(bytes)
}

/// One of the controller's two motor channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Motor {
    /// Channel 1 (keepsight: the left wheel).
    M1,
    /// Channel 2 (keepsight: the right wheel).
    M2,
}

impl Motor {
    /// 0 for M1, 1 for M2.
    pub const fn index(self) -> usize {
        match self {
            Motor::M1 => 0,
            Motor::M2 => 1,
        }
    }

    const fn pick(self, m1: u8, m2: u8) -> u8 {
        match self {
            Motor::M1 => m1,
            Motor::M2 => m2,
        }
    }
}

/// A request from the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// 14: stop both motors when no valid packet came for `tenths` x 100 ms (0 = never).
    SetSerialTimeout {
        /// Timeout, units of 100 ms.
        tenths: u8,
    },
    /// 15: the serial timeout.
    ReadSerialTimeout,
    /// 16 / 17: one encoder's count and status.
    ReadEncoder(Motor),
    /// 18 / 19: one encoder's speed.
    ReadSpeed(Motor),
    /// 20: both encoder counts to zero.
    ResetEncoders,
    /// 21: the firmware's version text.
    ReadVersion,
    /// 24: main battery voltage.
    ReadMainBattery,
    /// 34: signed duty cycle of both motors (+-32767 = +-100 %).
    DutyM1M2 {
        /// M1 duty.
        m1: i16,
        /// M2 duty.
        m2: i16,
    },
    /// 35 / 36: signed speed of one motor, counts/s.
    Speed {
        /// The motor.
        motor: Motor,
        /// Speed, counts/s.
        counts_per_s: i32,
    },
    /// 37: signed speed of both motors, counts/s.
    SpeedM1M2 {
        /// M1 speed, counts/s.
        m1: i32,
        /// M2 speed, counts/s.
        m2: i32,
    },
    /// 38 / 39: signed speed of one motor reached at `accel` counts/s^2.
    SpeedAccel {
        /// The motor.
        motor: Motor,
        /// Acceleration, counts/s^2.
        accel: u32,
        /// Speed, counts/s.
        counts_per_s: i32,
    },
    /// 40: signed speeds of both motors reached at `accel` counts/s^2.
    SpeedAccelM1M2 {
        /// Acceleration, counts/s^2.
        accel: u32,
        /// M1 speed, counts/s.
        m1: i32,
        /// M2 speed, counts/s.
        m2: i32,
    },
    /// 47: commands waiting in each motor's buffer.
    ReadBuffers,
    /// 78: both encoder counts.
    ReadEncoders,
    /// 79: both instantaneous speeds.
    ReadSpeeds,
    /// 82: board temperature.
    ReadTemperature,
    /// 90: status / error bits.
    ReadStatus,
}

/// Read commands of this codec (sent as `[address, command]`, no CRC).
const READ_CODES: [u8; 12] = [15, 16, 17, 18, 19, 21, 24, 47, 78, 79, 82, 90];

impl Request {
    /// The command number.
    pub const fn code(&self) -> u8 {
        match self {
            Request::SetSerialTimeout { .. } => 14,
            Request::ReadSerialTimeout => 15,
            Request::ReadEncoder(m) => m.pick(16, 17),
            Request::ReadSpeed(m) => m.pick(18, 19),
            Request::ResetEncoders => 20,
            Request::ReadVersion => 21,
            Request::ReadMainBattery => 24,
            Request::DutyM1M2 { .. } => 34,
            Request::Speed { motor, .. } => motor.pick(35, 36),
            Request::SpeedM1M2 { .. } => 37,
            Request::SpeedAccel { motor, .. } => motor.pick(38, 39),
            Request::SpeedAccelM1M2 { .. } => 40,
            Request::ReadBuffers => 47,
            Request::ReadEncoders => 78,
            Request::ReadSpeeds => 79,
            Request::ReadTemperature => 82,
            Request::ReadStatus => 90,
        }
    }

    /// Whether command `code` is a read of this codec (no CRC after it).
    pub fn is_read_code(code: u8) -> bool {
        READ_CODES.contains(&code)
    }

    /// Data bytes the host sends after write command `code`, `None` for a read or a command
    /// this codec does not know.
    pub const fn write_data_len(code: u8) -> Option<usize> {
        match code {
            20 => Some(0),
            14 => Some(1),
            34 => Some(4),
            35 | 36 => Some(4),
            37..=39 => Some(8),
            40 => Some(12),
            _ => None,
        }
    }

    /// Whether the command writes (CRC sent, acknowledged with 0xFF).
    pub fn is_write(&self) -> bool {
        Request::write_data_len(self.code()).is_some()
    }

    /// The whole reply's length given its first bytes `received`: 1 (the ack) for a write,
    /// data + 2 CRC bytes for a read; `None` while that is not known yet (the version text
    /// ends at its NUL).
    pub fn reply_len(&self, received: &[u8]) -> Option<usize> {
        let data = match self {
            _ if self.is_write() => return Some(1),
            Request::ReadVersion => {
                let window = &received[..received.len().min(VERSION_MAX_LEN)];
                return match window.iter().position(|&b| b == 0) {
                    Some(nul) => Some(nul + 1 + 2),
                    None if received.len() >= VERSION_MAX_LEN => Some(VERSION_MAX_LEN + 2),
                    None => None,
                };
            }
            Request::ReadSerialTimeout => 1,
            Request::ReadEncoder(_) | Request::ReadSpeed(_) => 5,
            Request::ReadMainBattery | Request::ReadBuffers | Request::ReadTemperature => 2,
            Request::ReadEncoders | Request::ReadSpeeds => 8,
            Request::ReadStatus => 4,
            _ => unreachable!("every write returned above"),
        };
        Some(data + 2)
    }

    /// The packet on the wire for the controller at `address`: `[address, command]` for a
    /// read, data and CRC appended for a write.
    pub fn encode(&self, address: u8) -> Vec<u8> {
        let mut p = vec![address, self.code()];
        match *self {
            Request::SetSerialTimeout { tenths } => p.push(tenths),
            Request::DutyM1M2 { m1, m2 } => {
                p.extend(m1.to_be_bytes());
                p.extend(m2.to_be_bytes());
            }
            Request::Speed { counts_per_s, .. } => p.extend(counts_per_s.to_be_bytes()),
            Request::SpeedM1M2 { m1, m2 } => {
                p.extend(m1.to_be_bytes());
                p.extend(m2.to_be_bytes());
            }
            Request::SpeedAccel {
                accel,
                counts_per_s,
                ..
            } => {
                p.extend(accel.to_be_bytes());
                p.extend(counts_per_s.to_be_bytes());
            }
            Request::SpeedAccelM1M2 { accel, m1, m2 } => {
                p.extend(accel.to_be_bytes());
                p.extend(m1.to_be_bytes());
                p.extend(m2.to_be_bytes());
            }
            _ => {}
        }
        if self.is_write() {
            let crc = crc16(&p);
            p.extend(crc.to_be_bytes());
        }
        p
    }

    /// The read request of command `code` (firmware side), `None` if it is not a read.
    pub fn read_from_code(code: u8) -> Option<Request> {
        Some(match code {
            15 => Request::ReadSerialTimeout,
            16 => Request::ReadEncoder(Motor::M1),
            17 => Request::ReadEncoder(Motor::M2),
            18 => Request::ReadSpeed(Motor::M1),
            19 => Request::ReadSpeed(Motor::M2),
            21 => Request::ReadVersion,
            24 => Request::ReadMainBattery,
            47 => Request::ReadBuffers,
            78 => Request::ReadEncoders,
            79 => Request::ReadSpeeds,
            82 => Request::ReadTemperature,
            90 => Request::ReadStatus,
            _ => return None,
        })
    }

    /// The write request of command `code` with its `data` (firmware side), `None` if
    /// unknown or the data length is wrong.
    pub fn write_from_parts(code: u8, data: &[u8]) -> Option<Request> {
        if Request::write_data_len(code) != Some(data.len()) {
            return None;
        }
        let i32_at =
            |i: usize| i32::from_be_bytes([data[i], data[i + 1], data[i + 2], data[i + 3]]);
        let u32_at =
            |i: usize| u32::from_be_bytes([data[i], data[i + 1], data[i + 2], data[i + 3]]);
        let i16_at = |i: usize| i16::from_be_bytes([data[i], data[i + 1]]);
        let motor = if code == 35 || code == 38 {
            Motor::M1
        } else {
            Motor::M2
        };
        Some(match code {
            14 => Request::SetSerialTimeout { tenths: data[0] },
            20 => Request::ResetEncoders,
            34 => Request::DutyM1M2 {
                m1: i16_at(0),
                m2: i16_at(2),
            },
            35 | 36 => Request::Speed {
                motor,
                counts_per_s: i32_at(0),
            },
            37 => Request::SpeedM1M2 {
                m1: i32_at(0),
                m2: i32_at(4),
            },
            38 | 39 => Request::SpeedAccel {
                motor,
                accel: u32_at(0),
                counts_per_s: i32_at(4),
            },
            40 => Request::SpeedAccelM1M2 {
                accel: u32_at(0),
                m1: i32_at(4),
                m2: i32_at(8),
            },
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests;
