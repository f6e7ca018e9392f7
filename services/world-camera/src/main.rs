//! `keepsight-world-camera`: renders what the simulated robot's camera sees, on its own
//! clock, into a GStreamer pipeline; a run with `camera.backend = "gstreamer"` receives it
//! (see the library docs). Start it before or after the run; it joins the run once it is
//! live and ends when the run does (or on SIGINT/SIGTERM).
//!
//! ```sh
//! target/release/keepsight-world-camera configs/paper.toml --print-camera-pipeline
//! target/release/keepsight-world-camera configs/paper.toml &
//! target/release/keepsight run configs/paper.toml --set 'scenario.timing="realtime"' \
//!     --set 'camera.backend="gstreamer"' --set "camera.gstreamer.pipeline='...printed above...'"
//! ```

use anyhow::{Context, bail};
use clap::Parser;
use keepsight_camera::SyntheticCamera;
use keepsight_config::Config;
use keepsight_ipc::{Participant, RunNamespace, Subscriber, ipc_base, signals};
use keepsight_msgs::PlantState;
use keepsight_world_camera::{Tally, Ticker, rtp_udp_receiver, rtp_udp_sender, truth_topic};
use opencv::core::{CV_8UC1, Mat, Scalar, Size};
use opencv::prelude::*;
use opencv::videoio::{self, VideoWriter};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Render the landmark from the simulated robot's true pose on this process's clock and
/// stream it into a GStreamer pipeline (default: RTP raw video over UDP).
#[derive(Parser, Debug)]
#[command(name = "keepsight-world-camera", version)]
struct Args {
    /// The run's config file (camera model, landmark, synthetic camera settings, seed).
    config: PathBuf,
    /// Overrides, as for `keepsight run --set KEY=TOML_VALUE` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// The run to join (its directory name under $KEEPSIGHT_IPC_DIR); default: the only
    /// live run there.
    #[arg(long)]
    run_id: Option<String>,
    /// How long to wait for the run to be live, seconds.
    #[arg(long, default_value_t = 30.0)]
    wait_s: f64,
    /// Frame rate of this camera's own clock; default `camera.fps`.
    #[arg(long)]
    fps: Option<f64>,
    /// Where the default pipeline sends RTP: HOST:PORT.
    #[arg(long, default_value = "127.0.0.1:5600")]
    udp: String,
    /// A sending pipeline of your own, starting with `appsrc` (overrides --udp).
    #[arg(long)]
    pipeline: Option<String>,
    /// Print the `camera.gstreamer.pipeline` that receives --udp's stream, and exit.
    #[arg(long)]
    print_camera_pipeline: bool,
}

const NAME: &str = "keepsight-world-camera";

