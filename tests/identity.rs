//! Message identity across restarts and who may publish, through the real binaries: a
//! restarted controller or camera must not corrupt the record, and a process outside the
//! run (same user, joined to the live namespace) must neither enter the record nor drive
//! the robot.

use keepsight_e2e::{SHORT_START, Sandbox, bin_dir};
use std::collections::HashSet;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const PAPER: &str = "configs/paper.toml";
const REALTIME: &str = "scenario.timing=\"realtime\"";

/// One parsed `trajectory.csv` row: (t_s, x, mode, v, omega, omega_cmd).
struct Row {
    t_s: f64,
    x: f64,
    mode: String,
    v: f64,
    omega: f64,
    omega_cmd: f64,
}

fn rows(csv: &str) -> Vec<Row> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (t, x, m, v, w, wc) = (
        col("t_s"),
        col("x"),
        col("mode"),
        col("v"),
        col("omega"),
        col("omega_cmd"),
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |i: usize| f[i].parse::<f64>().unwrap();
            Row {
                t_s: num(t),
                x: num(x),
                mode: f[m].to_owned(),
                v: num(v),
                omega: num(w),
                omega_cmd: num(wc),
            }
        })
        .collect()
}

/// Kills the controller at `at_s` of the lockstep paper scenario and checks the record is
/// whole and each row's mode and command belong to the state they are joined to.
fn controller_restart_keeps_the_record(at_s: u32) {
    let sb = Sandbox::new();
    let fault = format!("controller@{at_s}");
    let run = sb.run(&fault, PAPER, &["--fault", &fault]);
    run.assert_exit(0);
    let s = run.summary();
    assert_eq!(s["converged"], true, "{s:#}");
    assert_eq!(s["restarts_by_service"]["controller"], 1, "{s:#}");
    let rows = rows(&run.trajectory());
    // The paper scenario reaches the goal after about 1 170 frames (38.9 s).
    assert!(rows.len() > 1100, "only {} rows", rows.len());
    let last = rows.last().unwrap();
    assert_eq!(last.mode, "done");
    assert!(last.t_s > 38.0, "the record ends at {} s", last.t_s);
    assert!(
        (last.t_s - s["sim_time_s"].as_f64().unwrap()).abs() < 1e-9,
        "{s:#}"
    );
    assert_eq!(
        rows.iter().filter(|r| r.mode == "done").count(),
        1,
        "`done` before the end"
    );
    // The plant applies the command of its row: a pure rotation does not translate, and the
    // actual turn rate is the commanded one except while braking or limited (the unbroken
    // run: 15 of 1 168 rows). A row joined to another incarnation's command breaks both.
    let rotating_with_v = rows
        .iter()
        .filter(|r| r.mode.starts_with("rotate") && r.v != 0.0)
        .count();
    assert_eq!(rotating_with_v, 0);
    let mismatched = rows
        .iter()
        .filter(|r| (r.omega - r.omega_cmd).abs() > 1e-9)
        .count();
    assert!(
        mismatched * 20 < rows.len(),
        "{mismatched} of {} rows turn at another rate than their command",
        rows.len()
    );
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn controller_restart_at_20_s_keeps_a_whole_and_consistent_record() {
    controller_restart_keeps_the_record(20);
}

#[test]
fn controller_restart_at_38_s_keeps_a_whole_and_consistent_record() {
    controller_restart_keeps_the_record(38);
}

#[test]
fn camera_restart_in_realtime_keeps_frame_identities_unique() {
    let sb = Sandbox::new();
    let run = sb.run(
        "camera",
        PAPER,
        &[
            "--set",
            SHORT_START,
            "--set",
            REALTIME,
            "--set",
            "supervisor.restart.camera.backoff_ms=400",
            "--fault",
            "camera@3",
        ],
    );
    run.assert_exit(0);
    let s = run.summary();
    assert_eq!(s["restarts_by_service"]["camera"], 1, "{s:#}");
    let csv = run.file("latency.csv").expect("latency.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..2], ["frame_epoch", "frame_seq"]);
    let ids: Vec<(u64, u64)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[1].parse().unwrap())
        })
        .collect();
    assert!(ids.len() > 100, "{} rows", ids.len());
    let unique: HashSet<_> = ids.iter().collect();
    assert_eq!(unique.len(), ids.len(), "duplicated frame identities");
    // The restarted camera numbered its frames from 0 again: frame_seq alone repeats, and
    // the second epoch is there.
    let seqs: HashSet<u64> = ids.iter().map(|&(_, seq)| seq).collect();
    assert!(seqs.len() < ids.len(), "no frame_seq repeated: no restart?");
    assert!(ids.iter().any(|&(epoch, _)| epoch == 1));
}

