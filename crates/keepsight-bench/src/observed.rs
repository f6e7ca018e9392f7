//! The `30fps-observed` case of the pipeline part: the closed loop at 30 fps with
//! `keepsight top` (in a pseudo-terminal, redrawing) and two `keepsight echo` (`vision/pose`
//! and `control/command`, JSON to /dev/null) attached, against the same run unobserved. The
//! capture-to-command p99 of both and their ratio (observed / unobserved) come from one
//! bench run.

use crate::loaded::p99_ratio;
use crate::model::Measurement;
use crate::pipeline::Variant;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The unobserved and the observed variant.
pub fn variants() -> [Variant; 2] {
    let stock = Variant::stock(30.0);
    [
        stock,
        Variant {
            observers: true,
            ..stock
        },
    ]
}

/// The observers of one run; dropping them ends them (SIGTERM, then they are reaped).
pub struct Observers(Vec<Child>);

impl Observers {
    /// Waits (until `stop`) for a live run under `ipc_base`, then attaches `top` and the two
    /// `echo`s of `exe` to it.
    pub fn attach(exe: &Path, ipc_base: &Path, stop: &AtomicBool) -> Observers {
        while !stop.load(Ordering::Relaxed) {
            let live = keepsight_live::discover::list_runs(ipc_base)
                .is_ok_and(|runs| runs.iter().any(|r| r.live));
            if live {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        if stop.load(Ordering::Relaxed) {
            return Observers(Vec::new());
        }
        let spawn = |cmd: &mut Command| {
            cmd.env(keepsight_ipc::IPC_BASE_ENV, ipc_base)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
        };
        let top = format!("stty cols 120 rows 40; exec '{}' top", exe.display());
        let children = [
            spawn(Command::new("script").args(["-qfec", &top, "/dev/null"])),
            spawn(Command::new(exe).args(["echo", "vision/pose", "--json"])),
            spawn(Command::new(exe).args(["echo", "control/command", "--json"])),
        ];
        Observers(children.into_iter().filter_map(Result::ok).collect())
    }
}

impl Drop for Observers {
    fn drop(&mut self) {
        for c in &mut self.0 {
            // SAFETY: kill of a child this value spawned and has not reaped.
            unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGTERM) };
            let _ = c.wait();
        }
    }
}

/// `pipeline/30fps-observed/capture_to_command_p99_ratio`: observed p99 / unobserved p99
/// (1.0: the observers cost nothing).
pub fn ratio(measurements: &[Measurement]) -> Option<Measurement> {
    let [plain, observed] = variants();
    p99_ratio(
        measurements,
        [&observed, &plain],
        ratio_id(),
        "capture-to-command p99 with keepsight top and two keepsight echo attached, divided by the same run unobserved (1.0: observers cost nothing; target at most 1.1)",
    )
}

/// Id of the ratio measurement.
pub fn ratio_id() -> String {
    crate::ids::pipeline_scalar(&variants()[1].label(), "capture_to_command_p99_ratio")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_observed_variant_is_labelled_and_its_ratio_named() {
        assert_eq!(variants()[1].label(), "30fps-observed");
        assert_eq!(
            ratio_id(),
            "pipeline/30fps-observed/capture_to_command_p99_ratio"
        );
        assert!(variants()[1].scheduling().contains("keepsight top"));
    }
}
