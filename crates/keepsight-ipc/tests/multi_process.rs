//! Multi-process tests: real publisher and subscriber processes (`keepsight-ipc-probe`)
//! exchanging messages over iceoryx2 shared memory in fresh run namespaces.

use keepsight_ipc::{IPC_BASE_ENV, RunNamespace};
use keepsight_msgs::topics;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// The probe binary, built through the one place every test gets a keepsight binary from.
fn probe_binary() -> std::path::PathBuf {
    keepsight_test_support::binary("keepsight-ipc-probe")
}

/// A fresh namespace under its own temporary base directory.
struct Scratch {
    base: tempfile::TempDir,
    ns: RunNamespace,
}

impl Scratch {
    fn new(tag: &str) -> Self {
        static N: AtomicU32 = AtomicU32::new(0);
        let base = tempfile::tempdir().unwrap();
        let id = format!(
            "t{}-{tag}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        );
        let ns = RunNamespace::with_base(&id, base.path()).unwrap();
        Scratch { base, ns }
    }

    fn probe(&self, args: &[&str]) -> Command {
        let mut cmd = Command::new(probe_binary());
        cmd.env(IPC_BASE_ENV, self.base.path())
            .args(["--run-id", self.ns.run_id()])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        cmd
    }

    /// Starts a probe and waits until it printed `ready`.
    fn start_ready(&self, args: &[&str]) -> (Child, std::thread::JoinHandle<Vec<String>>) {
        let mut child = self.probe(args).spawn().unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let reader = std::thread::spawn(move || {
            let mut lines = Vec::new();
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if line == "ready" {
                    let _ = tx.send(());
                }
                lines.push(line);
            }
            lines
        });
        rx.recv_timeout(Duration::from_secs(20))
            .expect("probe did not become ready");
        (child, reader)
    }

    fn run(&self, args: &[&str]) -> Output {
        self.probe(args).output().unwrap()
    }

    /// After every process exited: only iceoryx2's per-prefix management segment and empty
    /// directories may remain, and `remove_all` leaves nothing at all.
    fn assert_clean_after_exit(self) {
        let services = self.ns.root().join("services");
        let leftover_services: Vec<_> = std::fs::read_dir(&services)
            .map(|d| d.flatten().map(|e| e.path()).collect())
            .unwrap_or_default();
        assert!(
            leftover_services.is_empty(),
            "services left: {leftover_services:?}"
        );
        let shm: Vec<_> = self
            .ns
            .leftovers()
            .into_iter()
            .filter(|p| p.starts_with("/dev/shm") && !p.to_string_lossy().ends_with("global_mgmt"))
            .collect();
        assert!(shm.is_empty(), "shared memory left: {shm:?}");
        self.ns.remove_all().unwrap();
        assert!(self.ns.leftovers().is_empty(), "{:?}", self.ns.leftovers());
    }
}

