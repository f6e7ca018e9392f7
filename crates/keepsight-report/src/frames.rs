//! Frames that were due but never captured (realtime): the camera should capture one frame
//! every 1 / `camera.fps`; comparing the capture stamps and frame sequence numbers of the
//! poses the estimator published with that schedule tells how many frames the camera did
//! not capture, and why when it is known (late: the camera ran behind its schedule, e.g.
//! starved of CPU or stopped; restart: the camera was down between two of its processes).
//! The same stamps give the camera's own clock ([`CaptureTiming`]): when the frames were
//! captured and how regularly.

use crate::stats::{NsHistogram, Stats};
use serde::Serialize;

/// What `summary.json` reports as `frames_missed`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct MissedFrames {
    /// Frames due on the camera's schedule over the observed span.
    pub due: u64,
    /// Frames the camera captured over that span.
    pub captured: u64,
    /// Frames due but not captured, in total (`late` + `camera_restart`).
    pub total: u64,
    /// Not captured while the camera ran: it was behind its schedule (CPU load, stopped).
    pub late: u64,
    /// Not captured while the camera was being restarted.
    pub camera_restart: u64,
}

/// One camera process's frames seen so far: first and last (seq, capture time).
#[derive(Debug, Clone, Copy)]
struct Incarnation {
    first: (u64, u64),
    last: (u64, u64),
}

/// What `summary.json` reports as `capture` (realtime): the capture stamps of the frames
/// seen downstream, on the camera's clock (CLOCK_MONOTONIC; a live camera stamps a frame
/// when it reaches keepsight).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CaptureTiming {
    /// `camera.backend`.
    pub backend: &'static str,
    /// Frames seen downstream (the estimator turned them into poses).
    pub frames_seen: u64,
    /// Capture stamp of the first of them, CLOCK_MONOTONIC ns.
    pub first_capture_ns: u64,
    /// Capture stamp of the last of them, CLOCK_MONOTONIC ns.
    pub last_capture_ns: u64,
    /// The camera's rate: 1 / the mean time between consecutive frames, frames per second.
    pub rate_fps: Option<f64>,
    /// Time between the captures of consecutive frames (seq and seq + 1 of one camera
    /// process), ms.
    pub interval_ms: Option<Stats>,
}

/// Counts missed frames from `(frame_seq, capture_time_ns)` of the frames seen downstream.
#[derive(Debug, Clone)]
pub struct FrameSchedule {
    period_ns: f64,
    current: Option<Incarnation>,
    closed: MissedFrames,
    /// Capture stamps of the first and last frame seen, and how many.
    seen: Option<(u64, u64, u64)>,
    intervals: NsHistogram,
}

impl FrameSchedule {
    /// A schedule of one frame every `period_ns`.
    pub fn new(period_ns: u64) -> Self {
        FrameSchedule {
            period_ns: period_ns.max(1) as f64,
            current: None,
            closed: MissedFrames::default(),
            seen: None,
            intervals: NsHistogram::default(),
        }
    }

    /// Frame periods (rounded) between two capture times.
    fn periods(&self, from_ns: u64, to_ns: u64) -> u64 {
        (to_ns.saturating_sub(from_ns) as f64 / self.period_ns).round() as u64
    }

    /// What one camera process contributed.
    fn account(&self, inc: &Incarnation) -> MissedFrames {
        let due = self.periods(inc.first.1, inc.last.1) + 1;
        let captured = inc.last.0 - inc.first.0 + 1;
        let late = due.saturating_sub(captured);
        MissedFrames {
            due,
            captured,
            total: late,
            late,
            camera_restart: 0,
        }
    }

    /// Notes a frame the estimator turned into a pose. A sequence number that goes back
    /// starts a new camera process (a restart).
    pub fn observe(&mut self, frame_seq: u64, capture_time_ns: u64) {
        self.note_capture(frame_seq, capture_time_ns);
        match &mut self.current {
            None => {
                self.current = Some(Incarnation {
                    first: (frame_seq, capture_time_ns),
                    last: (frame_seq, capture_time_ns),
                });
            }
            Some(inc) if frame_seq > inc.last.0 && capture_time_ns >= inc.last.1 => {
                inc.last = (frame_seq, capture_time_ns);
            }
            Some(inc) if frame_seq < inc.first.0 || capture_time_ns > inc.last.1 => {
                // A new camera process: close the old one and count the frames due while
                // no camera ran (between its last frame and the new one's first).
                let old = *inc;
                let m = self.account(&old);
                let gap = self.periods(old.last.1, capture_time_ns).saturating_sub(1);
                self.closed = sum(sum(self.closed, m), restart_gap(gap));
                self.current = Some(Incarnation {
                    first: (frame_seq, capture_time_ns),
                    last: (frame_seq, capture_time_ns),
                });
            }
            // A repeat or reordering within one process: nothing new.
            Some(_) => {}
        }
    }