/// A `keepsight-ipc-probe` publishing `count` pattern messages on `topic` into the live run
/// under `ipc_dir`, as a same-user process outside the run would (no run token).
fn stray(ipc_dir: &std::path::Path, run_id: &str, topic: &str) -> Child {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let mut child = Command::new(bin_dir().join("keepsight-ipc-probe"))
            .env("KEEPSIGHT_IPC_DIR", ipc_dir)
            .env_remove("KEEPSIGHT_RUN_TOKEN")
            .args(["--run-id", run_id, "--seed", "7", "publish", topic])
            .args(["--count", "4000", "--interval-ms", "2"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(300));
        match child.try_wait().unwrap() {
            None => return child,
            // The namespace was not set up yet (no contract file): try again.
            Some(_) if Instant::now() < deadline => continue,
            Some(status) => {
                let out = child.wait_with_output().unwrap();
                panic!(
                    "stray publisher on {topic} could not join: {status}: {}",
                    String::from_utf8_lossy(&out.stderr)
                );
            }
        }
    }
}

fn wait_for_run_dir(ipc_dir: &std::path::Path) -> String {
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline {
        let runs: Vec<PathBuf> = std::fs::read_dir(ipc_dir)
            .map(|d| d.flatten().map(|e| e.path()).collect())
            .unwrap_or_default();
        if let Some(run) = runs.iter().find(|p| p.join("ready").is_dir()) {
            return run.file_name().unwrap().to_string_lossy().into_owned();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("the run namespace did not appear");
}

#[test]
fn a_stray_publisher_neither_enters_the_record_nor_drives_the_robot() {
    let sb = Sandbox::new();
    let out = sb.out.path().join("stray");
    // The controller is killed 3 s in and stays away 1.5 s: the plant must stop the robot on
    // its watchdog although the stray keeps publishing commands (the probe's pattern has
    // v = 7 000 m/s) and fake states (x = 7 000 m).
    let supervisor = sb
        .keepsight()
        .args(["run", PAPER, "--out"])
        .arg(&out)
        .args(["--set", "supervisor.progress=false", "--set", SHORT_START])
        .args(["--set", REALTIME])
        .args(["--set", "supervisor.restart.controller.backoff_ms=1500"])
        .args(["--fault", "controller@3"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let run_id = wait_for_run_dir(sb.ipc.path());
    let mut states = stray(sb.ipc.path(), &run_id, "plant/state");
    let mut commands = stray(sb.ipc.path(), &run_id, "control/command");
    let output = supervisor.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    for p in [&mut states, &mut commands] {
        let _ = p.kill();
        let _ = p.wait();
    }
    assert_eq!(output.status.code(), Some(0), "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let s = &summary;
    assert_eq!(s["converged"], true, "{s:#}");
    let rejected = &s["foreign_samples_rejected"];
    assert!(rejected["plant/state"].as_u64() > Some(0), "{s:#}");
    assert!(rejected["control/command"].as_u64() > Some(0), "{s:#}");
    // The robot stood still during the controller's absence: no stray command was applied.
    let stop_ms = s["faults"][0]["stop_latency_ms"].as_f64();
    assert!(stop_ms.is_some_and(|ms| ms <= 201.0), "{s:#}");
    // No fake state in the record, and the record runs to the goal.
    let rows = rows(&std::fs::read_to_string(out.join("trajectory.csv")).unwrap());
    assert!(
        rows.iter().all(|r| r.x.abs() < 10.0),
        "a fake state was recorded"
    );
    assert!(
        rows.iter().all(|r| r.v.abs() < 1.0),
        "driven by a fake command"
    );
    assert_eq!(rows.last().unwrap().mode, "done");
    assert!(rows.len() > 300, "{} rows", rows.len());
    assert!(
        stderr.contains("outside the run"),
        "the rejection is not logged: {stderr}"
    );
}
