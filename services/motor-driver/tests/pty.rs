//! The motor driver against the firmware emulator over a real pseudo-terminal, per protocol:
//! commands reach the wheels with the right sign and speed, odometry over a driven square
//! matches the emulated robot, the driver sends nothing the firmware rejects, the link
//! survives an unplug and 1% corrupted bytes, the firmware's own timeout stops the wheels
//! when the driver is killed, the driver waits out a board's boot (an Arduino resets when
//! its port opens) and names what it tried when nothing answers, and a killed emulator's
//! port link is cleared by the next one.

mod rig;

use keepsight_msgs::DriveLink;
use rig::Rig;
use std::f64::consts::FRAC_PI_2;
use std::time::{Duration, Instant};

fn wrap(a: f64) -> f64 {
    keepsight_geometry::wrap_angle(a)
}

fn started(protocol: &str, overrides: &[&str]) -> Rig {
    let mut rig = Rig::new(protocol, overrides);
    rig.start_emulator();
    rig.start_driver();
    rig
}

/// Drives a 0.5 m square (four straights at 0.25 m/s, four 90 deg turns at 1 rad/s) and
/// compares the driver's odometry with the emulator's truth.
fn square(protocol: &str) {
    let mut rig = started(protocol, &[]);
    rig.drive(0.25, 0.0, Duration::from_millis(1500), |_| {});
    let (s, t) = (rig.state.unwrap(), rig.truth_state.unwrap());
    // Sign and speed at the wheels: the robot moves forward (+x at psi = 0) at the command.
    assert!((t.v_mps - 0.25).abs() < 0.0125, "true speed {}", t.v_mps);
    assert!((s.v_mps - 0.25).abs() < 0.02, "odometry speed {}", s.v_mps);
    assert!(t.pose.x_m > -2.0 + 0.2, "moved forward: {:?}", t.pose);
    assert_eq!(s.pose_source, keepsight_msgs::PoseSource::Odometry);
    assert_eq!(s.link, DriveLink::Up);
    rig.drive(0.0, 1.0, Duration::from_millis(500), |_| {});
    let t = rig.truth_state.unwrap();
    assert!(
        (t.omega_radps - 1.0).abs() < 0.05,
        "true omega {}",
        t.omega_radps
    );
    rig.drive(0.0, 1.0, Duration::from_secs_f64(FRAC_PI_2 - 0.5), |_| {});
    for _ in 0..3 {
        rig.drive(0.25, 0.0, Duration::from_secs(2), |_| {});
        rig.drive(0.0, 1.0, Duration::from_secs_f64(FRAC_PI_2), |_| {});
    }
    rig.drive(0.0, 0.0, Duration::from_millis(500), |_| {});
    let (s, t) = (rig.state.unwrap(), rig.truth_state.unwrap());
    let dist_err = (s.path_length_m - t.path_length_m).abs() / t.path_length_m;
    let heading_err = wrap(s.pose.psi_rad - t.pose.psi_rad).abs().to_degrees();
    eprintln!(
        "{protocol} square: true path {:.3} m, odometry {:.3} m ({:.3}%), heading error {heading_err:.3} deg, position error {:.4} m",
        t.path_length_m,
        s.path_length_m,
        100.0 * dist_err,
        (s.pose.x_m - t.pose.x_m).hypot(s.pose.y_m - t.pose.y_m)
    );
    assert!(t.path_length_m > 1.8, "{}", t.path_length_m);
    assert!(dist_err < 0.01, "distance error {dist_err}");
    assert!(heading_err < 1.0, "heading error {heading_err} deg");
    // Every byte the driver sent was a valid packet (RoboClaw) or a command the firmware
    // knows (ROSArduinoBridge).
    rig.stop_emulator();
    let log = rig.log_text("keepsight-motor-emulator");
    assert!(log.contains("rejected=0"), "{log}");
}

#[test]
fn arduino_square_path() {
    square("arduino");
}

#[test]
fn roboclaw_square_path() {
    square("roboclaw");
}

