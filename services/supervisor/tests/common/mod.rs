//! Helpers shared by the closed-loop tests.
#![allow(dead_code)]

use keepsight::{RunMetrics, SimRun, evaluate_run, simulate};
use keepsight_config::Config;
use keepsight_msgs::ControlMode;
use std::path::PathBuf;

/// Path of a file in the repository's `configs/`.
pub fn config_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(name)
}

/// Loads `configs/NAME` with ground truth, the given law and overrides.
pub fn load(name: &str, law: &str, extra: &[String]) -> Config {
    let mut ov = vec![
        format!("controller.law=\"{law}\""),
        "controller.estimator=\"ground-truth\"".to_string(),
    ];
    ov.extend_from_slice(extra);
    keepsight_config::load(&config_path(name), &ov).expect("config loads")
}

/// Default config with ground truth, `law`, and a start pose.
pub fn with_start(law: &str, x: f64, y: f64, psi_deg: f64) -> Config {
    let ov = vec![
        format!("controller.law=\"{law}\""),
        "controller.estimator=\"ground-truth\"".to_string(),
        format!("scenario.start={{x={x},y={y},psi_deg={psi_deg}}}"),
        "scenario.time_limit_s=200.0".to_string(),
    ];
    keepsight_config::parse("test.toml", "", &ov).expect("config valid")
}

/// Runs `config` in process (its configs use ground truth).
pub fn run(config: &Config) -> (SimRun, RunMetrics) {
    let run = simulate(config).expect("the loop runs in process");
    let metrics = evaluate_run(config, &run);
    (run, metrics)
}

/// The S-curve modes (1-4).
pub fn is_s_curve(mode: ControlMode) -> bool {
    matches!(
        mode,
        ControlMode::RotateToEdge
            | ControlMode::DriveOut
            | ControlMode::RotateToOtherEdge
            | ControlMode::DriveIn
    )
}
