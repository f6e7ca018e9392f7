//! keepsight's motor driver: a differential-drive robot's motor controller over a serial
//! port (ROSArduinoBridge or RoboClaw packet serial), as a drive of the drive kit.
//!
//! - [`port`]: opening the port by path, with actionable errors.
//! - [`link`]: the [`link::MotorLink`] trait and one implementation per protocol.
//! - [`drive`]: [`drive::MotorDrive`], the [`keepsight_drive::Drive`] over a link.
//! - [`probe`]: opening the port and proving the controller answers (driver start-up,
//!   `keepsight doctor`).

pub mod drive;
pub mod link;
pub mod port;
pub mod probe;

use keepsight_config::{MotorConfig, MotorProtocol};
use keepsight_drive::{DiffDrive, WheelLimits};
use std::time::Duration;

/// The drive geometry of `[motor]`.
pub fn geometry(m: &MotorConfig) -> DiffDrive {
    DiffDrive {
        wheel_radius_m: m.wheel_radius_m,
        wheel_base_m: m.wheel_base_m,
        counts_per_rev: m.encoder_counts_per_rev,
    }
}

/// The wheel limits of `[motor]`.
pub fn limits(m: &MotorConfig) -> WheelLimits {
    WheelLimits {
        speed_max_radps: m.wheel_speed_max_radps,
        accel_max_radps2: m.wheel_accel_max_radps2,
    }
}

/// The protocol link of `[motor]`.
pub fn link(m: &MotorConfig) -> Box<dyn link::MotorLink> {
    let timeout = Duration::from_secs_f64(m.reply_timeout_ms * 1e-3);
    match m.protocol {
        MotorProtocol::Arduino => Box::new(link::ArduinoLink::new(timeout, m.baud)),
        MotorProtocol::Roboclaw => Box::new(link::RoboclawLink::new(
            m.roboclaw_address,
            timeout,
            m.roboclaw_serial_timeout_ms,
        )),
    }
}