/// Unplug for 1 s mid-run: the driver reports the link down, reopens the same path, resumes
/// its odometry without a jump, and moves again only on a command newer than the outage.
fn unplug(protocol: &str) {
    let mut rig = started(protocol, &["plant.watchdog_ms=5000"]);
    rig.drive(0.2, 0.0, Duration::from_millis(800), |_| {});
    let mut pose_before_down = rig.state.map(|s| s.pose);
    rig.unplug(Duration::from_secs(1), 0);
    let mut saw_down = false;
    rig.drive(0.2, 0.0, Duration::from_millis(600), |r| {
        if let Some(s) = r.state {
            saw_down |= s.link == DriveLink::Down;
            if !saw_down {
                pose_before_down = Some(s.pose);
            }
        }
    });
    assert!(
        saw_down,
        "link reported down: {}",
        rig.log_text("keepsight-motor-driver")
    );
    // Stop commanding: the last command is still within the (5 s) watchdog.
    let t0 = Instant::now();
    let mut pose_after_up = None;
    rig.idle(Duration::from_secs(3), |r| {
        if let Some(s) = r.state
            && s.link == DriveLink::Up
            && pose_after_up.is_none()
        {
            pose_after_up = Some(s.pose);
        }
    });
    let s = rig.state.unwrap();
    assert_eq!(
        s.link,
        DriveLink::Up,
        "link back within 3 s: {}",
        rig.log_text("keepsight-motor-driver")
    );
    assert_eq!(s.link_outages, 1);
    let before = rig.truth_state.unwrap();
    rig.idle(Duration::from_millis(500), |_| {});
    let after = rig.truth_state.unwrap();
    let moved = (after.pose.x_m - before.pose.x_m).hypot(after.pose.y_m - before.pose.y_m);
    assert!(
        moved < 1e-3,
        "moved {moved} m on a command older than the outage ({:?})",
        t0.elapsed()
    );
    rig.drive(0.2, 0.0, Duration::from_millis(600), |_| {});
    let fresh = rig.truth_state.unwrap();
    assert!(
        fresh.pose.x_m > after.pose.x_m + 0.05,
        "a fresh command moves the robot"
    );
    // The odometry did not jump across the outage: it resumes from its last pose (the
    // motion during the outage, until the firmware's timeout stopped the wheels, is lost).
    let (a, b) = (pose_before_down.unwrap(), pose_after_up.unwrap());
    let jump = (b.x_m - a.x_m).hypot(b.y_m - a.y_m);
    assert!(jump < 0.01, "odometry jumped {jump} m across the outage");
    let s = rig.state.unwrap();
    let drift = (s.pose.x_m - fresh.pose.x_m).hypot(s.pose.y_m - fresh.pose.y_m);
    eprintln!("{protocol}: odometry behind the truth by {drift:.3} m after a 1 s outage");
}

#[test]
fn arduino_unplug_and_replug() {
    unplug("arduino");
}

#[test]
fn roboclaw_unplug_and_replug() {
    unplug("roboclaw");
}

/// 1% of the bytes corrupted both ways: no link loss, the odometry's pose still within 1%
/// of the distance and 1 deg. With ~30 bytes per exchange about a quarter of the exchanges
/// carry a corrupted byte, so three failures in a row (the default outage count) happen
/// every few seconds by chance: the test counts ten, as the HIL configs do.
///
/// The path length is printed, not bounded: ROSArduinoBridge's replies have no checksum,
/// and a flipped digit that stays within the driver's plausibility bound (an encoder jump
/// no wheel could make) is taken. The next good reading undoes it in the pose, since the
/// odometry works from the absolute counts, but the path length keeps the spurious step
/// out and back (a flip in the hundreds digit alone adds 2% on this 0.75 m run).
fn corrupted(protocol: &str) {
    let mut rig = started(
        protocol,
        &[
            "motor.emulator.corrupt_fraction=0.01",
            "motor.failures_to_down=10",
        ],
    );
    let mut downs = 0;
    rig.drive(0.25, 0.0, Duration::from_secs(3), |r| {
        downs += usize::from(r.state.is_some_and(|s| s.link == DriveLink::Down));
    });
    rig.drive(0.0, 0.0, Duration::from_millis(400), |_| {});
    let (s, t) = (rig.state.unwrap(), rig.truth_state.unwrap());
    let dist_err = (s.path_length_m - t.path_length_m).abs() / t.path_length_m;
    let position_err = (s.pose.x_m - t.pose.x_m).hypot(s.pose.y_m - t.pose.y_m) / t.path_length_m;
    let heading_err = wrap(s.pose.psi_rad - t.pose.psi_rad).abs().to_degrees();
    eprintln!(
        "{protocol} 1% corrupted: position error {:.3}% of the distance, heading error {heading_err:.3} deg, path length error {:.3}%, link-down samples {downs}",
        100.0 * position_err,
        100.0 * dist_err
    );
    assert_eq!(
        s.link_outages,
        0,
        "{}",
        rig.log_text("keepsight-motor-driver")
    );
    assert!(t.path_length_m > 0.5, "{}", t.path_length_m);
    assert!(position_err < 0.01, "position error {position_err}");
    assert!(heading_err < 1.0, "heading error {heading_err} deg");
}

