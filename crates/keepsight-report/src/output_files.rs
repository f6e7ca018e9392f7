//! Which files keepsight writes in a run or sweep directory (how they are written is
//! [`crate::output`]).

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

/// Every file keepsight writes in a run directory of `services` (outputs and logs).
pub fn run_dir_files(services: &[&str]) -> Vec<String> {
    RUN_FILES
        .iter()
        .map(|f| f.to_string())
        .chain(services.iter().map(|s| log_file(s)))
        .collect()
}

/// Every name keepsight may have written in an output directory (a run's or a sweep's): what
/// reusing the directory may remove, when its manifest lists it.
pub fn known_outputs(services: &[&str]) -> Vec<String> {
    let mut all = run_dir_files(services);
    all.extend(SWEEP_FILES.iter().map(|f| f.to_string()));
    all
}

#[cfg(test)]
mod tests {
    #[test]
    fn run_files_list_outputs_then_logs_and_known_outputs_add_the_sweep() {
        let run = super::run_dir_files(&["camera"]);
        assert_eq!(run.first().map(String::as_str), Some("summary.json"));
        assert_eq!(run.last().map(String::as_str), Some("logs/camera.log"));
        assert!(super::known_outputs(&["camera"]).contains(&"sweep.csv".to_string()));
    }
}
