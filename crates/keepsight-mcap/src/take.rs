//! How the capture takes frames out of `camera/frame`, and what it knows about the frames it
//! did not get.
//!
//! - Lockstep: the recorder is a participant of the loop. After each drain it acks the
//!   newest frame it has taken on `record/ack`; the plant does not render more than
//!   [`topics::RECORDER_MAX_LAG_FRAMES`] frames past that ack, so the camera never
//!   overwrites a frame the recorder has not read. When the writer falls behind, the capture
//!   waits for room in the queue (and so acks later, and the plant waits): nothing is
//!   dropped, lockstep time does not move meanwhile.
//! - Realtime: time does not wait. A frame that does not fit in the queue is dropped and
//!   counted (`frames_dropped`).
//!
//! In both modes a frame sequence number skipped between two taken frames is counted
//! (`frames_missing`): frames the camera overwrote before the capture read them.
//!
//! Once the writer has failed (a full disk), frames are no longer taken, only drained, and a
//! lockstep capture releases the plant for good: one last ack of
//! [`topics::RECORDER_RELEASED`].

use crate::capture::QUEUE_FRAMES;
use crate::encoder::Item;
use crossbeam::channel::Sender;
use keepsight_ipc::{FrameSubscriber, IpcError, Publisher};
use keepsight_msgs::{RecorderAck, topics};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::Duration;

/// How often a lockstep capture looks again for room in a full queue.
const QUEUE_FULL_POLL: Duration = Duration::from_micros(500);

/// Frame sequence numbers missing between the frames taken, in order of arrival.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeqGaps {
    last: Option<u64>,
    incarnation: Option<u32>,
    /// Sequence numbers skipped so far (a frame 0 that never came counts too).
    pub missing: u64,
}

impl SeqGaps {
    /// Notes frame `seq` from camera `incarnation`; returns whether to take it. A frame at or
    /// before the newest one is not taken (a restarted lockstep camera rendering the newest
    /// state again), unless a new incarnation numbers its frames afresh (a restarted
    /// realtime camera counts from 0 again: not a gap).
    pub fn note(&mut self, seq: u64, incarnation: u32) -> bool {
        let restarted = self.incarnation.is_some_and(|i| i != incarnation);
        self.incarnation = Some(incarnation);
        match self.last {
            Some(l) if restarted && seq < l => {}
            Some(l) if seq <= l => return false,
            Some(l) => self.missing += seq - l - 1,
            None => self.missing += seq,
        }
        self.last = Some(seq);
        true
    }

    /// The newest frame sequence number noted.
    pub fn last(&self) -> Option<u64> {
        self.last
    }
}

/// Counters shared between the capture and the writer (and read when the recording ends).
#[derive(Debug, Default)]
pub struct FrameCounters {
    /// Frames queued for the writer and not yet written.
    pub queued: AtomicUsize,
    /// Frames the capture saw but could not queue (realtime only).
    pub dropped: AtomicU64,
    /// Frame sequence numbers the capture never saw.
    pub missing: AtomicU64,
}

impl FrameCounters {
    /// The frames lost so far.
    pub fn loss(&self) -> FrameLoss {
        FrameLoss {
            dropped: self.dropped.load(Ordering::SeqCst),
            missing: self.missing.load(Ordering::SeqCst),
        }
    }
}

/// Frames a recording lacks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameLoss {
    /// Frames the capture saw but could not queue (realtime: the writer fell behind).
    pub dropped: u64,
    /// Frame sequence numbers the capture never saw (overwritten in shared memory before
    /// it read them).
    pub missing: u64,
}

/// Takes frames for the recording (every `every_n`th is kept).
pub struct FrameTaker<'a> {
    acks: Option<Publisher<RecorderAck>>,
    ack_seq: u64,
    every_n: u64,
    gaps: SeqGaps,
    counters: Arc<FrameCounters>,
    tx: &'a Sender<Item>,
    stop: &'a AtomicBool,
    /// The writer failed: the recording has ended.
    failed: &'a AtomicBool,
    released: bool,
}

