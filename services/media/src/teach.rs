//! `keepsight teach CONFIG [--frames N] [--out FILE] [--force]`: with the robot standing at the goal
//! facing the landmark, averages the LED features of N frames and saves them with d* to the
//! file `estimator.goal_features_file` names (or `--out`); an existing file is replaced only
//! with `--force`. With the synthetic camera the frames are rendered at the goal pose, so the
//! command can be tried without hardware. The frames come through the camera's
//! [`FrameSource`](keepsight_camera::FrameSource), as in the camera service.

use super::CliError;
use anyhow::Context;
use clap::Args;
use keepsight_camera::{FrameInput, open_frame_source};
use keepsight_config::ConfigError;
use keepsight_msgs::PlantState;
use keepsight_pose_estimator::GoalTeacher;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `teach`.
#[derive(Debug, Args)]
pub struct TeachArgs {
    /// The scenario config (TOML).
    pub config: PathBuf,
    /// Override a config key (repeatable).
    #[arg(long = "set", value_name = "KEY=TOML_VALUE")]
    pub set: Vec<String>,
    /// Frames to average.
    #[arg(long, default_value_t = 30)]
    pub frames: u32,
    /// Where to save the features (default: estimator.goal_features_file).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite the goal-features file if it exists.
    #[arg(long)]
    pub force: bool,
}

/// Captures, averages and saves the goal features.
pub fn run(args: &TeachArgs) -> Result<ExitCode, CliError> {
    let config = keepsight_config::load(&args.config, &args.set)?;
    let file = args.config.display().to_string();
    let out = args
        .out
        .clone()
        .or_else(|| config.estimator.goal_features_file.clone())
        .ok_or_else(|| {
            ConfigError::new(
                &file,
                "estimator.goal_features_file",
                "not set; set it or pass --out FILE",
            )
        })?;
    if out.exists() && !args.force {
        return Err(CliError::BadInput(format!(
            "{}: exists; pass --force to overwrite it (it holds the goal image taught before)",
            out.display()
        )));
    }
    if args.frames == 0 {
        return Err(CliError::BadInput("--frames: must be at least 1".into()));
    }
    let mut teacher = GoalTeacher::new(&config).context("cannot set up the LED detector")?;
    let (w, h) = (config.camera.width_px, config.camera.height_px);
    let mut pixels = vec![0u8; w as usize * h as usize];
    let mut source =
        open_frame_source(&config).map_err(|e| CliError::BadInput(format!("{file}: {e}")))?;
    // The synthetic camera renders the robot standing at the goal.
    let at_goal = PlantState {
        pose: config
            .landmark()
            .goal_image_pose(&config.scenario.goal.to_pose()),
        ..PlantState::default()
    };
    for seq in 0..args.frames as u64 {
        let input = FrameInput {
            seq,
            capture_time_ns: seq,
            state: Some(&at_goal),
        };
        let Some(header) = source
            .next_frame(input, &mut pixels, w)
            .map_err(anyhow::Error::from)?
        else {
            break;
        };
        if let Err(e) = teacher.add_frame(&pixels, &header) {
            errln!("teach: frame {seq}: {}", e.reason);
        }
    }
    let detected = teacher.frames_detected();
    let features = teacher
        .finish()
        .context("no frame showed all four LEDs; is the landmark in view?")?;
    features
        .save(&out)
        .with_context(|| format!("cannot write {}", out.display()))?;
    outln!(
        "saved {}: {detected} of {} frames averaged, d* = {:.4} m, LED spread {:.3} px RMS, LEDs (TL, TR, BR, BL) = {:?}",
        out.display(),
        args.frames,
        features.d_star_m,
        features.spread_px,
        features.leds_px.map(|p| [
            (p[0] * 100.0).round() / 100.0,
            (p[1] * 100.0).round() / 100.0
        ])
    );
    Ok(ExitCode::SUCCESS)
}
