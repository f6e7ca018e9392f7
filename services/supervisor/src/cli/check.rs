//! `keepsight check CONFIG [--set KEY=VALUE]...`: validate and print the resolved config
//! with the values derived from it and the absolute path of every program a run starts.

use super::CliError;
use clap::Args;
use keepsight::run::services::{ServiceKind, locate_binary};
use keepsight_config::Config;
use keepsight_controller::Params;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The scenario config (TOML).
    pub config: PathBuf,
    /// Override a config key, e.g. --set controller.law="ideal".
    #[arg(long = "set", value_name = "KEY=TOML_VALUE")]
    pub set: Vec<String>,
}

/// Validates and prints.
pub fn run(args: &CheckArgs) -> Result<ExitCode, CliError> {
    let config = keepsight_config::load(&args.config, &args.set)?;
    super::check_goal_features(&args.config, &config, true)?;
    super::check_link_files(&args.config, &config)?;
    outln!("# {}: valid", args.config.display());
    out!("{}", config.to_toml());
    outln!();
    out!("{}", derived_values(&config));
    outln!();
    out!("{}", programs(&config));
    Ok(ExitCode::SUCCESS)
}

/// The program each service runs as, resolved the way `run` resolves it (beside
/// `keepsight`, else on `PATH`), as absolute paths in TOML comments; `plant.service` can name
/// any program, so this shows what a run would really execute.
fn programs(config: &Config) -> String {
    let mut out = String::from("# programs a run starts:\n");
    for kind in ServiceKind::of_run(config) {
        let binary = kind.binary(config);
        let resolved = match locate_binary(&binary) {
            Some(path) => std::fs::canonicalize(&path)
                .unwrap_or(path)
                .display()
                .to_string(),
            None => format!("NOT FOUND ({binary} is neither beside keepsight nor on PATH)"),
        };
        out.push_str(&format!("# {} = {resolved}\n", kind.name()));
    }
    out
}

/// The values the controller derives from `config`, as TOML comments.
fn derived_values(config: &Config) -> String {
    let p = Params::from_config(config);
    let k = &p.intrinsics;
    let steps_per_frame = config.camera.period_ns() as f64 / config.plant.step_ns() as f64;
    let lines = [
        format!("r_star_m = {:.4}  (r_min)", p.r_star_m),
        format!("r_max_m = {:.4}", p.r_max_m),
        format!("theta_star_deg = {:.3}", p.theta_star_rad.to_degrees()),
        format!("psi_star_deg = {:.3}", p.psi_star_rad.to_degrees()),
        format!("half_hfov_deg = {:.3}", k.half_hfov_rad().to_degrees()),
        format!(
            "edge_target_bearing_deg = {:.3}  (extreme LED; u_left target {:.1} px, u_right target {:.1} px)",
            p.edge_bearing_rad.to_degrees(),
            k.cx_px - k.fx_px * p.edge_bearing_rad.tan(),
            k.cx_px + k.fx_px * p.edge_bearing_rad.tan()
        ),
        format!(
            "phi_edge_deg_at_r_min = {:.3}  (landmark centre on a T-curve at r_min)",
            p.phi_edge_at_rad(p.r_min_m).to_degrees()
        ),
        format!(
            "phi_edge_deg_at_r_max = {:.3}",
            p.phi_edge_at_rad(p.r_max_m).to_degrees()
        ),
        format!(
            "controller_period_ms = {:.3}  (camera.fps)",
            p.period_s * 1e3
        ),
        format!("plant_steps_per_frame = {steps_per_frame:.2}"),
    ];
    let mut out = String::from("# derived:\n");
    for l in lines {
        out.push_str("# ");
        out.push_str(&l);
        out.push('\n');
    }
    out
}
