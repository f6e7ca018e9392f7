//! Compute part: the per-frame work of the pipeline in one thread, on the frames of the
//! real closed loop (`keepsight-engine`: plant, synthetic camera, pose estimator, controller
//! in process, the services' own steps), timed with `Instant` per operation.

use crate::ids;
use crate::model::{Measurement, Params, Part};
use keepsight_camera::{FrameRequest, RobotMotion};
use keepsight_config::Config;
use keepsight_engine::{Engine, Message};
use keepsight_msgs::{FrameHeader, PlantState};
use keepsight_pose_estimator::PoseInput;
use keepsight_pose_estimator::eval::PoseError;
use keepsight_report::stats::NsHistogram;
use std::ops::ControlFlow;
use std::time::Instant;

/// Time per operation, ns.
#[derive(Debug, Default, Clone)]
pub struct ComputeTimes {
    /// Rendering one synthetic frame into a buffer (the camera service's work).
    pub render_frame: NsHistogram,
    /// LED detection + pose estimation on one frame (the pose estimator's work).
    pub detect_and_pose: NsHistogram,
    /// The same on a frame after `reset()`: no tracking window, the whole image searched
    /// (the estimator's start and its cost after losing the landmark).
    pub detect_and_pose_full_search: NsHistogram,
    /// The same after sleeping one camera period, as the service does between frames
    /// (caches and the idle CPU gone cold; the frame rendered just before).
    pub detect_and_pose_after_idle: NsHistogram,
    /// The very first frame of the run (cold: allocations, caches, full search), ns.
    pub detect_and_pose_first_frame_ns: Option<u64>,
    /// One controller update (the controller's work per pose).
    pub controller_step: NsHistogram,
    /// One plant integration step (mean over the steps between two frames).
    pub plant_step: NsHistogram,
    /// One CLOCK_MONOTONIC read (mean over batches of 1,000), the stamping cost.
    pub clock_read: NsHistogram,
    /// Frames whose pose was valid.
    pub valid_poses: u64,
    /// The plain OpenCV pipeline ([`crate::baseline`]) on the same frames.
    pub opencv_baseline: NsHistogram,
    /// Pose errors of keepsight's estimator on the timed frames (valid poses).
    pub keepsight_errors: Vec<PoseError>,
    /// Pose errors of the OpenCV pipeline on the same frames (poses it found).
    pub baseline_errors: Vec<PoseError>,
    /// Frames the comparison ran on.
    pub compared_frames: u64,
}

/// Times the engine's steps from the instants its messages come out: state k to frame k is
/// the render, frame k to pose k the estimate, pose k to command k the controller, and the
/// plant's integration steps between two frames.
struct StepTimer<'a> {
    t: &'a mut ComputeTimes,
    frames: u64,
    last: Instant,
    plant_steps: u64,
    last_header: Option<FrameHeader>,
    last_state: Option<PlantState>,
    /// The timed frames' render requests, for the baseline to see the same frames.
    requests: Vec<FrameRequest>,
}

impl StepTimer<'_> {
    fn on_message(&mut self, message: Message<'_>) -> ControlFlow<()> {
        let now = Instant::now();
        let elapsed_ns = (now - self.last).as_nanos() as u64;
        match message {
            Message::State(s) => {
                if s.seq >= self.frames {
                    return ControlFlow::Break(());
                }
                self.last_state = Some(*s);
                if let Some(per_step_ns) = elapsed_ns.checked_div(self.plant_steps) {
                    self.t.plant_step.record_ns(per_step_ns);
                }
                self.plant_steps = 0;
            }
            Message::Frame(h) => {
                self.t.render_frame.record_ns(elapsed_ns);
                self.last_header = Some(*h);
                if let Some(state) = &self.last_state {
                    self.requests
                        .push(FrameRequest::of_state(state, h.seq, h.capture_time_ns));
                }
            }
            Message::Pose(p) => {
                self.t.detect_and_pose.record_ns(elapsed_ns);
                self.t
                    .detect_and_pose_first_frame_ns
                    .get_or_insert(elapsed_ns);
                self.t.valid_poses += u64::from(p.valid);
                if p.valid && p.truth_valid {
                    self.t
                        .keepsight_errors
                        .push(PoseError::of(&p.pose, &p.truth));
                }
            }
            Message::Command(_) => self.t.controller_step.record_ns(elapsed_ns),
            Message::PlantStep(_) => {
                self.plant_steps += 1;
                return ControlFlow::Continue(()); // timed over the whole period
            }
            Message::Status(_) => {}
        }
        self.last = Instant::now();
        ControlFlow::Continue(())
    }
}

