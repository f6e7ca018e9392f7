//! Runs the real pose-estimator and controller processes in a fresh run namespace and feeds
//! them recorded frames in lockstep: frame k is published, then its pose and its command are
//! awaited before frame k+1, so each process sees its inputs in the recorded order. With
//! `--record`, the replay itself is recorded by the same capture as a run (and frame k+1
//! waits until the recorder has taken frame k, so the new file has every frame).

use foxglove::Decode;
use foxglove::messages as fg;
use keepsight_ipc::{Credentials, Participant, RunNamespace, RunToken, Subscriber};
use keepsight_mcap::{Capture, CaptureRequest, Channel, RecordingFile, raw};
use keepsight_msgs::{
    ControlStatus, FrameHeader, PoseEstimate, RecorderAck, VelocityCommand, topics,
};
use keepsight_runtime::process::{self, Launch};
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

/// How long one frame's pose or command may take.
const STEP_TIMEOUT: Duration = Duration::from_secs(10);
/// How long a service may take to become ready.
const READY_TIMEOUT: Duration = Duration::from_secs(20);

/// One replayed frame: its header and the new pose and command.
pub struct Replayed {
    /// The recorded frame header (as fed).
    pub header: FrameHeader,
    /// The new pose.
    pub pose: PoseEstimate,
    /// The new command, if the controller sent one for this frame.
    pub command: Option<VelocityCommand>,
}

/// The two services under test.
const SERVICES: [(&str, &str); 2] = [
    ("controller", "keepsight-controller"),
    ("pose-estimator", "keepsight-pose-estimator"),
];

struct Children(Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for c in self.0.iter_mut().rev() {
            process::stop(c, Duration::from_secs(3));
        }
    }
}

/// Where and how the replay itself is recorded (`keepsight replay --record FILE.mcap`).
#[derive(Debug, Clone)]
pub struct RecordReplay {
    /// The MCAP file to write.
    pub path: PathBuf,
    /// The replay's resolved config.
    pub config: keepsight_config::Config,
}

/// Replays every recorded frame `wanted` accepts through the services started with
/// `config_path` and `overrides`; their logs go to `log_dir`. `record`: record the replay.
pub fn replay(
    file: &RecordingFile,
    (config_path, overrides): (&Path, &[String]),
    log_dir: &Path,
    record: Option<&RecordReplay>,
    wanted: impl Fn(u64) -> bool,
) -> Result<Vec<Replayed>, String> {
    let run_id = RunNamespace::fresh_run_id(std::process::id());
    let ns = RunNamespace::new(&run_id).map_err(|e| e.to_string())?;
    ns.create().map_err(|e| e.to_string())?;
    // Like a run: what dead earlier runs of this user left behind goes first.
    let stale = ns.remove_stale_runs();
    if !stale.is_empty() {
        tracing::info!(runs = ?stale, "removed shared memory of dead earlier runs");
    }
    let result = replay_in(&ns, file, (config_path, overrides), log_dir, record, wanted);
    ns.cleanup_dead_nodes();
    if let Err(e) = ns.remove_all() {
        tracing::warn!(error = %e, "could not remove the replay's namespace");
    }
    result
}

