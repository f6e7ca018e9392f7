//! What the controller returns each period, and its mapping to the `control/command` and
//! `control/status` messages.

use keepsight_msgs::{
    ControlMode, ControlStatus, ControllerFault, Direction, PoseEstimate, VelocityCommand,
};

/// One controller output.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    /// Commanded forward velocity, m/s.
    pub v_mps: f64,
    /// Commanded angular velocity, rad/s, counter-clockwise positive.
    pub omega_radps: f64,
    /// Mode that produced the command.
    pub mode: ControlMode,
    /// Direction of travel around the annulus.
    pub direction: Direction,
    /// Whether the goal pose is reached within tolerance (mode `done`).
    pub goal_reached: bool,
    /// Current fault (`None` when healthy).
    pub fault: ControllerFault,
    /// Radial error r - r* of the latest valid measurement, metres.
    pub e_r_m: f64,
    /// Angular error wrap(theta - theta*), radians.
    pub e_theta_rad: f64,
    /// Heading error wrap(psi - psi*), radians (dead-reckoned while the landmark is out of
    /// view during the final rotation).
    pub e_psi_rad: f64,
    /// Number of mode changes since the start.
    pub mode_switches: u64,
}

impl ControlOutput {
    /// The `control/command` message for this output, computed from `source`.
    pub fn velocity_command(
        &self,
        seq: u64,
        source: &PoseEstimate,
        publish_time_ns: u64,
    ) -> VelocityCommand {
        VelocityCommand {
            seq,
            source_frame_seq: source.frame_seq,
            source_capture_time_ns: source.capture_time_ns,
            source_pose_time_ns: source.publish_time_ns,
            publish_time_ns,
            v_mps: self.v_mps,
            omega_radps: self.omega_radps,
            mode: self.mode,
            direction: self.direction,
        }
    }

    /// The `control/status` message for this output.
    pub fn status(&self, time_ns: u64, poses_processed: u64, last_frame_seq: u64) -> ControlStatus {
        ControlStatus {
            time_ns,
            mode: self.mode,
            direction: self.direction,
            goal_reached: self.goal_reached,
            fault: self.fault,
            e_r_m: self.e_r_m,
            e_theta_rad: self.e_theta_rad,
            e_psi_rad: self.e_psi_rad,
            poses_processed,
            mode_switches: self.mode_switches,
            last_frame_seq,
        }
    }
}
