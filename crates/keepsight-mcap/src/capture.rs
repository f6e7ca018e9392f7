//! Live recording of a run: a capture thread with its own iceoryx2 node subscribes
//! `camera/frame` and the four small topics and copies the samples out of shared memory
//! (lockstep: as each arrives; realtime: when a command arrives, or on a tick of two frame
//! periods when none does); a writer thread, fed through a bounded queue (bounded memory
//! whatever the run length), encodes and writes them. Supervisor events and the services'
//! log lines arrive through the same queue.
//!
//! A recording never stops the run: when a write fails (a full disk), the writer cuts the
//! file after its last complete chunk and closes it ([`RecordingWriter::abandon`]), then
//! drains the queue unwritten; the capture releases a waiting lockstep plant (a last
//! `record/ack`, [`topics::RECORDER_RELEASED`]) and from then on only drains its
//! subscriptions. The error is in the [`CaptureSummary`].

use crate::encoder::{Encoder, Item};
use crate::take::{self, FrameCounters, FrameLoss, FrameTaker};
use crate::writer::{Abandoned, ChannelStats, RecordingWriter, WriteError};
use crate::{Channel, logs};
use crossbeam::channel::{Receiver, Sender, bounded};
use keepsight_config::{Config, FrameStorage};
use keepsight_ipc::{Credentials, Participant, RunNamespace, Subscriber, WaitInput, Wake};
use keepsight_msgs::{ControlStatus, PlantState, PoseEstimate, VelocityCommand, topics};
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// Frames the queue between capture and writer holds at most (about 40 MB of VGA frames);
/// beyond, a realtime capture drops and counts a frame, a lockstep one waits (see
/// [`crate::take`]).
pub const QUEUE_FRAMES: usize = 128;
/// Nice value of the writer thread.
pub const WRITER_NICE: libc::c_int = 19;
/// Messages the queue holds at most (small messages; frames count against [`QUEUE_FRAMES`]).
pub const QUEUE_ITEMS: usize = 16_384;

/// What to record and where.
#[derive(Debug, Clone)]
pub struct CaptureRequest {
    /// The MCAP file to write.
    pub path: PathBuf,
    /// The resolved config of the run.
    pub config: Config,
    /// The config file (attached as is).
    pub config_path: PathBuf,
    /// `--set` overrides of the run (in the metadata).
    pub overrides: Vec<String>,
    /// The run's id.
    pub run_id: String,
    /// The services' log directory (each `NAME.log` is followed into `/log`).
    pub log_dir: PathBuf,
}

/// Sends supervisor events into the recording (see [`crate::EventLayer`]).
#[derive(Clone)]
pub struct EventSink {
    tx: Sender<Item>,
}

impl EventSink {
    /// Records one supervisor event.
    pub fn send(&self, level: foxglove::messages::log::Level, message: String) {
        let _ = self.tx.send(Item::Log {
            channel: Channel::Events,
            level,
            name: "supervisor".into(),
            message,
        });
    }
}

/// A recording in progress.
pub struct Capture {
    tx: Sender<Item>,
    stop: Arc<AtomicBool>,
    capture: Option<JoinHandle<()>>,
    writer: Option<JoinHandle<WriterOutcome>>,
    counters: Arc<FrameCounters>,
}

/// What the writer thread ends with.
struct WriterOutcome {
    channels: BTreeMap<Channel, ChannelStats>,
    write_error: Option<WriteError>,
    abandoned: Option<Abandoned>,
}

/// How a recording ended.
#[derive(Debug, Clone)]
pub struct CaptureSummary {
    /// Messages and bytes per channel (handed to the writer; after a write error, what
    /// came before it, of which the file keeps every complete chunk).
    pub channels: BTreeMap<Channel, ChannelStats>,
    /// Frames the recording lacks (dropped or missing).
    pub loss: FrameLoss,
    /// The write error that ended the recording early (`None`: it finished whole).
    pub write_error: Option<WriteError>,
    /// After a write error: how much the file kept and whether it could be closed.
    pub abandoned: Option<Abandoned>,
}