#[test]
fn arduino_corrupted_bytes() {
    corrupted("arduino");
}

#[test]
fn roboclaw_corrupted_bytes() {
    corrupted("roboclaw");
}

/// SIGKILL of the driver while driving: the firmware's own timeout stops the wheels.
fn firmware_timeout(protocol: &str, expect_ms: std::ops::Range<f64>) {
    let mut rig = started(protocol, &[]);
    rig.drive(0.2, 0.0, Duration::from_millis(600), |_| {});
    let driver = rig.driver.take().unwrap();
    let killed_ns = keepsight_ipc::monotonic_ns();
    Rig::signal(&driver, libc::SIGKILL);
    let mut driver = driver;
    driver.wait().unwrap();
    rig.idle(Duration::from_millis(expect_ms.end as u64 + 300), |_| {});
    let events = rig.stop_events();
    let (t, cause) = events
        .iter()
        .find(|(t, _)| *t > killed_ns)
        .unwrap_or_else(|| {
            panic!(
                "no stop after the kill: {events:?}\n{}",
                rig.log_text("keepsight-motor-emulator")
            )
        });
    let ms = (*t - killed_ns) as f64 * 1e-6;
    eprintln!("{protocol}: firmware stopped the wheels {ms:.1} ms after SIGKILL of the driver");
    assert_eq!(cause, "FirmwareTimeout");
    assert!(expect_ms.contains(&ms), "{ms} ms");
}

#[test]
fn arduino_firmware_stops_after_two_seconds_without_the_driver() {
    // AUTO_STOP_INTERVAL, checked on every loop, from the last `m` (up to a cycle before).
    firmware_timeout("arduino", 1_900.0..2_100.0);
}

#[test]
fn roboclaw_serial_timeout_stops_without_the_driver() {
    // Serial timeout 100 ms, counted from the last valid packet (up to one cycle before).
    firmware_timeout("roboclaw", 50.0..160.0);
}

#[test]
fn no_such_port_is_bad_input() {
    let rig = Rig::new("arduino", &[]);
    let out = rig.run_driver();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("motor.port") && err.contains("no such port"),
        "{err}"
    );
}

