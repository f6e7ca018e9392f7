//! keepsight's drive kit: everything a service that moves the robot needs, as pure logic.
//!
//! - [`protocol`]: the byte-level codecs of the motor controllers keepsight speaks
//!   (ROSArduinoBridge ASCII and RoboClaw packet serial), both directions, so the motor
//!   driver and the firmware emulator share one implementation of each wire format.
//! - [`kinematics`]: differential-drive geometry, (v, omega) to wheel speeds and encoder
//!   counts, and wheel speed / acceleration limits that keep the commanded curvature.
//! - [`odometry`]: pose from encoder counts by exact arc integration.
//! - [`Watchdog`] and [`HeldCommand`]: the command watchdog and the zero-order hold with the
//!   provenance fields of `plant/state`.
//! - [`Drive`]: the trait a drive (simulated plant, motor driver) implements.

pub mod drive;
pub mod held;
pub mod kinematics;
pub mod odometry;
pub mod protocol;
mod watchdog;

pub use drive::{Drive, DriveReading, LinkStatus};
pub use held::HeldCommand;
pub use kinematics::{DiffDrive, WheelLimits, WheelSpeeds};
pub use odometry::{EncoderUnwrap, Implausible, Odometry};
pub use watchdog::Watchdog;