fn exchange(topic: &str, count: u64, interval_ms: u64) {
    let s = Scratch::new("x");
    let n = count.to_string();
    let (sub, reader) = s.start_ready(&["subscribe", topic, "--count", &n]);
    let publisher = s.run(&[
        "publish",
        topic,
        "--count",
        &n,
        "--interval-ms",
        &interval_ms.to_string(),
    ]);
    assert!(
        publisher.status.success(),
        "{}",
        String::from_utf8_lossy(&publisher.stderr)
    );
    let out = sub.wait_with_output().unwrap();
    let lines = reader.join().unwrap();
    assert!(
        out.status.success(),
        "subscriber failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let verified = lines
        .iter()
        .find(|l| l.starts_with("verified"))
        .expect("verified line");
    let words: Vec<&str> = verified.split_whitespace().collect();
    let received: u64 = words[1].parse().unwrap();
    let wakes: u64 = words[3].parse().unwrap();
    assert_eq!(received, count, "{verified}");
    assert!(
        wakes >= 1,
        "subscriber must have woken on its listener: {verified}"
    );
    s.assert_clean_after_exit();
}

#[test]
fn pose_estimates_arrive_bit_exact() {
    exchange(topics::VISION_POSE.name(), 20, 2);
}

#[test]
fn velocity_commands_arrive_bit_exact() {
    exchange(topics::CONTROL_COMMAND.name(), 20, 2);
}

#[test]
fn plant_states_arrive_bit_exact() {
    exchange(topics::PLANT_STATE.name(), 20, 2);
}

#[test]
fn control_status_arrives_bit_exact() {
    exchange(topics::CONTROL_STATUS.name(), 20, 2);
}

#[test]
fn full_640x480_frames_arrive_bit_exact() {
    // Frames keep only the latest sample; 30 ms apart every frame is still seen.
    exchange(topics::CAMERA_FRAME.name(), 8, 30);
}

#[test]
fn mismatched_layout_is_refused_with_the_topic_named() {
    let s = Scratch::new("mm");
    let (publisher, _r) = s.start_ready(&[
        "publish",
        topics::VISION_POSE.name(),
        "--count",
        "1",
        "--linger-ms",
        "1500",
    ]);
    let out = s.run(&["subscribe-mismatched"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(stderr.contains("topic `vision/pose`"), "{stderr}");
    assert!(
        stderr.contains("different message type or layout"),
        "{stderr}"
    );
    assert!(publisher.wait_with_output().unwrap().status.success());
    s.assert_clean_after_exit();
}

#[test]
fn a_third_command_publisher_is_refused() {
    // One slot for the controller, one spare (a stray process in it cannot lock a
    // restarting controller out), no third.
    let s = Scratch::new("sp");
    let linger = [
        "publish",
        topics::CONTROL_COMMAND.name(),
        "--count",
        "1",
        "--linger-ms",
        "3000",
    ];
    let (first, _r) = s.start_ready(&linger);
    let (second, _r2) = s.start_ready(&linger);
    let out = s.run(&["publish", topics::CONTROL_COMMAND.name(), "--count", "1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(stderr.contains("admits exactly one publisher"), "{stderr}");
    assert!(first.wait_with_output().unwrap().status.success());
    assert!(second.wait_with_output().unwrap().status.success());
    s.assert_clean_after_exit();
}

#[test]
fn command_publisher_can_be_replaced_after_sigkill() {
    let s = Scratch::new("kill");
    let (mut first, _r) = s.start_ready(&[
        "publish",
        topics::CONTROL_COMMAND.name(),
        "--count",
        "1",
        "--linger-ms",
        "30000",
    ]);
    first.kill().unwrap();
    first.wait().unwrap();
    let started = Instant::now();
    let (sub, _r2) = s.start_ready(&["subscribe", topics::CONTROL_COMMAND.name(), "--count", "5"]);
    let out = s.run(&["publish", topics::CONTROL_COMMAND.name(), "--count", "5"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(sub.wait_with_output().unwrap().status.success());
    assert!(started.elapsed() < Duration::from_secs(20));
    s.ns.cleanup_dead_nodes();
    s.assert_clean_after_exit();
}

#[test]
fn namespaces_with_the_same_topics_do_not_see_each_other() {
    let a = Scratch::new("nsa");
    let b = Scratch::new("nsb");
    // Different seeds: a subscriber fails on any message of the other namespace's pattern.
    let (sub_a, ra) = a.start_ready(&[
        "--seed",
        "7",
        "subscribe",
        topics::VISION_POSE.name(),
        "--count",
        "10",
    ]);
    let (sub_b, rb) = b.start_ready(&[
        "--seed",
        "9",
        "subscribe",
        topics::VISION_POSE.name(),
        "--count",
        "10",
    ]);
    let pa = a
        .probe(&[
            "--seed",
            "7",
            "publish",
            topics::VISION_POSE.name(),
            "--count",
            "10",
        ])
        .spawn()
        .unwrap();
    let pb = b
        .probe(&[
            "--seed",
            "9",
            "publish",
            topics::VISION_POSE.name(),
            "--count",
            "10",
        ])
        .spawn()
        .unwrap();
    for p in [pa, pb] {
        assert!(p.wait_with_output().unwrap().status.success());
    }
    for (sub, r) in [(sub_a, ra), (sub_b, rb)] {
        let out = sub.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            r.join()
                .unwrap()
                .iter()
                .any(|l| l == "verified 10 wakes 10" || l.starts_with("verified 10"))
        );
    }
    a.assert_clean_after_exit();
    b.assert_clean_after_exit();
}

#[test]
fn footprint_measures_every_topic_and_leaves_nothing() {
    let s = Scratch::new("footprint");
    let out = s.run(&["footprint"]);
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8(out.stdout).unwrap();
    for topic in topics::names() {
        let row = text
            .lines()
            .find(|l| l.starts_with(&format!("| `{topic}` |")))
            .unwrap_or_else(|| panic!("no row for {topic}: {text}"));
        let kib: f64 = row
            .rsplit('|')
            .nth(1)
            .unwrap()
            .trim()
            .trim_end_matches(" KiB")
            .parse()
            .unwrap();
        assert!(kib > 100.0, "{topic}: {kib} KiB");
    }
    assert!(s.ns.leftovers().is_empty(), "{:?}", s.ns.leftovers());

    // A namespace in use is refused: the measurement would be wrong and removal unsafe.
    let (mut holder, _reader) = s.start_ready(&[
        "publish",
        topics::VISION_POSE.name(),
        "--count",
        "1",
        "--linger-ms",
        "20000",
    ]);
    let refused = s.run(&["footprint"]);
    let _ = holder.kill();
    let _ = holder.wait();
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(err.contains("is in use"), "{err}");
    // The killed holder's resources are the test's to remove.
    s.ns.cleanup_dead_nodes();
    s.ns.remove_all().unwrap();
    assert!(s.ns.leftovers().is_empty(), "{:?}", s.ns.leftovers());
}
