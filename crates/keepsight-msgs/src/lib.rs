//! The typed message contract of the keepsight pipeline.
//!
//! Every type here is `#[repr(C)]` and [`ZeroCopySend`], so it lives directly in iceoryx2
//! shared memory. Each carries a versioned `#[type_name]`: iceoryx2 compares type name, size
//! and alignment when a process opens a topic, so **bump the `_vN` suffix whenever a layout
//! or a field's meaning changes**, otherwise two builds could silently disagree.
//!
//! Conventions (docs/design.md §3): world frame, landmark centre at the origin, z up; robot
//! pose (x, y, psi) with psi counter-clockwise from world x; r = |(x, y)|,
//! theta = atan2(y, x), phi = wrap(pi + theta - psi) (landmark bearing, positive to the
//! robot's left). Times are CLOCK_MONOTONIC nanoseconds, or simulated nanoseconds in
//! lockstep mode, stamped at capture and carried through every hop.

mod codes;
pub mod topics;

pub use codes::{
    ControlMode, ControllerFault, Direction, DriveLink, PixelFormat, PoseInvalidReason, PoseSource,
    WatchdogState,
};
use iceoryx2::prelude::ZeroCopySend;

/// A planar pose in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("keepsight::Pose2_v1")]
pub struct Pose2 {
    /// World x of the robot (camera) centre, metres.
    pub x_m: f64,
    /// World y of the robot (camera) centre, metres.
    pub y_m: f64,
    /// Heading, radians, counter-clockwise from world x, wrapped to (-pi, pi].
    pub psi_rad: f64,
}

/// User header of every `camera/frame` sample; the payload is the `[u8]` pixel buffer.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("keepsight::FrameHeader_v1")]
pub struct FrameHeader {
    /// Frame sequence number, starting at 0 and increasing by 1 per published frame.
    pub seq: u64,
    /// Capture time: CLOCK_MONOTONIC ns (realtime) or simulated ns (lockstep).
    pub capture_time_ns: u64,
    /// Publish time of this frame, same clock as `capture_time_ns`, ns.
    pub publish_time_ns: u64,
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Bytes from the start of one row to the start of the next.
    pub stride_bytes: u32,
    /// Pixel format of the payload.
    pub pixel_format: PixelFormat,
    /// True pose of the robot at capture (synthetic camera only); see `truth_valid`.
    pub truth: Pose2,
    /// Whether `truth` is set (true only for the synthetic camera).
    pub truth_valid: bool,
    /// Sequence number of the `plant/state` sample the frame was rendered from (synthetic
    /// camera in lockstep), else `u64::MAX`.
    pub plant_state_seq: u64,
}

impl FrameHeader {
    /// Payload length in bytes implied by the header (`stride_bytes * height_px`).
    pub const fn payload_len(&self) -> usize {
        self.stride_bytes as usize * self.height_px as usize
    }
}

/// Who published a sample: the iceoryx2 *user header* of every keepsight pub-sub sample,
/// stamped by the publishing port in `keepsight-ipc` (service code never sees it).
///
/// `run_token` is the run's secret (random, handed by the supervisor to its children);
/// subscribers drop samples whose token differs from their own. `incarnation` numbers the
/// publishing process among the (re)starts of its service in the run (0 for the first start,
/// +1 per restart), so `(incarnation, seq)` identifies a message across restarts although a
/// restarted process numbers its messages from 0 again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("keepsight::SampleOrigin_v1")]
pub struct SampleOrigin {
    /// The run's secret, 128 bits; all zero outside a supervised run.
    pub run_token: [u64; 2],
    /// Start number of the publishing process within its service (0, 1, 2, ...).
    pub incarnation: u32,
    /// Process id of the publisher (diagnostics only).
    pub pid: u32,
}

/// The user header of `camera/frame` samples as it lies in shared memory: the sample's
/// [`SampleOrigin`] followed by the [`FrameHeader`] the camera fills in.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("keepsight::FrameUserHeader_v1")]
pub struct FrameUserHeader {
    /// Who published the frame.
    pub origin: SampleOrigin,
    /// The frame's own header.
    pub frame: FrameHeader,
}

/// Pose of the robot estimated from one frame, published on `vision/pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("keepsight::PoseEstimate_v1")]
pub struct PoseEstimate {
    /// Sequence number of the frame this estimate comes from.
    pub frame_seq: u64,
    /// Capture time of that frame, ns (copied from its [`FrameHeader`]).
    pub capture_time_ns: u64,
    /// Time this estimate was published, ns (same clock).
    pub publish_time_ns: u64,
    /// Whether the pose fields are meaningful; if false see `reason`.
    pub valid: bool,
    /// Why the estimate is invalid (`Valid` when `valid`).
    pub reason: PoseInvalidReason,
    /// Estimated robot pose in the world frame.
    pub pose: Pose2,
    /// Distance from the landmark centre, metres.
    pub r_m: f64,
    /// Polar angle of the robot about the landmark, radians, atan2(y, x).
    pub theta_rad: f64,
    /// Bearing of the landmark centre from the optical axis, radians, positive to the left.
    pub phi_rad: f64,
    /// Horizontal pixel coordinate of the leftmost LED (smallest u), pixels.
    pub u_left_px: f64,
    /// Horizontal pixel coordinate of the rightmost LED (largest u), pixels.
    pub u_right_px: f64,
    /// Number of LED blobs found in the frame.
    pub leds_found: u32,
    /// LED centroids in order TL, TR, BR, BL as (u, v) pixels; zero when not found.
    pub leds_px: [[f32; 2]; 4],
    /// RMS reprojection error of the LEDs under the estimated pose, pixels.
    pub reprojection_error_px: f64,
    /// True pose from the frame header (synthetic camera), for recording; see `truth_valid`.
    pub truth: Pose2,
    /// Whether `truth` is set.
    pub truth_valid: bool,
}

