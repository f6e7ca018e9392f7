//! keepsight's supervisor library: the in-process closed loop seen as trajectory rows
//! ([`closed_loop`], on `keepsight-engine`), run metrics ([`metrics`]), trajectories
//! ([`trajectory`]), sweeps ([`sweep`]) and their map ([`plot`]), the run ([`run`]). The
//! latency tuning a run may apply is the shared `keepsight-tuning` crate ([`tuning`]); the
//! benchmark is its own crate and binary, `keepsight-bench`. The command line lives in the
//! binary (`main.rs` and `cli/`, one module per subcommand).

pub mod closed_loop;
pub mod output;
pub mod plot;
pub mod run;
pub mod sweep;

pub use closed_loop::evaluate_run;
pub use closed_loop::{SimRun, simulate};
pub use keepsight_report::{metrics, trajectory};
pub use keepsight_tuning as tuning;
pub use metrics::{ConvergenceThresholds, RunMetrics, evaluate};
pub use trajectory::{TrajectoryRow, write_trajectory_csv};
