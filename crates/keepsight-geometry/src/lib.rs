//! Geometry shared by the synthetic renderer, the pose estimator and the ground-truth
//! measurement model: angle conventions, the pinhole camera and the LED landmark.
//!
//! World frame: landmark centre at the origin, x/y horizontal, z up (z = 0 is camera
//! height). Robot pose (x, y, psi), psi counter-clockwise from world x.

pub mod angles;
pub mod camera;
pub mod landmark;

pub use angles::{Polar, wrap_angle};
pub use camera::{CameraIntrinsics, CameraPose, camera_to_world_rotation};
pub use landmark::{LED_COUNT, Landmark, LedProjection};
