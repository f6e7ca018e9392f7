//! Per-hop and end-to-end latency from the stamps every message carries, in HDR histograms
//! (no outlier is dropped).

use crate::stats::{NsHistogram, Stats};
use serde::Serialize;

/// One latency distribution (the shared [`NsHistogram`]), summarized in milliseconds.
#[derive(Debug, Clone, Default)]
pub struct LatencyHistogram(NsHistogram);

/// Percentiles of one distribution, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatencySummary {
    /// Samples recorded.
    pub count: u64,
    /// Median, ms.
    pub p50_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// 99.9th percentile, ms.
    pub p99_9_ms: f64,
    /// Largest sample, ms.
    pub max_ms: f64,
}

impl LatencySummary {
    /// The percentiles of `ns`, a summary in nanoseconds, in milliseconds.
    pub fn from_ns(ns: &Stats) -> Self {
        let ms = ns.scaled(1e-6);
        LatencySummary {
            count: ms.count,
            p50_ms: ms.p50,
            p99_ms: ms.p99,
            p99_9_ms: ms.p99_9,
            max_ms: ms.max,
        }
    }
}

impl LatencyHistogram {
    /// Records `to_ns - from_ns` (a negative difference, impossible on one clock, counts as 0).
    pub fn record_between(&mut self, from_ns: u64, to_ns: u64) {
        self.0.record_between(from_ns, to_ns);
    }

    /// The percentiles, or `None` when nothing was recorded.
    pub fn summary(&self) -> Option<LatencySummary> {
        self.0.stats().map(|s| LatencySummary::from_ns(&s))
    }
}

/// The pipeline's hops. Capture-based hops need the capture stamp on the wall clock, so
/// they are recorded in realtime runs only; `pose_to_command` uses publish stamps
/// (CLOCK_MONOTONIC in both timing modes).
#[derive(Debug, Clone, Default)]
pub struct PipelineLatency {
    /// Frame capture → pose published (camera, transport, detection, pose).
    pub capture_to_pose: LatencyHistogram,
    /// Pose published → command published (transport, controller).
    pub pose_to_command: LatencyHistogram,
    /// Frame capture → command published (end to end).
    pub capture_to_command: LatencyHistogram,
    /// Command published → first applied by the plant.
    pub command_to_applied: LatencyHistogram,
}

/// [`PipelineLatency`] as written to `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct PipelineLatencySummary {
    /// Frame capture → pose published.
    pub capture_to_pose: Option<LatencySummary>,
    /// Pose published → command published.
    pub pose_to_command: Option<LatencySummary>,
    /// Frame capture → command published.
    pub capture_to_command: Option<LatencySummary>,
    /// Command published → applied by the plant.
    pub command_to_applied: Option<LatencySummary>,
}

impl PipelineLatency {
    /// Percentiles of every hop.
    pub fn summary(&self) -> PipelineLatencySummary {
        PipelineLatencySummary {
            capture_to_pose: self.capture_to_pose.summary(),
            pose_to_command: self.pose_to_command.summary(),
            capture_to_command: self.capture_to_command.summary(),
            command_to_applied: self.command_to_applied.summary(),
        }
    }
}

/// One frame's trip through the pipeline, a row of `latency.csv` (realtime runs): every
/// frame a command was computed from, so tails can be traced to the frames that caused them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrameLatency {
    /// Camera incarnation of the frame: 0 until the first camera restart, +1 at each one
    /// (a restarted camera numbers its frames from 0 again); `(frame_epoch, frame_seq)`
    /// identifies a frame within the run.
    pub frame_epoch: u32,
    /// Camera sequence number of the frame (within its epoch).
    pub frame_seq: u64,
    /// Capture time, seconds after the run's first plant state.
    pub capture_s: f64,
    /// Capture → pose published, ms.
    pub capture_to_pose_ms: f64,
    /// Pose published → command published, ms.
    pub pose_to_command_ms: f64,
    /// Capture → command published (end to end), ms.
    pub capture_to_command_ms: f64,
    /// Whether the pose was valid (an invalid pose still yields a hold command).
    pub pose_valid: bool,
}

/// Writes `rows` as CSV with a header line.
pub fn write_latency_csv<W: std::io::Write>(out: W, rows: &[FrameLatency]) -> csv::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    for r in rows {
        w.serialize(r)?;
    }
    if rows.is_empty() {
        w.write_record([
            "frame_epoch",
            "frame_seq",
            "capture_s",
            "capture_to_pose_ms",
            "pose_to_command_ms",
            "capture_to_command_ms",
            "pose_valid",
        ])?;
    }
    w.flush()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_keep_the_outlier() {
        let mut h = LatencyHistogram::default();
        for _ in 0..999 {
            h.record_between(0, 1_000_000);
        }
        h.record_between(0, 50_000_000);
        let s = h.summary().unwrap();
        assert_eq!(s.count, 1000);
        assert!((s.p50_ms - 1.0).abs() < 0.01);
        assert!((s.max_ms - 50.0).abs() < 0.1, "{s:?}");
        assert!(LatencyHistogram::default().summary().is_none());
    }

    #[test]
    fn latency_csv_has_one_row_per_frame_under_its_header() {
        let row = FrameLatency {
            frame_epoch: 1,
            frame_seq: 7,
            capture_s: 0.25,
            capture_to_pose_ms: 0.5,
            pose_to_command_ms: 0.125,
            capture_to_command_ms: 0.625,
            pose_valid: true,
        };
        let mut out = Vec::new();
        write_latency_csv(&mut out, &[row]).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines,
            [
                "frame_epoch,frame_seq,capture_s,capture_to_pose_ms,pose_to_command_ms,capture_to_command_ms,pose_valid",
                "1,7,0.25,0.5,0.125,0.625,true"
            ]
        );
        let mut empty = Vec::new();
        write_latency_csv(&mut empty, &[]).unwrap();
        assert_eq!(
            String::from_utf8(empty).unwrap(),
            lines[0].to_owned() + "\n"
        );
    }
}

/// Numbers the camera's incarnations in `rows` (sorted by capture time): one camera process
/// numbers its frames upwards from 0, so wherever `frame_seq` does not increase, a restarted
/// camera took over and the epoch goes up by one. `(frame_epoch, frame_seq)` then identifies
/// each frame of the run.
pub fn number_frame_epochs(rows: &mut [FrameLatency]) {
    let mut epoch = 0;
    let mut last_seq: Option<u64> = None;
    for r in rows.iter_mut() {
        if last_seq.is_some_and(|prev| r.frame_seq <= prev) {
            epoch += 1;
        }
        last_seq = Some(r.frame_seq);
        r.frame_epoch = epoch;
    }
}

/// Messages missing from a topic's sequence numbers, as the recorder saw them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Gaps {
    /// Plant states missing (lockstep: every state has the next seq; realtime states are
    /// per plant step and may skip steps by design, so this counts only in lockstep).
    pub plant_states: u64,
    /// Commands missing (command seq increases by 1 per command of one controller process).
    pub commands: u64,
    /// Frames without a pose: frames the estimator skipped (latest-frame-only) or poses the
    /// recorder lost.
    pub pose_frames: u64,
}

/// Adds the gap between `last` and `seq` to `count` and remembers `seq` (a restart that
/// resets the sequence is not a gap).
pub fn track_gap(last: &mut Option<u64>, seq: u64, count: &mut u64) {
    if let Some(prev) = *last
        && seq > prev + 1
    {
        *count += seq - prev - 1;
    }
    *last = Some(seq);
}
