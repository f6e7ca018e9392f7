//! What keepsight's reports share: latency distributions in HDR histograms and their
//! percentile summary ([`stats`], used by a run's `summary.json` and by the benchmark), and
//! the SVG plotting primitives of the world-plane figures ([`plot`], used by a run's
//! `trajectory.svg` and the sweep's `sweep.svg`).

pub mod plot;
pub mod stats;