impl<'a> FrameTaker<'a> {
    /// A taker; `acks` is the lockstep recorder's `record/ack` publisher (`None` in
    /// realtime, where nothing waits); `failed` is set when the writer failed.
    pub fn new(
        acks: Option<Publisher<RecorderAck>>,
        every_n: u64,
        counters: Arc<FrameCounters>,
        (tx, stop, failed): (&'a Sender<Item>, &'a AtomicBool, &'a AtomicBool),
    ) -> Self {
        FrameTaker {
            acks,
            ack_seq: 0,
            every_n: every_n.max(1),
            gaps: SeqGaps::default(),
            counters,
            tx,
            stop,
            failed,
            released: false,
        }
    }

    /// The recording has ended early: drains `frames` without copying them, and releases
    /// a lockstep plant for good, once.
    fn release(&mut self, frames: &FrameSubscriber) -> Result<(), IpcError> {
        frames.drain(|_| {})?;
        if self.released {
            return Ok(());
        }
        self.released = true;
        if let Some(acks) = &self.acks {
            acks.send(RecorderAck {
                seq: self.ack_seq,
                frame_seq: topics::RECORDER_RELEASED,
            })?;
            self.ack_seq += 1;
            tracing::warn!("recording ended early: the plant no longer waits for the recorder");
        }
        Ok(())
    }

    /// Takes every frame queued in `frames`, then acks the newest (lockstep).
    pub fn take(&mut self, frames: &FrameSubscriber) -> Result<(), IpcError> {
        if self.failed.load(Ordering::SeqCst) {
            return self.release(frames);
        }
        let lockstep = self.acks.is_some();
        let (gaps, counters, tx, stop, failed, every_n) = (
            &mut self.gaps,
            &self.counters,
            self.tx,
            self.stop,
            self.failed,
            self.every_n,
        );
        let taken = frames.drain(|frame| {
            let header = *frame.header();
            if !gaps.note(header.seq, frame.origin().incarnation) || header.seq % every_n != 0 {
                return;
            }
            if lockstep {
                // The plant waits for our ack meanwhile; the writer always drains.
                while counters.queued.load(Ordering::Acquire) >= QUEUE_FRAMES
                    && !stop.load(Ordering::SeqCst)
                    && !failed.load(Ordering::SeqCst)
                {
                    std::thread::sleep(QUEUE_FULL_POLL);
                }
                if failed.load(Ordering::SeqCst) {
                    return;
                }
            } else if counters.queued.load(Ordering::Acquire) >= QUEUE_FRAMES {
                counters.dropped.fetch_add(1, Ordering::Relaxed);
                return;
            }
            let pixels = frame.pixels().to_vec();
            counters.queued.fetch_add(1, Ordering::AcqRel);
            let item = Item::Frame { header, pixels };
            let sent = if lockstep {
                tx.send(item).is_ok()
            } else {
                tx.try_send(item).is_ok()
            };
            if !sent {
                counters.queued.fetch_sub(1, Ordering::AcqRel);
                counters.dropped.fetch_add(1, Ordering::Relaxed);
            }
        })?;
        self.counters
            .missing
            .store(self.gaps.missing, Ordering::Relaxed);
        if self.failed.load(Ordering::SeqCst) {
            return self.release(frames);
        }
        if taken > 0
            && let (Some(acks), Some(frame_seq)) = (&self.acks, self.gaps.last())
        {
            acks.send(RecorderAck {
                seq: self.ack_seq,
                frame_seq,
            })?;
            self.ack_seq += 1;
        }
        Ok(())
    }
}

/// The `record/ack` publisher of a lockstep recorder.
pub fn ack_publisher(
    me: &keepsight_ipc::Participant,
    lockstep: bool,
) -> Result<Option<Publisher<RecorderAck>>, IpcError> {
    lockstep
        .then(|| me.publisher(topics::RECORDER_ACK))
        .transpose()
}

#[cfg(test)]
mod tests {
    use super::SeqGaps;

    #[test]
    fn consecutive_frames_have_no_gap() {
        let mut g = SeqGaps::default();
        for seq in 0..10 {
            assert!(g.note(seq, 0));
        }
        assert_eq!((g.missing, g.last()), (0, Some(9)));
    }

    #[test]
    fn skipped_frames_are_counted_from_frame_zero() {
        let mut g = SeqGaps::default();
        assert!(g.note(2, 0));
        assert!(g.note(3, 0));
        assert!(g.note(7, 0));
        assert_eq!(g.missing, 2 + 3);
    }

    #[test]
    fn a_restarted_camera_numbering_afresh_is_not_a_gap() {
        let mut g = SeqGaps::default();
        assert!(g.note(0, 0));
        assert!(g.note(1, 0));
        assert!(g.note(50, 0));
        assert!(g.note(0, 1));
        assert!(g.note(1, 1));
        assert_eq!((g.missing, g.last()), (48, Some(1)));
    }

    #[test]
    fn a_repeated_frame_is_not_taken_again() {
        let mut g = SeqGaps::default();
        g.note(4, 0);
        assert!(!g.note(4, 0));
        assert!(!g.note(1, 0));
        // A restarted lockstep camera renders the newest state again: not taken twice.
        assert!(!g.note(4, 1));
        assert_eq!((g.missing, g.last()), (4, Some(4)));
    }
}