impl CaptureSummary {
    /// Logs how the recording ended: loudly when it lacks frames (`lockstep`: that should
    /// not happen, the plant waits for the recorder).
    pub fn log(&self, lockstep: bool) {
        let FrameLoss { dropped, missing } = self.loss;
        if missing > 0 && lockstep {
            tracing::error!(
                frames_missing = missing,
                "the lockstep recording is incomplete: frames were overwritten before the recorder read them"
            );
        } else if missing > 0 {
            tracing::warn!(
                frames_missing = missing,
                "the recorder was too slow to read some frames before the camera replaced them"
            );
        }
        if dropped > 0 {
            tracing::warn!(
                frames_dropped = dropped,
                "the recording could not keep up: frames were dropped"
            );
        }
        let messages: u64 = self.channels.values().map(|c| c.messages).sum();
        match (&self.write_error, self.abandoned) {
            (None, _) => tracing::info!(messages, "recording finished"),
            (Some(e), a) => tracing::error!(
                error = %e,
                kept_bytes = a.map(|a| a.kept_bytes),
                closed = a.is_some_and(|a| a.closed),
                "the recording ended early; the file ends after its last complete chunk"
            ),
        }
    }
}

impl Capture {
    /// Creates the file, starts the writer and the capture thread, and returns once the
    /// capture's subscribers are open (so the run's first frame is recorded).
    pub fn start(
        ns: &RunNamespace,
        credentials: Credentials,
        request: CaptureRequest,
    ) -> Result<Capture, WriteError> {
        let jpeg = request.config.record.frames == FrameStorage::Jpeg;
        let mut writer = RecordingWriter::create(&request.path, &Channel::set(jpeg))?;
        crate::encoder::write_header(&mut writer, &request)?;
        // The header is complete on disk before the run starts.
        writer.close_chunk()?;
        let (tx, rx) = bounded::<Item>(QUEUE_ITEMS);
        let counters = Arc::new(FrameCounters::default());
        let writer_failed = Arc::new(AtomicBool::new(false));
        let failed = writer_failed.clone();
        let encoder = Encoder::new(&request.config, counters.clone());
        let writer_thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || write_loop(writer, encoder, rx, &failed))
            .map_err(|e| WriteError {
                path: request.path.clone(),
                reason: format!("cannot start the writer thread: {e}"),
            })?;
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = bounded(1);
        let capture_thread = {
            let (ns, tx, stop) = (ns.clone(), tx.clone(), stop.clone());
            let failed = writer_failed.clone();
            let counters = counters.clone();
            let request = request.clone();
            let path = request.path.clone();
            std::thread::Builder::new()
                .name("mcap-capture".into())
                .spawn(move || {
                    capture_loop(
                        &ns,
                        credentials,
                        &request,
                        (&tx, &stop, &failed),
                        &counters,
                        &ready_tx,
                    )
                })
                .map_err(|e| WriteError {
                    path,
                    reason: format!("cannot start the capture thread: {e}"),
                })?
        };
        let ready = ready_rx
            .recv()
            .unwrap_or_else(|_| Err("the capture thread ended before it was ready".into()));
        if let Err(reason) = ready {
            let _ = tx.send(Item::Finish {
                loss: FrameLoss::default(),
            });
            let _ = writer_thread.join();
            let _ = capture_thread.join();
            return Err(WriteError {
                path: request.path,
                reason,
            });
        }
        Ok(Capture {
            tx,
            stop,
            capture: Some(capture_thread),
            writer: Some(writer_thread),
            counters,
        })
    }

    /// A handle that records supervisor events.
    pub fn events(&self) -> EventSink {
        EventSink {
            tx: self.tx.clone(),
        }
    }

    /// Stops the capture (after draining what is queued in shared memory) and finishes the
    /// file: summary, footer. A recording that ended early on a write error is that error
    /// ([`Self::end`] tells what was kept).
    pub fn finish(self) -> Result<CaptureSummary, WriteError> {
        let summary = self.end();
        match &summary.write_error {
            Some(e) => Err(e.clone()),
            None => Ok(summary),
        }
    }

    /// Stops the capture and finishes the file like [`Self::finish`]; the summary says
    /// whether the recording ended early and why.
    pub fn end(mut self) -> CaptureSummary {
        self.end_inner()
    }

    fn end_inner(&mut self) -> CaptureSummary {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(c) = self.capture.take() {
            let _ = c.join();
        }
        let loss = self.counters.loss();
        let _ = self.tx.send(Item::Finish { loss });
        let outcome = match self.writer.take() {
            Some(w) => w.join().unwrap_or_else(|_| WriterOutcome {
                channels: BTreeMap::new(),
                write_error: Some(WriteError {
                    path: PathBuf::new(),
                    reason: "the writer thread panicked".into(),
                }),
                abandoned: None,
            }),
            None => WriterOutcome {
                channels: BTreeMap::new(),
                write_error: None,
                abandoned: None,
            },
        };
        CaptureSummary {
            channels: outcome.channels,
            loss,
            write_error: outcome.write_error,
            abandoned: outcome.abandoned,
        }
    }
}

