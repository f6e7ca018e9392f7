//! `keepsight-camera`: publishes `camera/frame` zero-copy from one of three backends.
//!
//! - `synthetic`: renders the LEDs from the plant's true pose (`plant/state`) straight into
//!   the loaned shared-memory frame. Lockstep: one frame per published state (frame seq =
//!   state seq, capture time = plant time). Realtime: one frame per camera period on the wall
//!   clock, from the newest state.
//! - `device`: a V4L2 camera through OpenCV, converted to Gray8 into the loaned frame.
//! - `file`: a video file or image sequence, at its own rate or as fast as consumed.
//!
//! `publish_time_ns` is always CLOCK_MONOTONIC, so per-hop latency is measurable in both
//! timing modes.

use clap::Parser;
use keepsight_camera::{FrameRequest, RobotMotion, SyntheticCamera};
use keepsight_config::{CameraBackend, Timing};
use keepsight_ipc::{
    FramePublisher, IpcError, Subscriber, WaitInput, Wake, monotonic_ns, run_wait_loop,
};
use keepsight_msgs::{FrameHeader, PlantState, topics};
use keepsight_runtime::{ServiceArgs, ServiceContext, fail};
use std::ops::ControlFlow;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "keepsight-camera",
    version,
    about = "Camera service: synthetic, V4L2 device or video file"
)]
struct Cli {
    #[command(flatten)]
    service: ServiceArgs,
}

/// Failures of the camera service.
#[derive(Debug)]
enum ServiceError {
    Ipc(IpcError),
    Camera(keepsight_camera::CameraError),
}

impl std::fmt::Display for ServiceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ServiceError::Ipc(e) => e.fmt(f),
            ServiceError::Camera(e) => e.fmt(f),
        }
    }
}

impl From<IpcError> for ServiceError {
    fn from(e: IpcError) -> Self {
        ServiceError::Ipc(e)
    }
}

impl From<keepsight_camera::CameraError> for ServiceError {
    fn from(e: keepsight_camera::CameraError) -> Self {
        ServiceError::Camera(e)
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let ctx = keepsight_runtime::start("camera", &cli.service);
    match run(&ctx) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail("camera", &e),
    }
}

fn run(ctx: &ServiceContext) -> Result<(), ServiceError> {
    let cfg = &ctx.config;
    let frame_bytes = cfg.camera.width_px as usize * cfg.camera.height_px as usize;
    let frames = ctx
        .participant
        .frame_publisher(topics::CAMERA_FRAME, frame_bytes)?;
    match cfg.camera.backend {
        CameraBackend::Synthetic => synthetic(ctx, &frames),
        CameraBackend::Device => keepsight_camera_wiring::device(ctx, &frames),
        CameraBackend::File => keepsight_camera_wiring::file(ctx, &frames),
    }
}

/// Renders one frame for `state` into a loaned frame and publishes it.
fn render_and_publish(
    camera: &mut SyntheticCamera,
    frames: &FramePublisher,
    state: &PlantState,
    seq: u64,
    capture_time_ns: u64,
    background_dn: u8,
) -> Result<(), ServiceError> {
    let (w, h) = (camera.intrinsics().width_px, camera.intrinsics().height_px);
    let mut loan = frames.loan(w as usize * h as usize, background_dn)?;
    let request = FrameRequest {
        seq,
        capture_time_ns,
        pose: state.pose,
        motion: RobotMotion {
            v_mps: state.v_mps,
            omega_radps: state.omega_radps,
        },
    };
    let rendered = camera.render_into(&request, loan.pixels_mut(), w)?;
    let header = loan.header_mut();
    *header = rendered.header;
    header.plant_state_seq = state.seq;
    header.publish_time_ns = monotonic_ns();
    loan.send()?;
    Ok(())
}

fn synthetic(ctx: &ServiceContext, frames: &FramePublisher) -> Result<(), ServiceError> {
    let cfg = &ctx.config;
    let mut camera = SyntheticCamera::new(cfg);
    let background = cfg.camera.synthetic.background_dn.round().clamp(0.0, 255.0) as u8;
    let states: Subscriber<PlantState> = ctx.participant.subscriber(topics::PLANT_STATE)?;
    ctx.mark_ready();
    let mut error = None;
    let mut seq = 0u64;
    let mut on_result = |r: Result<(), ServiceError>| match r {
        Ok(()) => ControlFlow::Continue(()),
        Err(e) => {
            error = Some(e);
            ControlFlow::Break(())
        }
    };
    match cfg.scenario.timing {
        Timing::Lockstep => {
            run_wait_loop(&[WaitInput::new(&states)], None, |wake| {
                if wake != Wake::Data(0) {
                    return ControlFlow::Continue(());
                }
                let mut r = Ok(());
                let drained = states.drain(|s| {
                    if r.is_ok() {
                        r = render_and_publish(
                            &mut camera,
                            frames,
                            s,
                            s.seq,
                            s.time_ns,
                            background,
                        );
                    }
                });
                on_result(drained.map_err(ServiceError::from).and(r))
            })?;
        }
        Timing::Realtime => {
            let period = Duration::from_nanos(cfg.camera.period_ns());
            let mut latest: Option<PlantState> = None;
            run_wait_loop(&[], Some(period), |_| {
                let r = states
                    .drain(|s| latest = Some(*s))
                    .map_err(ServiceError::from)
                    .and_then(|_| {
                        let Some(state) = latest else { return Ok(()) };
                        let r = render_and_publish(
                            &mut camera,
                            frames,
                            &state,
                            seq,
                            monotonic_ns(),
                            background,
                        );
                        seq += 1;
                        r
                    });
                on_result(r)
            })?;
        }
    }
    error.map_or(Ok(()), Err)
}

