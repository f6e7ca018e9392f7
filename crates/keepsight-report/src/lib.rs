//! What keepsight's reports share: one row per frame and `trajectory.csv` ([`trajectory`]),
//! the run metrics of `summary.json` and `sweep.csv` ([`metrics`]), frames due but not
//! captured ([`frames`]), the robot side of a run with a motor driver ([`drive`]: link outages,
//! odometry drift against the emulator's truth), latency distributions in HDR histograms and their percentile
//! summary ([`stats`], used by a run's `summary.json` and by the benchmark), a run's per-hop
//! latencies and `latency.csv` ([`latency`]), the SVG plotting
//! primitives of the world-plane figures ([`plot`], used by a run's `trajectory.svg` and the
//! sweep's `sweep.svg`), and output files that are never seen half-written ([`output`]).

pub mod drive;
pub mod frames;
pub mod latency;
pub mod metrics;
pub mod output;
pub mod output_files;
pub mod plot;
pub mod stats;
pub mod trajectory;
