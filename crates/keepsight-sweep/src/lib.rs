//! Closed-loop runs in one process, without IPC: [`closed_loop`] turns the engine's run
//! (`keepsight-engine`, the services' own node steps in lockstep order) into trajectory rows
//! and metrics; [`sweep`] runs many start poses on worker threads (`keepsight sweep`);
//! [`map`] draws a sweep's map (`sweep.svg`).

pub mod closed_loop;
pub mod map;
pub mod plan_map;
pub mod planned;
pub mod sweep;

pub use closed_loop::{SimRun, evaluate_run, simulate};
pub use keepsight_report::{metrics, output, trajectory};