    /// Records the stamp of a frame, and the interval from the one before it.
    fn note_capture(&mut self, frame_seq: u64, capture_time_ns: u64) {
        if let Some(inc) = &self.current
            && frame_seq == inc.last.0 + 1
            && capture_time_ns >= inc.last.1
        {
            self.intervals.record_between(inc.last.1, capture_time_ns);
        }
        let (first, last, n) = self.seen.unwrap_or((capture_time_ns, capture_time_ns, 0));
        self.seen = Some((first.min(capture_time_ns), last.max(capture_time_ns), n + 1));
    }

    /// The capture stamps seen so far, for a camera of `backend`; `None` before any.
    pub fn capture_timing(&self, backend: &'static str) -> Option<CaptureTiming> {
        let (first, last, n) = self.seen?;
        let interval = self.intervals.stats();
        Some(CaptureTiming {
            backend,
            frames_seen: n,
            first_capture_ns: first,
            last_capture_ns: last,
            rate_fps: interval
                .and_then(|s| s.mean)
                .filter(|m| *m > 0.0)
                .map(|m| 1e9 / m),
            interval_ms: interval.map(|s| s.scaled(1e-6)),
        })
    }

    /// The count so far.
    pub fn missed(&self) -> MissedFrames {
        match &self.current {
            Some(inc) => sum(self.closed, self.account(inc)),
            None => self.closed,
        }
    }
}

fn restart_gap(frames: u64) -> MissedFrames {
    MissedFrames {
        due: frames,
        captured: 0,
        total: frames,
        late: 0,
        camera_restart: frames,
    }
}

fn sum(a: MissedFrames, b: MissedFrames) -> MissedFrames {
    MissedFrames {
        due: a.due + b.due,
        captured: a.captured + b.captured,
        total: a.total + b.total,
        late: a.late + b.late,
        camera_restart: a.camera_restart + b.camera_restart,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 5_000_000; // 200 fps

    #[test]
    fn an_on_time_camera_misses_nothing_even_when_the_estimator_skips_frames() {
        let mut s = FrameSchedule::new(P);
        for k in (0..100u64).step_by(3) {
            s.observe(k, 1_000 + k * P + (k % 2) * 1_000_000);
        }
        assert_eq!(s.missed().total, 0);
        assert_eq!(s.missed().due, s.missed().captured);
    }

    #[test]
    fn a_slow_camera_is_counted_late() {
        // Captures every 5.6 ms instead of 5 ms: 180 fps against 200.
        let mut s = FrameSchedule::new(P);
        for k in 0..1800u64 {
            s.observe(k, k * 5_600_000);
        }
        let m = s.missed();
        assert_eq!(m.captured, 1800);
        assert!((210..=220).contains(&m.late), "{m:?}");
        assert_eq!(m.camera_restart, 0);
    }

    #[test]
    fn capture_timing_measures_the_cameras_own_clock() {
        let mut s = FrameSchedule::new(P);
        assert_eq!(s.capture_timing("gstreamer"), None);
        // A camera at 4 ms (250 fps, not the configured 200), every other frame seen, then
        // seq 10 to 20 all seen; a restart's first frame adds no interval.
        for k in (0..10u64).step_by(2).chain(10..=20) {
            s.observe(k, 1_000 + k * 4_000_000);
        }
        s.observe(0, 1_000 + 30 * 4_000_000);
        let t = s.capture_timing("gstreamer").unwrap();
        assert_eq!(t.backend, "gstreamer");
        assert_eq!(t.frames_seen, 5 + 11 + 1);
        assert_eq!(t.first_capture_ns, 1_000);
        assert_eq!(t.last_capture_ns, 1_000 + 120_000_000);
        let interval = t.interval_ms.unwrap();
        assert_eq!(interval.count, 10);
        assert!((interval.p50 - 4.0).abs() < 0.01, "{interval:?}");
        assert!((t.rate_fps.unwrap() - 250.0).abs() < 0.5, "{t:?}");
    }

    #[test]
    fn a_stopped_camera_is_late_and_a_restart_is_reported_as_such() {
        let mut s = FrameSchedule::new(P);
        for k in 0..10u64 {
            s.observe(k, k * P);
        }
        // Stopped for 100 ms (20 frames), then goes on with seq 10.
        for k in 10..20u64 {
            s.observe(k, (k + 20) * P);
        }
        assert_eq!(s.missed().late, 20);
        // A new process starts at seq 0, 50 ms (10 periods) after the last frame.
        let last = 39 * P;
        for k in 0..5u64 {
            s.observe(k, last + (10 + k) * P);
        }
        let m = s.missed();
        assert_eq!(m.camera_restart, 9);
        assert_eq!(m.late, 20);
        assert_eq!(m.total, 29);
    }
}
