//! `[motor]`: the motor driver's serial link, the robot's drive geometry and, for bench and
//! CI runs without hardware, `[motor.emulator]` (the firmware emulator on a pseudo-terminal).

use crate::validate::Validator;
use serde::{Deserialize, Serialize};

/// The motor controller's protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotorProtocol {
    /// ROSArduinoBridge ASCII firmware (the driver sends `b`, `e` and `m L R`).
    Arduino,
    /// BasicMicro RoboClaw packet serial.
    Roboclaw,
}

impl MotorProtocol {
    /// The name used in configs and logs.
    pub const fn name(self) -> &'static str {
        match self {
            MotorProtocol::Arduino => "arduino",
            MotorProtocol::Roboclaw => "roboclaw",
        }
    }
}

/// A wheel of the differential drive, for the emulator's faults.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WheelSide {
    /// No wheel.
    None,
    /// The left wheel (Arduino `L`, RoboClaw M1).
    Left,
    /// The right wheel (Arduino `R`, RoboClaw M2).
    Right,
}

/// ROSArduinoBridge's PID frame, `PID_INTERVAL = 1000 / 30` ms (integer division), seconds.
const ARDUINO_PID_INTERVAL_S: f64 = (1000 / 30) as f64 / 1000.0;

/// Baud rates the driver accepts (the standard rates both firmwares can be set to).
pub const BAUD_RATES: [u32; 7] = [9_600, 19_200, 38_400, 57_600, 115_200, 230_400, 460_800];

/// `[motor]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorConfig {
    /// `arduino` or `roboclaw`.
    pub protocol: MotorProtocol,
    /// Serial device path, e.g. `/dev/serial/by-id/usb-...` (a udev name that stays put).
    pub port: String,
    /// Baud rate, 8N1.
    pub baud: u32,
    /// How long `--fault motor-link@S` drops the link, seconds.
    pub link_outage_s: f64,
    /// Driver cycle rate (command, read encoders, publish `plant/state`), Hz.
    pub rate_hz: f64,
    /// How long the driver waits for a reply before it counts the exchange as failed, ms
    /// (RoboClaw's manual suggests 10 ms: the controller clears a partial packet after it).
    pub reply_timeout_ms: f64,
    /// Failed exchanges in a row after which the link is reported down.
    pub failures_to_down: u32,
    /// How long the driver keeps greeting a controller that does not answer at start-up, ms
    /// (an Arduino resets when its port opens and its bootloader drops input for 1-2 s).
    pub boot_wait_ms: f64,
    /// Wheel radius, metres.
    pub wheel_radius_m: f64,
    /// Distance between the wheels' contact points, metres.
    pub wheel_base_m: f64,
    /// Encoder counts per wheel revolution (after the gearbox; quadrature counts).
    pub encoder_counts_per_rev: f64,
    /// Largest |wheel speed| the driver commands, rad/s.
    pub wheel_speed_max_radps: f64,
    /// Largest |wheel acceleration| the driver commands, rad/s^2.
    pub wheel_accel_max_radps2: f64,
    /// RoboClaw packet-serial address (128..=135).
    pub roboclaw_address: u8,
    /// RoboClaw serial timeout the driver sets at start-up, ms (multiple of 100; the
    /// controller stops both motors when no valid packet came for this long).
    pub roboclaw_serial_timeout_ms: u32,
    /// The firmware emulator (HIL runs without hardware).
    pub emulator: MotorEmulatorConfig,
}

impl Default for MotorConfig {
    fn default() -> Self {
        MotorConfig {
            protocol: MotorProtocol::Arduino,
            port: String::new(),
            baud: 57_600,
            link_outage_s: 1.0,
            rate_hz: 50.0,
            reply_timeout_ms: 10.0,
            failures_to_down: 3,
            boot_wait_ms: 2_000.0,
            wheel_radius_m: 0.05,
            wheel_base_m: 0.3,
            encoder_counts_per_rev: 4096.0,
            wheel_speed_max_radps: 12.0,
            wheel_accel_max_radps2: 40.0,
            roboclaw_address: 0x80,
            roboclaw_serial_timeout_ms: 100,
            emulator: MotorEmulatorConfig::default(),
        }
    }
}

/// `[motor.emulator]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorEmulatorConfig {
    /// Run `keepsight-motor-emulator` on a pseudo-terminal linked at `motor.port`; the
    /// synthetic camera renders from its true pose (`sim/truth`).
    pub enabled: bool,
    /// Baud rate the emulated firmware listens at (0 = `motor.baud`); a different value
    /// makes it ignore the driver, like a controller set to another rate.
    pub baud: u32,
    /// First-order time constant of each wheel's speed response, ms.
    pub motor_time_constant_ms: f64,
    /// Fraction of the left wheel's motion lost to slip (0 = none).
    pub slip_left_fraction: f64,
    /// Fraction of the right wheel's motion lost to slip (0 = none).
    pub slip_right_fraction: f64,
    /// Fraction of the bytes it sends and receives that it corrupts (one bit flipped).
    pub corrupt_fraction: f64,
    /// Extra delay before each reply, ms.
    pub reply_delay_ms: f64,
    /// Time from power-up (and, for the Arduino, from each opening of the port, which
    /// resets the board) to the firmware reading input, ms; input is dropped meanwhile.
    pub boot_delay_ms: f64,
    /// The Arduino firmware was built with `#define USE_BASE` (`false`: it answers `e`, `m`,
    /// `r` and `u` with `Invalid Command`).
    pub use_base: bool,
    /// A wheel that does not turn (`none`, `left`, `right`).
    pub stall_wheel: WheelSide,
}