/// Why the compute part could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum ComputeError {
    /// The in-process loop could not be built or run.
    #[error("the in-process loop")]
    Engine(#[from] keepsight_engine::EngineError),
    /// The scenario's loop has no camera to time (ground-truth poses only).
    #[error("the scenario has no camera to time")]
    NoCamera,
    /// The camera could not render the timed frames.
    #[error("rendering a timed frame")]
    Render(#[from] keepsight_camera::CameraError),
    /// The OpenCV baseline could not be set up or failed.
    #[error("the opencv-baseline pipeline")]
    Baseline(#[from] keepsight_pose_estimator::EstimatorError),
}

/// Runs `frames` frames of `config`'s scenario in process (the engine: the services' own
/// steps) and times each operation.
pub fn measure(config: &Config, frames: u64) -> Result<ComputeTimes, ComputeError> {
    let mut config = config.clone();
    config.controller.estimator = keepsight_config::EstimatorKind::Vision;
    let mut t = ComputeTimes::default();
    let mut engine = Engine::new(&config)?;
    let intrinsics = config.camera.intrinsics();
    let w = intrinsics.width_px;
    let period_ns = config.camera.period_ns();
    let mut timer = StepTimer {
        t: &mut t,
        frames,
        last: Instant::now(),
        plant_steps: 0,
        last_header: None,
        last_state: None,
        requests: Vec::new(),
    };
    engine.run(&mut |m: Message<'_>| timer.on_message(m))?;
    let mut last_header = timer.last_header;
    let requests = std::mem::take(&mut timer.requests);
    let mut pixels = engine.last_frame().to_vec();
    let state = engine.plant().state();
    let (camera, estimator) = engine.nodes_mut();
    let camera = camera.ok_or(ComputeError::NoCamera)?;
    compare_with_baseline(&config, &mut t, camera, &requests, w)?;
    // After idling one camera period: the service's situation at 30 fps.
    let period = std::time::Duration::from_nanos(period_ns);
    for k in 0..(frames / 10).max(10) {
        let request = FrameRequest {
            seq: frames + k,
            capture_time_ns: state.time_ns,
            pose: state.pose,
            motion: RobotMotion::default(),
        };
        std::thread::sleep(period);
        let rendered = camera.render_into(&request, &mut pixels, w)?;
        let t0 = Instant::now();
        std::hint::black_box(estimator.estimate(PoseInput::Frame {
            pixels: &pixels,
            header: &rendered.header,
        }));
        t.detect_and_pose_after_idle
            .record_ns(t0.elapsed().as_nanos() as u64);
        last_header = Some(rendered.header);
    }
    // Full-image search: the last frame again, each time after forgetting the track.
    for _ in 0..(frames / 10).max(10) {
        estimator.reset();
        let Some(header) = last_header else { break };
        let t0 = Instant::now();
        std::hint::black_box(estimator.estimate(PoseInput::Frame {
            pixels: &pixels,
            header: &header,
        }));
        t.detect_and_pose_full_search
            .record_ns(t0.elapsed().as_nanos() as u64);
    }
    for _ in 0..frames.max(100) {
        let t0 = Instant::now();
        let mut acc = 0u64;
        for _ in 0..1_000 {
            acc = acc.wrapping_add(keepsight_ipc::monotonic_ns());
        }
        std::hint::black_box(acc);
        t.clock_read
            .record_ns(t0.elapsed().as_nanos() as u64 / 1_000);
    }
    Ok(t)
}

/// Renders the timed frames again (the camera is deterministic per frame) and runs the
/// OpenCV pipeline on each, timing it and recording its pose errors.
fn compare_with_baseline(
    config: &Config,
    t: &mut ComputeTimes,
    camera: &mut keepsight_camera::SyntheticCamera,
    requests: &[FrameRequest],
    stride_px: u32,
) -> Result<(), ComputeError> {
    let baseline = crate::baseline::OpenCvBaseline::new(config)?;
    let mut pixels = vec![0; stride_px as usize * config.camera.height_px as usize];
    for request in requests {
        camera.render_into(request, &mut pixels, stride_px)?;
        let t0 = Instant::now();
        let pose = baseline
            .estimate(std::hint::black_box(&pixels), stride_px as usize)
            .map_err(keepsight_pose_estimator::EstimatorError::from)?;
        t.opencv_baseline.record_ns(t0.elapsed().as_nanos() as u64);
        if let Some(pose) = pose {
            t.baseline_errors.push(PoseError::of(&pose, &request.pose));
        }
        t.compared_frames += 1;
    }
    Ok(())
}

/// The compute measurements.
pub fn measurements(t: &ComputeTimes, image: &str) -> Vec<Measurement> {
    let params = |op: &str| Params {
        op: Some(op.into()),
        image: Some(image.to_owned()),
        ..Params::default()
    };
    let ops: [(&str, &NsHistogram, &str); 8] = [
        (
            "render_frame",
            &t.render_frame,
            "synthetic camera: render one Gray8 frame (background, noise, LED spots)",
        ),
        (
            "detect_and_pose",
            &t.detect_and_pose,
            "pose estimator: LED detection, centroids, homography/IPPE pose, EKF on one frame",
        ),
        (
            "detect_and_pose_after_idle",
            &t.detect_and_pose_after_idle,
            "pose estimator after sleeping one camera period (cold caches, as in the service at 30 fps)",
        ),
        (
            "detect_and_pose_full_search",
            &t.detect_and_pose_full_search,
            "pose estimator on a frame after reset(): whole image searched, no tracking window",
        ),
        (
            "controller_step",
            &t.controller_step,
            "controller: one update from a pose",
        ),
        (
            "plant_step",
            &t.plant_step,
            "plant: one integration step (mean over the steps between two frames)",
        ),
        (
            "clock_read",
            &t.clock_read,
            "one CLOCK_MONOTONIC read (mean over 1,000): the cost of a stamp",
        ),
        (
            crate::versus::BASELINE_OP,
            &t.opencv_baseline,
            "plain OpenCV pipeline on the same frames: threshold, connectedComponentsWithStats, centroids, findHomography, decomposeHomographyMat",
        ),
    ];
    let mut v: Vec<Measurement> = ops
        .into_iter()
        .filter_map(|(op, hist, description)| {
            hist.stats().map(|stats| {
                Measurement::distribution(
                    ids::compute(op),
                    Part::Compute,
                    "ns",
                    description,
                    params(op),
                    stats,
                )
            })
        })
        .collect();
    if let Some(first_ns) = t.detect_and_pose_first_frame_ns {
        v.push(Measurement::scalar(
            ids::compute("detect_and_pose_first_frame"),
            Part::Compute,
            "ns",
            "pose estimator on the run's first frame (cold start, whole image searched)",
            params("detect_and_pose_first_frame"),
            first_ns as f64,
        ));
    }
    v.extend(crate::versus::accuracy_measurements(t, image));
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_every_operation_of_a_few_frames() {
        let config =
            keepsight_config::parse("paper.toml", crate::pipeline::PAPER_CONFIG, &[]).unwrap();
        let t = measure(&config, 5).unwrap();
        assert_eq!(t.detect_and_pose.count(), 5);
        assert_eq!(t.plant_step.count(), 4);
        assert_eq!(t.detect_and_pose_full_search.count(), 10);
        assert_eq!(t.detect_and_pose_after_idle.count(), 10);
        let m = measurements(&t, "640x480");
        assert_eq!(t.opencv_baseline.count(), 5);
        assert!(!t.keepsight_errors.is_empty() && !t.baseline_errors.is_empty());
        assert_eq!(
            m.len(),
            ids::COMPUTE_OPS.len() + 1 + crate::versus::ACCURACY_IDS.len()
        );
        assert!(m.iter().all(|x| x.is_complete()));
    }
}
