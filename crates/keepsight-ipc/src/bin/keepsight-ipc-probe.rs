//! `keepsight-ipc-probe`: publishes or subscribes to one keepsight topic in a run namespace
//! with deterministic test patterns, verifying on receipt that every field arrived
//! bit-exact. Used by the IPC crate's multi-process tests and handy for checking a
//! machine's shared-memory setup by hand:
//!
//! ```text
//! keepsight-ipc-probe --run-id demo subscribe vision/pose --count 10 &
//! keepsight-ipc-probe --run-id demo publish vision/pose --count 10
//! ```

use clap::{Parser, Subcommand};
use iceoryx2::prelude::ZeroCopySend;
use keepsight_ipc::{LoopExit, Participant, RunNamespace, WaitInput, Wake, run_wait_loop};
use keepsight_msgs::topics::{Topic, TopicId, TopicInfo};
use keepsight_msgs::*;
use std::ops::ControlFlow;
use std::time::Duration;

#[derive(Parser)]
#[command(about = "Publish or verify deterministic test messages on a keepsight topic")]
struct Cli {
    /// Run namespace to join.
    #[arg(long)]
    run_id: String,
    /// Seed of the test pattern (both sides must agree).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Publish `count` pattern messages, `interval_ms` apart.
    Publish {
        topic: String,
        #[arg(long, default_value_t = 10)]
        count: u64,
        #[arg(long, default_value_t = 5)]
        interval_ms: u64,
        /// Keep the publisher alive this long after the last message.
        #[arg(long, default_value_t = 0)]
        linger_ms: u64,
    },
    /// Wait on the listener and verify messages until `count` arrived.
    Subscribe {
        topic: String,
        #[arg(long, default_value_t = 10)]
        count: u64,
        #[arg(long, default_value_t = 10_000)]
        timeout_ms: u64,
    },
    /// Open `vision/pose` with a type of the same name but another layout.
    SubscribeMismatched,
    /// Print the shared memory each topic takes with one publisher and one subscriber.
    Footprint,
}

/// Deterministic, field-covering test content for a message type.
trait Pattern: Sized + Copy + PartialEq + core::fmt::Debug + ZeroCopySend + 'static {
    fn pattern(seed: u64, seq: u64) -> Self;
    fn seq_of(&self) -> u64;
}

fn f(seed: u64, seq: u64, k: u64) -> f64 {
    (seed as f64) * 1000.0 + (seq as f64) + (k as f64) * 0.125 + 1.0 / 3.0
}

fn pose(seed: u64, seq: u64, k: u64) -> Pose2 {
    Pose2 {
        x_m: f(seed, seq, k),
        y_m: -f(seed, seq, k + 1),
        psi_rad: f(seed, seq, k + 2) * 1e-3,
    }
}

fn pick<T: Copy>(all: &[T], i: u64) -> T {
    all[(i as usize) % all.len()]
}

impl Pattern for PoseEstimate {
    fn pattern(seed: u64, seq: u64) -> Self {
        let mut leds = [[0f32; 2]; 4];
        for (i, l) in leds.iter_mut().enumerate() {
            *l = [seq as f32 + i as f32 * 0.25, seed as f32 - i as f32 * 0.5];
        }
        PoseEstimate {
            frame_seq: seq,
            capture_time_ns: seed << 32 | seq,
            publish_time_ns: (seed << 32 | seq) + 17,
            valid: seq.is_multiple_of(2),
            reason: pick(PoseInvalidReason::ALL, seq),
            pose: pose(seed, seq, 0),
            r_m: f(seed, seq, 3),
            theta_rad: f(seed, seq, 4),
            phi_rad: f(seed, seq, 5),
            u_left_px: f(seed, seq, 6),
            u_right_px: f(seed, seq, 7),
            leds_found: (seq % 5) as u32,
            leds_px: leds,
            reprojection_error_px: f(seed, seq, 8),
            truth: pose(seed, seq, 9),
            truth_valid: seq.is_multiple_of(3),
        }
    }
    fn seq_of(&self) -> u64 {
        self.frame_seq
    }
}

impl Pattern for VelocityCommand {
    fn pattern(seed: u64, seq: u64) -> Self {
        VelocityCommand {
            seq,
            source_frame_seq: seq + 1,
            source_capture_time_ns: seed << 32 | seq,
            source_pose_time_ns: (seed << 32 | seq) + 3,
            publish_time_ns: (seed << 32 | seq) + 5,
            v_mps: f(seed, seq, 0),
            omega_radps: -f(seed, seq, 1),
            mode: pick(ControlMode::ALL, seq),
            direction: pick(Direction::ALL, seq),
        }
    }
    fn seq_of(&self) -> u64 {
        self.seq
    }
}