fn main() -> ExitCode {
    signals::install();
    let args = Args::parse();
    let setup = match Setup::from_args(&args) {
        Ok(setup) => setup,
        Err(e) => {
            eprintln!("{NAME}: {e:#}");
            return ExitCode::from(2);
        }
    };
    if args.print_camera_pipeline {
        println!("{}", setup.receiver);
        return ExitCode::SUCCESS;
    }
    match serve(&args, &setup) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{NAME}: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// What the arguments resolve to (bad input when they do not).
struct Setup {
    config: Config,
    fps: f64,
    sender: String,
    receiver: String,
}

impl Setup {
    fn from_args(args: &Args) -> anyhow::Result<Self> {
        let config = keepsight_config::load(&args.config, &args.overrides)?;
        truth_topic(&config).map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?;
        let fps = args.fps.unwrap_or(config.camera.fps);
        if !(fps.is_finite() && (0.1..=1000.0).contains(&fps)) {
            bail!("--fps: must be within [0.1, 1000], got {fps}");
        }
        let (host, port) = args
            .udp
            .rsplit_once(':')
            .and_then(|(h, p)| Some((h.to_owned(), p.parse::<u16>().ok()?)))
            .with_context(|| format!("--udp: `{}` is not HOST:PORT", args.udp))?;
        let (w, h) = (config.camera.width_px, config.camera.height_px);
        Ok(Setup {
            sender: args
                .pipeline
                .clone()
                .unwrap_or_else(|| rtp_udp_sender(&host, port)),
            receiver: rtp_udp_receiver(&host, port, w, h),
            config,
            fps,
        })
    }
}

/// Opens the pipeline, joins the run and streams until the run ends or a stop signal.
fn serve(args: &Args, setup: &Setup) -> anyhow::Result<()> {
    let cam = &setup.config.camera;
    let size = Size::new(cam.width_px as i32, cam.height_px as i32);
    let mut writer = VideoWriter::new_with_backend(
        &setup.sender,
        videoio::CAP_GSTREAMER,
        0,
        setup.fps,
        size,
        false,
    )
    .context("opening the sending pipeline")?;
    if !writer.is_opened()? {
        bail!(
            "--pipeline `{}`: OpenCV's GStreamer backend cannot open it (a syntax error or an \
             element whose plugin is not installed; GStreamer's warning is above)",
            setup.sender
        );
    }
    let ns = wait_for_run(args)?;
    let node = Participant::join(&ns, "world-camera")
        .with_context(|| format!("joining run {}", ns.run_id()))?;
    let topic = truth_topic(&setup.config).map_err(anyhow::Error::msg)?;
    let truth = node.polled_subscriber(topic)?;
    eprintln!(
        "{NAME}: joined run {}; rendering from {} at {} fps into `{}`",
        ns.run_id(),
        topic.name(),
        setup.fps,
        setup.sender
    );
    let mut frame =
        Mat::new_rows_cols_with_default(size.height, size.width, CV_8UC1, Scalar::all(0.0))?;
    let mut renderer = SyntheticCamera::new(&setup.config);
    let start = Instant::now();
    // keepsight starts the plant last, once the camera is ready, and the camera is ready
    // at its first frame: until the simulator publishes, the robot stands at the start.
    let at_start = PlantState {
        pose: setup.config.scenario.start.to_pose(),
        ..PlantState::default()
    };
    let tally = stream(
        &truth,
        at_start,
        &mut renderer,
        &mut frame,
        &mut writer,
        setup.fps,
    )?;
    eprintln!("{NAME}: {}", tally.line(start.elapsed().as_secs_f64()));
    Ok(())
}

/// The world's clock: at every tick, the newest true pose (`at_start` before the first)
/// rendered and written; until the truth's publisher has gone (the run ended) or a stop
/// signal.
fn stream(
    truth: &Subscriber<PlantState>,
    at_start: PlantState,
    renderer: &mut SyntheticCamera,
    frame: &mut Mat,
    writer: &mut VideoWriter,
    fps: f64,
) -> anyhow::Result<Tally> {
    let mut ticker = Ticker::new(Duration::from_secs_f64(1.0 / fps), Instant::now());
    let width = frame.cols() as u32;
    let mut tally = Tally::default();
    let mut newest: Option<PlantState> = None;
    let mut had_publisher = false;
    while !signals::stop_requested() {
        std::thread::sleep(ticker.due().saturating_duration_since(Instant::now()));
        truth.drain(|s| newest = Some(*s))?;
        let state = newest.unwrap_or(at_start);
        let now_ns = keepsight_ipc::monotonic_ns();
        renderer.step(&state, tally.sent, now_ns, frame.data_bytes_mut()?, width)?;
        writer.write(frame)?;
        tally.sent += 1;
        tally.before_truth += u64::from(newest.is_none());
        let live = truth.publisher_count() > 0;
        if had_publisher && !live {
            eprintln!("{NAME}: the run ended");
            break;
        }
        had_publisher |= live;
        tally.skipped += ticker.advance(Instant::now());
    }
    Ok(tally)
}

/// The run's namespace once it is live (has a process): `--run-id`, or the only live run
/// under the base directory; waits up to `--wait-s`.
fn wait_for_run(args: &Args) -> anyhow::Result<RunNamespace> {
    let base = ipc_base();
    let deadline = Instant::now() + Duration::from_secs_f64(args.wait_s.max(0.0));
    loop {
        let live: Vec<RunNamespace> = match &args.run_id {
            Some(id) => vec![RunNamespace::with_base(id, &base).context("--run-id")?],
            None => std::fs::read_dir(&base)
                .into_iter()
                .flatten()
                .flatten()
                .filter(|e| e.path().is_dir())
                .filter_map(|e| {
                    RunNamespace::with_base(&e.file_name().to_string_lossy(), &base).ok()
                })
                .collect(),
        }
        .into_iter()
        .filter(RunNamespace::has_alive_nodes)
        .collect();
        match live.as_slice() {
            [one] => return Ok(one.clone()),
            [] if Instant::now() < deadline && !signals::stop_requested() => {
                std::thread::sleep(Duration::from_millis(50));
            }
            [] => bail!(
                "no live keepsight run under {} within {} s",
                base.display(),
                args.wait_s
            ),
            many => bail!(
                "{} live keepsight runs under {}: pass --run-id",
                many.len(),
                base.display()
            ),
        }
    }
}
