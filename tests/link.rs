//! Two hosts on one machine: two supervisors with disjoint iceoryx2 roots and prefixes (two
//! sandboxes), each running half of the pipeline, joined only by their links over TCP. As
//! root the two halves also run in two network namespaces joined by a veth pair, so only
//! the (virtual) network carries data; otherwise they meet on loopback, and the test says so.
//!
//! - the split closed loop converges from the paper's start;
//! - killing the link (its supervisor restarts it after 2 s) holds and stops the robot, the
//!   run reports the stop, and the loop resumes and converges;
//! - a ground station's `ls`, `echo` and `top --once --json` see a remote run; `stop
//!   --connect` is refused without a credential and stops the run with one.
//!
//! The halves share a run token and the pipeline credential (`link.credential_file`): a
//! split pipeline imports only over an authenticated link. tests/link_hostile.rs has the
//! peers that should get nothing.

use keepsight_e2e::Sandbox;
use keepsight_e2e::link_hosts::{Hosts, Shared, finish, free_port, secret, spawn_half, summary};
use serde_json::Value;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

fn split_run(extra_control: &[String]) -> (Value, Value, Sandbox, Sandbox, String) {
    let (a, b) = (Sandbox::new(), Sandbox::new());
    let hosts = Hosts::new();
    let shared = Shared::new(a.out.path());
    let camera = spawn_half(&a, &hosts, 0, "camera-host", &shared, &[]);
    let control = spawn_half(&b, &hosts, 1, "control-host", &shared, extra_control);
    let control = finish(control, Duration::from_secs(150));
    let camera = finish(camera, Duration::from_secs(20));
    let (sa, sb) = (
        summary(&a, "camera-host", &camera),
        summary(&b, "control-host", &control),
    );
    assert!(
        a.leftovers().is_empty() && b.leftovers().is_empty(),
        "{:?} {:?}",
        a.leftovers(),
        b.leftovers()
    );
    let where_ = if hosts.net.is_some() {
        "two network namespaces over veth"
    } else {
        "loopback"
    };
    (sa, sb, a, b, where_.into())
}

#[test]
fn a_split_pipeline_converges_across_two_hosts() {
    let (camera, control, _a, _b, where_) = split_run(&[]);
    eprintln!(
        "split run over {where_}: control host {control:#}\ncamera host latency {:#}",
        camera["latency"]
    );
    assert_eq!(control["stop_reason"], "goal-reached", "{control:#}");
    assert_eq!(control["converged"], true, "{control:#}");
    assert!(
        control["final_position_error_m"].as_f64().unwrap() < 0.01,
        "{control:#}"
    );
    assert_eq!(control["fov_violation_frames"], 0, "{control:#}");
    // The camera's host saw the same run end through the link.
    assert_eq!(camera["stop_reason"], "goal-reached", "{camera:#}");
    assert!(camera["frames"].as_u64().unwrap() > 300, "{camera:#}");
}

#[test]
fn a_cut_link_stops_the_robot_and_the_loop_resumes_when_it_returns() {
    let extra: Vec<String> = [
        "--fault",
        "link@8",
        "--set",
        "supervisor.restart.link.backoff_ms=2000",
    ]
    .iter()
    .map(|s| (*s).to_owned())
    .collect();
    let (_camera, control, _a, _b, where_) = split_run(&extra);
    eprintln!("cut link over {where_}: {:#}", control["faults"]);
    let fault = &control["faults"][0];
    assert_eq!(fault["service"], "link", "{control:#}");
    assert_eq!(fault["fired"], true, "{control:#}");
    assert_eq!(
        fault["resumed_without_stop"], false,
        "the robot had to stop: {control:#}"
    );
    // Pose timeout (150 ms) + the plant's stop within a few steps.
    let stop_ms = fault["stop_latency_ms"]
        .as_f64()
        .expect("the robot stopped");
    assert!(
        stop_ms <= 400.0,
        "stopped {stop_ms} ms after the cut: {control:#}"
    );
    assert_eq!(control["restarts_by_service"]["link"], 1, "{control:#}");
    assert_eq!(control["stop_reason"], "goal-reached", "{control:#}");
    assert_eq!(control["converged"], true, "{control:#}");
}

