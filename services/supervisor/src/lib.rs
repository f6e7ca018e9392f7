//! keepsight's supervisor library: the in-process closed loop seen as trajectory rows
//! ([`closed_loop`], on `keepsight-engine`), run metrics ([`metrics`]), trajectories
//! ([`trajectory`]), sweeps ([`sweep`]) and their plots ([`plot`]), the latency tuning a run
//! or the bench may apply ([`tuning`]). The command line lives
//! in the binary (`main.rs` and `cli/`, one module per subcommand).

pub mod bench;
pub mod closed_loop;
pub mod metrics;
pub mod plot;
pub mod run;
pub mod sweep;
pub mod trajectory;
pub mod tuning;

pub use closed_loop::{SimRun, simulate};
pub use metrics::{ConvergenceThresholds, RunMetrics, evaluate, evaluate_run};
pub use trajectory::{TrajectoryRow, write_trajectory_csv};
