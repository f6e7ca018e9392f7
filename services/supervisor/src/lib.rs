//! keepsight's supervisor library: the run ([`run`]: launch, watch, restart, record, report)
//! and the files it writes ([`output`]). The in-process closed loop, sweeps and their map are
//! the `keepsight-sweep` crate (re-exported here as [`closed_loop`], [`sweep`], [`plot`]);
//! run metrics and trajectories are `keepsight-report`'s. The latency tuning a run may apply
//! is the shared `keepsight-tuning` crate ([`tuning`]); the benchmark is its own crate and
//! binary, `keepsight-bench`. The command line lives in the binary (`main.rs` and `cli/`,
//! one module per subcommand).

pub mod cli_support;
pub mod output;
pub mod run;
pub use keepsight_runtime::service_manager;

pub use keepsight_report::{metrics, trajectory};
pub use keepsight_sweep::map as plot;
pub use keepsight_sweep::{SimRun, closed_loop, evaluate_run, simulate, sweep};
pub use keepsight_tuning as tuning;
pub use metrics::{ConvergenceThresholds, RunMetrics, evaluate};
pub use trajectory::{TrajectoryRow, write_trajectory_csv};