impl Default for MotorEmulatorConfig {
    fn default() -> Self {
        MotorEmulatorConfig {
            enabled: false,
            baud: 0,
            motor_time_constant_ms: 30.0,
            slip_left_fraction: 0.0,
            slip_right_fraction: 0.0,
            corrupt_fraction: 0.0,
            reply_delay_ms: 0.0,
            boot_delay_ms: 0.0,
            use_base: true,
            stall_wheel: WheelSide::None,
        }
    }
}

impl MotorConfig {
    /// Checks the section; `driven` tells whether `plant.kind = "motor-driver"` (then the port
    /// must be set), `camera_fps` bounds the rate from below.
    pub(crate) fn validate(&self, v: &mut Validator, driven: bool, camera_fps: f64) {
        v.check(!driven || !self.port.trim().is_empty(), "motor.port", || {
            "must name the serial device (e.g. /dev/serial/by-id/usb-...) when plant.kind = \"motor-driver\"".into()
        });
        v.check(!self.port.contains('\0'), "motor.port", || {
            "must not contain NUL".into()
        });
        v.check(BAUD_RATES.contains(&self.baud), "motor.baud", || {
            format!("must be one of {BAUD_RATES:?}, got {}", self.baud)
        });
        v.positive_at_most("motor.link_outage_s", self.link_outage_s, 60.0, "s");
        v.in_range("motor.rate_hz", self.rate_hz, 1.0, 500.0);
        // Only a motor driver publishes plant/state at motor.rate_hz.
        v.check(!driven || self.rate_hz >= camera_fps, "motor.rate_hz", || {
            format!(
                "must be at least camera.fps ({camera_fps}) so plant/state keeps up with the camera, got {}",
                self.rate_hz
            )
        });
        v.in_range(
            "motor.reply_timeout_ms",
            self.reply_timeout_ms,
            1.0,
            1_000.0,
        );
        v.count_in(
            "motor.failures_to_down",
            u64::from(self.failures_to_down),
            1,
            100,
        );
        v.non_negative_at_most("motor.boot_wait_ms", self.boot_wait_ms, 60_000.0, "ms");
        v.in_range("motor.wheel_radius_m", self.wheel_radius_m, 0.005, 2.0);
        v.in_range("motor.wheel_base_m", self.wheel_base_m, 0.02, 10.0);
        v.in_range(
            "motor.encoder_counts_per_rev",
            self.encoder_counts_per_rev,
            1.0,
            1e7,
        );
        v.positive_at_most(
            "motor.wheel_speed_max_radps",
            self.wheel_speed_max_radps,
            1_000.0,
            "rad/s",
        );
        v.positive_at_most(
            "motor.wheel_accel_max_radps2",
            self.wheel_accel_max_radps2,
            10_000.0,
            "rad/s^2",
        );
        v.count_in(
            "motor.roboclaw_address",
            u64::from(self.roboclaw_address),
            0x80,
            0x87,
        );
        let t = self.roboclaw_serial_timeout_ms;
        v.check(t.is_multiple_of(100) && (100..=25_500).contains(&t), "motor.roboclaw_serial_timeout_ms", || {
            format!("must be a multiple of 100 within [100, 25500] (the controller counts 100 ms units), got {t}")
        });
        let period_ms = 1_000.0 / self.rate_hz;
        v.check(
            self.protocol != MotorProtocol::Roboclaw || f64::from(t) >= 2.0 * period_ms,
            "motor.roboclaw_serial_timeout_ms",
            || {
                format!(
                    "must cover two driver cycles ({:.0} ms at motor.rate_hz = {})",
                    2.0 * period_ms,
                    self.rate_hz
                )
            },
        );
        v.check(2.0 * self.reply_timeout_ms <= period_ms, "motor.reply_timeout_ms", || {
            format!(
                "two exchanges (command, encoders) must fit one driver cycle: at most {:.1} ms at motor.rate_hz = {}",
                period_ms / 2.0,
                self.rate_hz
            )
        });
        self.validate_arduino_frame(v);
        self.emulator.validate(v);
    }

