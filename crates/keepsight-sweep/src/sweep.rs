//! `keepsight sweep`: many start poses through the in-process loop (`keepsight-engine`, no
//! IPC), one row each.

use crate::closed_loop::evaluate_run;
use crate::closed_loop::simulate;
use crate::metrics::RunMetrics;
use crate::planned::{PlannedPath, path_over_planned, planned_path};
use keepsight_config::{Config, ConfigError, PoseConfig};
use keepsight_engine::{Engine, EngineError};
use keepsight_geometry::Polar;
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// `sweep.csv`'s header (docs/design.md §6.2).
pub const SWEEP_HEADER: [&str; 14] = [
    "x",
    "y",
    "psi_deg",
    "converged",
    "verdict",
    "final_position_error_m",
    "final_heading_error_deg",
    "max_abs_phi_deg",
    "fov_violation_frames",
    "path_length_m",
    "sim_time_s",
    "planned_length_m",
    "path_over_planned",
    "planner_word",
];

/// One start pose (world metres, heading in degrees), as in a `--starts` CSV row.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
pub struct Start {
    /// World x, metres.
    pub x: f64,
    /// World y, metres.
    pub y: f64,
    /// Heading, degrees counter-clockwise from world x.
    pub psi_deg: f64,
}

/// One sweep result.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// Where the run started.
    pub start: Start,
    /// Its metrics.
    pub metrics: RunMetrics,
    /// Plant steps with an LED outside the image (after first acquisition).
    pub fov_violation_steps: u64,
    /// The shortest path from this start (`None` where the planner has none).
    pub planned: Option<PlannedPath>,
}

impl SweepRow {
    /// path_length_m / L*, `None` without a plan.
    pub fn path_over_planned(&self) -> Option<f64> {
        path_over_planned(self.metrics.path_length_m, self.planned.as_ref())
    }
}

/// Why a sweep could not run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A start pose is not acceptable to the config's rules.
    #[error(transparent)]
    BadStart(#[from] ConfigError),
    /// The configured loop cannot run in process.
    #[error("controller.estimator: {0}")]
    Engine(#[from] EngineError),
}

/// `--grid N`: N radii from 0.75 r_min to 1.25 r_max (so starts inside r_min and outside
/// r_max are included) times N polar angles across the side of the landmark its LEDs are
/// seen from (theta* +- (LED cone half angle - 5 deg), at most +-85 deg), each heading at the
/// landmark (phi = 0).
pub fn grid_starts(config: &Config, n: usize) -> Vec<Start> {
    let n = n.max(1);
    let lerp = |lo: f64, hi: f64, i: usize| {
        if n == 1 {
            0.5 * (lo + hi)
        } else {
            lo + (hi - lo) * i as f64 / (n - 1) as f64
        }
    };
    let theta_star = Polar::of(&config.scenario.goal.to_pose()).theta_rad;
    let half_span = (config.landmark.led_cone_half_angle_deg - 5.0)
        .clamp(1.0, 85.0)
        .to_radians();
    let (r_lo, r_hi) = (0.75 * config.r_star_m(), 1.25 * config.r_max_m());
    let mut starts = Vec::with_capacity(n * n);
    for i in 0..n {
        let r = lerp(r_lo, r_hi, i);
        for j in 0..n {
            let theta = theta_star + lerp(-half_span, half_span, j);
            starts.push(Start {
                x: r * theta.cos(),
                y: r * theta.sin(),
                psi_deg: keepsight_geometry::wrap_angle(theta + std::f64::consts::PI).to_degrees(),
            });
        }
    }
    starts
}

/// Reads a `--starts` CSV with header `x,y,psi_deg`; errors name the file and row.
pub fn read_starts_csv(path: &Path) -> Result<Vec<Start>, ConfigError> {
    let file = path.display().to_string();
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| ConfigError::new(&file, "(file)", format!("cannot read: {e}")))?;
    let header = reader
        .headers()
        .map_err(|e| ConfigError::new(&file, "(header)", e.to_string()))?
        .clone();
    if header.iter().collect::<Vec<_>>() != ["x", "y", "psi_deg"] {
        return Err(ConfigError::new(
            &file,
            "(header)",
            format!(
                "expected `x,y,psi_deg`, got `{}`",
                header.iter().collect::<Vec<_>>().join(",")
            ),
        ));
    }
    let mut starts = Vec::new();
    for (i, rec) in reader.deserialize::<Start>().enumerate() {
        let start =
            rec.map_err(|e| ConfigError::new(&file, format!("row {}", i + 2), e.to_string()))?;
        starts.push(start);
    }
    if starts.is_empty() {
        return Err(ConfigError::new(&file, "(rows)", "no start poses"));
    }
    Ok(starts)
}

