//! The `30fps-loaded` case of the pipeline part: the closed loop at 30 fps while two CPU hogs
//! (busy threads of the bench, default scheduler) compete for the cores, once on the default
//! scheduler and once tuned (SCHED_FIFO, services pinned to cores, memory locked). The
//! capture-to-command p99 of both and their ratio (default / tuned) come from one bench run.

use crate::model::{Measurement, Params, Part};
use crate::pipeline::{RT_PRIORITY, Variant};
use std::sync::atomic::{AtomicBool, Ordering};

/// CPU hogs of the loaded case.
pub const HOGS: u32 = 2;

/// The two variants of the case: default scheduling, and SCHED_FIFO + affinity + locked
/// memory.
pub fn variants() -> [Variant; 2] {
    let loaded = Variant {
        cpu_hogs: HOGS,
        ..Variant::stock(30.0)
    };
    [
        loaded,
        Variant {
            rt_priority: Some(RT_PRIORITY),
            pin_and_lock: true,
            ..loaded
        },
    ]
}

/// `supervisor.cpu_affinity` of the tuned variant on a machine with `cpus` logical CPUs:
/// the pose estimator (the heaviest service) alone on the last core, the others on core 0.
pub fn affinity_override(cpus: usize) -> String {
    let last = cpus.saturating_sub(1);
    format!(
        "supervisor.cpu_affinity={{camera=[0],pose-estimator=[{last}],controller=[0],plant=[0]}}"
    )
}

/// Busy threads that spin until dropped.
pub struct Hogs {
    stop: std::sync::Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Hogs {
    /// Starts `n` busy threads.
    pub fn start(n: u32) -> Self {
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let threads = (0..n)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(Ordering::Relaxed) {
                        x = std::hint::black_box(
                            x.wrapping_mul(6364136223846793005).wrapping_add(1),
                        );
                    }
                })
            })
            .collect();
        Hogs { stop, threads }
    }
}

impl Drop for Hogs {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// The p99 of `capture_to_command` of the variant labelled `label`, ns.
fn p99_of(measurements: &[Measurement], label: &str) -> Option<f64> {
    let id = crate::ids::pipeline_hop(label, "capture_to_command");
    measurements
        .iter()
        .find(|m| m.id == id)
        .and_then(|m| m.stats.as_ref())
        .map(|s| s.p99)
}

/// A capture-to-command p99 ratio `numerator / denominator` of two variants run in one
/// bench, as the scalar `id`, when both ran.
pub fn p99_ratio(
    measurements: &[Measurement],
    [numerator, denominator]: [&Variant; 2],
    id: String,
    description: &'static str,
) -> Option<Measurement> {
    let (n_label, d_label) = (numerator.label(), denominator.label());
    let (n, d) = (
        p99_of(measurements, &n_label)?,
        p99_of(measurements, &d_label)?,
    );
    Some(Measurement::scalar(
        id,
        Part::Pipeline,
        "ratio",
        description,
        Params {
            fps: Some(numerator.fps),
            scheduling: Some(format!(
                "{n_label} p99 {:.3} ms / {d_label} p99 {:.3} ms",
                n * 1e-6,
                d * 1e-6
            )),
            ..Params::default()
        },
        n / d,
    ))
}

/// The ratio measurement `pipeline/30fps-loaded/capture_to_command_p99_ratio` (default p99 /
/// tuned p99) from the measurements of both variants, when both ran.
pub fn ratio(measurements: &[Measurement]) -> Option<Measurement> {
    let [default, tuned] = variants();
    p99_ratio(
        measurements,
        [&default, &tuned],
        ratio_id(),
        "capture-to-command p99 under two CPU hogs, default scheduling divided by SCHED_FIFO + cpu_affinity + lock_memory (above 1: the tuning helps)",
    )
}

/// Id of the ratio measurement.
pub fn ratio_id() -> String {
    crate::ids::pipeline_scalar(&variants()[0].label(), "capture_to_command_p99_ratio")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_overrides_and_hogs() {
        let [d, t] = variants();
        assert_eq!(
            (d.label(), t.label()),
            ("30fps-loaded".into(), "30fps-loaded-rt".into())
        );
        assert!(
            t.scheduling().contains("cores pinned"),
            "{}",
            t.scheduling()
        );
        assert_eq!(
            affinity_override(2),
            "supervisor.cpu_affinity={camera=[0],pose-estimator=[1],controller=[0],plant=[0]}"
        );
        let cpu = || {
            let stat = std::fs::read_to_string("/proc/self/stat").unwrap();
            crate::sysload::parse_process_stat(&stat).unwrap().1
        };
        let before = cpu();
        {
            let _h = Hogs::start(1);
            std::thread::sleep(std::time::Duration::from_millis(300));
        }
        assert!(cpu() > before, "a hog burns CPU");
    }
}