impl Drop for Capture {
    fn drop(&mut self) {
        if self.writer.is_some()
            && let Some(e) = self.end_inner().write_error
        {
            tracing::error!(error = %e, "recording not finished");
        }
    }
}

fn write_loop(
    writer: RecordingWriter,
    mut encoder: Encoder,
    rx: Receiver<Item>,
    failed: &AtomicBool,
) -> WriterOutcome {
    // Below the run's processes and the capture thread: the writer uses the CPU they leave
    // (in lockstep the plant waits for it, see `take`; in realtime it must not delay
    // the loop).
    // SAFETY: setpriority on this thread's own id has no memory preconditions.
    unsafe {
        libc::setpriority(
            libc::PRIO_PROCESS,
            libc::gettid() as libc::id_t,
            WRITER_NICE,
        );
    }
    let mut writer = Some(writer);
    let mut outcome = WriterOutcome {
        channels: BTreeMap::new(),
        write_error: None,
        abandoned: None,
    };
    loop {
        let item = match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(Item::Finish { loss }) => {
                if let Some(w) = writer.as_mut()
                    && let Err(e) = encoder.write_end(w, loss)
                {
                    abandon(&mut writer, e, &mut outcome, failed);
                }
                break;
            }
            Err(crossbeam::channel::RecvTimeoutError::Disconnected) => break,
            Ok(item) => Some(item),
            Err(crossbeam::channel::RecvTimeoutError::Timeout) => None,
        };
        let Some(w) = writer.as_mut() else {
            // Keep draining so that the capture never blocks on a dead writer.
            if let Some(item) = item {
                encoder.discard(item);
            }
            continue;
        };
        let result = match item {
            Some(item) => encoder.write(w, item),
            None => w.flush_if_due(),
        };
        if let Err(e) = result {
            abandon(&mut writer, e, &mut outcome, failed);
        }
    }
    // The last chunk first: a failure there still keeps every chunk before it.
    if let Some(w) = writer.as_mut()
        && let Err(e) = w.close_chunk()
    {
        abandon(&mut writer, e, &mut outcome, failed);
    }
    if let Some(w) = writer {
        match w.finish() {
            Ok(channels) => outcome.channels = channels,
            Err(e) => outcome.write_error = Some(e),
        }
    }
    outcome
}

/// The recording cannot be written any more (`e`): cut and close the file after its last
/// complete chunk and tell the capture (which releases the plant).
fn abandon(
    writer: &mut Option<RecordingWriter>,
    e: WriteError,
    outcome: &mut WriterOutcome,
    failed: &AtomicBool,
) {
    tracing::error!(error = %e, "recording stopped: cannot write; the run goes on without it");
    failed.store(true, Ordering::SeqCst);
    if let Some(w) = writer.take() {
        let (channels, left) = w.abandon();
        outcome.channels = channels;
        match left {
            Ok(a) => outcome.abandoned = Some(a),
            Err(close) => tracing::error!(error = %close, "the partial recording"),
        }
    }
    outcome.write_error = Some(e);
}

/// How often a realtime capture wakes when no command comes (a dead or holding
/// controller): every two frame periods, so that the camera's frames wait in the
/// subscriber's buffer ([`topics::CAMERA_FRAME`] holds four) until they are taken, and at
/// most every 100 ms, the log lines' pace.
fn realtime_tick(frame_period_ns: u64) -> Duration {
    Duration::from_nanos(frame_period_ns.saturating_mul(2)).min(LOG_TICK)
}

