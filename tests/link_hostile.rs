//! The link against peers that should get nothing: a foreign Zenoh peer written on Zenoh's
//! own public Python API (eclipse-zenoh, tests/python/zenoh_intruder.py; none of keepsight's
//! carrier code) that reads what it can (the run token from the frames), forges
//! `control/command` and `plant/state` frames with it at 200 Hz, offers services and a
//! liveliness token as if it were a link peer, answers queries, and issues the listing and
//! wildcard queries a Zenoh browser issues.
//!
//! - an open link (`link.allow_unauthenticated`): the robot converges as usual, nothing forged
//!   is executed, the rejections are counted per topic and peer, no query stops the run;
//! - a ground-station credential: the same, and the stop by name is refused
//!   (`link.ground_may_stop = false`); without any credential a peer reads nothing; a
//!   ground credential that may stop does stop by name;
//! - a split pipeline: a ground station at the camera host cannot put on the topics that host
//!   imports;
//! - the dangerous default is refused at load, and `check` reads the credential files as the
//!   link does.

use keepsight_e2e::Sandbox;
use keepsight_e2e::link_hosts::{
    Hosts, Shared, finish, forged_rows, free_port, intruder, report, secret, spawn_half, summary,
};
use serde_json::Value;
use std::path::Path;
use std::process::{Child, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The realtime runs of this file take turns: each keeps two cores busy, and a starved
/// pipeline would make the verdicts about the machine rather than the link.
static ONE_RUN_AT_A_TIME: Mutex<()> = Mutex::new(());

/// `keepsight run configs/paper.toml` in realtime with a link, in the background (stdout
/// and stderr captured).
fn spawn_robot(sb: &Sandbox, name: &str, link: &[String]) -> Child {
    let mut cmd = sb.keepsight();
    cmd.args(["run", "configs/paper.toml", "--out"])
        .arg(sb.out.path().join(name))
        .args(["--set", "scenario.timing=\"realtime\""])
        .args(["--set", "supervisor.progress=false"])
        .args(["--set", "link.enabled=true"]);
    for s in link {
        cmd.arg("--set").arg(s);
    }
    cmd.stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until the sandbox's run has its five services ready.
fn wait_ready(sb: &Sandbox, timeout: Duration) {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        let ready = std::fs::read_dir(sb.ipc.path())
            .unwrap()
            .flatten()
            .any(|e| std::fs::read_dir(e.path().join("ready")).is_ok_and(|d| d.count() == 5));
        if ready {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("the run's services did not become ready within {timeout:?}");
}

/// What every run the intruder attacked must show: the usual convergence, nothing forged
/// executed, no FOV violation, no sequence gap, nothing foreign in the shared memory.
fn assert_unharmed(run_dir: &Path, s: &Value) {
    assert_eq!(
        s["stop_reason"], "goal-reached",
        "not stopped by a query: {s:#}"
    );
    assert_eq!(s["converged"], true, "{s:#}");
    assert_eq!(s["fov_violation_frames"], 0, "{s:#}");
    assert!(s["max_abs_phi_deg"].as_f64().unwrap() < 45.0, "{s:#}");
    assert!(
        s["final_position_error_m"].as_f64().unwrap() < 0.01,
        "{s:#}"
    );
    assert_eq!(
        s["gaps"]["commands"], 0,
        "no forged sequence number counted: {s:#}"
    );
    assert_eq!(
        s["foreign_samples_rejected"],
        serde_json::json!({}),
        "nothing forged reached the shared memory: {s:#}"
    );
    let trajectory = std::fs::read_to_string(run_dir.join("trajectory.csv")).unwrap();
    assert_eq!(
        forged_rows(&trajectory),
        0,
        "the plant executed a forged command"
    );
}

/// The attack was real: the intruder read frames, found the token and forged from them.
fn assert_attacked(r: &Value) -> u64 {
    assert!(r["frames_seen"].as_u64().unwrap() > 100, "{r}");
    assert_eq!(r["token_found"], true, "{r}");
    let puts = r["puts"]["command"].as_u64().unwrap_or(0);
    assert!(puts > 1_000, "forged commands put: {r}");
    for (selector, keys) in r["wildcard_replies"].as_object().unwrap() {
        for k in keys.as_array().unwrap() {
            assert!(
                !k.as_str().unwrap().ends_with("/stop"),
                "{selector} got a stop answer: {r}"
            );
        }
    }
    puts
}

/// The rejections counted for `peer` on `topic` are (nearly) all it put: Zenoh may drop a
/// few under congestion, none may go uncounted into the run.
fn assert_counted(s: &Value, topic: &str, peer: &str, puts: u64) {
    let counted = s["network_samples_rejected"][topic][peer]
        .as_u64()
        .unwrap_or_else(|| panic!("no count for {topic} from {peer}: {s:#}"));
    assert!(
        counted <= puts && counted * 10 >= puts * 9,
        "{counted} of {puts} counted: {s:#}"
    );
}

#[test]
fn a_foreign_peer_on_an_open_link_reads_but_never_drives_or_stops_the_robot() {
    let _turn = ONE_RUN_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let robot = Sandbox::new();
    let port = free_port();
    let run = spawn_robot(
        &robot,
        "open",
        &[
            format!("link.listen=[\"tcp/0.0.0.0:{port}\"]"),
            "link.allow_unauthenticated=true".into(),
        ],
    );
    wait_ready(&robot, Duration::from_secs(30));
    let id = "a7".repeat(16);
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let r = report(
        intruder(&endpoint, &id, None, &["--try-stop"])
            .output()
            .unwrap(),
    );
    let out = finish(run, Duration::from_secs(120));
    eprintln!("intruder: {}", r["puts"]);
    let s = summary(&robot, "open", &out);
    assert_eq!(out.status.code(), Some(0), "{s:#}");
    let puts = assert_attacked(&r);
    assert!(
        r["stop_by_name_replies"]
            .as_object()
            .unwrap()
            .values()
            .all(|v| v.as_array().unwrap().is_empty()),
        "an open link answers no stop: {r}"
    );
    let dir = robot.out.path().join("open");
    assert_unharmed(&dir, &s);
    assert_counted(&s, "control/command", &id, puts);
    assert_counted(&s, "plant/state", &id, r["puts"]["state"].as_u64().unwrap());
    // The opt-in was warned about at start and is in the summary; the one-line summary
    // names the rejections; the link's log names each topic and peer once.
    let warning = "link.allow_unauthenticated = true";
    assert!(
        s["warnings"][0].as_str().unwrap().contains(warning),
        "{s:#}"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(warning), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("samples rejected from the network (control/command: "),
        "{stdout}"
    );
    let log = std::fs::read_to_string(dir.join("logs/link.log")).unwrap();
    let named = log
        .lines()
        .filter(|l| {
            l.contains("rejected a sample from the network")
                && l.contains("topic=\"control/command\"")
        })
        .count();
    assert_eq!(named, 1, "{log}");
    assert!(robot.leftovers().is_empty(), "{:?}", robot.leftovers());
}

#[test]
fn a_ground_credential_reads_but_cannot_publish_or_stop_and_no_credential_reads_nothing() {
    let _turn = ONE_RUN_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (robot, ground) = (Sandbox::new(), Sandbox::new());
    let port = free_port();
    let dir = robot.out.path();
    let pipeline = secret(dir, "pipeline", "pipeline:pipe-secret\n");
    let watcher = secret(dir, "ground", "ground:ground-secret\n");
    let wrong = secret(ground.out.path(), "wrong", "ground:not-the-secret\n");
    let run = spawn_robot(
        &robot,
        "guarded",
        &[
            format!("link.listen=[\"tcp/0.0.0.0:{port}\"]"),
            format!("link.credential_file=\"{}\"", pipeline.display()),
            format!("link.ground_credential_file=\"{}\"", watcher.display()),
            "link.ground_may_stop=false".into(),
        ],
    );
    wait_ready(&robot, Duration::from_secs(30));
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let (ground_id, stranger_id) = ("b1".repeat(16), "c2".repeat(16));
    let holder = intruder(
        &endpoint,
        &ground_id,
        Some(("ground", "ground-secret")),
        &["--try-stop"],
    )
    .spawn()
    .unwrap();
    let stranger = report(
        intruder(
            &endpoint,
            &stranger_id,
            None,
            &["--try-stop", "--attack-s", "3"],
        )
        .output()
        .unwrap(),
    );
    // A wrong credential: one clear line, no Zenoh noise.
    let ls = ground.ks(&[
        "ls",
        "--connect",
        &endpoint,
        "--credential",
        wrong.to_str().unwrap(),
        "--connect-timeout-s",
        "3",
    ]);
    let holder = report(holder.wait_with_output().unwrap());
    let out = finish(run, Duration::from_secs(120));
    let s = summary(&robot, "guarded", &out);
    assert_eq!(out.status.code(), Some(0), "{s:#}");
    let puts = assert_attacked(&holder);
    assert!(
        holder["stop_by_name_replies"]
            .as_object()
            .unwrap()
            .values()
            .all(|v| v.as_array().unwrap().is_empty()),
        "the ground role may not stop here: {holder}"
    );
    assert_eq!(
        stranger["frames_seen"], 0,
        "no session without a credential: {stranger}"
    );
    assert_eq!(stranger["run_ids"], serde_json::json!([]), "{stranger}");
    assert_unharmed(&robot.out.path().join("guarded"), &s);
    assert_counted(&s, "control/command", &ground_id, puts);
    assert!(
        s["network_samples_rejected"]["control/command"]
            .get(&stranger_id)
            .is_none(),
        "{s:#}"
    );
    assert!(s["warnings"].as_array().unwrap().is_empty(), "{s:#}");
    assert_eq!(ls.status.code(), Some(1));
    let line = String::from_utf8_lossy(&ls.stderr);
    assert_eq!(line.lines().count(), 1, "one line: {line}");
    assert!(line.contains("no keepsight run answered"), "{line}");
    assert!(robot.leftovers().is_empty() && ground.leftovers().is_empty());
}

#[test]
fn a_ground_credential_that_may_stop_stops_the_run_by_name() {
    let _turn = ONE_RUN_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (robot, ground) = (Sandbox::new(), Sandbox::new());
    let port = free_port();
    let dir = robot.out.path();
    let pipeline = secret(dir, "pipeline", "pipeline:pipe-secret\n");
    let watcher = secret(ground.out.path(), "ground", "ground:ground-secret\n");
    let run = spawn_robot(
        &robot,
        "stopped",
        &[
            format!("link.listen=[\"tcp/127.0.0.1:{port}\"]"),
            format!("link.credential_file=\"{}\"", pipeline.display()),
            format!("link.ground_credential_file=\"{}\"", watcher.display()),
        ],
    );
    wait_ready(&robot, Duration::from_secs(30));
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let stop = ground.ks(&[
        "stop",
        "--connect",
        &endpoint,
        "--credential",
        watcher.to_str().unwrap(),
    ]);
    assert!(
        stop.status.success(),
        "{}",
        String::from_utf8_lossy(&stop.stderr)
    );
    let out = finish(run, Duration::from_secs(30));
    assert_eq!(out.status.code(), Some(130), "stopped as Ctrl-C does");
    let s = summary(&robot, "stopped", &out);
    assert_eq!(s["stop_reason"], "interrupted", "{s:#}");
}

#[test]
fn a_ground_station_at_a_split_pipeline_cannot_put_on_what_the_host_imports() {
    let _turn = ONE_RUN_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // At the camera host a ground station sees only what that host publishes (poses); the
    // commands and states it takes in cross from the control host alone. keepsight's keys
    // and layouts are the same in every run, so the intruder learns them from another run.
    let start = Instant::now();
    let (_learned, templates) = learn_templates();
    eprintln!("templates learned after {:?}", start.elapsed());
    let (a, b) = (Sandbox::new(), Sandbox::new());
    let hosts = Hosts::new();
    let shared = Shared::new(a.out.path());
    let watcher = secret(a.out.path(), "ground", "ground:ground-secret\n");
    let ground_role = [
        "--set".to_owned(),
        format!("link.ground_credential_file=\"{}\"", watcher.display()),
    ];
    let camera = spawn_half(&a, &hosts, 0, "camera-host", &shared, &ground_role);
    let control = spawn_half(&b, &hosts, 1, "control-host", &shared, &[]);
    std::thread::sleep(Duration::from_secs(4));
    let id = "d3".repeat(16);
    let endpoint = hosts.endpoint();
    // From the control host's side of the network: the camera host listens to both.
    let forge_from = ["--templates", templates.to_str().unwrap()];
    let credential = Some(("ground", "ground-secret"));
    let holder = hosts
        .on(1, intruder(&endpoint, &id, credential, &forge_from))
        .output()
        .unwrap();
    let holder = report(holder);
    eprintln!("intruder done after {:?}", start.elapsed());
    let control = finish(control, Duration::from_secs(150));
    let camera = finish(camera, Duration::from_secs(20));
    let (sc, sa) = (
        summary(&b, "control-host", &control),
        summary(&a, "camera-host", &camera),
    );
    eprintln!(
        "halves done after {:?}; intruder at the camera host: {}",
        start.elapsed(),
        holder["puts"]
    );
    // The camera host imports control/command and plant/state: what the intruder forged of
    // them with the run's token never entered it (no forged sequence number among the
    // commands it recorded), and the closed loop went on as usual.
    assert_attacked(&holder);
    assert!(
        holder["puts"]["state"].as_u64().unwrap() > 1_000,
        "{holder}"
    );
    assert_unharmed(&b.out.path().join("control-host"), &sc);
    assert_eq!(sa["stop_reason"], "goal-reached", "{sa:#}");
    assert_eq!(sa["gaps"]["commands"], 0, "{sa:#}");
    let nothing = serde_json::json!({});
    assert_eq!(sa["foreign_samples_rejected"], nothing, "{sa:#}");
    // Zenoh's access control dropped them before keepsight saw them: nothing to count.
    for topic in ["control/command", "plant/state"] {
        let counted = &sa["network_samples_rejected"][topic];
        assert!(counted.get(&id).is_none(), "{topic}: {sa:#}");
    }
    let camera_cmds = sa["commands_received"].as_u64().unwrap();
    let control_cmds = sc["commands_received"].as_u64().unwrap();
    assert!(
        camera_cmds <= control_cmds + 5,
        "the camera host recorded {camera_cmds} commands, the controller's host {control_cmds}"
    );
    assert!(a.leftovers().is_empty() && b.leftovers().is_empty());
}

/// Frames and keys of a run that shows them (an open link on loopback, watched for 3 s),
/// in a file for the intruder's `--templates` (the directory is removed on drop).
fn learn_templates() -> (tempfile::TempDir, std::path::PathBuf) {
    let sb = Sandbox::new();
    let port = free_port();
    let listen = format!("link.listen=[\"tcp/127.0.0.1:{port}\"]");
    let run = spawn_robot(&sb, "learn", &[listen]);
    wait_ready(&sb, Duration::from_secs(30));
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("templates.json");
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let spy = intruder(&endpoint, &"e4".repeat(16), None, &["--attack-s", "0"])
        .arg("--save-templates")
        .arg(&file)
        .output()
        .unwrap();
    report(spy);
    // SAFETY: kill has no memory preconditions; the pid is our child's.
    unsafe { libc::kill(run.id() as i32, libc::SIGINT) };
    let out = finish(run, Duration::from_secs(30));
    assert_eq!(out.status.code(), Some(130));
    (dir, file)
}

/// `keepsight check` / `run` on the paper config with `sets`: exit code and stderr.
fn load(sb: &Sandbox, command: &str, sets: &[String]) -> (Option<i32>, String) {
    let mut cmd = sb.keepsight();
    cmd.args([command, "configs/paper.toml"]);
    if command == "run" {
        cmd.arg("--out").arg(sb.out.path().join("refused"));
    }
    for s in sets {
        cmd.arg("--set").arg(s);
    }
    let out = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_refused(sb: &Sandbox, sets: &[String], words: &[&str]) {
    for command in ["check", "run"] {
        let (code, err) = load(sb, command, sets);
        assert_eq!(code, Some(2), "{command} {sets:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{command}: one line: {err}");
        for w in words {
            assert!(err.contains(w), "{command} {sets:?}: no `{w}` in: {err}");
        }
    }
    assert!(
        sb.leftovers().is_empty(),
        "nothing started: {:?}",
        sb.leftovers()
    );
    assert!(!sb.out.path().join("refused/summary.json").exists());
}

#[test]
fn the_dangerous_default_is_refused_and_check_reads_the_credentials_as_the_link_does() {
    let sb = Sandbox::new();
    let open = vec![
        "link.enabled=true".to_owned(),
        "link.listen=[\"tcp/0.0.0.0:7447\"]".to_owned(),
    ];
    assert_refused(
        &sb,
        &open,
        &["link.listen", "link.credential_file", "tcp/0.0.0.0:7447"],
    );
    let mut accepted = open.clone();
    accepted.push("link.allow_unauthenticated=true".into());
    let (code, err) = load(&sb, "check", &accepted);
    assert_eq!(code, Some(0), "{err}");
    let with = |file: &Path| {
        let mut sets = open.clone();
        sets.push(format!("link.credential_file=\"{}\"", file.display()));
        sets
    };
    let dir = sb.out.path();
    let good = secret(dir, "good", "pipeline:pw\n");
    let (code, err) = load(&sb, "check", &with(&good));
    assert_eq!(code, Some(0), "{err}");
    let readable = secret(dir, "readable", "pipeline:pw\n");
    std::fs::set_permissions(
        &readable,
        std::os::unix::fs::PermissionsExt::from_mode(0o644),
    )
    .unwrap();
    assert_refused(&sb, &with(&readable), &["link.credential_file", "0644"]);
    let two = secret(dir, "two", "pipeline:pw\nother:pw\n");
    assert_refused(&sb, &with(&two), &["link.credential_file", "one line"]);
    let bare = secret(dir, "bare", "no-colon\n");
    assert_refused(
        &sb,
        &with(&bare),
        &["link.credential_file", "user:password"],
    );
    assert_refused(
        &sb,
        &with(dir),
        &["link.credential_file", "not a regular file"],
    );
    assert_refused(&sb, &with(&dir.join("missing")), &["link.credential_file"]);
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } == 0 {
        let theirs = secret(dir, "theirs", "pipeline:pw\n");
        std::os::unix::fs::chown(&theirs, Some(65534), None).unwrap();
        assert_refused(
            &sb,
            &with(&theirs),
            &["link.credential_file", "owned by uid 65534"],
        );
    } else {
        eprintln!("not root: the owner check is covered by keepsight-config's unit test only");
    }
    let mut same_user = with(&good);
    let also = secret(dir, "also", "pipeline:other\n");
    same_user.push(format!(
        "link.ground_credential_file=\"{}\"",
        also.display()
    ));
    assert_refused(&sb, &same_user, &["link.ground_credential_file", "user"]);
    // A split pipeline imports only over an authenticated link.
    let token = secret(dir, "token", "0123456789abcdef0123456789abcdef\n");
    let split = vec![
        "scenario.timing=\"realtime\"".to_owned(),
        "supervisor.services=[\"controller\",\"plant\"]".into(),
        "link.enabled=true".into(),
        "link.connect=[\"tcp/127.0.0.1:7447\"]".into(),
        format!("link.token_file=\"{}\"", token.display()),
    ];
    assert_refused(&sb, &split, &["link.credential_file", "authenticated"]);
}
