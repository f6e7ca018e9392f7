//! Counting frames through the running pipeline: a passive participant in the run's
//! namespace sees the camera's frame headers, the poses' `frame_seq` and the commands'
//! `source_frame_seq`, and counts captured frames that never got a pose or a command. From
//! the same stamps it splits capture → pose into the camera's part (capture stamp to frame
//! published) and the estimator's part (frame published to pose published).

use keepsight_ipc::{Participant, RunNamespace, Subscriber};
use keepsight_msgs::{PoseEstimate, VelocityCommand, topics};
use keepsight_report::stats::{NsHistogram, Stats};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How often the observer polls (it never blocks the pipeline: it only reads).
const POLL: Duration = Duration::from_millis(2);
/// After the observation window, poses and commands of the last frames still count if they
/// arrive within this grace period.
const GRACE: Duration = Duration::from_millis(250);

/// Frames counted over the observation window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrameCounts {
    /// Frames the camera published in the window (sequence number range).
    pub captured: u64,
    /// Of those, frames a pose was published for.
    pub with_pose: u64,
    /// Of those, frames a command was computed from.
    pub with_command: u64,
    /// Length of the window, seconds.
    pub window_s: f64,
}

/// Pure counting of frame, pose and command sequence numbers.
#[derive(Debug, Default, Clone)]
pub struct FrameCounter {
    first: Option<u64>,
    last: Option<u64>,
    frozen: bool,
    poses: BTreeSet<u64>,
    commands: BTreeSet<u64>,
}

impl FrameCounter {
    /// A frame with sequence number `seq` was seen (ignored once frozen).
    pub fn on_frame(&mut self, seq: u64) {
        if self.frozen {
            return;
        }
        self.first = Some(self.first.map_or(seq, |f| f.min(seq)));
        self.last = Some(self.last.map_or(seq, |l| l.max(seq)));
    }

    /// A pose of frame `frame_seq` was published.
    pub fn on_pose(&mut self, frame_seq: u64) {
        self.poses.insert(frame_seq);
    }

    /// A command computed from frame `source_frame_seq` was published (`u64::MAX`: a hold
    /// without a fresh pose, not counted).
    pub fn on_command(&mut self, source_frame_seq: u64) {
        if source_frame_seq != u64::MAX {
            self.commands.insert(source_frame_seq);
        }
    }

    /// Stops extending the frame range (the window ended; only late poses and commands of
    /// frames inside it still count).
    pub fn freeze(&mut self) {
        self.frozen = true;
    }

    /// The first frame seen, if any.
    pub fn first_frame(&self) -> Option<u64> {
        self.first
    }

    /// Counts over the frame range seen.
    pub fn counts(&self, window_s: f64) -> FrameCounts {
        let (Some(first), Some(last)) = (self.first, self.last) else {
            return FrameCounts {
                captured: 0,
                with_pose: 0,
                with_command: 0,
                window_s,
            };
        };
        FrameCounts {
            captured: last - first + 1,
            with_pose: self.poses.range(first..=last).count() as u64,
            with_command: self.commands.range(first..=last).count() as u64,
            window_s,
        }
    }
}

/// Frames remembered for matching their poses.
const FRAMES_REMEMBERED: u64 = 512;

/// capture → pose split at the frame's publish stamp. Pure.
#[derive(Debug, Default, Clone)]
pub struct Breakdown {
    frame_published_ns: BTreeMap<u64, u64>,
    /// Capture stamp → frame published (render into the loan + send), ns.
    pub capture_to_frame_published: NsHistogram,
    /// Frame published → pose published (frame hop, wake-up, detection + pose), ns.
    pub frame_published_to_pose: NsHistogram,
}

impl Breakdown {
    /// A frame header seen by the observer.
    pub fn on_frame(&mut self, seq: u64, capture_time_ns: u64, publish_time_ns: u64) {
        if self
            .frame_published_ns
            .insert(seq, publish_time_ns)
            .is_none()
        {
            self.capture_to_frame_published
                .record_between(capture_time_ns, publish_time_ns);
        }
        while self
            .frame_published_ns
            .first_key_value()
            .is_some_and(|(&s, _)| s + FRAMES_REMEMBERED < seq)
        {
            self.frame_published_ns.pop_first();
        }
    }

    /// A pose of frame `frame_seq`, published at `publish_time_ns`.
    pub fn on_pose(&mut self, frame_seq: u64, publish_time_ns: u64) {
        if let Some(&published) = self.frame_published_ns.get(&frame_seq) {
            self.frame_published_to_pose
                .record_between(published, publish_time_ns);
        }
    }
}

/// What the observer saw.
#[derive(Debug, Clone)]
pub struct Observation {
    /// Frame counts.
    pub counts: FrameCounts,
    /// Capture stamp → frame published, ns (frames the observer caught).
    pub capture_to_frame_published: Option<Stats>,
    /// Frame published → pose published, ns (poses of frames the observer caught).
    pub frame_published_to_pose: Option<Stats>,
}