/// How often the services' logs are read into the recording.
const LOG_TICK: Duration = Duration::from_millis(100);

fn capture_loop(
    ns: &RunNamespace,
    credentials: Credentials,
    request: &CaptureRequest,
    (tx, stop, failed): (&Sender<Item>, &AtomicBool, &AtomicBool),
    counters: &Arc<FrameCounters>,
    ready: &Sender<Result<(), String>>,
) {
    let lockstep = request.config.scenario.timing == keepsight_config::Timing::Lockstep;
    let opened = (|| {
        let me = Participant::join_with(ns, "recorder", credentials)?;
        let frames = me.frame_subscriber(topics::CAMERA_FRAME)?;
        let acks = take::ack_publisher(&me, lockstep)?;
        let states: Subscriber<PlantState> = me.subscriber(topics::PLANT_STATE)?;
        let commands: Subscriber<VelocityCommand> = me.subscriber(topics::CONTROL_COMMAND)?;
        let poses: Subscriber<PoseEstimate> = me.subscriber(topics::VISION_POSE)?;
        let status: Subscriber<ControlStatus> = me.subscriber(topics::CONTROL_STATUS)?;
        Ok::<_, keepsight_ipc::IpcError>((me, frames, acks, states, commands, poses, status))
    })();
    let (_me, frames, acks, states, commands, poses, status) = match opened {
        Ok(ports) => {
            let _ = ready.send(Ok(()));
            ports
        }
        Err(e) => {
            let _ = ready.send(Err(format!("cannot subscribe the run's topics: {e}")));
            return;
        }
    };
    let every_n = u64::from(request.config.record.frame_every_n.max(1));
    let mut taker = FrameTaker::new(acks, every_n, counters.clone(), (tx, stop, failed));
    let mut tail = logs::LogTail::new(&request.log_dir);
    // After a write error nothing is recorded any more (the samples are still drained).
    let send = |item: Item| {
        if !failed.load(Ordering::Relaxed) {
            let _ = tx.send(item);
        }
    };
    let drain_small = || {
        let _ = states.drain(|s| send(Item::State(*s)));
        let _ = poses.drain(|p| send(Item::Pose(*p)));
        let _ = commands.drain(|c| send(Item::Command(*c)));
        let _ = status.drain(|s| send(Item::Status(*s)));
    };
    let mut take = || {
        if let Err(e) = taker.take(&frames) {
            tracing::warn!(error = %e, "recording: cannot take a frame");
        }
    };
    let send_logs = |tail: &mut logs::LogTail| {
        for (service, level, line) in tail.poll() {
            send(Item::Log {
                channel: Channel::Log,
                level,
                name: service,
                message: line,
            });
        }
    };
    let mut on_wake = |wake: Wake<()>| {
        match wake {
            // Lockstep: every frame at once, after the small messages (the ack releases
            // the plant). Realtime: everything once the command computed from a frame has
            // come, or on the tick.
            Wake::Data(()) | Wake::Tick => {
                drain_small();
                take();
            }
            Wake::Deadline(_) | Wake::PublisherDied(_) | Wake::Rehearse(_) => {}
        }
        if matches!(wake, Wake::Tick) {
            send_logs(&mut tail);
        }
        if stop.load(Ordering::SeqCst) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    // Realtime: the capture wakes only on commands (and its tick), never while the pose
    // estimator and the controller work on a frame, so that waking and copying the frame
    // out do not compete with them for the CPU.
    let result = if lockstep {
        let inputs = [
            WaitInput::new((), &frames),
            WaitInput::new((), &states),
            WaitInput::new((), &poses),
            WaitInput::new((), &commands),
            WaitInput::new((), &status),
        ];
        keepsight_ipc::run_wait_loop(&inputs, Some(LOG_TICK), &mut on_wake)
    } else {
        let inputs = [WaitInput::new((), &commands)];
        let tick = realtime_tick(request.config.camera.period_ns());
        keepsight_ipc::run_wait_loop(&inputs, Some(tick), &mut on_wake)
    };
    if let Err(e) = result {
        tracing::error!(error = %e, "recording: the capture loop failed");
    }
    // What arrived while stopping.
    drain_small();
    take();
    send_logs(&mut tail);
}
