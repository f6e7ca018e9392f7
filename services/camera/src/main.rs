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

use keepsight_camera::{DeviceSource, FileSource, SyntheticCamera};
use keepsight_config::{CameraBackend, FilePlayback, Timing};
use keepsight_ipc::{FramePublisher, Subscriber, WaitInput, Wake, monotonic_ns, try_run_wait_loop};
use keepsight_msgs::{FrameHeader, PlantState, PoseEstimate, topics};
use keepsight_runtime::{Failure, ServiceContext};
use std::ops::ControlFlow;
use std::process::ExitCode;
use std::time::{Duration, Instant};

fn main() -> ExitCode {
    keepsight_runtime::service_main(
        "keepsight-camera",
        "camera",
        "Camera service: synthetic, V4L2 device or video file",
        run,
    )
}

fn run(ctx: &ServiceContext) -> Result<(), Failure> {
    // One OpenCV thread: the camera shares the cores with the rest of the pipeline.
    opencv::core::set_num_threads(1).map_err(Failure::failed)?;
    let cfg = &ctx.config;
    let frame_bytes = cfg.camera.width_px as usize * cfg.camera.height_px as usize;
    let frames = ctx
        .participant
        .frame_publisher(topics::CAMERA_FRAME, frame_bytes)?;
    match cfg.camera.backend {
        CameraBackend::Synthetic => synthetic(ctx, &frames),
        CameraBackend::Device => device(ctx, &frames),
        CameraBackend::File => file(ctx, &frames),
    }
}

/// Renders one frame for `state` into a loaned frame (the library's camera step) and
/// publishes it.
fn render_and_publish(
    camera: &mut SyntheticCamera,
    frames: &FramePublisher,
    state: &PlantState,
    seq: u64,
    capture_time_ns: u64,
    background_dn: u8,
) -> Result<(), Failure> {
    let (w, h) = (camera.intrinsics().width_px, camera.intrinsics().height_px);
    let mut loan = frames.loan(w as usize * h as usize, background_dn)?;
    let header = camera
        .step(state, seq, capture_time_ns, loan.pixels_mut(), w)
        .map_err(Failure::failed)?;
    *loan.header_mut() = FrameHeader {
        publish_time_ns: monotonic_ns(),
        ..header
    };
    loan.send()?;
    Ok(())
}

fn synthetic(ctx: &ServiceContext, frames: &FramePublisher) -> Result<(), Failure> {
    let cfg = &ctx.config;
    let mut camera = SyntheticCamera::new(cfg);
    let background = cfg.camera.synthetic.background_dn.round().clamp(0.0, 255.0) as u8;
    let states: Subscriber<PlantState> = ctx.participant.subscriber(topics::PLANT_STATE)?;
    ctx.mark_ready();
    match cfg.scenario.timing {
        Timing::Lockstep => {
            try_run_wait_loop(&[WaitInput::new(&states)], None, |wake| {
                if wake == Wake::Data(0) {
                    let mut result = Ok(());
                    states.drain(|s| {
                        if result.is_ok() {
                            result = render_and_publish(
                                &mut camera,
                                frames,
                                s,
                                s.seq,
                                s.time_ns,
                                background,
                            );
                        }
                    })?;
                    result?;
                }
                Ok::<_, Failure>(ControlFlow::Continue(()))
            })?;
        }
        Timing::Realtime => {
            let period = Duration::from_nanos(cfg.camera.period_ns());
            let mut latest: Option<PlantState> = None;
            let mut seq = 0u64;
            try_run_wait_loop(&[], Some(period), |_| {
                states.drain(|s| latest = Some(*s))?;
                if let Some(state) = latest {
                    render_and_publish(
                        &mut camera,
                        frames,
                        &state,
                        seq,
                        monotonic_ns(),
                        background,
                    )?;
                    seq += 1;
                }
                Ok::<_, Failure>(ControlFlow::Continue(()))
            })?;
        }
    }
    Ok(())
}

/// Whether SIGINT/SIGTERM arrived (checked between blocking reads).
fn terminated(ctx: &ServiceContext) -> bool {
    ctx.participant.node().wait(Duration::ZERO).is_err()
}

/// A V4L2 camera: OpenCV decodes each frame straight into the loaned frame.
fn device(ctx: &ServiceContext, frames: &FramePublisher) -> Result<(), Failure> {
    let cfg = &ctx.config.camera;
    let mut source = DeviceSource::open(cfg).map_err(Failure::bad_input)?;
    tracing::info!(fps = source.fps(), "device opened");
    ctx.mark_ready();
    let (w, h) = (cfg.width_px, cfg.height_px);
    while !terminated(ctx) {
        let mut loan = frames.loan(w as usize * h as usize, 0)?;
        let header = source
            .read_into(loan.pixels_mut(), w, monotonic_ns())
            .map_err(Failure::failed)?;
        *loan.header_mut() = FrameHeader {
            publish_time_ns: monotonic_ns(),
            ..header
        };
        loan.send()?;
    }
    Ok(())
}

/// A recording, played at its own rate or as fast as the estimator consumes it; exits 0 at
/// the end of the file.
fn file(ctx: &ServiceContext, frames: &FramePublisher) -> Result<(), Failure> {
    let cfg = &ctx.config.camera;
    let mut source = FileSource::open(cfg).map_err(Failure::bad_input)?;
    let poses: Subscriber<PoseEstimate> = ctx.participant.subscriber(topics::VISION_POSE)?;
    let period = Duration::from_secs_f64(1.0 / source.fps().max(0.1));
    tracing::info!(fps = source.fps(), frames = ?source.frame_count(), "file opened");
    ctx.mark_ready();
    let (w, h) = (cfg.width_px, cfg.height_px);
    let mut next = Instant::now();
    loop {
        let mut loan = frames.loan(w as usize * h as usize, 0)?;
        let Some(header) = source
            .read_into(loan.pixels_mut(), w)
            .map_err(Failure::failed)?
        else {
            tracing::info!("end of file");
            return Ok(());
        };
        let seq = header.seq;
        // Capture is stamped on this host's clock (latency, pose staleness); the recording's
        // truth stays in the header's truth fields.
        *loan.header_mut() = FrameHeader {
            capture_time_ns: monotonic_ns(),
            publish_time_ns: monotonic_ns(),
            ..header
        };
        loan.send()?;
        match cfg.file.playback {
            FilePlayback::Native => {
                next += period;
                let wait = next.saturating_duration_since(Instant::now());
                if ctx.participant.node().wait(wait).is_err() {
                    return Ok(());
                }
            }
            FilePlayback::AsFastAsConsumed => {
                let wait = [WaitInput::with_deadline(&poses, Duration::from_secs(2))];
                try_run_wait_loop(&wait, None, |wake| {
                    let mut consumed = false;
                    match wake {
                        Wake::Data(_) => {
                            poses.drain(|p| consumed |= p.frame_seq >= seq)?;
                        }
                        Wake::Deadline(_) => {
                            tracing::warn!(
                                frame = seq,
                                "no pose for the frame within 2 s; playing on"
                            );
                            consumed = true;
                        }
                        Wake::PublisherDied(_) | Wake::Tick => {}
                    }
                    Ok::<_, Failure>(if consumed {
                        ControlFlow::Break(())
                    } else {
                        ControlFlow::Continue(())
                    })
                })?;
                if terminated(ctx) {
                    return Ok(());
                }
            }
        }
    }
}
