//! The closed loop on the serial path, without hardware: synthetic camera (rendering the
//! emulator's true pose), vision estimator, five-mode controller, `keepsight-motor-driver`
//! and `keepsight-motor-emulator` on a real pseudo-terminal, all started by `keepsight run`
//! from `configs/hil-*.toml`.
//!
//! Convergence from the paper's start and three others with the landmark in view on every
//! frame, for both protocols; drift of the odometry under wheel slip while vision still
//! brings the robot home; an unplugged cable; and the safety chain measured at the emulator.

use keepsight_e2e::{RunResult, Sandbox};
use std::path::Path;

/// The paper's start and three others: the mirror image (counter-clockwise), inside the
/// annulus, and a far start beside the goal line.
const STARTS: [(&str, &str); 4] = [
    ("paper", "{ x = -1.375, y = -2.382, psi_deg = 60.0 }"),
    ("ccw", "{ x = -1.375, y = 2.382, psi_deg = -60.0 }"),
    ("inside", "{ x = -0.693, y = -0.4, psi_deg = 30.0 }"),
    ("far", "{ x = -2.4, y = -1.2, psi_deg = 30.0 }"),
];

/// `keepsight run configs/hil-PROTOCOL.toml` with its port inside the sandbox, the services
/// logging at INFO (the emulator's wheel and link events are read from its log).
fn hil(sb: &Sandbox, protocol: &str, name: &str, args: &[&str]) -> RunResult {
    let port = format!(
        "motor.port=\"{}\"",
        sb.out.path().join(format!("{name}.tty")).display()
    );
    let dir = sb.out.path().join(name);
    let output = sb
        .keepsight()
        .env("RUST_LOG", "info")
        .args(["run", &format!("configs/hil-{protocol}.toml"), "--out"])
        .arg(&dir)
        .args(["--set", "supervisor.progress=false", "--set", &port])
        .args(args)
        .output()
        .unwrap();
    RunResult { dir, output }
}

/// Checks a converged HIL run: the goal reached, every frame with the landmark whole, the
/// states marked as odometry.
fn assert_converged(run: &RunResult) -> serde_json::Value {
    run.assert_exit(0);
    let s = run.summary();
    assert_eq!(s["converged"], true, "{s:#}");
    assert_eq!(s["stop_reason"], "goal-reached", "{s:#}");
    assert_eq!(s["fov_violation_frames"], 0, "{s:#}");
    assert_eq!(s["drive"]["pose_source"], "odometry", "{s:#}");
    assert_eq!(s["restarts"], 0, "{s:#}");
    s
}

