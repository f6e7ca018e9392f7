//! Which files keepsight writes in a run or sweep directory; how they are written (never
//! half-written, a reused directory cleaned by its manifest) is
//! [`keepsight_report::output`], re-exported here.

pub use keepsight_report::output::*;

/// Files of a run directory, in the order they are written: `summary.json` first (small, and
/// it holds the verdict, so a run that converged still says so when the disk fills up later),
/// then the trajectory, the per-frame latencies, the report and the figures.
pub const RUN_FILES: [&str; 6] = [
    "summary.json",
    "trajectory.csv",
    "latency.csv",
    "report.md",
    "trajectory.svg",
    "errors.svg",
];

/// Files of a sweep directory, in the order they are written (summary first, as for runs).
pub const SWEEP_FILES: [&str; 3] = ["sweep_summary.json", "sweep.csv", "sweep.svg"];

/// The log file of a service in a run directory, relative to it.
pub fn log_file(service: &str) -> String {
    format!("logs/{service}.log")
}

/// Every file keepsight writes in a run directory (outputs and logs).
pub fn run_dir_files() -> Vec<String> {
    RUN_FILES
        .iter()
        .map(|f| f.to_string())
        .chain(
            crate::run::services::ServiceKind::ALL
                .iter()
                .map(|k| log_file(k.name())),
        )
        .collect()
}

/// Every name keepsight may have written in an output directory (a run's or a sweep's): what
/// reusing the directory may remove, when its manifest lists it.
pub fn known_outputs() -> Vec<String> {
    let mut all = run_dir_files();
    all.extend(SWEEP_FILES.iter().map(|f| f.to_string()));
    all
}