/// `config` with `scenario.start` replaced by `start`, validated (errors name the start).
pub fn config_for_start(
    config: &Config,
    start: &Start,
    origin: &str,
) -> Result<Config, ConfigError> {
    let mut c = config.clone();
    c.scenario.start = PoseConfig {
        x: start.x,
        y: start.y,
        psi_deg: start.psi_deg,
    };
    c.validate().map_err(|(key, reason)| {
        ConfigError::new(
            origin,
            key,
            format!(
                "start (x={}, y={}, psi_deg={}): {reason}",
                start.x, start.y, start.psi_deg
            ),
        )
    })?;
    Ok(c)
}

/// A sweep whose every start has been checked: nothing runs (and nothing is written) before
/// all of them are known to be valid.
#[derive(Debug)]
pub struct SweepPlan {
    starts: Vec<Start>,
    configs: Vec<Config>,
}

impl SweepPlan {
    /// Checks that the loop of `config` runs in process and that every start is acceptable
    /// (`origin` names where the starts came from, for the error).
    pub fn new(config: &Config, starts: &[Start], origin: &str) -> Result<Self, SweepError> {
        Engine::new(config)?;
        let configs = starts
            .iter()
            .map(|s| config_for_start(config, s, origin))
            .collect::<Result<_, _>>()?;
        Ok(SweepPlan {
            starts: starts.to_vec(),
            configs,
        })
    }

    /// Runs every start on up to `threads` worker threads; `on_done` is called after each
    /// run (for a progress bar). Rows come back in the order of the starts.
    pub fn run(&self, threads: usize, on_done: &(dyn Fn() + Sync)) -> Vec<SweepRow> {
        let (starts, configs) = (&self.starts, &self.configs);
        let next = AtomicUsize::new(0);
        let results: Mutex<Vec<Option<SweepRow>>> = Mutex::new(vec![None; starts.len()]);
        crossbeam::scope(|scope| {
            for _ in 0..threads.clamp(1, starts.len().max(1)) {
                scope.spawn(|_| {
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= starts.len() {
                            break;
                        }
                        let cfg = &configs[i];
                        let run = simulate(cfg).expect("the engine was built in SweepPlan::new");
                        let row = SweepRow {
                            start: starts[i],
                            metrics: evaluate_run(cfg, &run),
                            fov_violation_steps: run.fov_violation_steps,
                            planned: planned_path(cfg),
                        };
                        results.lock().expect("no worker panicked")[i] = Some(row);
                        on_done();
                    }
                });
            }
        })
        .expect("sweep worker panicked");
        results
            .into_inner()
            .expect("no worker panicked")
            .into_iter()
            .map(|r| r.expect("every start ran"))
            .collect()
    }
}

/// Writes `sweep.csv`.
pub fn write_sweep_csv<W: Write>(out: W, rows: &[SweepRow]) -> csv::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    w.write_record(SWEEP_HEADER)?;
    for r in rows {
        let m = &r.metrics;
        w.write_record([
            r.start.x.to_string(),
            r.start.y.to_string(),
            r.start.psi_deg.to_string(),
            m.converged.to_string(),
            m.verdict.name().to_owned(),
            m.final_position_error_m.to_string(),
            m.final_heading_error_deg.to_string(),
            m.max_abs_phi_deg.to_string(),
            m.fov_violation_frames.to_string(),
            m.path_length_m.to_string(),
            m.sim_time_s.to_string(),
            r.planned
                .as_ref()
                .map_or(String::new(), |p| p.length_m.to_string()),
            r.path_over_planned()
                .map_or(String::new(), |x| x.to_string()),
            r.planned.as_ref().map_or(String::new(), |p| p.word.clone()),
        ])?;
    }
    w.flush()?;
    Ok(())
}

