//! The `gstreamer` camera backend end to end, with a live pipeline and no camera: frames come
//! from `keepsight-world-camera`, a process of its own that renders the landmark from the
//! simulated robot's true pose (`plant/state` of keepsight-plant-sim) on its own 30 Hz
//! clock and sends them as RTP raw video over UDP on loopback; the run's camera receives
//! them with `udpsrc ! rtpvrawdepay ! videoconvert ! appsink` through OpenCV's
//! `CAP_GSTREAMER`, in the device backend's capture loop. Real processes, real GStreamer,
//! real sockets, real shared memory.

use keepsight_e2e::{RunResult, Sandbox, processes_mentioning};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const REALTIME: &str = "scenario.timing=\"realtime\"";
const GSTREAMER: &str = "camera.backend=\"gstreamer\"";

/// A UDP port on loopback that nothing listens on (bound once, then released).
fn free_udp_port() -> u16 {
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    socket.local_addr().unwrap().port()
}

fn world_camera(sb: &Sandbox) -> Command {
    let mut cmd = Command::new(keepsight_test_support::binary("keepsight-world-camera"));
    cmd.current_dir(keepsight_e2e::workspace())
        .env("KEEPSIGHT_IPC_DIR", sb.ipc.path());
    cmd
}

/// The `camera.gstreamer.pipeline` receiving the world camera's stream on `port`, as the
/// world camera prints it.
fn receiving_pipeline(sb: &Sandbox, port: u16) -> String {
    let out = world_camera(sb)
        .args(["configs/paper.toml", "--print-camera-pipeline", "--udp"])
        .arg(format!("127.0.0.1:{port}"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap().trim().to_owned()
}

/// The world camera for `configs/paper.toml`, started before the run (it waits for it);
/// its stderr goes to a file.
fn start_world_camera(sb: &Sandbox, port: u16) -> (Child, PathBuf) {
    start_world_camera_for(sb, "configs/paper.toml", port)
}

/// [`start_world_camera`] for the run of `config`.
fn start_world_camera_for(sb: &Sandbox, config: &str, port: u16) -> (Child, PathBuf) {
    let log = sb.out.path().join("world-camera.log");
    let child = world_camera(sb)
        .args([config, "--set", REALTIME, "--wait-s", "60", "--udp"])
        .arg(format!("127.0.0.1:{port}"))
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    (child, log)
}

/// `--set` arguments for a realtime run whose camera is the live pipeline `pipeline`.
fn live_camera_args(pipeline: &str) -> Vec<String> {
    vec![
        "--set".into(),
        REALTIME.into(),
        "--set".into(),
        GSTREAMER.into(),
        "--set".into(),
        format!("camera.gstreamer.pipeline='{pipeline}'"),
    ]
}

/// Waits for `child` to exit by itself within `timeout` (killed and failed otherwise).
fn wait_exit(child: &mut Child, timeout: Duration, what: &str) -> std::process::ExitStatus {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if Instant::now() >= deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} did not exit within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn f64_at(v: &serde_json::Value, path: &str) -> f64 {
    v.pointer(path)
        .and_then(serde_json::Value::as_f64)
        .unwrap_or_else(|| panic!("{path} missing in {v:#}"))
}

/// Frames the world camera says it sent (its last line: `sent N frames in ...`).
fn frames_sent(log: &str) -> u64 {
    let tail = log
        .split("sent ")
        .nth(1)
        .unwrap_or_else(|| panic!("no `sent N frames` line in: {log}"));
    tail.split_whitespace().next().unwrap().parse().unwrap()
}

#[test]
fn a_live_pipeline_closes_the_loop_at_30_fps_and_converges() {
    let sb = Sandbox::new();
    let port = free_udp_port();
    let pipeline = receiving_pipeline(&sb, port);
    let (mut world, world_log) = start_world_camera(&sb, port);
    let world_pid = world.id() as i32;
    // The world stands still for 1 s mid-run (SIGSTOP): ~30 frames are never sent, which
    // the run must report as dropped, and the loop must hold and then go on.
    let pause = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_secs(12));
        // SAFETY: signalling our own child.
        unsafe { libc::kill(world_pid, libc::SIGSTOP) };
        std::thread::sleep(Duration::from_secs(1));
        unsafe { libc::kill(world_pid, libc::SIGCONT) };
    });
    let args = live_camera_args(&pipeline);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = sb.run("live", "configs/paper.toml", &args);
    pause.join().unwrap();
    let world_status = wait_exit(
        &mut world,
        Duration::from_secs(10),
        "keepsight-world-camera",
    );
    let world_text = std::fs::read_to_string(&world_log).unwrap();
    assert!(world_status.success(), "world camera: {world_text}");
    assert!(world_text.contains("the run ended"), "{world_text}");
    run.assert_exit(0);
    check_live_run(&run, frames_sent(&world_text));
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