#[test]
fn wrong_baud_is_reported() {
    let mut rig = Rig::new("roboclaw", &["motor.emulator.baud=38400"]);
    rig.start_emulator();
    let out = rig.run_driver();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("motor.baud") && err.contains("does not answer at 115200 baud"),
        "{err}"
    );
    assert!(err.contains("21 (Read Firmware Version)"), "{err}");
    assert!(err.contains("packet serial mode"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

/// The board resets when the driver opens the port and drops its input while it boots: the
/// driver greets it until it answers (within `motor.boot_wait_ms`, default 2 s), then drives.
fn waits_out_the_boot(protocol: &str, boot_delay_ms: u32) {
    let delay = format!("motor.emulator.boot_delay_ms={boot_delay_ms}");
    let mut rig = Rig::new(protocol, &[&delay]);
    rig.start_emulator();
    let t0 = Instant::now();
    rig.start_driver();
    let ready_ms = t0.elapsed().as_millis();
    let log = rig.log_text("keepsight-motor-driver");
    eprintln!(
        "{protocol}: driver ready {ready_ms} ms after its start, boot delay {boot_delay_ms} ms"
    );
    assert!(log.contains("the controller answered"), "{log}");
    rig.drive(0.2, 0.0, Duration::from_millis(800), |_| {});
    let t = rig.truth_state.unwrap();
    assert!(
        t.pose.x_m > -2.0 + 0.05,
        "drives after the boot: {:?}",
        t.pose
    );
}

#[test]
fn arduino_driver_waits_out_the_reset_on_open() {
    // An Uno's bootloader: about 1.5 s.
    waits_out_the_boot("arduino", 1_500);
}

#[test]
fn roboclaw_driver_waits_out_the_controllers_start_up() {
    waits_out_the_boot("roboclaw", 700);
}

#[test]
fn a_board_that_never_answers_is_one_line_naming_what_was_tried_and_the_causes() {
    let mut rig = Rig::new(
        "arduino",
        &[
            "motor.emulator.boot_delay_ms=30000",
            "motor.boot_wait_ms=600",
        ],
    );
    rig.start_emulator();
    let t0 = Instant::now();
    let out = rig.run_driver();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        t0.elapsed() >= Duration::from_millis(600),
        "gave up before the boot wait"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    for needle in [
        "motor.baud: the arduino controller",
        "does not answer at 57600 baud",
        "motor.boot_wait_ms = 600",
        "`b` (GET_BAUDRATE), then `e`",
        "still resetting",
        "another baud rate",
        "not ROSArduinoBridge",
        "USE_BASE",
    ] {
        assert!(err.contains(needle), "{needle:?} in {err}");
    }
}

#[test]
fn firmware_built_without_use_base_is_named() {
    let mut rig = Rig::new(
        "arduino",
        &["motor.emulator.use_base=false", "motor.boot_wait_ms=300"],
    );
    rig.start_emulator();
    let out = rig.run_driver();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(
            "`e` answered Invalid Command: the firmware was built without #define USE_BASE"
        ),
        "{err}"
    );
}

/// Pseudo-terminals opened until `device` exists again: the kernel hands out the lowest
/// free number, so a killed emulator's number soon names someone else's terminal.
fn reuse_pty_number(device: &std::path::Path) -> Vec<std::fs::File> {
    let mut held = Vec::new();
    while !device.exists() && held.len() < 64 {
        let ptmx = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open("/dev/ptmx");
        held.push(ptmx.unwrap());
    }
    held
}

/// A killed emulator leaves its link and record; the next emulator at that path removes
/// them (also when the pseudo-terminal number they name belongs to another terminal by
/// then) and links a new one. A link no record claims, or a plain file, is refused and
/// left alone.
#[test]
fn a_killed_emulators_port_link_is_replaced_and_nothing_else_is_touched() {
    let mut first = Rig::new("arduino", &[]);
    first.start_emulator();
    let old_device = std::fs::read_link(&first.port).unwrap();
    let emulator = first.emulator.take().unwrap();
    Rig::signal(&emulator, libc::SIGKILL);
    let mut emulator = emulator;
    emulator.wait().unwrap();
    assert_eq!(
        std::fs::read_link(&first.port).unwrap(),
        old_device,
        "left behind"
    );
    let held = reuse_pty_number(&old_device);
    assert!(
        old_device.exists(),
        "{} is another terminal now",
        old_device.display()
    );
    let mut second = Rig::new_at("arduino", &[], Some(first.port.clone()));
    second.start_emulator();
    let new_device = std::fs::read_link(&first.port).unwrap();
    assert_ne!(new_device, old_device);
    drop(held);
    second.stop_emulator();
    assert!(
        std::fs::symlink_metadata(&first.port).is_err(),
        "a clean exit removes the link"
    );
    let dir = first.port.parent().unwrap().to_owned();
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .filter(|n| n.to_string_lossy().contains("keepsight-emulator"))
        .collect();
    assert!(leftovers.is_empty(), "record left: {leftovers:?}");
    // Not the emulator's: a link without a record, and a file.
    for foreign in ["link", "file"] {
        if foreign == "link" {
            std::os::unix::fs::symlink("/dev/null", &first.port).unwrap();
        } else {
            std::fs::write(&first.port, b"mine").unwrap();
        }
        let out = first.run_emulator();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{foreign}: {err}");
        assert!(err.contains("motor.port"), "{err}");
        let meta = std::fs::symlink_metadata(&first.port).unwrap();
        assert_eq!(
            meta.file_type().is_symlink(),
            foreign == "link",
            "{foreign} left as it was"
        );
        std::fs::remove_file(&first.port).unwrap();
    }
}

/// `keepsight doctor CONFIG --json` on the rig's config (the emulator seen as real hardware:
/// `motor.emulator.enabled = false` for doctor), run as `uid` when given; the motor check.
fn doctor_motor_check(rig: &Rig, port: &std::path::Path, uid: Option<u32>) -> serde_json::Value {
    // A config every user can read, naming the port by its device.
    let dir = tempfile::tempdir().unwrap();
    std::fs::set_permissions(
        dir.path(),
        std::os::unix::fs::PermissionsExt::from_mode(0o755),
    )
    .unwrap();
    let config = dir.path().join("robot.toml");
    std::fs::copy(&rig.config, &config).unwrap();
    std::fs::set_permissions(&config, std::os::unix::fs::PermissionsExt::from_mode(0o644)).unwrap();
    let keepsight = keepsight_test_support::binary("keepsight");
    let mut cmd = match uid {
        // Another user with no supplementary groups (not tty, not dialout).
        Some(uid) => {
            let mut c = std::process::Command::new("setpriv");
            c.arg(format!("--reuid={uid}"))
                .arg(format!("--regid={uid}"))
                .arg("--clear-groups")
                .arg(&keepsight);
            c
        }
        None => std::process::Command::new(&keepsight),
    };
    cmd.arg("doctor")
        .arg(&config)
        .args(["--set", "motor.emulator.enabled=false", "--set"])
        .arg(format!("motor.port=\"{}\"", port.display()))
        .arg("--json");
    let out = cmd.output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let report: serde_json::Value = serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("{e}: {text} {}", String::from_utf8_lossy(&out.stderr)));
    // No camera on this machine: doctor fails overall, but it must have checked the motor.
    assert_eq!(out.status.code(), Some(1), "{report:#}");
    report["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "motor-port")
        .cloned()
        .unwrap_or_else(|| panic!("no motor-port check: {report:#}"))
}

#[test]
fn doctor_asks_the_firmware_and_names_a_wrong_baud_rate() {
    for protocol in ["arduino", "roboclaw"] {
        let mut rig = Rig::new(protocol, &[]);
        rig.start_emulator();
        let check = doctor_motor_check(&rig, &rig.port, None);
        assert_eq!(check["status"], "ok", "{check:#}");
        assert!(
            check["detail"].as_str().unwrap().contains("answers"),
            "{check:#}"
        );
    }
    let mut rig = Rig::new("roboclaw", &["motor.emulator.baud=38400"]);
    rig.start_emulator();
    let check = doctor_motor_check(&rig, &rig.port, None);
    assert_eq!(check["status"], "fail", "{check:#}");
    assert!(
        check["detail"].as_str().unwrap().starts_with("motor.baud:"),
        "{check:#}"
    );
}

/// Another user (uid 65534, no groups) may not open root's pseudo-terminal: doctor says to
/// join the `dialout` group. Needs root to switch users; skipped (and says so) otherwise.
#[test]
fn doctor_names_the_dialout_group_for_a_port_without_permission() {
    if unsafe { libc::geteuid() } != 0
        || std::process::Command::new("setpriv")
            .arg("--help")
            .output()
            .is_err()
    {
        eprintln!("skipped: needs root and setpriv (util-linux) to run doctor as another user");
        return;
    }
    let mut rig = Rig::new("arduino", &[]);
    rig.start_emulator();
    let device = std::fs::read_link(&rig.port).unwrap();
    let check = doctor_motor_check(&rig, &device, Some(65534));
    assert_eq!(check["status"], "fail", "{check:#}");
    assert!(
        check["detail"]
            .as_str()
            .unwrap()
            .contains("permission denied"),
        "{check:#}"
    );
    assert!(
        check["fix"].as_str().unwrap().contains("dialout"),
        "{check:#}"
    );
}