#[test]
fn a_ground_station_watches_a_remote_run_and_stops_it_only_with_the_credential() {
    let (robot, ground) = (Sandbox::new(), Sandbox::new());
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let spawn_robot = |name: &str, credential: Option<&Path>| {
        let mut cmd = robot.keepsight();
        cmd.args(["run", "configs/paper.toml", "--out"])
            .arg(robot.out.path().join(name))
            .args([
                "--set",
                "scenario.timing=\"realtime\"",
                "--set",
                "supervisor.progress=false",
            ])
            .args(["--set", "link.enabled=true", "--set"])
            .arg(format!("link.listen=[\"{endpoint}\"]"));
        if let Some(c) = credential {
            cmd.arg("--set")
                .arg(format!("link.credential_file=\"{}\"", c.display()));
        }
        cmd.stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };

    // Without a credential: everything is readable, and a remote stop is refused.
    let run = spawn_robot("open", None);
    // The run publishes its info before its services are up: ask until they are.
    let deadline = Instant::now() + Duration::from_secs(30);
    let ls = loop {
        let out = ground.ks(&["ls", "--json", "--connect", &endpoint]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let ls: Value = serde_json::from_slice(&out.stdout).unwrap();
        let running = ls["runs"][0]["services"]
            .as_array()
            .is_some_and(|s| s.iter().filter(|s| s["state"] == "running").count() == 5);
        if running || Instant::now() > deadline {
            break ls;
        }
        std::thread::sleep(Duration::from_millis(300));
    };
    let r = &ls["runs"][0];
    assert_eq!(r["live"], true, "{ls}");
    assert_eq!(r["timing"], "realtime", "{ls}");
    assert!(
        r["remote"]["run_id"].as_str().unwrap().starts_with("run-"),
        "{ls}"
    );
    assert_eq!(r["remote"]["endpoint"], endpoint.as_str(), "{ls}");
    for s in r["services"].as_array().unwrap() {
        assert!(
            s["pid"].is_null(),
            "another host's process ids are not shown: {s}"
        );
    }
    assert!(
        r["services"]
            .as_array()
            .unwrap()
            .iter()
            .any(|s| s["name"] == "link"),
        "{ls}"
    );
    let echo = ground.ks(&[
        "echo",
        "vision/pose",
        "--count",
        "5",
        "--json",
        "--connect",
        &endpoint,
    ]);
    assert!(
        echo.status.success(),
        "{}",
        String::from_utf8_lossy(&echo.stderr)
    );
    let poses: Vec<Value> = String::from_utf8_lossy(&echo.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(poses.len(), 5, "{poses:?}");
    assert!(
        poses
            .windows(2)
            .all(|w| w[1]["frame_seq"].as_u64() > w[0]["frame_seq"].as_u64()),
        "{poses:?}"
    );
    let top = ground.ks(&["top", "--once", "--json", "--connect", &endpoint]);
    assert!(
        top.status.success(),
        "{}",
        String::from_utf8_lossy(&top.stderr)
    );
    let top: Value = serde_json::from_slice(&top.stdout).unwrap();
    let text = top.to_string();
    assert!(
        text.contains("vision/pose") && text.contains("plant/state"),
        "{top:#}"
    );
    let refused = ground.ks(&["stop", "--connect", &endpoint]);
    assert_eq!(
        refused.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    let line = String::from_utf8_lossy(&refused.stderr);
    assert!(
        line.contains("refused a remote stop") && line.lines().count() == 1,
        "{line}"
    );
    let out = finish(run, Duration::from_secs(120));
    assert!(
        out.status.success(),
        "the refused stop did not end the run: {}",
        String::from_utf8_lossy(&out.stderr)
    );

    // With a credential on both ends the stop is taken; a wrong one reaches nothing.
    let cred = secret(robot.out.path(), "cred", "ground:correct-horse\n");
    let wrong = secret(ground.out.path(), "wrong", "ground:battery-staple\n");
    let run = spawn_robot("guarded", Some(&cred));
    std::thread::sleep(Duration::from_secs(2));
    let denied = ground.ks(&[
        "stop",
        "--connect",
        &endpoint,
        "--credential",
        wrong.to_str().unwrap(),
        "--connect-timeout-s",
        "3",
    ]);
    assert_ne!(
        denied.status.code(),
        Some(0),
        "a wrong credential stopped the run"
    );
    let stop = ground.ks(&[
        "stop",
        "--connect",
        &endpoint,
        "--credential",
        cred.to_str().unwrap(),
    ]);
    assert!(
        stop.status.success(),
        "{}",
        String::from_utf8_lossy(&stop.stderr)
    );
    let out = finish(run, Duration::from_secs(30));
    assert_eq!(out.status.code(), Some(130), "stopped as Ctrl-C does");
    let s: Value = serde_json::from_str(
        &std::fs::read_to_string(robot.out.path().join("guarded/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(s["stop_reason"], "interrupted", "{s:#}");
    assert!(robot.leftovers().is_empty() && ground.leftovers().is_empty());
}