/// Device and file backends: OpenCV decodes straight into the loaned frame (Gray8).
mod keepsight_camera_wiring {
    use super::*;
    use keepsight_camera::{DeviceSource, FileSource};
    use keepsight_config::FilePlayback;
    use keepsight_msgs::PoseEstimate;

    /// Opening the source failed: a config problem (path), reported with exit code 2.
    fn bad_input(e: keepsight_camera::CameraError) -> ! {
        eprintln!("keepsight-camera: {e}");
        std::process::exit(keepsight_runtime::EXIT_BAD_INPUT.into());
    }

    /// Whether SIGINT/SIGTERM arrived (checked between blocking reads).
    fn terminated(ctx: &ServiceContext) -> bool {
        ctx.participant.node().wait(Duration::ZERO).is_err()
    }

    pub fn device(ctx: &ServiceContext, frames: &FramePublisher) -> Result<(), ServiceError> {
        let cfg = &ctx.config.camera;
        let mut source = DeviceSource::open(cfg).unwrap_or_else(|e| bad_input(e));
        tracing::info!(fps = source.fps(), "device opened");
        ctx.mark_ready();
        let (w, h) = (cfg.width_px, cfg.height_px);
        while !terminated(ctx) {
            let mut loan = frames.loan(w as usize * h as usize, 0)?;
            let header = source.read_into(loan.pixels_mut(), w, monotonic_ns())?;
            *loan.header_mut() = FrameHeader {
                publish_time_ns: monotonic_ns(),
                ..header
            };
            loan.send()?;
        }
        Ok(())
    }

    pub fn file(ctx: &ServiceContext, frames: &FramePublisher) -> Result<(), ServiceError> {
        let cfg = &ctx.config.camera;
        let mut source = FileSource::open(cfg).unwrap_or_else(|e| bad_input(e));
        let poses: Subscriber<PoseEstimate> = ctx.participant.subscriber(topics::VISION_POSE)?;
        let period = Duration::from_secs_f64(1.0 / source.fps().max(0.1));
        tracing::info!(fps = source.fps(), frames = ?source.frame_count(), "file opened");
        ctx.mark_ready();
        let (w, h) = (cfg.width_px, cfg.height_px);
        let mut next = std::time::Instant::now();
        loop {
            let mut loan = frames.loan(w as usize * h as usize, 0)?;
            let Some(header) = source.read_into(loan.pixels_mut(), w)? else {
                tracing::info!("end of file");
                return Ok(());
            };
            let seq = header.seq;
            // Capture is stamped on this host's clock (latency, pose staleness); the
            // recording's own time and truth stay in the header's truth fields.
            *loan.header_mut() = FrameHeader {
                capture_time_ns: monotonic_ns(),
                publish_time_ns: monotonic_ns(),
                ..header
            };
            loan.send()?;
            match cfg.file.playback {
                FilePlayback::Native => {
                    next += period;
                    let wait = next.saturating_duration_since(std::time::Instant::now());
                    if ctx.participant.node().wait(wait).is_err() {
                        return Ok(());
                    }
                }
                FilePlayback::AsFastAsConsumed => {
                    let mut consumed = false;
                    run_wait_loop(
                        &[WaitInput::with_deadline(&poses, Duration::from_secs(2))],
                        None,
                        |wake| {
                            if let Wake::Data(_) = wake {
                                let _ = poses.drain(|p| consumed |= p.frame_seq >= seq);
                            } else if let Wake::Deadline(_) = wake {
                                tracing::warn!(
                                    frame = seq,
                                    "no pose for the frame within 2 s; playing on"
                                );
                                consumed = true;
                            }
                            if consumed {
                                ControlFlow::Break(())
                            } else {
                                ControlFlow::Continue(())
                            }
                        },
                    )?;
                    if terminated(ctx) {
                        return Ok(());
                    }
                }
            }
        }
    }
}