    /// Arduino targets are whole ticks per 33 ms PID frame: the top speed must be
    /// resolvable (else every command rounds to a crawl or to zero) and fit the firmware's
    /// 16-bit `atoi`.
    fn validate_arduino_frame(&self, v: &mut Validator) {
        if self.protocol != MotorProtocol::Arduino {
            return;
        }
        let counts_per_frame = self.wheel_speed_max_radps * self.encoder_counts_per_rev
            / core::f64::consts::TAU
            * ARDUINO_PID_INTERVAL_S;
        v.check(counts_per_frame >= 10.0, "motor.encoder_counts_per_rev", || {
            format!(
                "gives only {counts_per_frame:.1} ticks per 33 ms PID frame at motor.wheel_speed_max_radps; the \
                 Arduino firmware's targets are whole ticks per frame: need >= 10"
            )
        });
        v.check(counts_per_frame <= 32_767.0, "motor.encoder_counts_per_rev", || {
            format!(
                "gives {counts_per_frame:.0} ticks per 33 ms PID frame at motor.wheel_speed_max_radps; the \
                 Arduino firmware reads targets with a 16-bit atoi: at most 32767"
            )
        });
    }

    /// Driver cycle, nanoseconds.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }
}

impl MotorEmulatorConfig {
    fn validate(&self, v: &mut Validator) {
        v.check(
            self.baud == 0 || BAUD_RATES.contains(&self.baud),
            "motor.emulator.baud",
            || {
                format!(
                    "must be 0 (= motor.baud) or one of {BAUD_RATES:?}, got {}",
                    self.baud
                )
            },
        );
        v.positive_at_most(
            "motor.emulator.motor_time_constant_ms",
            self.motor_time_constant_ms,
            5_000.0,
            "ms",
        );
        v.in_range(
            "motor.emulator.slip_left_fraction",
            self.slip_left_fraction,
            0.0,
            0.9,
        );
        v.in_range(
            "motor.emulator.slip_right_fraction",
            self.slip_right_fraction,
            0.0,
            0.9,
        );
        v.in_range(
            "motor.emulator.corrupt_fraction",
            self.corrupt_fraction,
            0.0,
            0.5,
        );
        v.non_negative_at_most(
            "motor.emulator.reply_delay_ms",
            self.reply_delay_ms,
            1_000.0,
            "ms",
        );
        v.non_negative_at_most(
            "motor.emulator.boot_delay_ms",
            self.boot_delay_ms,
            60_000.0,
            "ms",
        );
    }
}

#[cfg(test)]
mod tests {
    use crate::parse;

    fn driven(extra: &[&str]) -> Vec<String> {
        let mut v = vec![
            "plant.kind=\"motor-driver\"".to_string(),
            "camera.backend=\"device\"".into(),
            "motor.port=\"/dev/ttyUSB0\"".into(),
            "scenario.timing=\"realtime\"".into(),
        ];
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    }

    #[test]
    fn the_odometry_rate_binds_only_a_motor_driver() {
        // The simulated plant publishes every step: a fast camera needs no motor keys.
        assert!(parse("t.toml", "", &["camera.fps=120.0".into()]).is_ok());
        let e = parse("t.toml", "", &driven(&["camera.fps=120.0"])).unwrap_err();
        assert_eq!(e.key, "motor.rate_hz");
    }

    #[test]
    fn a_motor_driver_needs_a_port() {
        let e = parse(
            "t.toml",
            "",
            &[
                "plant.kind=\"motor-driver\"".into(),
                "camera.backend=\"device\"".into(),
                "scenario.timing=\"realtime\"".into(),
            ],
        )
        .unwrap_err();
        assert_eq!(e.key, "motor.port");
        let c = parse("t.toml", "", &driven(&[])).unwrap();
        assert_eq!(c.plant.binary(), "keepsight-motor-driver");
    }

    #[test]
    fn each_key_is_checked() {
        for (set, key) in [
            ("motor.baud=12345", "motor.baud"),
            ("motor.link_outage_s=0", "motor.link_outage_s"),
            ("motor.rate_hz=10", "motor.rate_hz"),
            ("motor.wheel_radius_m=0", "motor.wheel_radius_m"),
            ("motor.wheel_base_m=-1", "motor.wheel_base_m"),
            (
                "motor.encoder_counts_per_rev=20",
                "motor.encoder_counts_per_rev",
            ),
            ("motor.roboclaw_address=7", "motor.roboclaw_address"),
            (
                "motor.roboclaw_serial_timeout_ms=150",
                "motor.roboclaw_serial_timeout_ms",
            ),
            ("motor.reply_timeout_ms=25", "motor.reply_timeout_ms"),
            ("motor.boot_wait_ms=-1", "motor.boot_wait_ms"),
            ("motor.boot_wait_ms=100000", "motor.boot_wait_ms"),
            (
                "motor.emulator.boot_delay_ms=-5",
                "motor.emulator.boot_delay_ms",
            ),
            (
                "motor.encoder_counts_per_rev=10000000",
                "motor.encoder_counts_per_rev",
            ),
            (
                "motor.emulator.corrupt_fraction=0.9",
                "motor.emulator.corrupt_fraction",
            ),
            (
                "motor.emulator.stall_wheel=\"middle\"",
                "motor.emulator.stall_wheel",
            ),
        ] {
            let mut extra = vec![set];
            if key == "motor.reply_timeout_ms" {
                extra.push("motor.rate_hz=50");
            }
            let e = parse("t.toml", "", &driven(&extra)).unwrap_err();
            assert!(e.key.starts_with(key), "{set}: {e}");
        }
    }
}
