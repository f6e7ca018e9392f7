//! keepsight pose estimator library: LED detection with sub-pixel centroids, the paper's
//! homography pose (goal → current, Euclidean decomposition, planar pose), an IPPE_SQUARE
//! alternative, an optional EKF, and the goal features `keepsight teach` saves.
//!
//! The service binary and the in-process sweep call [`PoseEstimator::estimate`] with a Gray8
//! frame slice and its [`FrameHeader`](keepsight_msgs::FrameHeader), and
//! [`PoseEstimator::on_command`] with each velocity command.

pub mod camera_model;
pub mod detect;
pub mod ekf;
pub mod error;
pub mod estimator;
pub mod eval;
pub mod goal;
pub mod homography;
pub mod ippe;
pub mod planar;
pub mod rehearsal;
pub mod source;
pub mod warm_up;

pub use detect::{DetectionFailure, LedDetection, LedDetector};
pub use error::EstimatorError;
pub use estimator::PoseEstimator;
pub use goal::{GoalFeatures, GoalTeacher};
pub use source::{
    PoseInput, PoseInputTopic, PoseSource, TruthPoses, command_time_ns, pose_source_for,
};
