//! A driver and an emulator as real processes on a real pseudo-terminal, in a fresh run
//! namespace; the test process plays the controller (publishes `control/command`) and reads
//! `plant/state` (odometry) and `sim/truth` (the emulated robot).

use keepsight_ipc::{IPC_BASE_ENV, Participant, Publisher, RunNamespace, Subscriber};
use keepsight_msgs::{MotorFault, PlantState, VelocityCommand, topics};
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// One driver + emulator pair.
pub struct Rig {
    pub dir: tempfile::TempDir,
    base: PathBuf,
    pub ns: RunNamespace,
    pub port: PathBuf,
    pub config: PathBuf,
    overrides: Vec<String>,
    pub emulator: Option<Child>,
    pub driver: Option<Child>,
    io: Option<Io>,
    seq: u64,
    pub state: Option<PlantState>,
    pub truth_state: Option<PlantState>,
}

/// The test's own ports (the node last: it outlives them).
struct Io {
    commands: Publisher<VelocityCommand>,
    faults: Publisher<MotorFault>,
    states: Subscriber<PlantState>,
    truth: Subscriber<PlantState>,
    _participant: Participant,
}

/// `text` without terminal colour sequences (ESC [ ... m).
fn strip_ansi(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            for d in chars.by_ref() {
                if d.is_ascii_alphabetic() {
                    break;
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}

fn bin(name: &str) -> PathBuf {
    keepsight_test_support::binary(name)
}

impl Rig {
    /// A config for `protocol` with `overrides` (`--set KEY=VALUE`); nothing started yet.
    pub fn new(protocol: &str, overrides: &[&str]) -> Rig {
        Rig::new_at(protocol, overrides, None)
    }

    /// As [`Rig::new`], the port linked at `port` (default: in the rig's directory).
    pub fn new_at(protocol: &str, overrides: &[&str], port: Option<PathBuf>) -> Rig {
        static N: AtomicU32 = AtomicU32::new(0);
        let dir = tempfile::tempdir().unwrap();
        let id = format!(
            "m{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        );
        let base = dir.path().join("ipc");
        let ns = RunNamespace::with_base(&id, &base).unwrap();
        ns.create().unwrap();
        let port = port.unwrap_or_else(|| dir.path().join("ttyMOTOR"));
        let baud = if protocol == "roboclaw" {
            115_200
        } else {
            57_600
        };
        let text = format!(
            "[scenario]\ntiming = \"realtime\"\nstart = {{ x = -2.0, y = -0.8, psi_deg = 0.0 }}\n\n\
             [camera]\nbackend = \"device\"\n\n[plant]\nkind = \"motor-driver\"\n\n\
             [motor]\nprotocol = \"{protocol}\"\nport = \"{}\"\nbaud = {baud}\n\n\
             [motor.emulator]\nenabled = true\n",
            port.display()
        );
        let config = dir.path().join("motor.toml");
        std::fs::write(&config, text).unwrap();
        let participant = Participant::join(&ns, "test").unwrap();
        let io = Io {
            commands: participant.publisher(topics::CONTROL_COMMAND).unwrap(),
            faults: participant.publisher(topics::MOTOR_FAULT).unwrap(),
            states: participant.subscriber(topics::PLANT_STATE).unwrap(),
            truth: participant.subscriber(topics::SIM_TRUTH).unwrap(),
            _participant: participant,
        };
        Rig {
            io: Some(io),
            dir,
            base,
            ns,
            port,
            config,
            overrides: overrides.iter().map(|s| s.to_string()).collect(),
            emulator: None,
            driver: None,
            seq: 0,
            state: None,
            truth_state: None,
        }
    }

    /// The command line of service binary `name` in this rig's run.
    pub fn command(&self, name: &str) -> Command {
        let mut c = Command::new(bin(name));
        c.env(IPC_BASE_ENV, &self.base)
            .arg(&self.config)
            .args(["--run-id", self.ns.run_id()]);
        for o in &self.overrides {
            c.args(["--set", o]);
        }
        c.env("RUST_LOG", "info");
        c
    }

    fn log(&self, name: &str) -> PathBuf {
        self.dir.path().join(format!("{name}.log"))
    }

    /// The log (stderr) of service `name` so far.
    pub fn log_text(&self, name: &str) -> String {
        strip_ansi(&std::fs::read_to_string(self.log(name)).unwrap_or_default())
    }

    fn spawn(&self, name: &str) -> Child {
        let log = std::fs::File::create(self.log(name)).unwrap();
        self.command(name)
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .unwrap()
    }

    fn wait_ready(&self, node: &str, child: &mut Child, name: &str) {
        let ready = keepsight_runtime::ready_file(&self.ns, node);
        let t0 = Instant::now();
        while !ready.exists() {
            if let Some(status) = child.try_wait().unwrap() {
                panic!("{name} exited with {status}: {}", self.log_text(name));
            }
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "{name} not ready: {}",
                self.log_text(name)
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Runs the emulator to its end (it is expected to fail).
    pub fn run_emulator(&self) -> Output {
        self.command("keepsight-motor-emulator").output().unwrap()
    }

    /// Stops the emulator with SIGTERM and waits for it; its log is then complete.
    pub fn stop_emulator(&mut self) {
        if let Some(mut c) = self.emulator.take() {
            Rig::signal(&c, libc::SIGTERM);
            c.wait().unwrap();
        }
    }

    /// Starts the emulator and waits until its port is linked.
    pub fn start_emulator(&mut self) {
        let mut child = self.spawn("keepsight-motor-emulator");
        self.wait_ready("motor-emulator", &mut child, "keepsight-motor-emulator");
        assert!(
            self.port.exists(),
            "port link {} missing",
            self.port.display()
        );
        self.emulator = Some(child);
    }

    /// Starts the driver and waits until it is ready.
    pub fn start_driver(&mut self) {
        let mut child = self.spawn("keepsight-motor-driver");
        self.wait_ready("plant", &mut child, "keepsight-motor-driver");
        self.driver = Some(child);
    }

    /// Runs the driver to its end (it is expected to fail).
    pub fn run_driver(&self) -> Output {
        self.command("keepsight-motor-driver").output().unwrap()
    }

    /// Reads every pending sample.
    pub fn poll(&mut self) {
        let io = self.io.as_ref().unwrap();
        let (mut state, mut truth) = (None, None);
        io.states.drain(|s| state = Some(*s)).unwrap();
        io.truth.drain(|s| truth = Some(*s)).unwrap();
        self.state = state.or(self.state);
        self.truth_state = truth.or(self.truth_state);
    }

    /// Publishes (v, omega) at 30 Hz for `duration`, calling `each` after every command.
    pub fn drive(
        &mut self,
        v_mps: f64,
        omega_radps: f64,
        duration: Duration,
        mut each: impl FnMut(&mut Rig),
    ) {
        let t0 = Instant::now();
        while t0.elapsed() < duration {
            self.send(v_mps, omega_radps);
            std::thread::sleep(Duration::from_millis(33));
            self.poll();
            each(self);
        }
    }

    /// Publishes one command.
    pub fn send(&mut self, v_mps: f64, omega_radps: f64) {
        self.io
            .as_ref()
            .unwrap()
            .commands
            .send(VelocityCommand {
                seq: self.seq,
                source_frame_seq: self.seq,
                publish_time_ns: keepsight_ipc::monotonic_ns(),
                v_mps,
                omega_radps,
                ..Default::default()
            })
            .unwrap();
        self.seq += 1;
    }

    /// Waits `duration` without commanding, reading samples.
    pub fn idle(&mut self, duration: Duration, mut each: impl FnMut(&mut Rig)) {
        let t0 = Instant::now();
        while t0.elapsed() < duration {
            std::thread::sleep(Duration::from_millis(10));
            self.poll();
            each(self);
        }
    }

    /// Asks the emulator to drop the link for `outage`.
    pub fn unplug(&mut self, outage: Duration, seq: u64) {
        self.io
            .as_ref()
            .unwrap()
            .faults
            .send(MotorFault {
                seq,
                link_outage_ns: outage.as_nanos() as u64,
            })
            .unwrap();
    }

    /// Kills `child` with `signal`.
    pub fn signal(child: &Child, signal: i32) {
        // SAFETY: plain kill(2) of a child this rig started.
        unsafe { libc::kill(child.id() as i32, signal) };
    }

    /// The times (CLOCK_MONOTONIC ns) and causes of the emulator's "set-points zero" lines.
    pub fn stop_events(&self) -> Vec<(u64, String)> {
        self.log_text("keepsight-motor-emulator")
            .lines()
            .filter(|l| l.contains("wheel set-points zero"))
            .filter_map(|l| {
                let t = l
                    .split("t_ns=")
                    .nth(1)?
                    .split_whitespace()
                    .next()?
                    .parse()
                    .ok()?;
                let cause = l
                    .split("cause=")
                    .nth(1)?
                    .split_whitespace()
                    .next()?
                    .to_owned();
                Some((t, cause))
            })
            .collect()
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        for c in [self.driver.take(), self.emulator.take()]
            .into_iter()
            .flatten()
        {
            let mut c = c;
            Rig::signal(&c, libc::SIGTERM);
            let t0 = Instant::now();
            while c.try_wait().ok().flatten().is_none() && t0.elapsed() < Duration::from_secs(5) {
                std::thread::sleep(Duration::from_millis(10));
            }
            if c.try_wait().ok().flatten().is_none() {
                c.kill().ok();
                c.wait().ok();
            }
        }
        self.io = None;
        if let Err(e) = self.ns.remove_all() {
            eprintln!("cannot remove the test namespace: {e}");
        }
    }
}
