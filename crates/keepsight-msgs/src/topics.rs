//! Topic names of docs/design.md §2.1's topic table. Every pub-sub topic is paired with an event
//! service of the same name, so subscribers block on a listener instead of spinning.

/// `[u8]` image + [`crate::FrameHeader`]: camera → pose-estimator, recorder.
pub const CAMERA_FRAME: &str = "camera/frame";
/// [`crate::PoseEstimate`]: pose-estimator → controller, recorder.
pub const VISION_POSE: &str = "vision/pose";
/// [`crate::VelocityCommand`]: controller → plant-sim or motor driver, recorder. One publisher.
pub const CONTROL_COMMAND: &str = "control/command";
/// [`crate::PlantState`]: plant-sim → camera (synthetic), recorder.
pub const PLANT_STATE: &str = "plant/state";
/// [`crate::ControlStatus`]: controller → supervisor.
pub const CONTROL_STATUS: &str = "control/status";

/// Every topic, in pipeline order.
pub const ALL: [&str; 5] = [
    CAMERA_FRAME,
    VISION_POSE,
    CONTROL_COMMAND,
    PLANT_STATE,
    CONTROL_STATUS,
];