impl Pattern for PlantState {
    fn pattern(seed: u64, seq: u64) -> Self {
        PlantState {
            seq,
            time_ns: seed << 32 | seq,
            pose: pose(seed, seq, 0),
            v_mps: f(seed, seq, 3),
            omega_radps: f(seed, seq, 4),
            watchdog: pick(WatchdogState::ALL, seq),
            applied_command_seq: seq + 2,
            applied_source_frame_seq: seq + 3,
            applied_source_capture_time_ns: seq + 4,
            applied_command_publish_time_ns: seq + 5,
            applied_time_ns: seq + 6,
            path_length_m: f(seed, seq, 5),
            pose_source: pick(PoseSource::ALL, seq),
            link: pick(DriveLink::ALL, seq + 1),
            link_outages: seq as u32,
        }
    }
    fn seq_of(&self) -> u64 {
        self.seq
    }
}

impl Pattern for ControlStatus {
    fn pattern(seed: u64, seq: u64) -> Self {
        ControlStatus {
            time_ns: seed << 32 | seq,
            mode: pick(ControlMode::ALL, seq),
            direction: pick(Direction::ALL, seq),
            goal_reached: seq % 2 == 1,
            fault: pick(ControllerFault::ALL, seq),
            e_r_m: f(seed, seq, 0),
            e_theta_rad: f(seed, seq, 1),
            e_psi_rad: f(seed, seq, 2),
            poses_processed: seq * 3,
            mode_switches: seq * 7,
            last_frame_seq: seq,
        }
    }
    fn seq_of(&self) -> u64 {
        self.time_ns & 0xffff_ffff
    }
}

const FRAME_W: u32 = 640;
const FRAME_H: u32 = 480;

fn frame_header(seed: u64, seq: u64) -> FrameHeader {
    FrameHeader {
        seq,
        capture_time_ns: seed << 32 | seq,
        publish_time_ns: (seed << 32 | seq) + 11,
        width_px: FRAME_W,
        height_px: FRAME_H,
        stride_bytes: FRAME_W,
        pixel_format: PixelFormat::Gray8,
        truth: pose(seed, seq, 0),
        truth_valid: true,
        plant_state_seq: seq + 9,
    }
}

fn frame_byte(seed: u64, seq: u64, i: usize) -> u8 {
    ((i as u64).wrapping_mul(2_654_435_761) ^ seed.wrapping_mul(31) ^ seq.wrapping_mul(131)) as u8
}

fn main() {
    let cli = Cli::parse();
    let code = match run(&cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("keepsight-ipc-probe: {e}");
            3
        }
    };
    std::process::exit(code);
}

fn run(cli: &Cli) -> Result<(), Box<dyn std::error::Error>> {
    let ns = RunNamespace::new(&cli.run_id)?;
    if matches!(cli.command, Command::Footprint) {
        return footprint_in_fresh(&ns);
    }
    let me = Participant::join(&ns, &format!("probe-{}", std::process::id()))?;
    match &cli.command {
        Command::Publish {
            topic,
            count,
            interval_ms,
            linger_ms,
        } => {
            let interval = Duration::from_millis(*interval_ms);
            let linger = Duration::from_millis(*linger_ms);
            let (seed, n) = (cli.seed, *count);
            match topic_id(topic)? {
                TopicId::VisionPose => {
                    publish(&me, topics::VISION_POSE, seed, n, interval, linger)?
                }
                TopicId::ControlCommand => {
                    publish(&me, topics::CONTROL_COMMAND, seed, n, interval, linger)?
                }
                TopicId::PlantState => {
                    publish(&me, topics::PLANT_STATE, seed, n, interval, linger)?
                }
                TopicId::ControlStatus => {
                    publish(&me, topics::CONTROL_STATUS, seed, n, interval, linger)?
                }
                TopicId::CameraFrame => {
                    let publisher =
                        me.frame_publisher(topics::CAMERA_FRAME, (FRAME_W * FRAME_H) as usize)?;
                    println!("ready");
                    for seq in 0..*count {
                        let mut loan = publisher.loan((FRAME_W * FRAME_H) as usize, 0)?;
                        *loan.header_mut() = frame_header(cli.seed, seq);
                        for (i, b) in loan.pixels_mut().iter_mut().enumerate() {
                            *b = frame_byte(cli.seed, seq, i);
                        }
                        loan.send()?;
                        std::thread::sleep(interval);
                    }
                    println!("published {count}");
                    std::thread::sleep(linger);
                }
            }
            Ok(())
        }
        Command::Subscribe {
            topic,
            count,
            timeout_ms,
        } => {
            let timeout = Duration::from_millis(*timeout_ms);
            let (seed, n) = (cli.seed, *count);
            let (received, wakes) = match topic_id(topic)? {
                TopicId::VisionPose => verify(&me, topics::VISION_POSE, seed, n, timeout)?,
                TopicId::ControlCommand => verify(&me, topics::CONTROL_COMMAND, seed, n, timeout)?,
                TopicId::PlantState => verify(&me, topics::PLANT_STATE, seed, n, timeout)?,
                TopicId::ControlStatus => verify(&me, topics::CONTROL_STATUS, seed, n, timeout)?,
                TopicId::CameraFrame => verify_frames(&me, topics::CAMERA_FRAME, seed, n, timeout)?,
            };
            println!("verified {received} wakes {wakes}");
            Ok(())
        }
        Command::Footprint => unreachable!("handled above"),
        Command::SubscribeMismatched => {
            #[derive(Debug, Clone, Copy, ZeroCopySend)]
            #[repr(C)]
            #[type_name("keepsight::PoseEstimate_v1")]
            struct OtherLayout {
                frame_seq: u64,
            }
            let pose = topics::VISION_POSE;
            let other = Topic::<OtherLayout>::new(pose.name(), pose.qos(), pose.policy());
            let _sub = me.subscriber(other)?;
            Err("opened a topic with a mismatched layout without error".into())
        }
    }
}