/// The median of `values`, `None` when empty.
fn median(mut values: Vec<f64>) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    match values.len() {
        0 => None,
        n if n % 2 == 1 => Some(values[n / 2]),
        n => Some(0.5 * (values[n / 2 - 1] + values[n / 2])),
    }
}

/// Aggregate numbers of a sweep (`sweep_summary.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepSummary {
    /// Runs in the sweep.
    pub runs: usize,
    /// Runs that converged: reached the goal with the landmark kept in view.
    pub converged: usize,
    /// converged / runs.
    pub converged_fraction: f64,
    /// Runs that reached the goal although the landmark left the image on the way (not
    /// counted in `converged`).
    pub reached_with_fov_violations: usize,
    /// Largest final position error over all runs, metres.
    pub worst_final_position_error_m: f64,
    /// Largest final heading error over all runs, degrees.
    pub worst_final_heading_error_deg: f64,
    /// Largest |phi| over all runs (after first acquisition), degrees.
    pub worst_max_abs_phi_deg: f64,
    /// FOV-violation frames summed over all runs.
    pub fov_violation_frames: u64,
    /// FOV-violation plant steps summed over all runs.
    pub fov_violation_steps: u64,
    /// Median path length over all runs, metres.
    pub median_path_length_m: f64,
    /// Median of path_length_m / L* over the runs with a plan (`null` without any).
    pub median_path_over_planned: Option<f64>,
    /// Largest path_length_m / L* over the converged runs whose shortest path has no
    /// boundary arc, and over those whose has one (`null` without such runs): the
    /// shortest-path law's targets are 1.05 and 1.15.
    pub worst_path_over_planned: [Option<f64>; 2],
    /// Longest simulated run, seconds.
    pub max_sim_time_s: f64,
    /// Wall time of the whole sweep, seconds.
    pub wall_time_s: f64,
}

impl SweepSummary {
    /// Summarizes `rows`; `wall_time_s` is the sweep's own wall time.
    pub fn of(rows: &[SweepRow], wall_time_s: f64) -> Self {
        let max = |f: &dyn Fn(&SweepRow) -> f64| rows.iter().map(f).fold(0.0, f64::max);
        let median_path_m =
            median(rows.iter().map(|r| r.metrics.path_length_m).collect()).unwrap_or(0.0);
        let worst_ratio = |arc: bool| {
            rows.iter()
                .filter(|r| r.metrics.converged)
                .filter(|r| {
                    r.planned
                        .as_ref()
                        .is_some_and(|p| p.has_boundary_arc == arc)
                })
                .filter_map(SweepRow::path_over_planned)
                .reduce(f64::max)
        };
        let converged = rows.iter().filter(|r| r.metrics.converged).count();
        let reached_with_fov_violations = rows
            .iter()
            .filter(|r| r.metrics.verdict == crate::metrics::Verdict::ReachedWithFovViolations)
            .count();
        SweepSummary {
            runs: rows.len(),
            converged,
            converged_fraction: converged as f64 / rows.len().max(1) as f64,
            reached_with_fov_violations,
            worst_final_position_error_m: max(&|r| r.metrics.final_position_error_m),
            worst_final_heading_error_deg: max(&|r| r.metrics.final_heading_error_deg),
            worst_max_abs_phi_deg: max(&|r| r.metrics.max_abs_phi_deg),
            fov_violation_frames: rows.iter().map(|r| r.metrics.fov_violation_frames).sum(),
            fov_violation_steps: rows.iter().map(|r| r.fov_violation_steps).sum(),
            median_path_length_m: median_path_m,
            median_path_over_planned: median(
                rows.iter()
                    .filter_map(SweepRow::path_over_planned)
                    .collect(),
            ),
            worst_path_over_planned: [worst_ratio(false), worst_ratio(true)],
            max_sim_time_s: max(&|r| r.metrics.sim_time_s),
            wall_time_s,
        }
    }
}
