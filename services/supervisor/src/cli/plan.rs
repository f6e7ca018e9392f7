//! `keepsight plan CONFIG [--json] [--svg FILE] [--set ...]`: the shortest path that keeps the
//! whole landmark in view from the config's start to its goal (docs/control.md §8), beside
//! the path the configured law drives (a lockstep run in this process).

use super::CliError;
use clap::Args;
use keepsight_controller::Params;
use keepsight_controller::shortest_path::square_input;
use keepsight_planner::{Point, SquarePlan, plan_for_square, sample_path};
use keepsight_sweep::plan_map::{Polyline, plan_map};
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
    let start = config.scenario.start.to_pose();
    let params = Params::from_config(&config);
    let plan = plan_for_square(&square_input(&params, Point::new(start.x_m, start.y_m)))
        .map_err(|e| CliError::BadInput(format!("{}: scenario: {e}", args.config.display())))?;
    let run = keepsight::simulate(&config).map_err(|e| {
        CliError::BadInput(format!(
            "{}: controller.estimator: {e}",
            args.config.display()
        ))
    })?;
    let metrics = keepsight::evaluate_run(&config, &run);
    let law = keepsight_controller::control_law_for(&config).name();
    let report = PlanReport::new(&plan, law, metrics.path_length_m, metrics.converged);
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

/// What `plan` prints.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
struct PlanReport {
    word: String,
    length_m: f64,
    driven_length_m: f64,
    r_min_m: f64,
    d_eff_deg: f64,
    law: String,
    law_path_length_m: f64,
    law_converged: bool,
    law_over_planned: f64,
}

impl PlanReport {
    fn new(plan: &SquarePlan, law: &str, law_path_length_m: f64, law_converged: bool) -> Self {
        PlanReport {
            word: plan.plan.word.clone(),
            length_m: plan.plan.length_m,
            driven_length_m: plan.plan.driven_length_m,
            r_min_m: plan.r_min_m,
            d_eff_deg: plan.d_eff_rad.to_degrees(),
            law: law.to_owned(),
            law_path_length_m,
            law_converged,
            law_over_planned: law_path_length_m / plan.plan.length_m,
        }
    }

    fn json(&self) -> String {
        serde_json::to_string(self).expect("plain numbers and strings serialise")
    }

    fn lines(&self) -> String {
        format!(
            "word = \"{}\"\nlength_m = {:.4}  (L*)\ndriven_length_m = {:.4}  (with the boundary zigzags)\nr_min_m = {:.4}\nd_eff_deg = {:.3}\nlaw = \"{}\"\nlaw_path_length_m = {:.4}\nlaw_converged = {}\nlaw_over_planned = {:.3}\n",
            self.word,
            self.length_m,
            self.driven_length_m,
            self.r_min_m,
            self.d_eff_deg,
            self.law,
            self.law_path_length_m,
            self.law_converged,
            self.law_over_planned
        )
    }
}
