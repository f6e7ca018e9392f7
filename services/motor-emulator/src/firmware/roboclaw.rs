//! A RoboClaw in packet-serial mode, as the BasicMicro manual describes it: reads answered
//! with their data and CRC, writes executed and acknowledged with 0xFF only when their CRC
//! is right, a packet dropped after a 10 ms pause inside it, and the serial timeout
//! (command 14) stopping both motors when no valid packet came for that long.
//!
//! The motors have no electrical model: a speed command is each wheel's set-point (reached
//! at the command's acceleration, or at once), a duty cycle is that fraction of `qpps` (the
//! speed at 100 % duty). The board reports fixed readings: 12.0 V main battery, 25.0 degC,
//! status 0 (normal), empty command buffers.

use super::StopCause;
use crate::wheels::Wheels;
use keepsight_drive::protocol::roboclaw::{
    self, BUFFER_EMPTY, DUTY_FULL_SCALE, Motor, PacketParser, Reply, Request,
};

/// What command 21 answers (the manual: the version text ends with a line feed).
pub const VERSION: &str = "keepsight-motor-emulator RoboClaw v4.2.8\n";
/// What command 24 answers, tenths of a volt.
const MAIN_BATTERY_TENTHS_V: u16 = 120;
/// What command 82 answers, tenths of a degree C.
const TEMPERATURE_TENTHS_C: u16 = 250;
const NS_PER_S: f64 = 1e9;

/// The controller's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoboclawSettings {
    /// Packet-serial address, 0x80..=0x87.
    pub address: u8,
    /// Speed at 100 % duty, counts/s (the controller's QPPS setting).
    pub qpps: f64,
    /// Time from power-up to the first packet it reads, ns.
    pub boot_delay_ns: u64,
}

#[derive(Debug, Clone, Copy, Default)]
struct Channel {
    target_cps: f64,
    /// Acceleration of the last command, counts/s^2; `None`: at once.
    accel_cps2: Option<f64>,
    setpoint_cps: f64,
}

/// RoboClaw packet-serial firmware.
#[derive(Debug)]
pub struct RoboclawFirmware {
    settings: RoboclawSettings,
    parser: PacketParser,
    channels: [Channel; 2],
    serial_timeout_tenths: u8,
    last_packet_ns: Option<u64>,
    last_byte_ns: u64,
    last_step_ns: u64,
    /// Encoder counts at the last read of 16 / 17, for their wrap bits.
    last_read_counts: [i64; 2],
}

impl RoboclawFirmware {
    /// A controller powered up at time 0, serial timeout off (its factory default).
    pub fn new(settings: RoboclawSettings) -> Self {
        RoboclawFirmware {
            settings,
            parser: PacketParser::default(),
            channels: [Channel::default(); 2],
            serial_timeout_tenths: 0,
            last_packet_ns: None,
            last_byte_ns: 0,
            last_step_ns: 0,
            last_read_counts: [0; 2],
        }
    }

    /// Bytes from the host at `now_ns`; appends the replies to `out`.
    pub fn on_bytes(&mut self, bytes: &[u8], now_ns: u64, wheels: &mut Wheels, out: &mut Vec<u8>) {
        if bytes.is_empty() || now_ns < self.settings.boot_delay_ns {
            return;
        }
        // A pause of more than 10 ms inside a packet discards it.
        if now_ns.saturating_sub(self.last_byte_ns) > roboclaw::INTER_BYTE_TIMEOUT_MS * 1_000_000 {
            self.parser.reset();
        }
        self.last_byte_ns = now_ns;
        let mut packets = Vec::new();
        self.parser.push(bytes, |p| packets.push(p));
        for p in packets {
            if p.address != self.settings.address {
                continue;
            }
            self.ramp(now_ns);
            self.last_packet_ns = Some(now_ns);
            let reply = if p.request.is_write() {
                self.write(&p.request, wheels);
                Reply::Ack
            } else {
                self.read(&p.request, wheels)
            };
            out.extend(reply.encode(self.settings.address, &p.request));
        }
    }

    fn set(&mut self, motor: Motor, cps: f64, accel_cps2: Option<f64>) {
        let c = &mut self.channels[motor.index()];
        c.target_cps = cps;
        c.accel_cps2 = accel_cps2;
        if accel_cps2.is_none() {
            c.setpoint_cps = cps;
        }
    }