/// Velocity command, published on `control/command` by exactly one publisher.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("keepsight::VelocityCommand_v1")]
pub struct VelocityCommand {
    /// Command sequence number, increasing by 1 per command.
    pub seq: u64,
    /// Sequence number of the frame whose pose produced this command.
    pub source_frame_seq: u64,
    /// Capture time of that frame, ns.
    pub source_capture_time_ns: u64,
    /// Publish time of the pose the command was computed from, ns.
    pub source_pose_time_ns: u64,
    /// Time this command was published, ns.
    pub publish_time_ns: u64,
    /// Forward linear velocity, m/s (positive forward along the robot x axis).
    pub v_mps: f64,
    /// Angular velocity, rad/s (positive counter-clockwise).
    pub omega_radps: f64,
    /// Controller mode that produced the command.
    pub mode: ControlMode,
    /// Direction of travel around the annulus.
    pub direction: Direction,
}

/// State of the robot, published on `plant/state` (and by the motor emulator on
/// `sim/truth`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("keepsight::PlantState_v2")]
pub struct PlantState {
    /// State sequence number, increasing by 1 per published state.
    pub seq: u64,
    /// Plant time, ns (CLOCK_MONOTONIC in realtime, simulated time in lockstep).
    pub time_ns: u64,
    /// Robot pose in the world frame: the truth or odometry, see `pose_source`.
    pub pose: Pose2,
    /// Actual forward velocity after limits, m/s.
    pub v_mps: f64,
    /// Actual angular velocity after limits, rad/s.
    pub omega_radps: f64,
    /// Command watchdog state.
    pub watchdog: WatchdogState,
    /// Sequence number of the command being applied (`u64::MAX` before the first).
    pub applied_command_seq: u64,
    /// Source frame sequence of the applied command (`u64::MAX` before the first).
    pub applied_source_frame_seq: u64,
    /// Capture time of the frame behind the applied command, ns.
    pub applied_source_capture_time_ns: u64,
    /// Publish time of the applied command, ns.
    pub applied_command_publish_time_ns: u64,
    /// Time the plant first applied that command, ns (same clock as `time_ns`).
    pub applied_time_ns: u64,
    /// Distance travelled since the start, metres.
    pub path_length_m: f64,
    /// Whether `pose` is the true pose or the drive's odometry.
    pub pose_source: PoseSource,
    /// Link to the motor controller (`None` for a simulated plant).
    pub link: DriveLink,
    /// Link outages (up to down transitions) since the start.
    pub link_outages: u32,
}

/// A fault the supervisor asks the motor emulator to inject, on `motor/fault`.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("keepsight::MotorFault_v1")]
pub struct MotorFault {
    /// Request number, increasing by 1 per request.
    pub seq: u64,
    /// Drop the serial link (remove the pseudo-terminal) for this long, ns; 0 = no outage.
    pub link_outage_ns: u64,
}

/// How far a lockstep run's recorder has read `camera/frame`, published on `record/ack`
/// after each frame it has copied out of shared memory. A lockstep plant that sees a
/// recorder publishing here does not run more frames ahead of it than the recorder's frame
/// queue holds, so the recording gets every frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("keepsight::RecorderAck_v1")]
pub struct RecorderAck {
    /// Ack number, increasing by 1 per ack.
    pub seq: u64,
    /// The newest frame sequence number the recorder has taken.
    pub frame_seq: u64,
}

/// Controller status for the supervisor, published on `control/status`.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("keepsight::ControlStatus_v1")]
pub struct ControlStatus {
    /// Time of this status, ns.
    pub time_ns: u64,
    /// Current mode.
    pub mode: ControlMode,
    /// Direction of travel around the annulus.
    pub direction: Direction,
    /// Whether the goal pose has been reached within tolerance.
    pub goal_reached: bool,
    /// Current fault, `None` if healthy.
    pub fault: ControllerFault,
    /// Radial error r - r*, metres (from the latest valid pose).
    pub e_r_m: f64,
    /// Angular error wrap(theta - theta*), radians.
    pub e_theta_rad: f64,
    /// Heading error wrap(psi - psi*), radians.
    pub e_psi_rad: f64,
    /// Number of poses processed since start.
    pub poses_processed: u64,
    /// Number of mode switches since start.
    pub mode_switches: u64,
    /// Frame sequence of the latest pose used.
    pub last_frame_seq: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_are_versioned_and_distinct() {
        let names = unsafe {
            [
                <Pose2 as ZeroCopySend>::type_name(),
                <FrameHeader as ZeroCopySend>::type_name(),
                <PoseEstimate as ZeroCopySend>::type_name(),
                <VelocityCommand as ZeroCopySend>::type_name(),
                <PlantState as ZeroCopySend>::type_name(),
                <ControlStatus as ZeroCopySend>::type_name(),
                <SampleOrigin as ZeroCopySend>::type_name(),
                <MotorFault as ZeroCopySend>::type_name(),
                <RecorderAck as ZeroCopySend>::type_name(),
                <FrameUserHeader as ZeroCopySend>::type_name(),
            ]
        };
        let mut seen = std::collections::HashSet::new();
        for n in names {
            assert!(n.starts_with("keepsight::"), "{n}");
            assert!(n.contains("_v"), "{n} has no version suffix");
            assert!(seen.insert(n));
        }
    }

    #[test]
    fn frame_payload_len_uses_stride() {
        let h = FrameHeader {
            width_px: 640,
            height_px: 480,
            stride_bytes: 640,
            ..Default::default()
        };
        assert_eq!(h.payload_len(), 307_200);
    }
}
