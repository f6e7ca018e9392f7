//! Failure containment through real processes: SIGKILL of the controller, the pose
//! estimator, the camera and the supervisor itself.

use keepsight_e2e::{SHORT_START, Sandbox, processes_mentioning};
use std::time::{Duration, Instant};

const PAPER: &str = "configs/paper.toml";
const REALTIME: &str = "scenario.timing=\"realtime\"";

/// Kills `service` 3 s into a realtime run whose restart backoff (400 ms) outlasts the
/// watchdog and the pose timeout, so the robot really has to stop; returns the summary.
fn kill_and_recover(service: &str) -> serde_json::Value {
    let sb = Sandbox::new();
    let fault = format!("{service}@3");
    let backoff = format!("supervisor.restart.{service}.backoff_ms=400");
    let run = sb.run(
        service,
        PAPER,
        &[
            "--set",
            SHORT_START,
            "--set",
            REALTIME,
            "--set",
            &backoff,
            "--fault",
            &fault,
        ],
    );
    run.assert_exit(0);
    let s = run.summary();
    assert_eq!(s["converged"], true, "{s:#}");
    assert_eq!(s["restarts_by_service"][service], 1, "{s:#}");
    assert_eq!(s["faults"][0]["fired"], true, "{s:#}");
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
    s
}

/// Kills `service` (see [`kill_and_recover`]) and checks the robot stood still within
/// `max_stop_ms` of the kill.
fn assert_stops_within(service: &str, max_stop_ms: f64) {
    let s = kill_and_recover(service);
    let latency = s["max_stop_latency_ms"]
        .as_f64()
        .unwrap_or_else(|| panic!("{service}: the robot never stood still: {s:#}"));
    assert!(
        latency <= max_stop_ms,
        "{service}: stopped {latency} ms after the kill"
    );
}

/// The controller's pose timeout (150 ms) + braking from at most 0.3 m/s at 2 m/s^2
/// (150 ms) + a frame (34 ms) + scheduling slack (50 ms).
const HOLD_STOP_MS: f64 = 150.0 + 150.0 + 34.0 + 50.0;

#[test]
fn killed_controller_stops_the_robot_within_the_watchdog_and_is_restarted() {
    // plant.watchdog_ms + one plant step.
    assert_stops_within("controller", 200.0 + 1.0);
}

#[test]
fn killed_pose_estimator_makes_the_controller_hold() {
    assert_stops_within("pose-estimator", HOLD_STOP_MS);
}

#[test]
fn killed_camera_makes_the_controller_hold() {
    assert_stops_within("camera", HOLD_STOP_MS);
}

#[test]
fn killed_supervisor_leaves_no_process_and_the_next_run_cleans_up() {
    let sb = Sandbox::new();
    let (mut sup, run_dir) = sb.spawn_ready_realtime_run("killed", PAPER, Duration::from_secs(20));
    let run_id = run_dir.file_name().unwrap().to_string_lossy().into_owned();
    assert_eq!(processes_mentioning(&run_id).len(), 4, "four services run");
    sup.kill().unwrap();
    sup.wait().unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    while !processes_mentioning(&run_id).is_empty() {
        assert!(
            Instant::now() < deadline,
            "services outlived the supervisor: {:?}",
            processes_mentioning(&run_id)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // The dead run left its shared memory; the next run removes it and succeeds.
    let stale_prefix = format!("ks_{run_id}_");
    let stale_shm = || {
        std::fs::read_dir("/dev/shm")
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(&stale_prefix))
            .count()
    };
    assert!(
        stale_shm() > 0,
        "the killed run should have left shared memory"
    );
    let next = sb.run("next", PAPER, &["--set", SHORT_START]);
    next.assert_exit(0);
    assert_eq!(
        stale_shm(),
        0,
        "the next run did not clean the stale shared memory"
    );
    assert!(!run_dir.exists());
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}
