//! The services the supervisor runs, their binaries and start order: the four of every run,
//! and the motor emulator of a run on the serial path without hardware.

use keepsight_config::{Config, RestartConfig};

/// A service of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ServiceKind {
    /// `keepsight-link`: the run's link to other hosts (`link.enabled`).
    Link,
    /// `keepsight-controller`.
    Controller,
    /// `keepsight-pose-estimator`.
    PoseEstimator,
    /// `keepsight-camera`.
    Camera,
    /// `keepsight-motor-emulator`: the motor controller and robot on a pseudo-terminal,
    /// behind the motor driver (`motor.emulator.enabled`).
    MotorEmulator,
    /// `keepsight-plant-sim` or the configured motor driver (`plant.service`).
    Plant,
}

impl ServiceKind {
    /// Start order: consumers first, the plant (which starts the clock) last, so no message
    /// of the run is lost and lockstep runs are deterministic.
    /// The emulator starts before the driver, which opens its port.
    /// The link starts first, so the other host's samples cross from the start.
    pub const ALL: [ServiceKind; 6] = [
        ServiceKind::Link,
        ServiceKind::Controller,
        ServiceKind::PoseEstimator,
        ServiceKind::Camera,
        ServiceKind::MotorEmulator,
        ServiceKind::Plant,
    ];

    /// The services a run of `config` starts on this host, in start order: those of
    /// `supervisor.services` (all when unset; the emulator goes with the plant), and the link
    /// when it is enabled.
    pub fn of_run(config: &Config) -> Vec<ServiceKind> {
        Self::ALL
            .into_iter()
            .filter(|&s| match s {
                ServiceKind::Link => config.link.enabled,
                ServiceKind::MotorEmulator => config.emulated() && config.supervisor.runs("plant"),
                other => config.supervisor.runs(other.name()),
            })
            .collect()
    }

    /// Whether this service may start together with its neighbours in the start order (the
    /// consumers controller, estimator and camera: none needs another one's ports first).
    pub const fn starts_with_neighbours(self) -> bool {
        matches!(
            self,
            ServiceKind::Controller | ServiceKind::PoseEstimator | ServiceKind::Camera
        )
    }

    /// Name used on the command line (`--fault`), in logs and as the iceoryx2 node name.
    pub const fn name(self) -> &'static str {
        match self {
            ServiceKind::Link => "link",
            ServiceKind::Controller => "controller",
            ServiceKind::PoseEstimator => "pose-estimator",
            ServiceKind::Camera => "camera",
            ServiceKind::MotorEmulator => "motor-emulator",
            ServiceKind::Plant => "plant",
        }
    }

    /// Parses a service name (`plant-sim` is accepted for `plant`).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "plant-sim" => Some(ServiceKind::Plant),
            _ => Self::ALL.into_iter().find(|s| s.name() == name),
        }
    }

    /// The executable to start.
    pub fn binary(self, config: &Config) -> String {
        match self {
            ServiceKind::Link => "keepsight-link".into(),
            ServiceKind::Controller => "keepsight-controller".into(),
            ServiceKind::PoseEstimator => "keepsight-pose-estimator".into(),
            ServiceKind::Camera => "keepsight-camera".into(),
            ServiceKind::MotorEmulator => "keepsight-motor-emulator".into(),
            ServiceKind::Plant => config.plant.binary().to_owned(),
        }
    }

    /// Restart settings from `[supervisor.restart]`.
    pub fn restart(self, config: &Config) -> &RestartConfig {
        let r = &config.supervisor.restart;
        match self {
            ServiceKind::Link => &r.link,
            ServiceKind::Controller => &r.controller,
            ServiceKind::PoseEstimator => &r.pose_estimator,
            ServiceKind::Camera => &r.camera,
            // The emulator is the robot: it shares the plant's restart settings.
            ServiceKind::MotorEmulator | ServiceKind::Plant => &r.plant,
        }
    }
}

pub use keepsight_runtime::locate_binary;
