//! Geometry shared by the synthetic renderer, the pose estimator and the ground-truth
//! measurement model: angle conventions, the pinhole camera, the LED landmark, the ideal
//! (ground-truth) pose estimate and the unicycle kinematics.
//!
//! World frame: landmark centre at the origin, x/y horizontal, z up (z = 0 is camera
//! height). Robot pose (x, y, psi), psi counter-clockwise from world x.

pub mod angles;
pub mod camera;
pub mod landmark;
pub mod truth;
pub mod unicycle;

pub use angles::{Polar, wrap_angle};
pub use camera::{CameraIntrinsics, CameraPose, camera_to_world_rotation};
pub use landmark::{LED_COUNT, Landmark, LedProjection};
pub use truth::true_pose_estimate;
