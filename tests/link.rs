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

use keepsight_e2e::Sandbox;
use serde_json::Value;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A free TCP port on this machine (bound and released).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A private file with `text`.
fn secret(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
    path
}

/// Two network namespaces joined by a veth pair (`10.77.N.1` and `10.77.N.2`); removed on
/// drop.
struct NetPair {
    names: [String; 2],
    addrs: [String; 2],
}

impl NetPair {
    /// The pair, or why it cannot be made here.
    fn new() -> Result<NetPair, String> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            return Err("not root: network namespaces need CAP_NET_ADMIN".into());
        }
        // Unique per pair: tests of this file run in parallel in one process.
        static PAIRS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = PAIRS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let tag = (std::process::id() % 1_000) * 10 + n % 10;
        let subnet = 1 + (std::process::id() * 7 + n) % 250;
        let names = [format!("ksa{tag}"), format!("ksb{tag}")];
        let veth = [format!("vka{tag}"), format!("vkb{tag}")];
        let addrs = [format!("10.77.{subnet}.1"), format!("10.77.{subnet}.2")];
        let pair = NetPair { names, addrs };
        let ip = |args: &[&str]| -> Result<(), String> {
            let out = Command::new("ip")
                .args(args)
                .output()
                .map_err(|e| format!("ip: {e}"))?;
            out.status.success().then_some(()).ok_or_else(|| {
                format!(
                    "ip {}: {}",
                    args.join(" "),
                    String::from_utf8_lossy(&out.stderr)
                )
            })
        };
        for n in &pair.names {
            ip(&["netns", "add", n])?;
        }
        ip(&[
            "link", "add", &veth[0], "type", "veth", "peer", "name", &veth[1],
        ])?;
        for (i, veth) in veth.iter().enumerate() {
            ip(&["link", "set", veth, "netns", &pair.names[i]])?;
            ip(&[
                "-n",
                &pair.names[i],
                "addr",
                "add",
                &format!("{}/24", pair.addrs[i]),
                "dev",
                veth,
            ])?;
            ip(&["-n", &pair.names[i], "link", "set", veth, "up"])?;
            ip(&["-n", &pair.names[i], "link", "set", "lo", "up"])?;
        }
        // Measurements may shape the virtual network: e.g. KEEPSIGHT_LINK_NETEM="delay 5ms
        // loss 1%" (tc netem on the camera host's side of the pair).
        if let Ok(netem) = std::env::var("KEEPSIGHT_LINK_NETEM") {
            let mut args = vec![
                "netns",
                "exec",
                &pair.names[0],
                "tc",
                "qdisc",
                "add",
                "dev",
                &veth[0],
                "root",
                "netem",
            ];
            args.extend(netem.split_whitespace());
            let ok = Command::new("ip")
                .args(&args)
                .status()
                .map_err(|e| format!("tc: {e}"))?;
            if !ok.success() {
                return Err(format!("tc netem {netem} failed"));
            }
            eprintln!("network shaped: netem {netem}");
        }
        Ok(pair)
    }
}

impl Drop for NetPair {
    fn drop(&mut self) {
        for n in &self.names {
            let _ = Command::new("ip").args(["netns", "del", n]).status();
        }
    }
}

/// Where the two halves run: in the namespaces of a [`NetPair`], or both on loopback.
struct Hosts {
    net: Option<NetPair>,
    port: u16,
}

impl Hosts {
    fn new() -> Hosts {
        let net = NetPair::new()
            .inspect_err(|why| {
                eprintln!(
                    "two network namespaces not available ({why}); the halves meet on loopback"
                )
            })
            .ok();
        Hosts {
            net,
            port: free_port(),
        }
    }

    /// The camera host's listening endpoint, as the other host reaches it.
    fn endpoint(&self) -> String {
        let host = self
            .net
            .as_ref()
            .map_or("127.0.0.1", |n| n.addrs[0].as_str());
        format!("tcp/{host}:{}", self.port)
    }

    /// `cmd` run inside host `i`'s network namespace (as is on loopback).
    fn on(&self, i: usize, cmd: Command) -> Command {
        match &self.net {
            None => cmd,
            Some(n) => {
                let mut wrapped = Command::new("ip");
                wrapped
                    .args(["netns", "exec", &n.names[i]])
                    .arg(cmd.get_program())
                    .args(cmd.get_args());
                for (k, v) in cmd.get_envs() {
                    match v {
                        Some(v) => wrapped.env(k, v),
                        None => wrapped.env_remove(k),
                    };
                }
                if let Some(d) = cmd.get_current_dir() {
                    wrapped.current_dir(d);
                }
                wrapped
            }
        }
    }
}

/// `keepsight run configs/paper.toml` for one half, started in the background.
fn spawn_half(
    sb: &Sandbox,
    hosts: &Hosts,
    i: usize,
    name: &str,
    token: &Path,
    extra: &[String],
) -> Child {
    let mut cmd = sb.keepsight();
    cmd.args(["run", "configs/paper.toml", "--out"])
        .arg(sb.out.path().join(name))
        .args([
            "--set",
            "scenario.timing=\"realtime\"",
            "--set",
            "supervisor.progress=false",
        ])
        .args(["--set", "link.enabled=true"])
        .arg("--set")
        .arg(format!("link.token_file=\"{}\"", token.display()));
    let endpoint = hosts.endpoint();
    let listen = format!(
        "tcp/{}:{}",
        hosts
            .net
            .as_ref()
            .map_or("127.0.0.1", |n| n.addrs[0].as_str()),
        hosts.port
    );
    match i {
        0 => cmd
            .args([
                "--set",
                "supervisor.services=[\"camera\",\"pose-estimator\"]",
            ])
            .arg("--set")
            .arg(format!("link.listen=[\"{listen}\"]")),
        _ => cmd
            .args(["--set", "supervisor.services=[\"controller\",\"plant\"]"])
            .arg("--set")
            .arg(format!("link.connect=[\"{endpoint}\"]")),
    };
    cmd.args(extra).stdout(Stdio::null()).stderr(Stdio::piped());
    hosts.on(i, cmd).spawn().unwrap()
}

/// Waits for `child` (killed after `timeout`); its output.
fn finish(mut child: Child, timeout: Duration) -> Output {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > timeout {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    child.wait_with_output().unwrap()
}

fn summary(sb: &Sandbox, name: &str, out: &Output) -> Value {
    let text = std::fs::read_to_string(sb.out.path().join(name).join("summary.json"))
        .unwrap_or_else(|e| {
            panic!(
                "{name}: no summary ({e}); exit {:?}; stderr: {}",
                out.status.code(),
                String::from_utf8_lossy(&out.stderr)
            )
        });
    serde_json::from_str(&text).unwrap()
}

fn split_run(extra_control: &[String]) -> (Value, Value, Sandbox, Sandbox, String) {
    let (a, b) = (Sandbox::new(), Sandbox::new());
    let hosts = Hosts::new();
    let token = secret(a.out.path(), "token", "0123456789abcdef0123456789abcdef\n");
    let camera = spawn_half(&a, &hosts, 0, "camera-host", &token, &[]);
    let control = spawn_half(&b, &hosts, 1, "control-host", &token, extra_control);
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
