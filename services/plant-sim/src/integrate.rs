//! The plant's choice of integrator for the kinematic unicycle (the kinematics themselves
//! live in `keepsight_geometry::unicycle`, shared with the camera's motion model).

use keepsight_config::Integrator;
pub use keepsight_geometry::unicycle::{exact_arc, rk4};
use keepsight_msgs::Pose2;

/// Advances `pose` by `dt_s` at constant `v_mps`, `omega_radps` with the chosen integrator.
pub fn advance(
    integrator: Integrator,
    pose: &Pose2,
    v_mps: f64,
    omega_radps: f64,
    dt_s: f64,
) -> Pose2 {
    match integrator {
        Integrator::Exact => exact_arc(pose, v_mps, omega_radps, dt_s),
        Integrator::Rk4 => rk4(pose, v_mps, omega_radps, dt_s),
    }
}
