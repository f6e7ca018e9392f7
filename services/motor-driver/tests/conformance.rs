//! The emulator against the vendors' own host code, through a real pseudo-terminal:
//!
//! - BasicMicro's RoboClaw library (PyPI `basicmicro` 2.0.10, pinned in
//!   tests/python/requirements.txt) reads the version, battery, temperature, status,
//!   buffers, encoders and speeds, sets speed, speed with acceleration and duty, resets the
//!   encoders, and sees a bad-CRC write not executed, a packet split by a pause dropped and
//!   the serial timeout stop the motors (tests/python/roboclaw_conformance.py).
//! - The ROSArduinoBridge reference host (tests/python/ros_arduino_host.py, ported from the
//!   project's arduino_driver.py) connects with its `b` handshake 1 s after opening the
//!   port, through the board's reset on open, and uses `u`, `r`, `e`, `m` and the other
//!   letters (tests/python/arduino_conformance.py).

#[allow(dead_code)]
mod rig;

use rig::Rig;
use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Runs `tests/python/SCRIPT ARGS` with the pinned venv's Python; its JSON report.
fn python(script: &str, args: &[String], timeout: Duration) -> serde_json::Value {
    let dir = keepsight_test_support::workspace().join("tests/python");
    let mut child = Command::new(keepsight_test_support::python())
        .arg(dir.join(script))
        .args(args)
        .current_dir(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > timeout {
            child.kill().ok();
            child.wait().ok();
            panic!("{script} still running after {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let (mut out, mut err) = (String::new(), String::new());
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    assert!(status.success(), "{script}: {status}\n{out}\n{err}");
    serde_json::from_str(out.trim().lines().last().unwrap_or_default())
        .unwrap_or_else(|e| panic!("{script}: {e}: {out}\n{err}"))
}

fn assert_no_failures(report: &serde_json::Value, rig: &Rig) {
    eprintln!("{:#}", report["observed"]);
    let failures = report["failures"].as_array().unwrap();
    assert!(
        failures.is_empty(),
        "{failures:#?}\n{}",
        rig.log_text("keepsight-motor-emulator")
    );
}

#[test]
fn basicmicro_library_drives_the_roboclaw_emulator() {
    let mut rig = Rig::new("roboclaw", &[]);
    rig.start_emulator();
    // The rig's [motor] defaults: 12 rad/s top speed, 4096 counts per revolution.
    let qpps = 12.0 * 4096.0 / std::f64::consts::TAU;
    let args = [
        rig.port.display().to_string(),
        "115200".into(),
        qpps.to_string(),
    ];
    let report = python("roboclaw_conformance.py", &args, Duration::from_secs(60));
    assert_no_failures(&report, &rig);
    let o = &report["observed"];
    // The library's ReadSpeedM2 returns the 32-bit word: -1000 counts/s is 2^32 - 1000,
    // not 1000 with a direction byte.
    let raw = o["speed_m2_raw"].as_u64().unwrap();
    assert!(
        ((1u64 << 32) - 1020..=(1 << 32) - 980).contains(&raw),
        "{raw}"
    );
    let stops = rig.stop_events();
    assert!(
        stops.iter().any(|(_, cause)| cause == "FirmwareTimeout"),
        "the serial timeout stopped the wheels: {stops:?}"
    );
}

#[test]
fn ros_arduino_bridge_reference_host_drives_the_arduino_emulator() {
    // The board resets when the host opens the port and boots for 0.8 s: the host's 1 s
    // wait before its `b` covers it, as on an Uno.
    let mut rig = Rig::new("arduino", &["motor.emulator.boot_delay_ms=800"]);
    rig.start_emulator();
    let args = [rig.port.display().to_string(), "57600".into()];
    let report = python("arduino_conformance.py", &args, Duration::from_secs(90));
    assert_no_failures(&report, &rig);
    let connect_s = report["observed"]["connect_s"].as_f64().unwrap();
    assert!(
        (1.0..2.0).contains(&connect_s),
        "connected after {connect_s} s"
    );
    let stops = rig.stop_events();
    assert!(
        stops.iter().any(|(_, cause)| cause == "FirmwareTimeout"),
        "the 2 s auto-stop stopped the wheels: {stops:?}"
    );
}

#[test]
fn the_reference_host_asks_again_when_the_board_still_boots() {
    // The host asks `b` 1 s after opening the port; this board boots for 1.5 s and drops
    // that `b`. The host's recv then waits out its 30 reads of 0.5 s and asks once more,
    // which the booted board answers: connected after about 16 s.
    let mut rig = Rig::new("arduino", &["motor.emulator.boot_delay_ms=1500"]);
    rig.start_emulator();
    let args = [rig.port.display().to_string(), "57600".into()];
    let report = python("arduino_conformance.py", &args, Duration::from_secs(120));
    assert_no_failures(&report, &rig);
    let connect_s = report["observed"]["connect_s"].as_f64().unwrap();
    assert!(
        connect_s > 15.0,
        "the first `b` came during the boot: {connect_s} s"
    );
}