/// The pipeline topic named `name`, or an error listing them.
fn topic_id(name: &str) -> Result<TopicId, Box<dyn std::error::Error>> {
    topics::by_name(name).map(|t| t.id).ok_or_else(|| {
        format!(
            "unknown topic `{name}` (topics: {})",
            topics::names().join(", ")
        )
        .into()
    })
}

fn publish<T: Pattern>(
    me: &Participant,
    topic: Topic<T>,
    seed: u64,
    count: u64,
    interval: Duration,
    linger: Duration,
) -> Result<(), Box<dyn std::error::Error>> {
    let publisher = me.publisher(topic)?;
    println!("ready");
    for seq in 0..count {
        publisher.send(T::pattern(seed, seq))?;
        std::thread::sleep(interval);
    }
    println!("published {count}");
    std::thread::sleep(linger);
    Ok(())
}

/// Blocks on `source` until `count` messages arrived or `check` reports a failure;
/// `check` receives every wake-up's new messages and adds them to `received`. Returns
/// (received, wakes).
fn receive_until(
    source: &dyn keepsight_ipc::Wakeable,
    what: &str,
    count: u64,
    timeout: Duration,
    mut check: impl FnMut(&mut u64) -> Option<String>,
) -> Result<(u64, u64), Box<dyn std::error::Error>> {
    println!("ready");
    let mut received = 0;
    let mut wakes = 0;
    let mut failure: Option<String> = None;
    let exit = run_wait_loop(
        &[WaitInput::with_deadline((), source, timeout)],
        None,
        |wake| {
            match wake {
                Wake::Data(()) => {
                    wakes += 1;
                    failure = check(&mut received);
                }
                Wake::Deadline(()) => failure = Some(format!("timed out after {received} {what}")),
                Wake::PublisherDied(()) | Wake::Tick | Wake::Rehearse(()) => {}
            }
            if failure.is_some() || received >= count {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        },
    )?;
    if let Some(f) = failure {
        return Err(f.into());
    }
    if exit == LoopExit::Terminated {
        return Err("terminated by signal".into());
    }
    Ok((received, wakes))
}

/// Waits on the listener until `count` verified messages arrived; returns (received, wakes).
fn verify<T: Pattern>(
    me: &Participant,
    topic: Topic<T>,
    seed: u64,
    count: u64,
    timeout: Duration,
) -> Result<(u64, u64), Box<dyn std::error::Error>> {
    let sub = me.subscriber(topic)?;
    receive_until(&sub, "messages", count, timeout, |received| {
        let mut failure = None;
        let drained = sub.drain(|m| {
            let expected = T::pattern(seed, m.seq_of());
            if *m != expected && failure.is_none() {
                failure = Some(format!("got {m:?}, expected {expected:?}"));
            }
            *received += 1;
        });
        drained.err().map(|e| e.to_string()).or(failure)
    })
}

/// Waits until `count` verified frames arrived (latest only); returns (received, wakes).
fn verify_frames(
    me: &Participant,
    topic: Topic<[u8]>,
    seed: u64,
    count: u64,
    timeout: Duration,
) -> Result<(u64, u64), Box<dyn std::error::Error>> {
    let sub = me.frame_subscriber(topic)?;
    receive_until(&sub, "frames", count, timeout, |received| {
        let frame = match sub.latest() {
            Ok(Some(frame)) => frame,
            Ok(None) => return None,
            Err(e) => return Some(e.to_string()),
        };
        *received += 1;
        let h = *frame.header();
        let expected = frame_header(seed, h.seq);
        if h != expected {
            Some(format!("header {h:?}, expected {expected:?}"))
        } else if frame.pixels().len() != h.payload_len() {
            Some(format!("payload of {} bytes", frame.pixels().len()))
        } else {
            frame
                .pixels()
                .iter()
                .enumerate()
                .position(|(i, &b)| b != frame_byte(seed, h.seq, i))
                .map(|i| format!("frame {} differs at byte {i}", h.seq))
        }
    })
}

fn shm_bytes(ns: &RunNamespace) -> std::collections::BTreeMap<String, u64> {
    ns.leftovers()
        .into_iter()
        .filter(|p| p.starts_with(keepsight_ipc::SHM_DIR))
        .filter_map(|p| Some((p.display().to_string(), std::fs::metadata(&p).ok()?.len())))
        .collect()
}

/// Measures the footprint in `ns`, which must be unused (the measurement is what the topics
/// add), and removes the namespace afterwards, so nothing is left behind.
fn footprint_in_fresh(ns: &RunNamespace) -> Result<(), Box<dyn std::error::Error>> {
    if !ns.leftovers().is_empty() {
        return Err(format!(
            "run id `{}` is in use (shared memory or root directory exists); footprint needs an unused run id",
            ns.run_id()
        )
        .into());
    }
    let me = Participant::join(ns, &format!("probe-{}", std::process::id()))?;
    let result = footprint(ns, &me);
    drop(me);
    ns.remove_all()?;
    result
}

/// Opens each topic with one publisher and one subscriber and reports the shared memory that
/// added (file sizes in /dev/shm; pages are only touched when written).
fn footprint(ns: &RunNamespace, me: &Participant) -> Result<(), Box<dyn std::error::Error>> {
    println!("| topic | payload | chunks per publisher | shared memory (1 pub + 1 sub) |");
    println!("|---|---|---|---|");
    let measure = |topic: TopicInfo,
                   payload: String,
                   open: &dyn Fn() -> Result<Box<dyn std::any::Any>, keepsight_ipc::IpcError>|
     -> Result<(), Box<dyn std::error::Error>> {
        let before = shm_bytes(ns);
        let ports = open()?;
        let after = shm_bytes(ns);
        let added: u64 = after
            .iter()
            .filter(|(k, _)| !before.contains_key(*k))
            .map(|(_, v)| v)
            .sum();
        drop(ports);
        println!(
            "| `{}` | {payload} | {} | {:.1} KiB |",
            topic.name,
            topic.qos.chunks_per_publisher(),
            added as f64 / 1024.0
        );
        Ok(())
    };
    fn pair<T: Pattern>(
        me: &Participant,
        topic: Topic<T>,
    ) -> Result<Box<dyn std::any::Any>, keepsight_ipc::IpcError> {
        Ok(Box::new((me.publisher(topic)?, me.subscriber(topic)?)))
    }
    let info = |id: TopicId| {
        topics::all()
            .into_iter()
            .find(|t| t.id == id)
            .expect("every id is in the table")
    };
    let frame = (FRAME_W * FRAME_H) as usize;
    measure(
        info(TopicId::CameraFrame),
        format!(
            "{frame} B frame + {} B header",
            core::mem::size_of::<keepsight_msgs::FrameUserHeader>()
        ),
        &|| {
            Ok(Box::new((
                me.frame_publisher(topics::CAMERA_FRAME, frame)?,
                me.frame_subscriber(topics::CAMERA_FRAME)?,
            )))
        },
    )?;
    measure(
        info(TopicId::VisionPose),
        format!("{} B", core::mem::size_of::<PoseEstimate>()),
        &|| pair(me, topics::VISION_POSE),
    )?;
    measure(
        info(TopicId::ControlCommand),
        format!("{} B", core::mem::size_of::<VelocityCommand>()),
        &|| pair(me, topics::CONTROL_COMMAND),
    )?;
    measure(
        info(TopicId::PlantState),
        format!("{} B", core::mem::size_of::<PlantState>()),
        &|| pair(me, topics::PLANT_STATE),
    )?;
    measure(
        info(TopicId::ControlStatus),
        format!("{} B", core::mem::size_of::<ControlStatus>()),
        &|| pair(me, topics::CONTROL_STATUS),
    )?;
    Ok(())
}
