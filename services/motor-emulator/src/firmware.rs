//! The emulated firmware of each protocol: parses the host's bytes with the drive kit's
//! codecs, answers like the real controller, holds the wheel set-points and applies the
//! firmware's own safety timeout (ROSArduinoBridge: motors off 2 s after the last motor
//! command; RoboClaw: the serial timeout set by command 14). Both model a boot time during
//! which input is dropped: at power-up, and for the Arduino each time the host opens the
//! port (its DTR line resets the board).

mod arduino;
mod roboclaw;

pub use arduino::{ArduinoFirmware, ArduinoSettings};
pub use roboclaw::{RoboclawFirmware, RoboclawSettings};

use crate::wheels::Wheels;

/// Why the set-points last changed to zero (for the emulator's log and the tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopCause {
    /// The host commanded zero.
    Command,
    /// The firmware's own timeout fired.
    FirmwareTimeout,
    /// The board reset (the Arduino's port was opened).
    Reset,
}

/// One of the two firmwares.
#[derive(Debug)]
pub enum Firmware {
    /// ROSArduinoBridge.
    Arduino(ArduinoFirmware),
    /// RoboClaw packet serial.
    Roboclaw(RoboclawFirmware),
}

impl Firmware {
    /// Handles bytes from the host at `now_ns`; appends the reply bytes to `out`.
    pub fn on_bytes(&mut self, bytes: &[u8], now_ns: u64, wheels: &mut Wheels, out: &mut Vec<u8>) {
        match self {
            Firmware::Arduino(f) => f.on_bytes(bytes, now_ns, wheels, out),
            Firmware::Roboclaw(f) => f.on_bytes(bytes, now_ns, wheels, out),
        }
    }

    /// Runs the firmware's loop at `now_ns` without new input (a blocking command that
    /// finished answers now); appends reply bytes to `out`.
    pub fn poll(&mut self, now_ns: u64, wheels: &mut Wheels, out: &mut Vec<u8>) {
        if let Firmware::Arduino(f) = self {
            f.poll(now_ns, wheels, out);
        }
    }

    /// The host opened the port at `now_ns` (DTR asserted): an Arduino resets and boots
    /// again, a RoboClaw does not notice.
    pub fn host_opened(&mut self, now_ns: u64, wheels: &mut Wheels) {
        if let Firmware::Arduino(f) = self {
            f.reset(now_ns, wheels);
        }
    }

    /// Host input the firmware rejected: RoboClaw bytes that formed no valid packet,
    /// ROSArduinoBridge commands answered `Invalid Command`.
    pub fn rejected(&self) -> u64 {
        match self {
            Firmware::Arduino(f) => f.rejected(),
            Firmware::Roboclaw(f) => f.rejected(),
        }
    }

    /// The wheel set-points at `now_ns` (counts/s) after the firmware's timeout; the second
    /// value reports a change to zero made by the firmware itself in this call.
    pub fn setpoints_cps(&mut self, now_ns: u64) -> ([f64; 2], Option<StopCause>) {
        match self {
            Firmware::Arduino(f) => f.setpoints_cps(now_ns),
            Firmware::Roboclaw(f) => f.setpoints_cps(now_ns),
        }
    }
}

#[cfg(test)]
mod tests;