    fn write(&mut self, request: &Request, wheels: &mut Wheels) {
        let accel = |a: u32| (a > 0).then_some(f64::from(a));
        match *request {
            Request::SetSerialTimeout { tenths } => self.serial_timeout_tenths = tenths,
            Request::ResetEncoders => {
                wheels.reset_encoders();
                self.last_read_counts = [0; 2];
            }
            Request::DutyM1M2 { m1, m2 } => {
                let scale = self.settings.qpps / f64::from(DUTY_FULL_SCALE);
                self.set(Motor::M1, f64::from(m1) * scale, None);
                self.set(Motor::M2, f64::from(m2) * scale, None);
            }
            Request::Speed {
                motor,
                counts_per_s,
            } => self.set(motor, counts_per_s.into(), None),
            Request::SpeedM1M2 { m1, m2 } => {
                self.set(Motor::M1, m1.into(), None);
                self.set(Motor::M2, m2.into(), None);
            }
            Request::SpeedAccel {
                motor,
                accel: a,
                counts_per_s,
            } => self.set(motor, counts_per_s.into(), accel(a)),
            Request::SpeedAccelM1M2 { accel: a, m1, m2 } => {
                self.set(Motor::M1, m1.into(), accel(a));
                self.set(Motor::M2, m2.into(), accel(a));
            }
            _ => unreachable!("reads are answered by read()"),
        }
    }

    fn read(&mut self, request: &Request, wheels: &Wheels) -> Reply {
        let speeds = wheels.speeds_cps().map(|s| s.round() as i32);
        let counts = wheels.encoders();
        match *request {
            Request::ReadSerialTimeout => Reply::SerialTimeout {
                tenths: self.serial_timeout_tenths,
            },
            Request::ReadEncoder(m) => {
                let i = m.index();
                let (before, now) = (self.last_read_counts[i], counts[i]);
                self.last_read_counts[i] = now;
                // Bit 0 underflow, bit 1 backward, bit 2 overflow (of the 32-bit counter).
                let wrapped = before >> 32 != now >> 32;
                let status = u8::from(wrapped && now < before)
                    | u8::from(speeds[i] < 0) << 1
                    | u8::from(wrapped && now > before) << 2;
                Reply::Encoder {
                    count: now as u32,
                    status,
                }
            }
            Request::ReadSpeed(m) => Reply::Speed {
                counts_per_s: speeds[m.index()],
                status: u8::from(speeds[m.index()] < 0),
            },
            Request::ReadVersion => Reply::Version(VERSION.into()),
            Request::ReadMainBattery => Reply::MainBattery {
                tenths_v: MAIN_BATTERY_TENTHS_V,
            },
            Request::ReadBuffers => Reply::Buffers {
                m1: BUFFER_EMPTY,
                m2: BUFFER_EMPTY,
            },
            Request::ReadEncoders => Reply::Encoders {
                m1: counts[0] as u32,
                m2: counts[1] as u32,
            },
            Request::ReadSpeeds => Reply::Speeds {
                m1: speeds[0],
                m2: speeds[1],
            },
            Request::ReadTemperature => Reply::Temperature {
                tenths_c: TEMPERATURE_TENTHS_C,
            },
            Request::ReadStatus => Reply::Status(0),
            _ => unreachable!("writes are executed by write()"),
        }
    }

    /// Bytes from the host that formed no valid packet of this controller's commands.
    pub fn rejected(&self) -> u64 {
        self.parser.dropped()
    }

    /// Moves each set-point towards its target at its command's acceleration, up to `now_ns`.
    fn ramp(&mut self, now_ns: u64) {
        let dt_s = now_ns.saturating_sub(self.last_step_ns) as f64 / NS_PER_S;
        self.last_step_ns = self.last_step_ns.max(now_ns);
        for c in &mut self.channels {
            if let Some(a) = c.accel_cps2 {
                let step = a * dt_s;
                c.setpoint_cps += (c.target_cps - c.setpoint_cps).clamp(-step, step);
            }
        }
    }

    /// The set-points at `now_ns`, counts/s: each ramps to its target at its command's
    /// acceleration; the serial timeout zeroes both.
    pub fn setpoints_cps(&mut self, now_ns: u64) -> ([f64; 2], Option<StopCause>) {
        self.ramp(now_ns);
        let mut cause = None;
        let moving = self
            .channels
            .iter()
            .any(|c| c.setpoint_cps != 0.0 || c.target_cps != 0.0);
        if let Some(t) = self.last_packet_ns
            && self.serial_timeout_tenths > 0
            && moving
            && now_ns.saturating_sub(t) > u64::from(self.serial_timeout_tenths) * 100_000_000
        {
            self.channels = [Channel::default(); 2];
            cause = Some(StopCause::FirmwareTimeout);
        }
        (self.channels.map(|c| c.setpoint_cps), cause)
    }
}
