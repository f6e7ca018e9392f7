//! The example third-party node (`examples/watch-run`, binary `keepsight-example-watch`)
//! joins a real realtime run, prints plant states and controller statuses once a second, and
//! ends with the run, leaving no shared memory behind.

use keepsight_e2e::{SHORT_START, Sandbox, bin_dir};
use keepsight_ipc::RunNamespace;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The example node, with the sandbox's IPC directory.
fn watch(sb: &Sandbox) -> Command {
    let mut cmd = Command::new(bin_dir().join("keepsight-example-watch"));
    cmd.env("KEEPSIGHT_IPC_DIR", sb.ipc.path());
    cmd
}

/// Waits for `child` to exit within `timeout`; kills it (and fails) otherwise.
fn wait_within(child: &mut Child, timeout: Duration, what: &str) {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > timeout {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("{what} did not exit within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The `seq=` value of the `plant/state` part of an output line.
fn plant_seq(line: &str) -> u64 {
    let rest = line
        .split("plant/state seq=")
        .nth(1)
        .expect("a plant state");
    rest.split_whitespace().next().unwrap().parse().unwrap()
}

#[test]
fn example_node_joins_a_realtime_run_and_prints_states_and_statuses() {
    let sb = Sandbox::new();
    let out = sb.out.path().join("run");
    let mut run = sb
        .keepsight()
        .args(["run", "configs/paper.toml", "--out"])
        .arg(&out)
        .args(["--set", "supervisor.progress=false"])
        .args([
            "--set",
            SHORT_START,
            "--set",
            "scenario.timing=\"realtime\"",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    // Wait for the run's processes, then join it without naming it: the only live run.
    let start = Instant::now();
    let live = || {
        std::fs::read_dir(sb.ipc.path())
            .unwrap()
            .flatten()
            .filter_map(|e| {
                RunNamespace::with_base(&e.file_name().to_string_lossy(), sb.ipc.path()).ok()
            })
            .any(|ns| ns.has_alive_nodes())
    };
    while !live() {
        assert!(
            run.try_wait().unwrap().is_none(),
            "the run ended before it was joined"
        );
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no live run after 60 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut node = watch(&sb)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    wait_within(&mut run, Duration::from_secs(120), "keepsight run");
    // The node notices the plant has gone within a second or two of the run's end.
    wait_within(&mut node, Duration::from_secs(15), "the example node");
    let run = run.wait_with_output().unwrap();
    let node = node.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&node.stdout);
    let stderr = String::from_utf8_lossy(&node.stderr);
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(node.status.success(), "stdout: {stdout}\nstderr: {stderr}");
    assert!(stderr.contains("joined run run-"), "{stderr}");
    assert!(stderr.contains("the run ended"), "{stderr}");

    // The short scenario runs about 17 s: at least 5 lines with both topics.
    let full: Vec<&str> = stdout
        .lines()
        .filter(|l| l.contains("plant/state seq=") && l.contains("control/status mode="))
        .collect();
    assert!(full.len() >= 5, "{stdout}");
    let seqs: Vec<u64> = full.iter().map(|l| plant_seq(l)).collect();
    assert!(seqs.windows(2).all(|w| w[0] <= w[1]), "{seqs:?}");
    assert!(
        seqs.last() > seqs.first(),
        "the plant state advanced: {seqs:?}"
    );
    assert!(
        full.iter().any(|l| l.contains("goal_reached=true")),
        "the node saw the controller report the goal: {stdout}"
    );
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn example_node_without_a_live_run_says_so_and_exits_2() {
    let sb = Sandbox::new();
    let out = watch(&sb).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("no live keepsight run under"), "{stderr}");
    let out = watch(&sb).args(["--run-id", "bad id"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("--run-id"));
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}