fn replay_in(
    ns: &RunNamespace,
    file: &RecordingFile,
    (config_path, overrides): (&Path, &[String]),
    log_dir: &Path,
    record: Option<&RecordReplay>,
    wanted: impl Fn(u64) -> bool,
) -> Result<Vec<Replayed>, String> {
    let token = RunToken::generate().map_err(|e| format!("cannot create a run token: {e}"))?;
    let credentials = Credentials {
        token,
        incarnation: 0,
    };
    let me = Participant::join_with(ns, "replay", credentials).map_err(|e| e.to_string())?;
    // Before the services start, like a run's recording.
    let capture = match record {
        Some(r) => Some(start_capture(
            ns,
            credentials,
            r,
            config_path,
            overrides,
            log_dir,
        )?),
        None => None,
    };
    let acks: Option<Subscriber<RecorderAck>> = match capture {
        Some(_) => Some(
            me.subscriber(topics::RECORDER_ACK)
                .map_err(|e| e.to_string())?,
        ),
        None => None,
    };
    let frames = me
        .frame_publisher(topics::CAMERA_FRAME, 16 << 20)
        .map_err(|e| e.to_string())?;
    let poses: Subscriber<PoseEstimate> = me
        .subscriber(topics::VISION_POSE)
        .map_err(|e| e.to_string())?;
    let commands: Subscriber<VelocityCommand> = me
        .subscriber(topics::CONTROL_COMMAND)
        .map_err(|e| e.to_string())?;
    let status: Subscriber<ControlStatus> = me
        .subscriber(topics::CONTROL_STATUS)
        .map_err(|e| e.to_string())?;
    std::fs::create_dir_all(log_dir).map_err(|e| format!("{}: {e}", log_dir.display()))?;
    let mut args = vec![config_path.display().to_string()];
    for o in overrides {
        args.push("--set".into());
        args.push(o.clone());
    }
    args.push("--run-id".into());
    args.push(ns.run_id().to_owned());
    let mut children = Children(Vec::new());
    for (name, binary) in SERVICES {
        let program = keepsight_runtime::locate_binary(binary).ok_or_else(|| {
            format!("no executable `{binary}` next to keepsight or on PATH; {}", keepsight_runtime::build_hint())
        })?;
        let launch = Launch {
            program,
            args: args.clone(),
            log: log_dir.join(format!("{name}.log")),
            env: vec![
                (keepsight_ipc::RUN_ID_ENV.into(), ns.run_id().to_owned()),
                (keepsight_ipc::RUN_TOKEN_ENV.into(), token.to_hex()),
                (keepsight_ipc::INCARNATION_ENV.into(), "0".into()),
            ],
            fifo_priority: None,
            cpu: None,
        };
        let mut child = process::spawn(&launch).map_err(|e| format!("cannot start {name}: {e}"))?;
        let marker = keepsight_runtime::ready_file(ns, name);
        if let Err(why) = process::wait_ready(&marker, &mut child, READY_TIMEOUT) {
            process::stop(&mut child, Duration::from_millis(500));
            let log = std::fs::read_to_string(&launch.log).unwrap_or_default();
            let last = log
                .lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("no output");
            return Err(format!("{name} {why}: {last}"));
        }
        children.0.push(child);
    }
    let mut out = Vec::new();
    let mut header: Option<FrameHeader> = None;
    let mut failure: Option<String> = None;
    let fed = file.for_each_message(|c, m| {
        if failure.is_some() || keepsight_ipc::signals::stop_requested() {
            return;
        }
        let pixels = match Channel::from_topic(&c.topic) {
            Some(Channel::RawFrame) => {
                header = serde_json::from_slice(&m.data)
                    .ok()
                    .and_then(|v| raw::frame_header_from_json(&v).ok());
                return;
            }
            Some(Channel::Image) => match fg::RawImage::decode(&m.data[..]) {
                Ok(img) => img.data.to_vec(),
                Err(e) => {
                    failure = Some(format!("frame image {}: {e}", m.sequence));
                    return;
                }
            },
            Some(Channel::CompressedImage) => {
                match fg::CompressedImage::decode(&m.data[..])
                    .map_err(|e| e.to_string())
                    .and_then(|img| keepsight_mcap::jpeg::decode_gray(&img.data))
                {
                    Ok((_, _, px)) => px,
                    Err(e) => {
                        failure = Some(format!("frame image {}: {e}", m.sequence));
                        return;
                    }
                }
            }
            _ => return,
        };
        let Some(mut h) = header.take() else { return };
        if !wanted(h.seq) {
            return;
        }
        if pixels.len() != h.payload_len() {
            // A JPEG frame decodes to gray8 at stride = width.
            h.stride_bytes = h.width_px;
            h.pixel_format = keepsight_msgs::PixelFormat::Gray8;
        }
        let outputs = Outputs {
            poses: &poses,
            commands: &commands,
            status: &status,
            acks: acks.as_ref(),
        };
        match feed(&frames, outputs, h, &pixels) {
            Ok(r) => out.push(r),
            Err(e) => failure = Some(e),
        }
    });
    drop(children);
    if let Some(c) = capture {
        c.finish()
            .map_err(|e| format!("the replay's recording: {e}"))?
            .log(true);
    }
    fed.map_err(|e| e.to_string())?;
    if let Some(f) = failure {
        return Err(f);
    }
    Ok(out)
}

