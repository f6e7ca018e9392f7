//! `keepsight top` in a real terminal: a tmux session runs it against a live realtime run;
//! the screen is read with `capture-pane`, a mode change is seen, `q` quits, and the
//! terminal is back in its normal mode (canonical input, echo, the main screen). SIGTERM
//! restores it too.

use keepsight_e2e::{Sandbox, bin_dir};
use std::process::Command;
use std::time::{Duration, Instant};

struct Tmux {
    session: String,
}

impl Tmux {
    fn start(name: &str, ipc: &std::path::Path) -> Option<Tmux> {
        let ok = Command::new("tmux")
            .arg("-V")
            .output()
            .is_ok_and(|o| o.status.success());
        if !ok {
            eprintln!("skipped: tmux is not installed (scripts/setup installs it)");
            return None;
        }
        let session = format!("ks-top-{name}-{}", std::process::id());
        let status = Command::new("tmux")
            .args(["new-session", "-d", "-s", &session, "-x", "120", "-y", "45"])
            .args([
                "env",
                &format!("KEEPSIGHT_IPC_DIR={}", ipc.display()),
                "PS1=$ ",
                "bash",
                "--norc",
                "--noprofile",
            ])
            .status()
            .unwrap();
        assert!(status.success());
        Some(Tmux { session })
    }

    fn send(&self, keys: &[&str]) {
        let status = Command::new("tmux")
            .args(["send-keys", "-t", &self.session])
            .args(keys)
            .status()
            .unwrap();
        assert!(status.success());
    }

    fn screen(&self) -> String {
        let out = Command::new("tmux")
            .args(["capture-pane", "-p", "-t", &self.session])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    fn wait_for(&self, what: &str, timeout: Duration, found: impl Fn(&str) -> bool) -> String {
        let start = Instant::now();
        loop {
            let screen = self.screen();
            if found(&screen) {
                return screen;
            }
            assert!(
                start.elapsed() < timeout,
                "no {what} within {timeout:?}; screen:\n{screen}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// The pid of the process the pane's shell runs in the foreground.
    fn foreground_child(&self) -> i32 {
        let out = Command::new("tmux")
            .args(["list-panes", "-t", &self.session, "-F", "#{pane_pid}"])
            .output()
            .unwrap();
        let shell = String::from_utf8_lossy(&out.stdout).trim().to_owned();
        let children =
            std::fs::read_to_string(format!("/proc/{shell}/task/{shell}/children")).unwrap();
        children
            .split_whitespace()
            .next()
            .expect("a foreground process")
            .parse()
            .unwrap()
    }

    /// Whether the pane's terminal is in canonical mode with echo (as a shell leaves it).
    fn assert_terminal_restored(&self, tag: &str) {
        self.send(&["clear; stty -a | tr ' ' '\\n' | grep -E '^-?(icanon|echo)$' | tr '\\n' ' '; echo STTY-DONE-", tag, "Enter"]);
        let screen = self.wait_for("stty output", Duration::from_secs(10), |s| {
            s.contains(&format!("STTY-DONE-{tag}")) && s.lines().any(|l| l.starts_with("icanon"))
        });
        let line = screen.lines().find(|l| l.starts_with("icanon")).unwrap();
        assert!(line.contains("icanon echo"), "raw mode left on: {line}");
        assert!(
            !screen.contains("keepsight top  run"),
            "still on top's screen:\n{screen}"
        );
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = Command::new("tmux")
            .args(["kill-session", "-t", &self.session])
            .status();
    }
}

#[test]
fn top_shows_the_run_sees_a_mode_change_quits_with_q_and_restores_the_terminal() {
    let sb = Sandbox::new();
    let Some(tmux) = Tmux::start("q", sb.ipc.path()) else {
        return;
    };
    let (mut run, root) =
        sb.spawn_ready_realtime_run("top", "configs/paper.toml", Duration::from_secs(60));
    let run_id = root.file_name().unwrap().to_string_lossy().into_owned();
    let top = bin_dir().join("keepsight");
    tmux.send(&[&format!("{} top; echo TOP-EXIT=$?", top.display()), "Enter"]);
    let screen = tmux.wait_for("top's screen", Duration::from_secs(20), |s| {
        s.contains(&run_id) && s.contains("plant/state") && s.contains("modes: ")
    });
    assert!(
        screen.contains("controller") && screen.contains("pose-estimator"),
        "{screen}"
    );
    // The paper scenario starts driving out and switches mode within a few seconds.
    let screen = tmux.wait_for("a mode change", Duration::from_secs(90), |s| {
        s.lines()
            .any(|l| l.contains("modes: ") && l.contains(" -> "))
    });
    assert!(
        screen.contains("RATE Hz") && screen.contains("CPU %"),
        "{screen}"
    );
    tmux.send(&["q"]);
    tmux.wait_for("top's exit", Duration::from_secs(10), |s| {
        s.contains("TOP-EXIT=0")
    });
    tmux.assert_terminal_restored("q");

    // SIGTERM: restored as well, exit 143.
    tmux.send(&["clear", "Enter"]);
    tmux.send(&[&format!("{} top; echo TOP-EXIT=$?", top.display()), "Enter"]);
    tmux.wait_for("top's screen", Duration::from_secs(20), |s| {
        s.contains(&run_id) && s.contains("modes: ")
    });
    let top_pid = tmux.foreground_child();
    // SAFETY: kill with a pid read from the pane's shell's children.
    assert_eq!(unsafe { libc::kill(top_pid, libc::SIGTERM) }, 0);
    tmux.wait_for("top's exit on SIGTERM", Duration::from_secs(20), |s| {
        s.contains("TOP-EXIT=143")
    });
    tmux.assert_terminal_restored("term");

    // SAFETY: kill of the run this test started.
    let _ = unsafe { libc::kill(run.id() as i32, libc::SIGINT) };
    let _ = run.wait();
}