/// What a converged live run reports: the capture stamps of the pipeline's frames at the
/// world camera's 30 fps, the paused second as dropped frames, capture -> command latency.
fn check_live_run(run: &RunResult, sent: u64) {
    let s = run.summary();
    println!(
        "capture: {:#}\nframes_missed: {:#}\ncapture_to_command: {:#}\nsent by the world camera: {sent}",
        s["capture"], s["frames_missed"], s["latency"]["capture_to_command"]
    );
    assert_eq!(s["converged"], true, "{s:#}");
    assert_eq!(s["timing"], "realtime");
    assert_eq!(s["capture"]["backend"], "gstreamer");
    // The camera's frames run on the world camera's clock, 30 fps.
    let rate = f64_at(&s, "/capture/rate_fps");
    assert!((27.0..=33.0).contains(&rate), "capture rate {rate} fps");
    let span_s =
        (f64_at(&s, "/capture/last_capture_ns") - f64_at(&s, "/capture/first_capture_ns")) * 1e-9;
    assert!(span_s > 10.0, "frames captured over {span_s} s");
    // Every frame captured came from the world camera.
    let captured = f64_at(&s, "/frames_missed/captured") as u64;
    let due = f64_at(&s, "/frames_missed/due");
    assert!(captured <= sent, "captured {captured} of {sent} sent");
    // The paused second is reported as frames missed (about 30), little else is.
    let late = f64_at(&s, "/frames_missed/late");
    assert!(
        late >= 20.0 && late <= 30.0 + 0.05 * due,
        "{late} late of {due} due"
    );
    // Commands are computed from the pipeline's frames, well within a frame period.
    let c2c = &s["latency"]["capture_to_command"];
    assert!(f64_at(c2c, "/count") > 0.5 * captured as f64, "{c2c}");
    assert!(f64_at(c2c, "/p50_ms") < 33.3, "{c2c}");
    let rows = run
        .file("latency.csv")
        .expect("latency.csv")
        .lines()
        .count();
    assert!(rows > 300, "latency.csv has {rows} lines");
}

#[test]
fn a_live_camera_and_serial_motors_close_the_loop_together() {
    // The whole path of a real robot without its hardware: frames from a live pipeline, the
    // wheels behind keepsight-motor-driver on a pseudo-terminal (configs/hil-arduino.toml).
    // The world renders the emulated robot's true pose (sim/truth), not the driver's
    // odometry on plant/state.
    let sb = Sandbox::new();
    let port = free_udp_port();
    let pipeline = receiving_pipeline(&sb, port);
    let (mut world, world_log) = start_world_camera_for(&sb, "configs/hil-arduino.toml", port);
    let args = live_camera_args(&pipeline);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = sb.run("hil-live", "configs/hil-arduino.toml", &args);
    let world_status = wait_exit(
        &mut world,
        Duration::from_secs(10),
        "keepsight-world-camera",
    );
    let world_text = std::fs::read_to_string(&world_log).unwrap();
    assert!(world_status.success(), "world camera: {world_text}");
    assert!(
        world_text.contains("rendering from sim/truth"),
        "{world_text}"
    );
    run.assert_exit(0);
    let s = run.summary();
    println!(
        "capture: {:#}\nframes_missed: {:#}",
        s["capture"], s["frames_missed"]
    );
    assert_eq!(s["converged"], true, "{s:#}");
    assert_eq!(s["capture"]["backend"], "gstreamer");
    let rate = f64_at(&s, "/capture/rate_fps");
    assert!((27.0..=33.0).contains(&rate), "capture rate {rate} fps");
    let captured = f64_at(&s, "/frames_missed/captured") as u64;
    assert!(captured <= frames_sent(&world_text), "{captured} captured");
    assert!(
        f64_at(&s, "/frames_missed/total") <= 0.05 * f64_at(&s, "/frames_missed/due"),
        "{:#}",
        s["frames_missed"]
    );
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

/// `keepsight run` with `args`; asserts exit 2 with one line naming every `needle`, and
/// nothing left behind.
fn assert_bad_input(sb: &Sandbox, name: &str, args: &[String], needles: &[&str]) {
    let child = sb
        .keepsight()
        .args(["run", "configs/paper.toml", "--out"])
        .arg(sb.out.path().join(name))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let run_ids = format!("run-{}-", child.id());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{name}: {stderr}");
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{name}: `{needle}` not in {stderr}"
        );
    }
    assert!(sb.leftovers().is_empty(), "{name}: {:?}", sb.leftovers());
    let alive = processes_mentioning(&run_ids);
    assert!(alive.is_empty(), "{name}: processes left: {alive:?}");
}