/// Why the observer could not count.
#[derive(Debug, thiserror::Error)]
pub enum ObserveError {
    /// No run namespace appeared under the base directory.
    #[error("no run appeared under {0} within 30 s")]
    NoRun(String),
    /// No frame was seen.
    #[error("no camera frame was seen")]
    NoFrames,
    /// keepsight-ipc failed.
    #[error(transparent)]
    Ipc(#[from] keepsight_ipc::IpcError),
}

/// Waits for the (only) run namespace under `base`, joins it with the run's `credentials`
/// (the token handed to its `keepsight run`), then counts frames for `window` from
/// the first frame seen (or until `stop` is set).
pub fn observe(
    base: &Path,
    credentials: keepsight_ipc::Credentials,
    window: Duration,
    stop: &AtomicBool,
) -> Result<Observation, ObserveError> {
    let deadline = Instant::now() + Duration::from_secs(30);
    let run_id = loop {
        let found = std::fs::read_dir(base).ok().and_then(|d| {
            d.flatten()
                .filter(|e| e.path().is_dir())
                .find_map(|e| e.file_name().to_str().map(str::to_owned))
        });
        if let Some(id) = found {
            break id;
        }
        if Instant::now() > deadline || stop.load(Ordering::Relaxed) {
            return Err(ObserveError::NoRun(base.display().to_string()));
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let ns = RunNamespace::with_base(&run_id, base)?;
    let me = Participant::join_with(&ns, "bench-observer", credentials)?;
    let frames = me.frame_subscriber(topics::CAMERA_FRAME)?;
    let poses: Subscriber<PoseEstimate> = me.subscriber(topics::VISION_POSE)?;
    let commands: Subscriber<VelocityCommand> = me.subscriber(topics::CONTROL_COMMAND)?;
    let mut counter = FrameCounter::default();
    let mut split = Breakdown::default();
    let mut started: Option<Instant> = None;
    let mut frozen_at: Option<Instant> = None;
    loop {
        if let Some(f) = frames.latest()? {
            let h = f.header();
            counter.on_frame(h.seq);
            split.on_frame(h.seq, h.capture_time_ns, h.publish_time_ns);
            started.get_or_insert_with(Instant::now);
        }
        poses.drain(|p| {
            counter.on_pose(p.frame_seq);
            split.on_pose(p.frame_seq, p.publish_time_ns);
        })?;
        commands.drain(|c| counter.on_command(c.source_frame_seq))?;
        let now = Instant::now();
        match (started, frozen_at) {
            (Some(s), None) if now - s >= window || stop.load(Ordering::Relaxed) => {
                counter.freeze();
                frozen_at = Some(now);
            }
            (_, Some(f)) if now - f >= GRACE => {
                let s = started.expect("started before frozen");
                return Ok(Observation {
                    counts: counter.counts((f - s).as_secs_f64()),
                    capture_to_frame_published: split.capture_to_frame_published.stats(),
                    frame_published_to_pose: split.frame_published_to_pose.stats(),
                });
            }
            (None, _) if stop.load(Ordering::Relaxed) => return Err(ObserveError::NoFrames),
            _ => {}
        }
        std::thread::sleep(POLL);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_frames_without_pose_or_command_inside_the_window() {
        let mut c = FrameCounter::default();
        for seq in 10..=19 {
            c.on_frame(seq);
        }
        for seq in [3, 10, 11, 12, 14, 15, 16, 17, 18, 19] {
            c.on_pose(seq);
        }
        for seq in [10, 12, 14, u64::MAX] {
            c.on_command(seq);
        }
        c.freeze();
        c.on_frame(25);
        c.on_pose(25);
        let n = c.counts(1.0);
        assert_eq!((n.captured, n.with_pose, n.with_command), (10, 9, 3));
        assert_eq!(c.first_frame(), Some(10));
        assert_eq!(FrameCounter::default().counts(0.0).captured, 0);
    }

    #[test]
    fn splits_capture_to_pose_at_the_frame_publish_stamp() {
        let mut b = Breakdown::default();
        b.on_frame(5, 1_000, 1_300);
        b.on_frame(5, 1_000, 1_300); // seen twice: recorded once
        b.on_pose(5, 2_000);
        b.on_pose(6, 9_999); // frame not seen: not matched
        let render = b.capture_to_frame_published.stats().unwrap();
        let estimate = b.frame_published_to_pose.stats().unwrap();
        assert_eq!((render.count, render.max), (1, 300.0));
        assert_eq!((estimate.count, estimate.max), (1, 700.0));
        b.on_frame(5 + FRAMES_REMEMBERED + 1, 0, 0);
        b.on_pose(5, 3_000);
        assert_eq!(
            b.frame_published_to_pose.count(),
            1,
            "old frames are forgotten"
        );
    }
}
