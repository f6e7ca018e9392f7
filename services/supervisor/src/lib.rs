//! keepsight's supervisor library: the in-process closed loop ([`sim`]) with pluggable
//! measurement sources ([`sensor`]), run metrics ([`metrics`]), trajectories
//! ([`trajectory`]), sweeps ([`sweep`]) and their plots ([`plot`]), the latency tuning a run
//! or the bench may apply ([`tuning`]). The command line lives
//! in the binary (`main.rs` and `cli/`, one module per subcommand).

pub mod bench;
pub mod metrics;
pub mod output;
pub mod plot;
pub mod run;
pub mod sensor;
pub mod sim;
pub mod sweep;
pub mod trajectory;
pub mod tuning;

pub use metrics::{ConvergenceThresholds, RunMetrics, evaluate, evaluate_run};
pub use sensor::{GroundTruthSensor, Sensor, SensorUnavailable, sensor_for};
pub use sim::{SimRun, simulate};
pub use trajectory::{TrajectoryRow, write_trajectory_csv};
