//! Errors of setting up the estimator. Per-frame problems are not errors: they are
//! `PoseEstimate { valid: false, reason }`.

use std::path::PathBuf;

/// Why the estimator cannot be built (or goal features not taught).
#[derive(Debug, thiserror::Error)]
pub enum EstimatorError {
    /// The goal features file cannot be read or written.
    #[error(
        "estimator.goal_features_file = \"{}\": {source}; run `keepsight teach CONFIG` with the robot at the \
         goal to create it, or remove the key to compute the goal image from the camera model (simulation)",
        path.display()
    )]
    GoalFeaturesIo {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The goal features file is not valid.
    #[error(
        "estimator.goal_features_file = \"{}\": not a goal features file ({reason}); re-run `keepsight teach CONFIG`",
        path.display()
    )]
    GoalFeaturesFormat {
        /// The file.
        path: PathBuf,
        /// The parse error.
        reason: String,
    },
    /// The goal features file parses but cannot be a goal image of the configured landmark.
    #[error(
        "estimator.goal_features_file = \"{}\": not a goal image of this landmark and camera ({reason}); \
         re-run `keepsight teach CONFIG --force` with the robot at the goal",
        path.display()
    )]
    GoalFeaturesInconsistent {
        /// The file.
        path: PathBuf,
        /// Which geometric rule the features break.
        reason: String,
    },
    /// The goal features were taken with another camera size or landmark.
    #[error(
        "estimator.goal_features_file was taught with {features} but the config has {config}; re-run \
         `keepsight teach CONFIG` or restore camera.width_px / camera.height_px / landmark.side_m"
    )]
    GoalFeaturesMismatch {
        /// What the features were taken with.
        features: String,
        /// What the config says.
        config: String,
    },
    /// From the goal pose the landmark is not entirely in the image.
    #[error(
        "the landmark is not entirely in view from scenario.goal; move the goal further from the landmark or \
         widen camera.hfov_deg"
    )]
    GoalNotVisible,
    /// Teaching saw no frame with the four LEDs.
    #[error(
        "no frame out of {attempted} showed the four LEDs; place the robot at the goal facing the landmark, \
         check the LEDs are on and adjust estimator.threshold_dn"
    )]
    NoGoalDetections {
        /// Frames tried.
        attempted: usize,
    },
    /// An OpenCV call failed during setup.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}
