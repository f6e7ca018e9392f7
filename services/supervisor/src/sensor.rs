//! Measurement sources of the in-process loop. The loop asks a [`Sensor`] once per camera
//! period; [`GroundTruthSensor`] projects the LEDs of the plant's true pose through the
//! pinhole camera (`controller.estimator = "ground-truth"`). A vision sensor (render a
//! frame, run the estimator, map its `PoseEstimate` with
//! `Measurement::from_pose_estimate`) plugs in here too.

use keepsight_config::{Config, EstimatorKind};
use keepsight_controller::Measurement;
use keepsight_geometry::{CameraIntrinsics, Landmark};
use keepsight_msgs::PlantState;

/// Produces the controller's measurement for the plant state at a capture instant.
pub trait Sensor {
    /// The measurement of a frame captured at `time_s` while the plant is in `plant`.
    fn measure(&mut self, plant: &PlantState, time_s: f64) -> Measurement;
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

/// `controller.estimator` names a sensor this build cannot run in process.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "\"{0}\" is not available for in-process simulation yet; use --set controller.estimator=\"ground-truth\""
)]
pub struct SensorUnavailable(pub &'static str);

/// The sensor `config.controller.estimator` asks for.
pub fn sensor_for(config: &Config) -> Result<Box<dyn Sensor + Send>, SensorUnavailable> {
    match config.controller.estimator {
        EstimatorKind::GroundTruth => Ok(Box::new(GroundTruthSensor::new(config))),
        EstimatorKind::Vision => Err(SensorUnavailable("vision")),
    }
}