fn converges_from_every_start(protocol: &str) {
    let sb = Sandbox::new();
    // One after the other: a realtime run must not compete with its siblings for the cores.
    let runs: Vec<(&str, RunResult)> = STARTS
        .iter()
        .map(|&(name, start)| {
            let start = format!("scenario.start={start}");
            (name, hil(&sb, protocol, name, &["--set", &start]))
        })
        .collect();
    for (name, run) in &runs {
        let s = assert_converged(run);
        eprintln!(
            "{protocol} {name}: converged in {:.1} s, final error {:.4} m / {:.3} deg, max |phi| {:.1} deg, odometry drift {:.4} m",
            s["sim_time_s"].as_f64().unwrap_or(f64::NAN),
            s["final_position_error_m"].as_f64().unwrap(),
            s["final_heading_error_deg"].as_f64().unwrap(),
            s["max_abs_phi_deg"].as_f64().unwrap(),
            s["drive"]["odometry_drift_m"].as_f64().unwrap(),
        );
        assert_eq!(s["drive"]["link_outages"], 0, "{name}: {s:#}");
        // Without slip the odometry follows the robot: within 1 % of the distance driven.
        let path_m = s["path_length_m"].as_f64().unwrap();
        assert!(
            s["drive"]["odometry_drift_m"].as_f64().unwrap() < 0.01 * path_m,
            "{name}: {s:#}"
        );
    }
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn roboclaw_converges_from_four_starts_with_the_landmark_in_view() {
    converges_from_every_start("roboclaw");
}

#[test]
fn arduino_converges_from_four_starts_with_the_landmark_in_view() {
    converges_from_every_start("arduino");
}

#[test]
fn slip_on_one_wheel_makes_the_odometry_drift_but_vision_brings_the_robot_home() {
    let sb = Sandbox::new();
    let run = hil(
        &sb,
        "roboclaw",
        "slip",
        &["--set", "motor.emulator.slip_left_fraction=0.03"],
    );
    let s = assert_converged(&run);
    let drift = s["drive"]["odometry_drift_m"].as_f64().unwrap();
    let error = s["final_position_error_m"].as_f64().unwrap();
    eprintln!("3% slip on the left wheel: odometry drift {drift:.3} m, final error {error:.4} m");
    assert!(drift > 0.02, "the odometry should drift under slip: {s:#}");
    assert!(error < 0.05, "{s:#}");
}

/// The `t_ns` of every `marker` line of a service log, in order.
fn log_times_ns(log: &Path, marker: &str) -> Vec<u64> {
    std::fs::read_to_string(log)
        .unwrap_or_else(|e| panic!("{}: {e}", log.display()))
        .lines()
        .filter(|l| l.contains(marker))
        .filter_map(|l| {
            let t = l.split("t_ns=").nth(1)?;
            t.split_whitespace().next()?.parse().ok()
        })
        .collect()
}

fn link_outage(protocol: &str) {
    let sb = Sandbox::new();
    let run = hil(&sb, protocol, "outage", &["--fault", "motor-link@6"]);
    let s = assert_converged(&run);
    assert_eq!(s["faults"][0]["service"], "motor-link", "{s:#}");
    assert_eq!(s["faults"][0]["fired"], true, "{s:#}");
    assert_eq!(s["drive"]["link_outages"], 1, "{s:#}");
    let down_s = s["drive"]["longest_link_down_s"].as_f64().unwrap();
    eprintln!(
        "{protocol}: link down {down_s:.3} s for a 1 s unplug; {s:#}",
        s = s["drive"]
    );
    // motor.link_outage_s = 1 s, seen by the driver within its failure detection and reopen;
    // an Arduino then resets when the driver opens the port again and boots for
    // motor.emulator.boot_delay_ms (1 s in hil-arduino.toml).
    let boot_s = if protocol == "arduino" { 1.0 } else { 0.0 };
    assert!((0.9 + boot_s..1.5 + boot_s).contains(&down_s), "{s:#}");
    assert!(!s["drive"]["link_down_at_end"].as_bool().unwrap());
    let emulator_log = run.dir.join("logs/motor-emulator.log");
    assert_eq!(log_times_ns(&emulator_log, "link dropped").len(), 1);
    assert_eq!(log_times_ns(&emulator_log, "link restored").len(), 1);
}

#[test]
fn roboclaw_survives_an_unplugged_cable_and_reports_it() {
    link_outage("roboclaw");
}

#[test]
fn arduino_survives_an_unplugged_cable_and_reports_it() {
    link_outage("arduino");
}

/// SIGKILL of the controller (restarted only after 400 ms, longer than the watchdog): the
/// emulator sees the wheel set-points go to zero within `plant.watchdog_ms`, one driver
/// cycle and the firmware's own latency of the kill, and the run still converges after the
/// restart.
fn killed_controller_zeroes_the_wheels(protocol: &str) {
    let sb = Sandbox::new();
    let run = hil(
        &sb,
        protocol,
        "kill",
        &[
            "--set",
            "supervisor.restart.controller.backoff_ms=400",
            "--fault",
            "controller@6",
        ],
    );
    run.assert_exit(0);
    let s = run.summary();
    assert_eq!(s["converged"], true, "{s:#}");
    let fired_ns = s["faults"][0]["fired_at_ns"].as_u64().expect("fired");
    let zero_ns = log_times_ns(
        &run.dir.join("logs/motor-emulator.log"),
        "wheel set-points zero",
    )
    .into_iter()
    .find(|&t| t >= fired_ns)
    .expect("the wheels were stopped after the kill");
    let stop_ms = (zero_ns - fired_ns) as f64 * 1e-6;
    // plant.watchdog_ms + one cycle at motor.rate_hz + the time the firmware takes to act
    // on a zero: none for either. RoboClaw applies a speed at once; ROSArduinoBridge applies
    // a target on its next 33 ms PID frame, but `m 0 0` calls setMotorSpeeds(0, 0) in the
    // command itself (MOTOR_SPEEDS in ROSArduinoBridge.ino).
    let firmware_ms = 0.0;
    // Wake-ups: the emulator polls its port every 1 ms, and the driver stamps a command when
    // it reads it, up to one serial exchange after it was published (which may be after the
    // kill).
    let wake_ms = 5.0;
    let bound_ms = 200.0 + 1000.0 / 50.0 + firmware_ms + wake_ms;
    eprintln!(
        "{protocol}: wheel set-points zero {stop_ms:.1} ms after SIGKILL of the controller (bound {bound_ms:.1} ms)"
    );
    assert!(stop_ms <= bound_ms, "{stop_ms} ms > {bound_ms} ms");
    // The watchdog, not the firmware, stopped them: far sooner than either firmware timeout
    // would, and later than a stop on the next command (the watchdog waited).
    assert!(
        stop_ms >= 100.0,
        "{stop_ms} ms: stopped before the watchdog expired?"
    );
}

#[test]
fn roboclaw_wheels_stop_within_the_watchdog_when_the_controller_dies() {
    killed_controller_zeroes_the_wheels("roboclaw");
}

#[test]
fn arduino_wheels_stop_within_the_watchdog_when_the_controller_dies() {
    killed_controller_zeroes_the_wheels("arduino");
}

#[test]
fn bad_motor_input_is_one_line_and_exit_2_with_nothing_left_behind() {
    let sb = Sandbox::new();
    for (config, args, needle) in [
        (
            "configs/hil-roboclaw.toml",
            vec!["--set", "motor.wheel_base_m=-1"],
            "motor.wheel_base_m",
        ),
        (
            "configs/hil-arduino.toml",
            vec!["--set", "motor.protocol=\"canbus\""],
            "motor.protocol",
        ),
        (
            "configs/paper.toml",
            vec!["--fault", "motor-link@5"],
            "needs the motor emulator",
        ),
        (
            "configs/hil-roboclaw.toml",
            vec!["--fault", "motor-link@500"],
            "after the run ends",
        ),
    ] {
        let run = sb.run("bad", config, &args);
        run.assert_exit(2);
        let err = String::from_utf8_lossy(&run.output.stderr);
        assert!(err.contains(needle), "{config} {args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}
