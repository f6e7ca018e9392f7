//! The motor driver's serial port: it opens (path, permissions, not busy) and the firmware
//! answers in `motor.protocol` at `motor.baud`, with the driver's own start-up code (nothing
//! moves: the greeting reads the encoders, and a RoboClaw gets its serial timeout).

use crate::{Check, Status};
use keepsight_config::{Config, MOTOR_DRIVER_SERVICE, PlantKind};
use keepsight_motor_driver::port::OpenError;
use keepsight_motor_driver::probe::{ProbeError, probe};

const NAME: &str = "motor-port";

/// The motor-port check, when the config has a motor driver.
pub fn check_motor(config: &Config) -> Option<Check> {
    if config.plant.kind == PlantKind::Sim {
        return None;
    }
    let m = &config.motor;
    if config.plant.binary() != MOTOR_DRIVER_SERVICE {
        return Some(Check::new(
            NAME,
            Status::Warn,
            format!(
                "plant.service = \"{}\" is your own motor driver: doctor does not know its protocol",
                config.plant.binary()
            ),
            "check by hand that its port opens and the controller answers",
        ));
    }
    if config.emulated() {
        return Some(Check::ok(
            NAME,
            format!(
                "{} is the motor emulator's pseudo-terminal (motor.emulator.enabled): created when the run starts, no hardware to check",
                m.port
            ),
        ));
    }
    Some(match probe(m) {
        Ok(r) => Check::ok(
            NAME,
            format!(
                "the {} controller answers on {} at {} baud (encoders {} {})",
                m.protocol.name(),
                m.port,
                m.baud,
                r.encoders[0],
                r.encoders[1]
            ),
        ),
        Err(e) => Check::new(NAME, Status::Fail, format!("{}: {e}", e.key()), fix_for(&e)),
    })
}

/// What to do about a failed probe.
fn fix_for(e: &ProbeError) -> &'static str {
    match e {
        ProbeError::Open(OpenError::NotFound { .. }) => {
            "plug the controller in and set motor.port to its name under /dev/serial/by-id/ (docs/motor-drivers.md has a udev rule for a stable name)"
        }
        ProbeError::Open(OpenError::PermissionDenied { .. }) => {
            "add the user to the dialout group: sudo usermod -aG dialout $USER, then log in again"
        }
        ProbeError::Open(OpenError::Busy { .. }) => {
            "stop the program holding the port (`fuser -v PORT` names it), e.g. a running keepsight"
        }
        ProbeError::Open(OpenError::Other { .. }) | ProbeError::Lost { .. } => {
            "check the cable and the controller's power"
        }
        ProbeError::Silent { .. } => {
            "set motor.baud to the controller's rate and motor.protocol to its firmware; check TX/RX wiring"
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn driven(port: &str) -> Config {
        let mut c = Config::default();
        c.plant.kind = PlantKind::MotorDriver;
        c.motor.port = port.into();
        c
    }

    #[test]
    fn only_a_motor_driver_gets_the_check() {
        assert!(check_motor(&Config::default()).is_none());
        let mut c = driven("/dev/ttyUSB0");
        c.plant.service = "my-motor-driver".into();
        let check = check_motor(&c).unwrap();
        assert_eq!(check.status, Status::Warn);
        assert!(check.detail.contains("my-motor-driver"));
        let mut c = driven("/tmp/x.tty");
        c.motor.emulator.enabled = true;
        assert_eq!(check_motor(&c).unwrap().status, Status::Ok);
    }

    #[test]
    fn a_missing_port_fails_with_the_key_and_the_fix() {
        let check = check_motor(&driven("/dev/serial/by-id/keepsight-no-such-port")).unwrap();
        assert_eq!(check.status, Status::Fail);
        assert!(check.detail.starts_with("motor.port: "), "{}", check.detail);
        assert!(check.detail.contains("no such port"), "{}", check.detail);
        assert!(check.fix.contains("/dev/serial/by-id"), "{}", check.fix);
    }

    #[test]
    fn a_file_that_is_not_a_serial_port_fails() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("not-a-tty");
        std::fs::write(&file, b"").unwrap();
        let check = check_motor(&driven(file.to_str().unwrap())).unwrap();
        assert_eq!(check.status, Status::Fail, "{check:?}");
    }
}
