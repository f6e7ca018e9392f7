//! Helpers for keepsight's end-to-end tests: run the real `keepsight` binary (which starts the
//! real service processes) in an isolated IPC directory and read what it wrote.

use std::path::PathBuf;
use std::process::{Command, Output};

pub mod link_hosts;
pub mod live_clients;

/// The workspace root.
pub fn workspace() -> PathBuf {
    keepsight_test_support::workspace()
}

/// Directory holding the workspace binaries of the profile this test was built with; the
/// first call in a test process builds them (`cargo build --workspace --bins`), so the tests
/// also pass on a fresh clone with nothing built before.
pub fn bin_dir() -> PathBuf {
    keepsight_test_support::bin_dir().to_path_buf()
}

/// An isolated place for one test: its own IPC base directory and output directory.
pub struct Sandbox {
    /// Base directory of the run namespaces (`KEEPSIGHT_IPC_DIR`).
    pub ipc: tempfile::TempDir,
    /// Output directories live here.
    pub out: tempfile::TempDir,
}

impl Default for Sandbox {
    fn default() -> Self {
        Self::new()
    }
}

impl Sandbox {
    /// A fresh sandbox.
    pub fn new() -> Self {
        Sandbox {
            ipc: tempfile::tempdir().unwrap(),
            out: tempfile::tempdir().unwrap(),
        }
    }

    /// A `keepsight` command with the sandbox's IPC directory.
    pub fn keepsight(&self) -> Command {
        let mut cmd = Command::new(bin_dir().join("keepsight"));
        cmd.current_dir(workspace())
            .env("KEEPSIGHT_IPC_DIR", self.ipc.path())
            .env("RUST_LOG", "warn");
        cmd
    }

    /// `keepsight ARGS` in the sandbox, run to its end; its output (stderr captured).
    pub fn ks(&self, args: &[&str]) -> Output {
        self.keepsight()
            .args(args)
            .stderr(std::process::Stdio::piped())
            .output()
            .unwrap()
    }

    /// Runs `keepsight run CONFIG --out <out>/<name> ARGS...`.
    pub fn run(&self, name: &str, config: &str, args: &[&str]) -> RunResult {
        let dir = self.out.path().join(name);
        let output = self
            .keepsight()
            .args(["run", config, "--out"])
            .arg(&dir)
            .args(["--set", "supervisor.progress=false"])
            .args(args)
            .output()
            .unwrap();
        RunResult { dir, output }
    }

    /// Starts a realtime `keepsight run CONFIG --out <out>/<name>` in the background and
    /// waits until all four services of its namespace are ready; returns the supervisor's
    /// process and the run's root directory.
    pub fn spawn_ready_realtime_run(
        &self,
        name: &str,
        config: &str,
        timeout: std::time::Duration,
    ) -> (std::process::Child, PathBuf) {
        self.spawn_ready_realtime_run_with(name, config, &[], timeout)
    }

    /// [`Sandbox::spawn_ready_realtime_run`] with more arguments (`--set KEY=VALUE` ...).
    // The child is returned to the caller, who waits for it; on a timeout it is killed and
    // reaped here. Clippy cannot follow the return.
    #[allow(clippy::zombie_processes)]
    pub fn spawn_ready_realtime_run_with(
        &self,
        name: &str,
        config: &str,
        args: &[&str],
        timeout: std::time::Duration,
    ) -> (std::process::Child, PathBuf) {
        let mut child = self
            .keepsight()
            .args(["run", config, "--out"])
            .arg(self.out.path().join(name))
            .args(["--set", "scenario.timing=\"realtime\""])
            .args(["--set", "supervisor.progress=false"])
            .args(args)
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let ready = std::fs::read_dir(self.ipc.path())
                .unwrap()
                .flatten()
                .map(|e| e.path())
                .find(|p| std::fs::read_dir(p.join("ready")).is_ok_and(|d| d.count() == 4));
            if let Some(dir) = ready {
                return (child, dir);
            }
            if std::time::Instant::now() >= deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!("services did not become ready within {timeout:?}");
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    }

    /// Shared-memory files and namespace directories the sandbox's runs left behind.
    pub fn leftovers(&self) -> Vec<PathBuf> {
        let mut left: Vec<PathBuf> = std::fs::read_dir(self.ipc.path())
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .collect();
        for run in &left.clone() {
            let prefix = format!("ks_{}_", run.file_name().unwrap().to_string_lossy());
            left.extend(
                std::fs::read_dir("/dev/shm")
                    .unwrap()
                    .flatten()
                    .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
                    .map(|e| e.path()),
            );
        }
        left
    }
}

/// The outcome of one `keepsight run`.
pub struct RunResult {
    /// The output directory.
    pub dir: PathBuf,
    /// Exit status and output.
    pub output: Output,
}

impl RunResult {
    /// `summary.json`.
    pub fn summary(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(self.dir.join("summary.json")).unwrap_or_else(|e| {
            panic!(
                "no summary.json ({e}); stderr: {}",
                String::from_utf8_lossy(&self.output.stderr)
            )
        });
        serde_json::from_str(&text).unwrap()
    }

    /// `trajectory.csv` as text.
    pub fn trajectory(&self) -> String {
        std::fs::read_to_string(self.dir.join("trajectory.csv")).unwrap()
    }

    /// A file of the run directory as text, `None` when it was not written.
    pub fn file(&self, name: &str) -> Option<String> {
        std::fs::read_to_string(self.dir.join(name)).ok()
    }

    /// The modes of `trajectory.csv` in order, consecutive repeats collapsed.
    pub fn mode_sequence(&self) -> Vec<String> {
        let mut modes: Vec<String> = Vec::new();
        for line in self.trajectory().lines().skip(1) {
            let mode = line.split(',').nth(7).unwrap().to_owned();
            if modes.last() != Some(&mode) {
                modes.push(mode);
            }
        }
        modes
    }

    /// Panics with the run's stderr unless it exited with `code`.
    pub fn assert_exit(&self, code: i32) {
        assert_eq!(
            self.output.status.code(),
            Some(code),
            "stderr: {}\nstdout: {}",
            String::from_utf8_lossy(&self.output.stderr),
            String::from_utf8_lossy(&self.output.stdout)
        );
    }
}

/// Pids of live processes whose command line mentions `needle`.
pub fn processes_mentioning(needle: &str) -> Vec<i32> {
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        let zombie = stat
            .rsplit(')')
            .next()
            .is_some_and(|rest| rest.trim_start().starts_with('Z'));
        if !zombie && String::from_utf8_lossy(&cmdline).contains(needle) {
            pids.push(pid);
        }
    }
    pids
}

/// A start pose 15 degrees clockwise of the goal's radial line at r = 1.6 m, facing the
/// landmark: converges in about 17 s of scenario time with the paper config.
pub const SHORT_START: &str = "scenario.start={x=-1.5455,y=-0.4141,psi_deg=15.0}";

/// Where two texts first differ: the 0-based line number and that line of each (`None` past
/// the end of one of them); `None` when they are equal.
pub fn first_difference<'a>(
    a: &'a str,
    b: &'a str,
) -> Option<(usize, Option<&'a str>, Option<&'a str>)> {
    if a == b {
        return None;
    }
    let line = a
        .lines()
        .zip(b.lines())
        .position(|(x, y)| x != y)
        .unwrap_or(a.lines().count().min(b.lines().count()));
    Some((line, a.lines().nth(line), b.lines().nth(line)))
}
