//! `keepsight plan CONFIG [--json] [--svg FILE] [--set ...]`: the shortest path that keeps the
//! whole landmark in view from the config's start to its goal (docs/control.md §8), beside
//! the path the configured law drives (a lockstep run in this process).

use super::CliError;
use clap::Args;
use keepsight_planner::sample_path;
use keepsight_sweep::plan_map::{Polyline, plan_map};
use keepsight_sweep::planned::{PlannedPath, square_plan};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The scenario config (TOML): its start, goal, camera and landmark.
    pub config: PathBuf,
    /// Print one JSON object instead of `key = value` lines.
    #[arg(long)]
    pub json: bool,
    /// Draw the planned path and the path the configured law drives into this SVG file.
    #[arg(long, value_name = "FILE.svg")]
    pub svg: Option<PathBuf>,
    /// Override a config key, e.g. --set controller.law='"five-mode"'.
    #[arg(long = "set", value_name = "KEY=TOML_VALUE")]
    pub set: Vec<String>,
}

/// Where the samples of the drawn plan lie apart, metres.
const SAMPLE_STEP_M: f64 = 0.01;

/// Plans, drives, prints and draws.
pub fn run(args: &PlanArgs) -> Result<ExitCode, CliError> {
    let config = keepsight_config::load(&args.config, &args.set)?;
    let plan = square_plan(&config)
        .map_err(|e| CliError::BadInput(format!("{}: scenario: {e}", args.config.display())))?;
    let run = keepsight::simulate(&config).map_err(|e| {
        CliError::BadInput(format!(
            "{}: controller.estimator: {e}",
            args.config.display()
        ))
    })?;
    let metrics = keepsight::evaluate_run(&config, &run);
    let law = keepsight_controller::control_law_for(&config).name();
    let report = PlanReport {
        planned: PlannedPath::of(&plan),
        law: law.to_owned(),
        law_path_length_m: metrics.path_length_m,
        law_converged: metrics.converged,
        law_over_planned: metrics.path_length_m / plan.plan.length_m,
    };
    if args.json {
        outln!("{}", report.json());
    } else {
        out!("{}", report.lines());
    }
    if let Some(svg) = &args.svg {
        let planned = Polyline {
            label: format!(
                "shortest path {} ({:.3} m)",
                plan.plan.word, plan.plan.driven_length_m
            ),
            points: sample_path(&plan.plan, SAMPLE_STEP_M)
                .map_err(|e| CliError::Failed(e.into()))?
                .iter()
                .map(|s| (s.at.x_m, s.at.y_m))
                .collect(),
        };
        let driven = Polyline {
            label: format!("{law} law drives ({:.3} m)", metrics.path_length_m),
            points: run.rows.iter().map(|r| (r.x, r.y)).collect(),
        };
        let caption = format!("keepsight plan: L* {:.3} m", plan.plan.length_m);
        plan_map(svg, &config, &caption, &planned, &driven)
            .map_err(|e| CliError::Failed(e.into()))?;
    }
    Ok(ExitCode::SUCCESS)
}

/// What `plan` prints: the planned path and what the configured law drove.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
struct PlanReport {
    #[serde(flatten)]
    planned: PlannedPath,
    law: String,
    law_path_length_m: f64,
    law_converged: bool,
    law_over_planned: f64,
}

impl PlanReport {
    fn json(&self) -> String {
        serde_json::to_string(self).expect("plain numbers and strings serialise")
    }

    fn lines(&self) -> String {
        let p = &self.planned;
        format!(
            "word = \"{}\"\nlength_m = {:.4}  (L*)\ndriven_length_m = {:.4}  (with the boundary zigzags)\nr_min_m = {:.4}\nd_eff_deg = {:.3}\nlaw = \"{}\"\nlaw_path_length_m = {:.4}\nlaw_converged = {}\nlaw_over_planned = {:.3}\n",
            p.word,
            p.length_m,
            p.driven_length_m,
            p.r_min_m,
            p.d_eff_deg,
            self.law,
            self.law_path_length_m,
            self.law_converged,
            self.law_over_planned
        )
    }
}
