//! keepsight's motor-controller emulator: the firmware of a ROSArduinoBridge Arduino or a
//! RoboClaw on a pseudo-terminal, the motors and robot body it drives, and the link faults
//! of a real serial cable. Pure parts ([`Emulator`], [`wheels`], [`firmware`]) apart from the
//! pseudo-terminal ([`link`]) and the service wiring (`main.rs`).

pub mod firmware;
pub mod link;
pub mod wheels;

use firmware::{
    ArduinoFirmware, ArduinoSettings, Firmware, RoboclawFirmware, RoboclawSettings, StopCause,
};
use keepsight_config::{MotorConfig, MotorProtocol, WheelSide};
use keepsight_drive::DiffDrive;
use keepsight_msgs::Pose2;
use rand::{Rng, SeedableRng, rngs::StdRng};
use std::collections::VecDeque;
use wheels::{WheelFaults, Wheels};

/// The drive geometry of `[motor]`.
pub fn geometry(m: &MotorConfig) -> DiffDrive {
    DiffDrive {
        wheel_radius_m: m.wheel_radius_m,
        wheel_base_m: m.wheel_base_m,
        counts_per_rev: m.encoder_counts_per_rev,
    }
}

/// The baud rate the emulated firmware runs at (`motor.emulator.baud`, 0 = `motor.baud`).
pub fn firmware_baud(m: &MotorConfig) -> u32 {
    if m.emulator.baud == 0 {
        m.baud
    } else {
        m.emulator.baud
    }
}

/// The firmware of `[motor]`, powered up at time 0.
fn firmware(m: &MotorConfig) -> Firmware {
    let boot_delay_ns = (m.emulator.boot_delay_ms * 1e6).round() as u64;
    match m.protocol {
        MotorProtocol::Arduino => Firmware::Arduino(ArduinoFirmware::new(ArduinoSettings {
            baud: firmware_baud(m),
            boot_delay_ns,
            use_base: m.emulator.use_base,
        })),
        MotorProtocol::Roboclaw => Firmware::Roboclaw(RoboclawFirmware::new(RoboclawSettings {
            address: m.roboclaw_address,
            qpps: m.wheel_speed_max_radps * geometry(m).counts_per_rad(),
            boot_delay_ns,
        })),
    }
}

/// The emulated controller, motors and body, driven by bytes and time.
pub struct Emulator {
    firmware: Firmware,
    wheels: Wheels,
    rng: StdRng,
    corrupt_fraction: f64,
    reply_delay_ns: u64,
    replies: VecDeque<(u64, Vec<u8>)>,
    last_step_ns: u64,
    setpoints_zero: bool,
    stop_event: Option<StopEvent>,
}

/// A change of the wheel set-points to zero, with its time and cause.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopEvent {
    /// Emulator time, ns.
    pub time_ns: u64,
    /// Who stopped the wheels.
    pub cause: StopCause,
}

impl Emulator {
    /// The emulator of `[motor]` with the robot at `start`; `seed` drives the byte corruption.
    pub fn new(m: &MotorConfig, start: Pose2, seed: u64) -> Self {
        let e = &m.emulator;
        let faults = WheelFaults {
            slip_fraction: [e.slip_left_fraction, e.slip_right_fraction],
            stalled: [
                e.stall_wheel == WheelSide::Left,
                e.stall_wheel == WheelSide::Right,
            ],
        };
        Emulator {
            firmware: firmware(m),
            wheels: Wheels::new(geometry(m), e.motor_time_constant_ms * 1e-3, faults, start),
            rng: StdRng::seed_from_u64(seed),
            corrupt_fraction: e.corrupt_fraction,
            reply_delay_ns: (e.reply_delay_ms * 1e6).round() as u64,
            replies: VecDeque::new(),
            last_step_ns: 0,
            setpoints_zero: true,
            stop_event: None,
        }
    }

    /// Flips one bit of each byte with probability `corrupt_fraction`.
    fn corrupt(&mut self, bytes: &mut [u8]) {
        if self.corrupt_fraction <= 0.0 {
            return;
        }
        for b in bytes {
            if self.rng.random_bool(self.corrupt_fraction) {
                *b ^= 1 << self.rng.random_range(0..8);
            }
        }
    }

    /// Bytes from the host at `now_ns` (`garbled`: the line runs at another baud rate, so the
    /// firmware reads noise).
    pub fn on_input(&mut self, bytes: &[u8], now_ns: u64, garbled: bool) {
        self.step(now_ns);
        let mut bytes = bytes.to_vec();
        if garbled {
            self.rng.fill(&mut bytes[..]);
        }
        self.corrupt(&mut bytes);
        let mut out = Vec::new();
        self.firmware
            .on_bytes(&bytes, now_ns, &mut self.wheels, &mut out);
        self.queue(out, now_ns, garbled);
    }

    /// The host opened the port at `now_ns` (an Arduino resets).
    pub fn host_opened(&mut self, now_ns: u64) {
        self.step(now_ns);
        self.firmware.host_opened(now_ns, &mut self.wheels);
    }

    fn queue(&mut self, mut out: Vec<u8>, now_ns: u64, garbled: bool) {
        if out.is_empty() {
            return;
        }
        if garbled {
            self.rng.fill(&mut out[..]);
        }
        self.corrupt(&mut out);
        self.replies.push_back((now_ns + self.reply_delay_ns, out));
    }

    /// Replies due at `now_ns`, in order.
    pub fn take_output(&mut self, now_ns: u64) -> Vec<u8> {
        let mut out = Vec::new();
        while self.replies.front().is_some_and(|(due, _)| *due <= now_ns) {
            if let Some((_, bytes)) = self.replies.pop_front() {
                out.extend(bytes);
            }
        }
        out
    }

    /// Drops replies not sent yet (the link went down).
    pub fn drop_output(&mut self) {
        self.replies.clear();
    }

    /// Runs the firmware's loop and moves the motors and body to `now_ns`; reports the
    /// set-points turning zero (since the last call).
    pub fn advance(&mut self, now_ns: u64) -> Option<StopEvent> {
        self.step(now_ns);
        self.stop_event.take()
    }

    fn step(&mut self, now_ns: u64) {
        let mut out = Vec::new();
        self.firmware.poll(now_ns, &mut self.wheels, &mut out);
        self.queue(out, now_ns, false);
        let (setpoints, timeout) = self.firmware.setpoints_cps(now_ns);
        let dt_s = now_ns.saturating_sub(self.last_step_ns) as f64 * 1e-9;
        self.wheels.step(setpoints, dt_s);
        self.last_step_ns = self.last_step_ns.max(now_ns);
        let zero = setpoints == [0.0, 0.0];
        if zero && !self.setpoints_zero {
            self.stop_event = Some(StopEvent {
                time_ns: now_ns,
                cause: timeout.unwrap_or(StopCause::Command),
            });
        }
        self.setpoints_zero = zero;
    }

    /// Host input the firmware rejected so far ([`Firmware::rejected`]).
    pub fn rejected(&self) -> u64 {
        self.firmware.rejected()
    }

    /// The motors and body.
    pub fn wheels(&self) -> &Wheels {
        &self.wheels
    }
}
