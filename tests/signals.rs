//! Signals through real processes: SIGSTOP + SIGCONT of any service or of the supervisor,
//! Ctrl-Z, SIGHUP, SIGTERM during start-up, closed pipes, hung services and missed frames.

use keepsight_e2e::{SHORT_START, Sandbox, processes_mentioning};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

const PAPER: &str = "configs/paper.toml";
const REALTIME: &str = "scenario.timing=\"realtime\"";

/// A `keepsight run` started in the background.
struct Background {
    child: Child,
    out: PathBuf,
}

fn spawn_run(sb: &Sandbox, name: &str, sets: &[&str]) -> Background {
    let out = sb.out.path().join(name);
    let mut cmd = sb.keepsight();
    cmd.args(["run", PAPER, "--out"])
        .arg(&out)
        .args(["--set", "supervisor.progress=false"]);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    Background { child, out }
}

impl Background {
    fn finish(self) -> (Option<i32>, String, PathBuf) {
        let out = self.child.wait_with_output().unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
            self.out,
        )
    }
}

/// Pid of `service` once its ready marker exists in the sandbox's (only) run.
fn wait_ready(sb: &Sandbox, service: &str) -> i32 {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        if let Some(pid) = std::fs::read_dir(sb.ipc.path())
            .unwrap()
            .flatten()
            .find_map(|run| std::fs::read_to_string(run.path().join("ready").join(service)).ok())
            .and_then(|t| t.trim().parse().ok())
        {
            return pid;
        }
        assert!(Instant::now() < deadline, "{service} did not become ready");
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn kill(pid: i32, sig: i32) {
    // SAFETY: signalling a pid of our own test run.
    unsafe {
        libc::kill(pid, sig);
    }
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn assert_clean(sb: &Sandbox) {
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn sigstop_and_sigcont_of_every_service_in_realtime_needs_no_restart_and_reports_missed_frames() {
    let sb = Sandbox::new();
    let run = spawn_run(&sb, "rt", &[SHORT_START, REALTIME]);
    let pids: Vec<(&str, i32)> = ["controller", "pose-estimator", "camera", "plant"]
        .into_iter()
        .map(|s| (s, wait_ready(&sb, s)))
        .collect();
    std::thread::sleep(Duration::from_secs(2));
    for &(service, pid) in &pids {
        // The camera long enough to miss frames (30 fps: ~15 frames in 0.5 s).
        let pause = if service == "camera" { 500 } else { 300 };
        kill(pid, libc::SIGSTOP);
        std::thread::sleep(Duration::from_millis(pause));
        kill(pid, libc::SIGCONT);
        std::thread::sleep(Duration::from_millis(700));
    }
    let (code, stderr, dir) = run.finish();
    assert_eq!(code, Some(0), "{stderr}");
    let s = summary(&dir);
    assert_eq!(s["converged"], true, "{s:#}");
    assert_eq!(s["stop_reason"], "goal-reached", "{s:#}");
    assert_eq!(s["restarts"], 0, "no restart needed: {s:#}\n{stderr}");
    let missed = &s["frames_missed"];
    assert!(missed["late"].as_u64().unwrap() >= 10, "{missed:#}");
    assert_eq!(missed["camera_restart"], 0, "{missed:#}");
    assert_clean(&sb);
}

/// The undisturbed lockstep trajectory of the short scenario.
fn undisturbed_lockstep(sb: &Sandbox) -> String {
    let run = sb.run("undisturbed", PAPER, &["--set", SHORT_START]);
    run.assert_exit(0);
    run.trajectory()
}

#[test]
fn sigstop_and_sigcont_of_services_in_lockstep_leave_the_trajectory_unchanged() {
    let sb = Sandbox::new();
    let reference = undisturbed_lockstep(&sb);
    for stopped in [
        vec!["controller"],
        vec!["controller", "pose-estimator", "camera"],
        vec!["plant"],
    ] {
        let run = spawn_run(&sb, &stopped.join("+"), &[SHORT_START]);
        // The plant starts last: stopping the others when the camera is ready holds the
        // pipeline at frame 0; the plant waits for frame 0's command (up to 1 s).
        let last = stopped.last().unwrap();
        let pids: Vec<i32> = if *last == "plant" {
            vec![wait_ready(&sb, "plant")]
        } else {
            let ids: Vec<i32> = stopped.iter().map(|s| wait_ready(&sb, s)).collect();
            wait_ready(&sb, "camera");
            ids
        };
        for &pid in &pids {
            kill(pid, libc::SIGSTOP);
        }
        std::thread::sleep(Duration::from_millis(400));
        for &pid in &pids {
            kill(pid, libc::SIGCONT);
        }
        let (code, stderr, dir) = run.finish();
        assert_eq!(code, Some(0), "{stopped:?}: {stderr}");
        let s = summary(&dir);
        assert_eq!(s["restarts"], 0, "{stopped:?}: {s:#}");
        let traj = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
        assert!(
            traj == reference,
            "{stopped:?}: trajectory differs from the undisturbed run"
        );
    }
    assert_clean(&sb);
}

#[test]
fn ctrl_z_and_fg_of_the_supervisor_in_lockstep_leave_the_result_unchanged() {
    let sb = Sandbox::new();
    let reference = undisturbed_lockstep(&sb);
    // Ctrl-Z (SIGTSTP) pauses the whole run; SIGCONT (fg) continues it.
    let run = spawn_run(&sb, "ctrl-z", &[SHORT_START]);
    let sup = run.child.id() as i32;
    wait_ready(&sb, "plant");
    kill(sup, libc::SIGTSTP);
    std::thread::sleep(Duration::from_millis(1500));
    kill(sup, libc::SIGCONT);
    let (code, stderr, dir) = run.finish();
    assert_eq!(code, Some(0), "{stderr}");
    let s = summary(&dir);
    assert_eq!(s["restarts"], 0, "{s:#}");
    for topic in ["plant_states", "commands", "pose_frames"] {
        assert_eq!(s["gaps"][topic], 0, "{topic}: {:#}", s["gaps"]);
    }
    let traj = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    assert!(traj == reference, "trajectory differs after Ctrl-Z + fg");
    assert_clean(&sb);
}

#[test]
fn sigstop_and_sigcont_of_the_supervisor_in_lockstep_keep_the_convergence_time() {
    let sb = Sandbox::new();
    let reference = sb.run("undisturbed", PAPER, &["--set", SHORT_START]);
    reference.assert_exit(0);
    let t_ref = reference.summary()["sim_time_s"].as_f64().unwrap();
    let run = spawn_run(&sb, "sigstop", &[SHORT_START]);
    let sup = run.child.id() as i32;
    wait_ready(&sb, "plant");
    // Longer than the supervisor's 2048-deep queues last at lockstep speed (about 1.5 s):
    // the plant must pause with it, or states are lost.
    std::thread::sleep(Duration::from_millis(200));
    kill(sup, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(3000));
    kill(sup, libc::SIGCONT);
    let (code, stderr, dir) = run.finish();
    assert_eq!(code, Some(0), "{stderr}");
    let s = summary(&dir);
    let t = s["sim_time_s"].as_f64().unwrap();
    assert!(
        (t - t_ref).abs() <= 0.034,
        "converged at {t} s instead of {t_ref} s"
    );
    assert_eq!(s["stop_reason"], "goal-reached", "{s:#}");
    assert_eq!(s["gaps"]["plant_states"], 0, "{s:#}");
    assert_eq!(s["gaps"]["commands"], 0, "{s:#}");
    let traj = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let want = reference.trajectory();
    if let Some((line, got, wanted)) = keepsight_e2e::first_difference(&traj, &want) {
        panic!(
            "a stopped supervisor changed the lockstep trajectory at line {} ({} rows vs {}):\n  got  {got:?}\n  want {wanted:?}\nsummary: {s:#}",
            line + 1,
            traj.lines().count(),
            want.lines().count()
        );
    }
    assert_clean(&sb);
}

#[test]
fn sighup_stops_the_run_cleanly_and_writes_the_outputs() {
    let sb = Sandbox::new();
    let run = spawn_run(&sb, "hup", &[REALTIME]);
    let sup = run.child.id() as i32;
    wait_ready(&sb, "plant");
    let run_id = run_id_of(&sb);
    std::thread::sleep(Duration::from_secs(2));
    kill(sup, libc::SIGHUP);
    let (code, stderr, dir) = run.finish();
    assert_eq!(code, Some(129), "{stderr}");
    let s = summary(&dir);
    assert_eq!(s["stop_reason"], "interrupted", "{s:#}");
    assert!(s["frames"].as_u64().unwrap() > 10, "{s:#}");
    assert!(processes_mentioning(&run_id).is_empty());
    assert_clean(&sb);
}

fn run_id_of(sb: &Sandbox) -> String {
    std::fs::read_dir(sb.ipc.path())
        .unwrap()
        .flatten()
        .next()
        .unwrap()
        .file_name()
        .to_string_lossy()
        .into_owned()
}

#[test]
fn sigterm_and_sigint_during_start_up_stop_cleanly() {
    for (sig, code) in [
        (libc::SIGTERM, 143),
        (libc::SIGINT, 130),
        (libc::SIGHUP, 129),
    ] {
        let sb = Sandbox::new();
        let run = spawn_run(&sb, "startup", &[]);
        let sup = run.child.id() as i32;
        // The controller is ready, the others are still starting.
        wait_ready(&sb, "controller");
        let run_id = run_id_of(&sb);
        kill(sup, sig);
        let (got, stderr, dir) = run.finish();
        assert_eq!(got, Some(code), "signal {sig}: {stderr}");
        assert!(stderr.contains("during start-up"), "{stderr}");
        assert!(!dir.join("summary.json").exists());
        assert!(processes_mentioning(&run_id).is_empty());
        assert_clean(&sb);
    }
}

#[test]
fn a_closed_stdout_does_not_panic_or_stop_the_run() {
    let sb = Sandbox::new();
    let dir = sb.out.path().join("pipe");
    // `keepsight run ... | true`: the reader is gone before anything is written.
    let mut child = sb
        .keepsight()
        .args(["run", PAPER, "--out"])
        .arg(&dir)
        .args(["--set", SHORT_START, "--set", "supervisor.progress=false"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(summary(&dir)["converged"], true);
    // `keepsight check ... | head -1`: the reader leaves after the first line.
    let mut child = sb
        .keepsight()
        .args(["check", PAPER])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let mut first = [0u8; 16];
    std::io::Read::read_exact(&mut stdout, &mut first).unwrap();
    drop(stdout);
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_clean(&sb);
}

#[test]
fn a_hung_controller_is_detected_and_restarted_in_realtime() {
    let sb = Sandbox::new();
    let run = spawn_run(&sb, "hung-rt", &[SHORT_START, REALTIME]);
    let controller = wait_ready(&sb, "controller");
    wait_ready(&sb, "plant");
    std::thread::sleep(Duration::from_secs(2));
    kill(controller, libc::SIGSTOP);
    let (code, stderr, dir) = run.finish();
    assert_eq!(code, Some(0), "{stderr}");
    let s = summary(&dir);
    assert_eq!(s["converged"], true, "{s:#}");
    assert_eq!(s["restarts_by_service"]["controller"], 1, "{s:#}");
    assert!(stderr.contains("hung"), "{stderr}");
    assert_clean(&sb);
}

#[test]
fn a_hung_controller_in_lockstep_is_restarted_within_seconds() {
    let sb = Sandbox::new();
    let run = spawn_run(&sb, "hung-ls", &[SHORT_START]);
    let started = Instant::now();
    let controller = wait_ready(&sb, "controller");
    wait_ready(&sb, "camera");
    // Stopped for good before the plant publishes its first state.
    kill(controller, libc::SIGSTOP);
    let (code, stderr, dir) = run.finish();
    let wall = started.elapsed();
    assert_eq!(code, Some(0), "{stderr}");
    let s = summary(&dir);
    assert_eq!(s["converged"], true, "{s:#}");
    assert_eq!(s["restarts_by_service"]["controller"], 1, "{s:#}");
    // Without liveness the plant would advance at one frame per second for ~17 s x 30 fps.
    assert!(wall < Duration::from_secs(40), "took {wall:?}");
    assert_clean(&sb);
}

#[test]
fn a_camera_at_half_a_frame_per_second_is_not_taken_for_hung_and_stops_at_once() {
    let sb = Sandbox::new();
    // Two seconds between frames: four times the shortest hang timeout.
    let run = spawn_run(&sb, "slow", &[REALTIME, "camera.fps=0.5"]);
    let sup = run.child.id() as i32;
    wait_ready(&sb, "plant");
    std::thread::sleep(Duration::from_millis(4_500));
    let asked = Instant::now();
    kill(sup, libc::SIGTERM);
    let (code, stderr, dir) = run.finish();
    // The camera was mid-sleep: it noticed the stop within its 50 ms slices, not after the
    // rest of its 2 s period (nor after the supervisor's 3 s grace and SIGKILL).
    assert!(
        asked.elapsed() < Duration::from_millis(1_500),
        "stop took {:?}",
        asked.elapsed()
    );
    assert_eq!(code, Some(143), "{stderr}");
    let s = summary(&dir);
    assert_eq!(
        s["restarts"], 0,
        "a slow camera is not hung: {s:#}\n{stderr}"
    );
    assert_eq!(s["stop_reason"], "interrupted", "{s:#}");
    assert_clean(&sb);
}
