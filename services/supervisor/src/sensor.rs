//! Measurement sources of the in-process loop. The loop asks a [`Sensor`] once per camera
//! period; [`GroundTruthSensor`] projects the LEDs of the plant's true pose through the
//! pinhole camera (`controller.estimator = "ground-truth"`); [`VisionSensor`] renders the
//! frame with the synthetic camera and runs the pose estimator on it
//! (`controller.estimator = "vision"`), so a sweep exercises the whole sensing chain.

use keepsight_camera::{FrameRequest, RobotMotion, SyntheticCamera};
use keepsight_config::{Config, EstimatorKind};
use keepsight_controller::Measurement;
use keepsight_geometry::{CameraIntrinsics, Landmark};
use keepsight_msgs::PlantState;
use keepsight_pose_estimator::PoseEstimator;

/// Produces the controller's measurement for the plant state at a capture instant.
pub trait Sensor {
    /// The measurement of a frame captured at `time_s` while the plant is in `plant`.
    fn measure(&mut self, plant: &PlantState, time_s: f64) -> Measurement;

    /// The command the plant applies from `time_ns` on (drives a temporal filter, as
    /// `control/command` does in the pose-estimator service).
    fn on_command(&mut self, _v_mps: f64, _omega_radps: f64, _time_ns: u64) {}
}

/// Ideal measurements: the true pose, and u_left / u_right from the LEDs projected through
/// the camera model; invalid when any LED falls outside the image.
#[derive(Debug, Clone)]
pub struct GroundTruthSensor {
    intrinsics: CameraIntrinsics,
    landmark: Landmark,
}

impl GroundTruthSensor {
    /// The ground-truth sensor for `config`'s camera and landmark.
    pub fn new(config: &Config) -> Self {
        GroundTruthSensor {
            intrinsics: config.camera.intrinsics(),
            landmark: config.landmark(),
        }
    }
}

impl Sensor for GroundTruthSensor {
    fn measure(&mut self, plant: &PlantState, _time_s: f64) -> Measurement {
        Measurement::from_true_pose(&plant.pose, &self.intrinsics, &self.landmark)
    }
}

/// The real sensing chain in process: a synthetic frame rendered from the true pose, LED
/// detection and pose estimation on it, exactly as the camera and estimator services do.
pub struct VisionSensor {
    camera: SyntheticCamera,
    estimator: PoseEstimator,
    intrinsics: CameraIntrinsics,
    seq: u64,
}

impl VisionSensor {
    /// The vision sensor for `config` (goal features from the camera model or the config's
    /// goal-features file).
    pub fn new(config: &Config) -> Result<Self, SensorUnavailable> {
        Ok(VisionSensor {
            camera: SyntheticCamera::new(config),
            estimator: PoseEstimator::new(config).map_err(|e| SensorUnavailable(e.to_string()))?,
            intrinsics: config.camera.intrinsics(),
            seq: 0,
        })
    }
}

impl Sensor for VisionSensor {
    fn measure(&mut self, plant: &PlantState, time_s: f64) -> Measurement {
        let request = FrameRequest {
            seq: self.seq,
            capture_time_ns: (time_s * 1e9).round() as u64,
            pose: plant.pose,
            motion: RobotMotion {
                v_mps: plant.v_mps,
                omega_radps: plant.omega_radps,
            },
        };
        self.seq += 1;
        let (frame, pixels) = self.camera.render_owned(&request);
        let pose = self.estimator.estimate(pixels, &frame.header);
        Measurement::from_pose_estimate(&pose, &self.intrinsics)
    }

    fn on_command(&mut self, v_mps: f64, omega_radps: f64, time_ns: u64) {
        self.estimator.on_command(v_mps, omega_radps, time_ns);
    }
}

/// The configured sensor cannot be built (e.g. an unreadable goal-features file).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("cannot build the measurement model: {0}")]
pub struct SensorUnavailable(pub String);

/// The sensor `config.controller.estimator` asks for.
pub fn sensor_for(config: &Config) -> Result<Box<dyn Sensor + Send>, SensorUnavailable> {
    match config.controller.estimator {
        EstimatorKind::GroundTruth => Ok(Box::new(GroundTruthSensor::new(config))),
        EstimatorKind::Vision => Ok(Box::new(VisionSensor::new(config)?)),
    }
}
