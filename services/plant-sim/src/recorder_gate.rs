//! Lockstep back-pressure from a recording: the plant is the lockstep clock, so it is the one
//! that waits. While a recorder publishes on `record/ack`, the plant publishes state k (and
//! so the camera renders frame k) only once the recorder has taken every frame up to
//! k - 1 - [`RECORDER_MAX_LAG_FRAMES`]: the recorder's `camera/frame` queue then never holds
//! more frames than it can, and the recording gets every one. Lockstep time does not move
//! while the plant waits, so the run's result is the same with and without a recording.
//! A recording that ends early (its file cannot be written) acks
//! [`topics::RECORDER_RELEASED`]: from then on the plant does not wait at all, so a failing
//! recorder never stops the run.

use keepsight_msgs::RecorderAck;
use keepsight_msgs::topics::{self, RECORDER_MAX_LAG_FRAMES};

/// What the plant knows of the recorder's progress.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RecorderGate {
    /// Frames the recorder has taken: every frame below this number.
    taken: u64,
}

impl RecorderGate {
    /// Notes an ack (acks of older frames, e.g. reordered, change nothing); returns whether
    /// it released the plant for good (the recording ended early).
    pub fn on_ack(&mut self, ack: &RecorderAck) -> bool {
        let was_released = self.released();
        self.taken = self.taken.max(ack.frame_seq.saturating_add(1));
        !was_released && self.released()
    }

    /// Whether the recorder released the plant ([`topics::RECORDER_RELEASED`]).
    pub fn released(&self) -> bool {
        self.taken == topics::RECORDER_RELEASED
    }

    /// Whether state (frame) `frame` may be published now; `recording` is whether a
    /// recorder is connected (none: nothing to wait for).
    pub fn allows(&self, frame: u64, recording: bool) -> bool {
        !recording || frame <= self.taken.saturating_add(RECORDER_MAX_LAG_FRAMES)
    }

    /// Frames the recorder has taken.
    pub fn taken(&self) -> u64 {
        self.taken
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use keepsight_msgs::topics::FRAME_QOS;

    fn ack(frame_seq: u64) -> RecorderAck {
        RecorderAck { seq: 0, frame_seq }
    }

    #[test]
    fn without_a_recorder_nothing_waits() {
        assert!(RecorderGate::default().allows(1_000, false));
    }

    #[test]
    fn the_recorder_queue_never_holds_more_than_it_can() {
        let mut gate = RecorderGate::default();
        // The recorder reads nothing: the plant renders only as many frames as its queue
        // holds, less one spare.
        let ahead = (0..100).take_while(|&k| gate.allows(k, true)).count() as u64;
        assert!(ahead < FRAME_QOS.subscriber_buffer as u64, "{ahead}");
        assert_eq!(ahead, RECORDER_MAX_LAG_FRAMES + 1);
        gate.on_ack(&ack(9));
        assert!(gate.allows(10 + RECORDER_MAX_LAG_FRAMES, true));
        assert!(!gate.allows(11 + RECORDER_MAX_LAG_FRAMES, true));
        // An older ack does not move it back.
        gate.on_ack(&ack(3));
        assert_eq!(gate.taken(), 10);
    }

    #[test]
    fn a_recording_that_ended_early_releases_the_plant_for_good() {
        let mut gate = RecorderGate::default();
        assert!(!gate.on_ack(&ack(9)));
        assert!(!gate.allows(100, true));
        assert!(gate.on_ack(&ack(topics::RECORDER_RELEASED)));
        assert!(gate.released());
        for frame in [11, 1_000_000, u64::MAX] {
            assert!(gate.allows(frame, true), "{frame}");
        }
        // Released once; a later (reordered) ack changes nothing.
        assert!(!gate.on_ack(&ack(12)) && gate.released());
    }
}