fn start_capture(
    ns: &RunNamespace,
    credentials: Credentials,
    r: &RecordReplay,
    config_path: &Path,
    overrides: &[String],
    log_dir: &Path,
) -> Result<Capture, String> {
    std::fs::create_dir_all(log_dir).map_err(|e| format!("{}: {e}", log_dir.display()))?;
    let request = CaptureRequest {
        path: r.path.clone(),
        config: r.config.clone(),
        config_path: config_path.to_path_buf(),
        overrides: overrides.to_vec(),
        run_id: ns.run_id().to_owned(),
        log_dir: log_dir.to_path_buf(),
    };
    let capture = Capture::start(ns, credentials, request).map_err(|e| e.to_string())?;
    tracing::info!(file = %r.path.display(), "recording the replay");
    Ok(capture)
}

/// What the replay waits for after each frame: the services' outputs and, when the replay
/// is recorded, the recorder's acks.
struct Outputs<'a> {
    poses: &'a Subscriber<PoseEstimate>,
    commands: &'a Subscriber<VelocityCommand>,
    status: &'a Subscriber<ControlStatus>,
    acks: Option<&'a Subscriber<RecorderAck>>,
}

fn feed(
    frames: &keepsight_ipc::FramePublisher,
    Outputs {
        poses,
        commands,
        status,
        acks,
    }: Outputs<'_>,
    header: FrameHeader,
    pixels: &[u8],
) -> Result<Replayed, String> {
    let mut loan = frames.loan(pixels.len(), 0).map_err(|e| e.to_string())?;
    loan.pixels_mut().copy_from_slice(pixels);
    *loan.header_mut() = header;
    loan.send().map_err(|e| e.to_string())?;
    let deadline = Instant::now() + STEP_TIMEOUT;
    let mut pose = None;
    let mut command = None;
    // The controller publishes its status after the command, so once the status is here the
    // command has reached every subscriber, the estimator's filter included: only then may
    // the next frame go out.
    let mut status_seen = false;
    // Recording the replay: the recorder has taken this frame (none when not recording).
    let mut recorded = acks.is_none();
    loop {
        if let Some(acks) = acks {
            acks.drain(|a| recorded |= a.frame_seq >= header.seq)
                .map_err(|e| e.to_string())?;
        }
        status
            .drain(|s| status_seen |= s.last_frame_seq == header.seq)
            .map_err(|e| e.to_string())?;
        poses
            .drain(|p| {
                if p.frame_seq == header.seq {
                    pose = Some(*p);
                }
            })
            .map_err(|e| e.to_string())?;
        commands
            .drain(|c| {
                if c.source_frame_seq == header.seq && command.is_none() {
                    command = Some(*c);
                }
            })
            .map_err(|e| e.to_string())?;
        if let (Some(p), Some(_), true, true) = (pose, command, status_seen, recorded) {
            return Ok(Replayed {
                header,
                pose: p,
                command,
            });
        }
        if Instant::now() >= deadline {
            return match pose {
                Some(p) => Ok(Replayed {
                    header,
                    pose: p,
                    command,
                }),
                None => Err(format!(
                    "frame {}: the pose estimator published no pose within {:?}",
                    header.seq, STEP_TIMEOUT
                )),
            };
        }
        if keepsight_ipc::signals::stop_requested() {
            return Err("interrupted".into());
        }
        std::thread::sleep(Duration::from_micros(20));
    }
}

/// Where the replay's services log.
pub fn log_dir(out: &Path) -> PathBuf {
    out.join("logs")
}
