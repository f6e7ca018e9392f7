//! The live tools against a real realtime run: `ls`, `echo`, `hz`, `top --once --json`,
//! `stop`; `top` in a real terminal (tmux); another user's run directory.

use keepsight_e2e::{Sandbox, bin_dir};
use serde_json::Value;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn json_lines(out: &Output) -> Vec<Value> {
    assert!(
        out.status.success(),
        "exit {:?}; stderr: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

fn within(measured: f64, expected: f64, fraction: f64) -> bool {
    (measured - expected).abs() <= fraction * expected
}

#[test]
fn ls_echo_hz_top_and_stop_on_a_live_realtime_run() {
    let sb = Sandbox::new();
    let (mut run, root) =
        sb.spawn_ready_realtime_run("live", "configs/paper.toml", Duration::from_secs(60));
    let run_id = root.file_name().unwrap().to_string_lossy().into_owned();

    // ls: the run, live, with its four services running.
    let deadline = Instant::now() + Duration::from_secs(10);
    let ls = loop {
        let ls = json_lines(&sb.ks(&["ls", "--json"])).remove(0);
        let running = ls["runs"][0]["services"]
            .as_array()
            .is_some_and(|s| s.iter().filter(|s| s["state"] == "running").count() == 4);
        if running || Instant::now() > deadline {
            break ls;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let r = &ls["runs"][0];
    assert_eq!(ls["runs"].as_array().unwrap().len(), 1, "{ls}");
    assert_eq!(r["run_id"], run_id.as_str());
    assert_eq!(r["live"], true);
    assert_eq!(r["timing"], "realtime");
    assert_eq!(r["supervisor_pid"], run.id());
    assert!(
        r["scenario"].is_string() && r["started_unix_ms"].as_u64().unwrap() > 0,
        "{r}"
    );
    let names: Vec<&str> = r["services"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["controller", "pose-estimator", "camera", "plant"]);
    for s in r["services"].as_array().unwrap() {
        assert_eq!(s["state"], "running", "{s}");
        assert!(s["pid"].as_u64().is_some() && s["restarts"] == 0, "{s}");
    }
    let camera_fps = r["camera_fps"].as_f64().unwrap();
    let plant_hz = r["plant_rate_hz"].as_f64().unwrap();
    let table = String::from_utf8(sb.ks(&["ls"]).stdout).unwrap();
    assert!(
        table.contains(&run_id) && table.contains("live") && table.contains("pose-estimator"),
        "{table}"
    );

    // echo --json: every field with its unit-bearing name; frames print their header only.
    let poses = json_lines(&sb.ks(&[
        "echo",
        "vision/pose",
        "--json",
        "--count",
        "5",
        "--run",
        &run_id,
    ]));
    assert_eq!(poses.len(), 5);
    for p in &poses {
        for key in [
            "frame_seq",
            "capture_time_ns",
            "publish_time_ns",
            "valid",
            "r_m",
            "theta_rad",
            "phi_rad",
            "leds_found",
        ] {
            assert!(p.get(key).is_some(), "{key} in {p}");
        }
        assert!(p["pose"]["x_m"].is_f64(), "{p}");
    }
    let frames = json_lines(&sb.ks(&["echo", "camera/frame", "--json", "--count", "3"]));
    assert_eq!(frames.len(), 3);
    assert_eq!(frames[0]["width_px"], 640, "{}", frames[0]);
    assert!(
        frames
            .iter()
            .all(|f| f.get("pixels").is_none() && f["seq"].is_u64())
    );
    let seqs: Vec<u64> = frames.iter().map(|f| f["seq"].as_u64().unwrap()).collect();
    assert!(seqs.windows(2).all(|w| w[1] > w[0]), "{seqs:?}");
    let text = String::from_utf8(sb.ks(&["echo", "plant/state", "--count", "2"]).stdout).unwrap();
    assert_eq!(text.lines().count(), 2, "{text}");
    assert!(
        text.contains("pose.x_m=") && text.contains("v_mps="),
        "{text}"
    );

    // echo | head -1: exits quietly when the reader goes away.
    let mut echo = sb
        .keepsight()
        .args(["echo", "plant/state"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(echo.stdout.take().unwrap()),
        &mut first,
    )
    .unwrap();
    assert!(first.contains("seq="), "{first}");
    let start = Instant::now();
    let status = loop {
        if let Some(s) = echo.try_wait().unwrap() {
            break s;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "echo did not exit after its reader left"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut echo.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(0), "{err}");
    assert!(err.is_empty(), "quiet on a closed pipe: {err}");

    // hz: rates within 10 % of the configured camera and plant rates. The camera sends every
    // frame it numbers; the realtime plant numbers every 1 ms step and sends one state per
    // wake-up, so its step rate is the sequence-number rate and its message rate is lower.
    for (topic, expected, key) in [
        ("camera/frame", camera_fps, "rate_hz"),
        ("plant/state", plant_hz, "seq_rate_hz"),
    ] {
        let reports = json_lines(&sb.ks(&["hz", topic, "--json", "--count", "3", "--window", "2"]));
        assert_eq!(reports.len(), 3);
        let last = reports.last().unwrap();
        assert_eq!(last["topic"], topic);
        for key in [
            "period_mean_ms",
            "period_min_ms",
            "period_max_ms",
            "period_std_ms",
            "periods",
        ] {
            assert!(last.get(key).is_some(), "{key} in {last}");
        }
        let rate = last[key].as_f64().unwrap();
        assert!(
            within(rate, expected, 0.10),
            "{topic}: {key} {rate} Hz, expected {expected}: {last}"
        );
        let sent = last["rate_hz"].as_f64().unwrap();
        assert!(sent > 0.0 && sent <= rate * 1.02, "{last}");
    }
    let hz_text = String::from_utf8(sb.ks(&["hz", "vision/pose", "--count", "1"]).stdout).unwrap();
    assert!(
        hz_text.starts_with("vision/pose: ") && hz_text.contains(" Hz"),
        "{hz_text}"
    );

    // top --once --json: services with CPU and memory, topics with rates and hop latency.
    let top = json_lines(&sb.ks(&["top", "--once", "--json"])).remove(0);
    assert_eq!(top["run_id"], run_id.as_str());
    assert_eq!(top["run_live"], true);
    let services = top["services"].as_array().unwrap();
    assert_eq!(services.len(), 5, "supervisor + four: {top}");
    for s in services {
        assert!(s["cpu_percent"].as_f64().is_some_and(|c| c >= 0.0), "{s}");
        assert!(s["rss_kib"].as_u64().is_some_and(|k| k > 0), "{s}");
    }
    let topic = |name: &str| {
        top["topics"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["topic"] == name)
            .unwrap()
            .clone()
    };
    let camera_rate = topic("camera/frame")["rate_hz"].as_f64().unwrap();
    assert!(within(camera_rate, camera_fps, 0.10), "{camera_rate} {top}");
    let plant_rate = topic("plant/state")["seq_rate_hz"].as_f64().unwrap();
    assert!(within(plant_rate, plant_hz, 0.10), "{plant_rate} {top}");
    let command = topic("control/command");
    assert_eq!(command["hop"], "capture->command");
    let (p50, p99) = (
        command["latency_p50_ms"].as_f64().unwrap(),
        command["latency_p99_ms"].as_f64().unwrap(),
    );
    assert!(p50 > 0.0 && p99 >= p50 && p99 < 1000.0, "{command}");
    assert!(top["controller"]["mode"].is_string(), "{top}");
    assert!(
        top["controller"]["e_r_m"].is_f64() && top["plant_watchdog"].is_string(),
        "{top}"
    );
    assert!(top["frames"]["captured"].as_u64().unwrap() > 0, "{top}");

    // stop: the run ends as on Ctrl-C, with its outputs written.
    let stop = sb.ks(&["stop"]);
    assert!(
        stop.status.success(),
        "{}",
        String::from_utf8_lossy(&stop.stderr)
    );
    assert!(String::from_utf8_lossy(&stop.stdout).contains(&run_id));
    let status = run.wait().unwrap();
    assert_eq!(status.code(), Some(130), "as on Ctrl-C (SIGINT)");
    let out = sb.out.path().join("live");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["stop_reason"], "interrupted");
    for f in [
        "trajectory.csv",
        "latency.csv",
        "report.md",
        "trajectory.svg",
        "errors.svg",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let ls = json_lines(&sb.ks(&["ls", "--json"])).remove(0);
    assert_eq!(ls["runs"].as_array().unwrap().len(), 0, "{ls}");
    let none = sb.ks(&["echo", "plant/state"]);
    assert_eq!(none.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&none.stderr).contains("no live run"));
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn another_users_run_directory_is_a_permission_error_not_a_hang() {
    let base = tempfile::tempdir().unwrap();
    let theirs = base.path().join("other");
    std::fs::create_dir(&theirs).unwrap();
    // SAFETY: getuid has no preconditions.
    let root = unsafe { libc::getuid() } == 0;
    let c = std::ffi::CString::new(theirs.to_str().unwrap()).unwrap();
    if root {
        // As root: a directory of another uid (root could read it, keepsight refuses).
        // SAFETY: chown on a path this test created.
        assert_eq!(unsafe { libc::chown(c.as_ptr(), 12345, 12345) }, 0);
    } else {
        // SAFETY: chmod on a path this test created.
        assert_eq!(unsafe { libc::chmod(c.as_ptr(), 0) }, 0);
    }
    for args in [&["ls"][..], &["echo", "plant/state"], &["stop"]] {
        let out = Command::new(bin_dir().join("keepsight"))
            .args(args)
            .env("KEEPSIGHT_IPC_DIR", &theirs)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("permission denied"), "{args:?}: {err}");
        if root {
            assert!(err.contains("uid 12345"), "{err}");
        }
    }
}

#[test]
fn unknown_topics_and_bad_windows_are_bad_input() {
    let sb = Sandbox::new();
    let out = sb.ks(&["echo", "plant/states"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("plant/states") && err.contains("control/status"),
        "{err}"
    );
    let out = sb.ks(&["hz", "plant/state", "--window", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--window"));
}