#[test]
fn pipelines_that_cannot_deliver_frames_are_bad_input_naming_the_key() {
    let sb = Sandbox::new();
    let set = |kv: &[&str]| -> Vec<String> {
        kv.iter()
            .flat_map(|s| ["--set".to_owned(), s.to_string()])
            .collect()
    };
    assert_bad_input(
        &sb,
        "lockstep",
        &set(&[GSTREAMER]),
        &["camera.backend", "gstreamer", "realtime"],
    );
    assert_bad_input(
        &sb,
        "no-appsink",
        &set(&[
            REALTIME,
            GSTREAMER,
            "camera.gstreamer.pipeline='videotestsrc ! autovideosink'",
        ]),
        &["camera.gstreamer.pipeline", "appsink"],
    );
    assert_bad_input(
        &sb,
        "no-such-element",
        &set(&[
            REALTIME,
            GSTREAMER,
            "camera.gstreamer.pipeline='keepsightnosuchsrc ! appsink'",
        ]),
        &[
            "configs/paper.toml",
            "camera.gstreamer.pipeline",
            "keepsightnosuchsrc",
        ],
    );
    // Nobody sends to the port: the camera gives up at 3/4 of the ready timeout.
    let pipeline = receiving_pipeline(&sb, free_udp_port());
    let mut args = live_camera_args(&pipeline);
    args.extend(set(&["supervisor.ready_timeout_ms=2000"]));
    assert_bad_input(
        &sb,
        "silent",
        &args,
        &["camera.gstreamer.pipeline", "no frame within 1.5 s"],
    );
    // A size other than the config's.
    let mut args = live_camera_args(
        "videotestsrc is-live=true ! video/x-raw,width=320,height=240 ! videoconvert ! \
         video/x-raw,format=GRAY8 ! appsink drop=true max-buffers=1 sync=false",
    );
    args.extend(set(&["supervisor.ready_timeout_ms=5000"]));
    assert_bad_input(
        &sb,
        "size",
        &args,
        &["camera.gstreamer.pipeline", "320x240", "camera.width_px"],
    );
}

#[test]
fn a_camera_whose_source_went_silent_still_stops_with_the_run() {
    let sb = Sandbox::new();
    let port = free_udp_port();
    let pipeline = receiving_pipeline(&sb, port);
    let (mut world, _log) = start_world_camera(&sb, port);
    let mut args = live_camera_args(&pipeline);
    args.extend(["--set".to_owned(), "supervisor.progress=false".to_owned()]);
    let dir = sb.out.path().join("silent");
    let mut run = sb
        .keepsight()
        .env("RUST_LOG", "info")
        .args(["run", "configs/paper.toml", "--out"])
        .arg(&dir)
        .args(&args)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Frames flow, then the world is gone for good: the camera waits for frames that never
    // come, and must still stop when the run is interrupted.
    std::thread::sleep(Duration::from_secs(6));
    world.kill().unwrap();
    world.wait().unwrap();
    std::thread::sleep(Duration::from_secs(2));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(run.id() as i32, libc::SIGINT) };
    let status = wait_exit(&mut run, Duration::from_secs(20), "keepsight run");
    assert_eq!(status.code(), Some(130));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["stop_reason"], "interrupted", "{summary:#}");
    assert_eq!(summary["restarts"], 0, "{summary:#}");
    let camera_log = std::fs::read_to_string(dir.join("logs/camera.log")).unwrap();
    assert!(camera_log.contains("no frame for"), "{camera_log}");
    assert!(
        camera_log.contains("source ended or stopped"),
        "{camera_log}"
    );
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}
