//! Tracking the shortest path with image features (docs/control.md §9): a tracker that
//! replans from the measured (r, theta) every control period and servos the landmark's
//! image bearing onto the bearing the current segment holds. Pure f64 logic: the caller
//! supplies the measurement and applies the (v, omega) command.

mod average;
mod law;
mod params;
mod segment;
mod tracker;
mod words;

pub use params::{
    TrackerCommand, TrackerError, TrackerGoal, TrackerMeasurement, TrackerParams, TrackerPhase,
};
pub use tracker::ShortestPathTracker;
