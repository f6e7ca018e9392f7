//! Two hosts on one machine for the link tests (tests/link.rs, tests/link_hostile.rs): as
//! root two network namespaces joined by a veth pair, else both on loopback; the two halves
//! of a split pipeline and the files they share.

use crate::Sandbox;
use serde_json::Value;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A free TCP port on this machine (bound and released).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A private file with `text`.
pub fn secret(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
    path
}

/// Two network namespaces joined by a veth pair (`10.77.N.1` and `10.77.N.2`); removed on
/// drop.
pub struct NetPair {
    /// The namespaces' names.
    pub names: [String; 2],
    /// Each namespace's address on the pair.
    pub addrs: [String; 2],
}

impl NetPair {
    /// The pair, or why it cannot be made here.
    pub fn new() -> Result<NetPair, String> {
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
pub struct Hosts {
    /// The namespaces, when this machine gives them.
    pub net: Option<NetPair>,
    /// The camera host's listening port.
    pub port: u16,
}

impl Hosts {
    /// The namespaces when they can be made here (said on stderr when not), and a free port.
    pub fn new() -> Hosts {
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
    pub fn endpoint(&self) -> String {
        let host = self
            .net
            .as_ref()
            .map_or("127.0.0.1", |n| n.addrs[0].as_str());
        format!("tcp/{host}:{}", self.port)
    }

    /// `cmd` run inside host `i`'s network namespace (as is on loopback).
    pub fn on(&self, i: usize, cmd: Command) -> Command {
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

impl Default for Hosts {
    fn default() -> Self {
        Hosts::new()
    }
}

/// The files both halves of a split pipeline share: the run token and the pipeline
/// credential (a split pipeline imports only over an authenticated link).
pub struct Shared {
    /// The run token file.
    pub token: PathBuf,
    /// The pipeline credential file.
    pub credential: PathBuf,
}

impl Shared {
    /// Both files, private, in `dir`.
    pub fn new(dir: &Path) -> Shared {
        Shared {
            token: secret(dir, "token", "0123456789abcdef0123456789abcdef\n"),
            credential: secret(dir, "pipeline", "pipeline:split-secret\n"),
        }
    }
}

/// `keepsight run configs/paper.toml` for one half, started in the background.
pub fn spawn_half(
    sb: &Sandbox,
    hosts: &Hosts,
    i: usize,
    name: &str,
    shared: &Shared,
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
        .arg(format!("link.token_file=\"{}\"", shared.token.display()))
        .arg("--set")
        .arg(format!(
            "link.credential_file=\"{}\"",
            shared.credential.display()
        ));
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
pub fn finish(mut child: Child, timeout: Duration) -> Output {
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

/// The summary.json of run `name` (panics with its stderr when there is none).
pub fn summary(sb: &Sandbox, name: &str, out: &Output) -> Value {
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

/// The hostile Zenoh peer of tests/python/zenoh_intruder.py (Zenoh's own Python API, none of
/// keepsight's code) on `endpoint`, putting frames under sender `id` (32 hex digits), with
/// `credential` (user, password) if given; 3 s of listening, then 15 s of forging at
/// 200 Hz unless `extra` says otherwise. Its stdout is its JSON report ([`report`]).
pub fn intruder(
    endpoint: &str,
    id: &str,
    credential: Option<(&str, &str)>,
    extra: &[&str],
) -> Command {
    let mut cmd = Command::new(keepsight_test_support::python());
    cmd.arg(keepsight_test_support::workspace().join("tests/python/zenoh_intruder.py"))
        .args(["--connect", endpoint, "--id", id])
        .args(["--listen-s", "3", "--attack-s", "15", "--rate-hz", "200"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if let Some((user, password)) = credential {
        cmd.args(["--user", user, "--password", password]);
    }
    cmd
}

/// The intruder's JSON report (panics when it failed).
pub fn report(out: Output) -> Value {
    assert!(
        out.status.success(),
        "the intruder failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "intruder report: {e}: {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// The intruder's forged commands: v = 0.3 m/s, omega = 1.5 rad/s.
pub const FORGED: (f64, f64) = (0.3, 1.5);

/// Rows of trajectory.csv whose velocities are the forged command's.
pub fn forged_rows(trajectory: &str) -> usize {
    let mut lines = trajectory.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (Some(v), Some(omega)) = (col("v"), col("omega")) else {
        return 0;
    };
    lines
        .filter(|l| {
            let f: Vec<f64> = l
                .split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect();
            let near = |i: usize, x: f64| f.get(i).is_some_and(|y| (y - x).abs() < 1e-9);
            near(v, FORGED.0) && near(omega, FORGED.1)
        })
        .count()
}
