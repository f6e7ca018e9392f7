//! The controller's replies: decoded host side (CRC checked), encoded firmware side.

use super::{ACK, CRC, Request, VERSION_MAX_LEN};
use crate::protocol::DecodeError;

/// A decoded reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reply {
    /// 0xFF: the write was accepted.
    Ack,
    /// 15: the serial timeout, units of 100 ms.
    SerialTimeout {
        /// Timeout, units of 100 ms (0 = off).
        tenths: u8,
    },
    /// 16 / 17: one encoder's count and status bits (bit 0 underflow, bit 1 backward,
    /// bit 2 overflow).
    Encoder {
        /// Count (a wrapping 32-bit counter).
        count: u32,
        /// Status bits.
        status: u8,
    },
    /// 18 / 19: one encoder's speed, counts/s (a signed 32-bit value), and its direction
    /// byte (0 forward, 1 backward).
    Speed {
        /// Signed speed, counts/s.
        counts_per_s: i32,
        /// Direction: 1 = backward.
        status: u8,
    },
    /// 21: the firmware's version text, without its NUL (it ends with a line feed).
    Version(String),
    /// 24: main battery voltage, tenths of a volt.
    MainBattery {
        /// Voltage, tenths of a volt.
        tenths_v: u16,
    },
    /// 47: commands waiting in each buffer (0x80 = empty, 0 = the last one executing).
    Buffers {
        /// M1 buffer.
        m1: u8,
        /// M2 buffer.
        m2: u8,
    },
    /// 78: both encoder counts.
    Encoders {
        /// M1 count.
        m1: u32,
        /// M2 count.
        m2: u32,
    },
    /// 79: both instantaneous speeds, counts/s.
    Speeds {
        /// M1 speed.
        m1: i32,
        /// M2 speed.
        m2: i32,
    },
    /// 82: board temperature, tenths of a degree Celsius.
    Temperature {
        /// Temperature, tenths of a degree C.
        tenths_c: u16,
    },
    /// 90: status bits (0 = normal).
    Status(u32),
}

impl Reply {
    /// Decodes the reply `bytes` to `request` sent to `address`; `bytes` must hold exactly
    /// the reply ([`Request::reply_len`]). Never accepts a read reply whose CRC does not
    /// match, nor a write acknowledged with anything but 0xFF.
    pub fn decode(address: u8, request: &Request, bytes: &[u8]) -> Result<Reply, DecodeError> {
        let Some(want) = request.reply_len(bytes) else {
            return Err(DecodeError::Truncated {
                got: bytes.len(),
                want: bytes.len() + 1,
            });
        };
        if bytes.len() < want {
            return Err(DecodeError::Truncated {
                got: bytes.len(),
                want,
            });
        }
        if bytes.len() > want {
            return Err(DecodeError::Malformed(format!(
                "{} bytes, expected {want}",
                bytes.len()
            )));
        }
        if request.is_write() {
            return if bytes[0] == ACK {
                Ok(Reply::Ack)
            } else {
                Err(DecodeError::Malformed(format!("ack {:#04x}", bytes[0])))
            };
        }
        let (data, crc) = bytes.split_at(want - 2);
        let received = u16::from_be_bytes([crc[0], crc[1]]);
        let computed = reply_crc(address, request, data);
        if computed != received {
            return Err(DecodeError::Crc { computed, received });
        }
        Reply::from_data(request, data)
    }

    fn from_data(request: &Request, data: &[u8]) -> Result<Reply, DecodeError> {
        let u32_at =
            |i: usize| u32::from_be_bytes([data[i], data[i + 1], data[i + 2], data[i + 3]]);
        let u16_at = |i: usize| u16::from_be_bytes([data[i], data[i + 1]]);
        Ok(match request {
            Request::ReadSerialTimeout => Reply::SerialTimeout { tenths: data[0] },
            Request::ReadEncoder(_) => Reply::Encoder {
                count: u32_at(0),
                status: data[4],
            },
            Request::ReadSpeed(_) => Reply::Speed {
                counts_per_s: u32_at(0) as i32,
                status: data[4],
            },
            Request::ReadVersion => match data.split_last() {
                Some((0, text)) => Reply::Version(String::from_utf8_lossy(text).into_owned()),
                _ => {
                    return Err(DecodeError::Malformed(format!(
                        "version text without its NUL in {VERSION_MAX_LEN} bytes"
                    )));
                }
            },
            Request::ReadMainBattery => Reply::MainBattery {
                tenths_v: u16_at(0),
            },
            Request::ReadBuffers => Reply::Buffers {
                m1: data[0],
                m2: data[1],
            },
            Request::ReadEncoders => Reply::Encoders {
                m1: u32_at(0),
                m2: u32_at(4),
            },
            Request::ReadSpeeds => Reply::Speeds {
                m1: u32_at(0) as i32,
                m2: u32_at(4) as i32,
            },
            Request::ReadTemperature => Reply::Temperature {
                tenths_c: u16_at(0),
            },
            Request::ReadStatus => Reply::Status(u32_at(0)),
            _ => unreachable!("writes return before"),
        })
    }

    /// The reply bytes the controller at `address` sends for `request` (firmware side): the
    /// ack alone for a write, the data and its CRC for a read. A version text is cut to fit
    /// 48 bytes with its NUL.
    pub fn encode(&self, address: u8, request: &Request) -> Vec<u8> {
        let mut data = Vec::with_capacity(12);
        match self {
            Reply::Ack => return vec![ACK],
            Reply::SerialTimeout { tenths } => data.push(*tenths),
            Reply::Encoder { count, status } => {
                data.extend(count.to_be_bytes());
                data.push(*status);
            }
            Reply::Speed {
                counts_per_s,
                status,
            } => {
                data.extend(counts_per_s.to_be_bytes());
                data.push(*status);
            }
            Reply::Version(text) => {
                let bytes = text.as_bytes();
                data.extend(&bytes[..bytes.len().min(VERSION_MAX_LEN - 1)]);
                data.push(0);
            }
            Reply::MainBattery { tenths_v: v } | Reply::Temperature { tenths_c: v } => {
                data.extend(v.to_be_bytes());
            }
            Reply::Buffers { m1, m2 } => data.extend([*m1, *m2]),
            Reply::Encoders { m1, m2 } => {
                data.extend(m1.to_be_bytes());
                data.extend(m2.to_be_bytes());
            }
            Reply::Speeds { m1, m2 } => {
                data.extend(m1.to_be_bytes());
                data.extend(m2.to_be_bytes());
            }
            Reply::Status(s) => data.extend(s.to_be_bytes()),
        }
        let crc = reply_crc(address, request, &data);
        data.extend(crc.to_be_bytes());
        data
    }
}

/// The CRC of a read's reply: over the address and command sent, then the data.
fn reply_crc(address: u8, request: &Request, data: &[u8]) -> u16 {
    let mut digest = CRC.digest();
    digest.update(&[address, request.code()]);
    digest.update(data);
    digest.finalize()
}
