//! Runs the real pose-estimator and controller processes in a fresh run namespace and feeds
//! them recorded frames in lockstep: frame k is published, then its pose and its command are
//! awaited before frame k+1, so each process sees its inputs in the recorded order. With
//! `--record`, the replay itself is recorded by the same capture as a run (and frame k+1
//! waits until the recorder has taken frame k, so the new file has every frame).

use crate::ReplayError;
use crate::frames::{FramePairer, MAX_FRAME_BYTES};
use keepsight_ipc::{Credentials, Participant, RunNamespace, RunToken, Subscriber};
use keepsight_mcap::{Capture, CaptureRequest, Item, RecordingFile};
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

fn failed(e: impl ToString) -> ReplayError {
    ReplayError::Failed(e.to_string())
}

/// Replays every recorded frame `wanted` accepts through the services started with
/// `config_path` and `overrides`; their logs go to `log_dir`. `record`: record the replay.
/// Damage found in the file on the way is bad input, as in the first pass.
pub fn replay(
    file: &RecordingFile,
    (config_path, overrides): (&Path, &[String]),
    log_dir: &Path,
    record: Option<&RecordReplay>,
    wanted: impl Fn(u64) -> bool,
) -> Result<Vec<Replayed>, ReplayError> {
    let run_id = RunNamespace::fresh_run_id(std::process::id());
    let ns = RunNamespace::new(&run_id).map_err(failed)?;
    ns.create().map_err(failed)?;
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

/// The replay's own ports: the frames it feeds, what it waits for after each.
struct Ports {
    frames: keepsight_ipc::FramePublisher,
    poses: Subscriber<PoseEstimate>,
    commands: Subscriber<VelocityCommand>,
    status: Subscriber<ControlStatus>,
    acks: Option<Subscriber<RecorderAck>>,
}

impl Ports {
    fn open(me: &Participant, recorded: bool) -> Result<Self, String> {
        let e = |e: keepsight_ipc::IpcError| e.to_string();
        Ok(Ports {
            frames: me
                .frame_publisher(topics::CAMERA_FRAME, MAX_FRAME_BYTES)
                .map_err(e)?,
            poses: me.subscriber(topics::VISION_POSE).map_err(e)?,
            commands: me.subscriber(topics::CONTROL_COMMAND).map_err(e)?,
            status: me.subscriber(topics::CONTROL_STATUS).map_err(e)?,
            acks: match recorded {
                true => Some(me.subscriber(topics::RECORDER_ACK).map_err(e)?),
                false => None,
            },
        })
    }

    fn outputs(&self) -> Outputs<'_> {
        Outputs {
            poses: &self.poses,
            commands: &self.commands,
            status: &self.status,
            acks: self.acks.as_ref(),
        }
    }
}

fn replay_in(
    ns: &RunNamespace,
    file: &RecordingFile,
    (config_path, overrides): (&Path, &[String]),
    log_dir: &Path,
    record: Option<&RecordReplay>,
    wanted: impl Fn(u64) -> bool,
) -> Result<Vec<Replayed>, ReplayError> {
    let token =
        RunToken::generate().map_err(|e| failed(format!("cannot create a run token: {e}")))?;
    let credentials = Credentials {
        token,
        incarnation: 0,
    };
    let me = Participant::join_with(ns, "replay", credentials).map_err(failed)?;
    // Before the services start, like a run's recording.
    let capture = match record {
        Some(r) => Some(
            start_capture(ns, credentials, r, config_path, overrides, log_dir)
                .map_err(ReplayError::Failed)?,
        ),
        None => None,
    };
    let ports = Ports::open(&me, capture.is_some()).map_err(ReplayError::Failed)?;
    let children = start_services(ns, token, (config_path, overrides), log_dir)
        .map_err(ReplayError::Failed)?;
    let result = feed_recording(file, &ports, wanted);
    drop(children);
    if let Some(c) = capture {
        c.finish()
            .map_err(|e| failed(format!("the replay's recording: {e}")))?
            .log(true);
    }
    result
}

/// Starts the estimator and the controller and waits until each is ready.
fn start_services(
    ns: &RunNamespace,
    token: RunToken,
    (config_path, overrides): (&Path, &[String]),
    log_dir: &Path,
) -> Result<Children, String> {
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
            format!(
                "no executable `{binary}` next to keepsight or on PATH; {}",
                keepsight_runtime::build_hint()
            )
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
    Ok(children)
}

/// Streams the file and feeds each wanted frame, checked as in the first pass (a header
/// that disagrees with its image is bad input, never fed).
fn feed_recording(
    file: &RecordingFile,
    ports: &Ports,
    wanted: impl Fn(u64) -> bool,
) -> Result<Vec<Replayed>, ReplayError> {
    let mut out = Vec::new();
    let mut pairer = FramePairer::default();
    let mut failure: Option<String> = None;
    let fed = file.for_each(|item| {
        let Item::Message { channel, message } = item else {
            return Ok(());
        };
        if failure.is_some() || keepsight_ipc::signals::stop_requested() {
            return Ok(());
        }
        let Some(frame) = pairer.take(channel, &message.data, true)? else {
            return Ok(());
        };
        if wanted(frame.header.seq) {
            let pixels = frame.pixels.unwrap_or_default();
            match feed(&ports.frames, ports.outputs(), frame.header, &pixels) {
                Ok(r) => out.push(r),
                Err(e) => failure = Some(e),
            }
        }
        Ok(())
    });
    if let Some(f) = failure {
        return Err(ReplayError::Failed(f));
    }
    fed.map_err(|e| ReplayError::BadInput(e.to_string()))?;
    if keepsight_ipc::signals::stop_requested() {
        return Err(failed("interrupted"));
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
