//! keepsight's scenario configuration: the TOML schema with defaults that work, `--set`
//! overrides and validation whose errors name the file, the key and the reason.
//!
//! Every section rejects unknown keys. Units are in the key names (`_m`, `_deg`, `_ms`, ...).

mod camera;
mod controller;
mod duration;
mod estimator;
mod landmark;
mod link;
mod link_files;
mod live;
mod load;
mod motor;
mod plant;
mod record;
mod scenario;
mod supervisor;
mod validate;

pub use camera::{
    CameraBackend, CameraConfig, DeviceCameraConfig, DistractorConfig, FileCameraConfig,
    FilePlayback, GstreamerCameraConfig, MAX_GSTREAMER_PIPELINE_BYTES, SyntheticCameraConfig,
};
pub use controller::{ControlLaw, ControllerConfig, EstimatorKind, ShortestPathConfig};
pub use duration::{duration_from_ms, duration_from_s};
pub use estimator::{EstimatorConfig, PoseFilter, PoseMethod};
pub use landmark::LandmarkConfig;
pub use link::{
    LINKABLE_TOPICS, LinkConfig, LinkDirection, LinkMode, check_endpoint, is_loopback_endpoint,
    publisher_of,
};
pub use link_files::{
    UserPassword, parse_credential, read_credential_file, read_secret_file, read_token_file,
};
pub use live::{LiveConfig, MAX_LIVE_CLIENTS, MAX_LIVE_QUEUE_MESSAGES, MAX_SLOW_CLIENT_TIMEOUT_MS};
pub use load::{ConfigError, apply_override, load, load_then, parse, parse_then};
pub use motor::{BAUD_RATES, MotorConfig, MotorEmulatorConfig, MotorProtocol, WheelSide};
pub use plant::{Integrator, PlantConfig, PlantKind};
pub use record::{FrameStorage, MAX_FRAME_EVERY_N, RecordConfig};
pub use scenario::{PoseConfig, ScenarioConfig, Timing};
pub use supervisor::{
    AFFINITY_SERVICES, MAX_CPU_INDEX, MAX_RESTART_WINDOW_S, MAX_RESTARTS,
    MAX_SUPERVISOR_TIMEOUT_MS, RestartConfig, RestartPolicy, RestartTable, SupervisorConfig,
};
pub use validate::Validator;

use keepsight_geometry::{Landmark, Polar};
use serde::{Deserialize, Serialize};

/// The simulated plant's service name; ground truth is only available with it.
pub const PLANT_SIM_SERVICE: &str = "keepsight-plant-sim";
/// The motor driver's service name (`plant.kind = "motor-driver"`).
pub const MOTOR_DRIVER_SERVICE: &str = "keepsight-motor-driver";
/// The firmware emulator's service name (`motor.emulator.enabled`).
pub const MOTOR_EMULATOR_SERVICE: &str = "keepsight-motor-emulator";

/// A whole scenario configuration (one TOML file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Start, goal, timing and limits.
    pub scenario: ScenarioConfig,
    /// Camera intrinsics and backend.
    pub camera: CameraConfig,
    /// The LED square.
    pub landmark: LandmarkConfig,
    /// Control law and gains.
    pub controller: ControllerConfig,
    /// Plant model and actuator limits.
    pub plant: PlantConfig,
    /// LED detection and pose estimation.
    pub estimator: EstimatorConfig,
    /// Process supervision.
    pub supervisor: SupervisorConfig,
    /// Motor driver, drive geometry and firmware emulator (`plant.kind = "motor-driver"`).
    pub motor: MotorConfig,
    /// What `keepsight run --record` stores of the frames.
    pub record: RecordConfig,
    /// The link to other hosts (split pipeline, ground station).
    pub link: LinkConfig,
    /// The limits of the `--live` Foxglove server.
    pub live: LiveConfig,
}

impl Config {
    /// Goal distance from the landmark r* = r_min, metres.
    pub fn r_star_m(&self) -> f64 {
        self.scenario.goal.x.hypot(self.scenario.goal.y)
    }

    /// Outer radius of the annulus r_max = r_max_factor * r*, metres.
    pub fn r_max_m(&self) -> f64 {
        self.controller.r_max_factor * self.r_star_m()
    }

    /// The landmark, facing the goal position.
    pub fn landmark(&self) -> Landmark {
        Landmark::facing_goal(
            self.landmark.side_m,
            self.landmark.led_cone_half_angle_deg.to_radians(),
            &self.scenario.goal.to_pose(),
        )
    }

    /// Whether the robot is the motor emulator behind the motor driver (HIL without hardware).
    pub fn emulated(&self) -> bool {
        self.plant.kind == PlantKind::MotorDriver && self.motor.emulator.enabled
    }

    /// Serializes the resolved configuration (defaults filled in) as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("config serializes")
    }

    /// Checks every section and the rules that span sections; returns (key, reason).
    pub fn validate(&self) -> Result<(), (String, String)> {
        let mut v = Validator::default();
        self.scenario.validate(&mut v);
        self.camera.validate(&mut v);
        self.landmark.validate(&mut v);
        self.controller.validate(&mut v);
        self.plant.validate(&mut v);
        self.estimator.validate(&mut v);
        self.supervisor.validate(&mut v);
        self.motor.validate(
            &mut v,
            self.plant.kind == PlantKind::MotorDriver,
            self.camera.fps,
        );
        self.record.validate(&mut v);
        self.link.validate(&mut v);
        self.live.validate(&mut v);
        v.finish()?;
        self.validate_cross_section()
    }

    /// A pipeline split across hosts: linked, in realtime, with a shared run token.
    fn validate_split(&self, v: &mut Validator) {
        if !self.supervisor.split() {
            return;
        }
        v.check(self.link.enabled, "supervisor.services", || {
            "runs part of the pipeline, but [link] is not enabled: the other host's half could \
             not join it (set link.enabled = true and link.listen or link.connect)"
                .into()
        });
        v.check(
            self.scenario.timing == Timing::Realtime,
            "scenario.timing",
            || {
                "a pipeline split across hosts (supervisor.services) runs in realtime; lockstep \
                 needs every service on one host"
                    .into()
            },
        );
        let synthetic = self.camera.backend == CameraBackend::Synthetic;
        for (topic, needed) in [("vision/pose", true), ("plant/state", synthetic)] {
            v.check(!needed || self.link.carries(topic), "link.topics", || {
                format!(
                    "a split pipeline needs `{topic}` to cross the link (poses to the controller's \
                     host; the robot's state to the synthetic camera's)"
                )
            });
        }
        v.check(self.link.token_file.is_some(), "link.token_file", || {
            "a split pipeline (supervisor.services) needs the run token both hosts share: set \
             link.token_file to a file of 32 hexadecimal digits (e.g. `openssl rand -hex 16`)"
                .into()
        });
        v.check(
            self.link.credential_file.is_some(),
            "link.credential_file",
            || {
                "a split pipeline imports topics that move the robot from the other host, which \
             needs an authenticated link: set link.credential_file to a file of one \
             `user:password` line, the same on both hosts (mode 0600)"
                    .into()
            },
        );
    }

    fn validate_cross_section(&self) -> Result<(), (String, String)> {
        let mut v = Validator::default();
        self.validate_split(&mut v);
        let intrinsics = self.camera.intrinsics();
        let half_h = intrinsics.half_hfov_rad().to_degrees();
        let half_v = ((self.camera.height_px as f64 / 2.0) / intrinsics.fy_px)
            .atan()
            .to_degrees();
        let r_star = self.r_star_m();
        let half_size_deg = ((self.landmark.side_m / 2.0) / r_star).atan().to_degrees();
        v.check(
            half_size_deg + self.controller.edge_margin_deg < half_v,
            "scenario.goal",
            || {
                format!(
                    "the landmark cannot be seen whole from the goal: at r* = {r_star:.3} m it spans \
                     +-{half_size_deg:.1} deg, more than the +-{half_v:.1} deg vertical half field of view \
                     minus controller.edge_margin_deg"
                )
            },
        );
        // At the goal the camera must see the landmark whole: the estimator measures the
        // final pose against the goal image, and the final rotation (to psi*) must not turn
        // the LEDs out of the image.
        let goal = &self.scenario.goal;
        let toward_landmark_deg = (-goal.y).atan2(-goal.x).to_degrees();
        let off_axis_deg =
            keepsight_geometry::wrap_angle((toward_landmark_deg - goal.psi_deg).to_radians())
                .to_degrees();
        let room_deg = half_h - half_size_deg;
        v.check(
            off_axis_deg.abs() < room_deg,
            "scenario.goal.psi_deg",
            || {
                format!(
                    "at the goal heading {} deg the landmark is {:.1} deg off the optical axis, but \
                     only {room_deg:.1} deg keep it whole in the image (half FOV {half_h:.1} deg - \
                     landmark half size {half_size_deg:.1} deg): the final rotation would turn the \
                     camera away from it; use psi_deg within ({:.1}, {:.1})",
                    goal.psi_deg,
                    off_axis_deg.abs(),
                    toward_landmark_deg - room_deg,
                    toward_landmark_deg + room_deg,
                )
            },
        );
        let phi_edge = half_h - self.controller.edge_margin_deg - half_size_deg;
        v.check(phi_edge > 2.0, "controller.edge_margin_deg", || {
            format!(
                "leaves no room to drive on the image edge: half FOV {half_h:.1} deg - margin {} deg - \
                 landmark half size {half_size_deg:.1} deg at r* = {phi_edge:.1} deg (need > 2 deg)",
                self.controller.edge_margin_deg
            )
        });
        let start = Polar::of(&self.scenario.start.to_pose());
        let facing = self.landmark().normal_w();
        let front = self.scenario.start.x * facing.x + self.scenario.start.y * facing.y;
        v.check(front > 0.05, "scenario.start", || {
            format!(
                "is behind (or in) the landmark plane (r = {:.2} m, theta = {:.1} deg); the LEDs are \
                 only seen from the side facing the goal",
                start.r_m,
                start.theta_rad.to_degrees()
            )
        });
        let sim = self.plant.kind == PlantKind::Sim;
        let emulated = self.emulated();
        v.check(
            self.controller.estimator != EstimatorKind::GroundTruth || sim,
            "controller.estimator",
            || {
                format!(
                    "\"ground-truth\" needs the simulated plant ({PLANT_SIM_SERVICE}), but plant.kind = \"motor-driver\" ({})",
                    self.plant.binary()
                )
            },
        );
        v.check(
            self.camera.backend != CameraBackend::Synthetic || sim || emulated,
            "camera.backend",
            || "\"synthetic\" renders from a simulated pose (plant-sim, or the motor emulator: motor.emulator.enabled = true); use \"device\", \"gstreamer\" or \"file\" with a motor driver".into(),
        );
        v.check(!(sim && self.motor.emulator.enabled), "motor.emulator.enabled", || {
            "the motor emulator stands in for the robot behind a motor driver: set plant.kind = \"motor-driver\"".into()
        });
        v.check(
            sim || self.scenario.timing == Timing::Realtime,
            "scenario.timing",
            || "a run over a serial link (plant.kind = \"motor-driver\") is realtime: set scenario.timing = \"realtime\"".into(),
        );
        v.check(
            !(self.camera.backend == CameraBackend::File
                && self.scenario.timing == Timing::Lockstep),
            "camera.backend",
            || {
                "\"file\" replays a recording at its own pace and cannot follow the lockstep \
                 plant; set scenario.timing = \"realtime\" to replay it"
                    .into()
            },
        );
        v.check(
            !(self.camera.backend == CameraBackend::Gstreamer
                && self.scenario.timing == Timing::Lockstep),
            "camera.backend",
            || {
                "\"gstreamer\" is a live camera on its own clock and cannot follow the lockstep \
                 plant; set scenario.timing = \"realtime\""
                    .into()
            },
        );
        v.finish()
    }
}

#[cfg(test)]
mod tests;
