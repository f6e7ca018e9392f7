//! Rate statistics over a sliding window of message stamps, like `ros2 topic hz`: rate,
//! and mean / min / max / standard deviation of the period.

use serde::Serialize;
use std::collections::VecDeque;

/// One report of a topic's rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RateStats {
    /// Messages per second (1 / mean period).
    pub rate_hz: f64,
    /// Mean period, ms.
    pub period_mean_ms: f64,
    /// Shortest period, ms.
    pub period_min_ms: f64,
    /// Longest period, ms.
    pub period_max_ms: f64,
    /// Standard deviation of the period, ms.
    pub period_std_ms: f64,
    /// Periods in the window.
    pub periods: usize,
    /// Sequence numbers per second over the window (for messages that carry one): the
    /// publisher's own rate, counting the messages it numbered but did not send or the
    /// observer lost (a realtime plant numbers every simulation step, and publishes one
    /// state per wake-up).
    pub seq_rate_hz: Option<f64>,
}

/// The stamps of the last `window_ns` of a topic.
#[derive(Debug, Clone)]
pub struct RateWindow {
    window_ns: u64,
    stamps: VecDeque<u64>,
    seqs: VecDeque<Option<u64>>,
}

impl RateWindow {
    /// A window `window_ns` long.
    pub fn new(window_ns: u64) -> Self {
        RateWindow {
            window_ns,
            stamps: VecDeque::new(),
            seqs: VecDeque::new(),
        }
    }

    /// Adds a message's stamp (and its sequence number, if it has one). A stamp before the
    /// newest one (a restarted publisher, a fresh clock) starts the window over.
    pub fn push(&mut self, stamp_ns: u64, seq: Option<u64>) {
        if self.stamps.back().is_some_and(|&last| stamp_ns < last) {
            self.stamps.clear();
            self.seqs.clear();
        }
        self.stamps.push_back(stamp_ns);
        self.seqs.push_back(seq);
        while self
            .stamps
            .front()
            .is_some_and(|&first| stamp_ns - first > self.window_ns)
        {
            self.stamps.pop_front();
            self.seqs.pop_front();
        }
    }

    /// The statistics of the window, once it holds two stamps.
    pub fn stats(&self) -> Option<RateStats> {
        let n = self.stamps.len().checked_sub(1).filter(|&n| n > 0)?;
        let periods = self
            .stamps
            .iter()
            .zip(self.stamps.iter().skip(1))
            .map(|(a, b)| (b - a) as f64 / 1e6);
        let (mut min, mut max, mut sum, mut sum_sq) = (f64::MAX, 0.0f64, 0.0, 0.0);
        for p in periods {
            min = min.min(p);
            max = max.max(p);
            sum += p;
            sum_sq += p * p;
        }
        let mean = sum / n as f64;
        let span_s = (self.stamps[n] - self.stamps[0]) as f64 / 1e9;
        let seq_rate_hz = match (self.seqs[0], self.seqs[n]) {
            (Some(a), Some(b)) if b >= a && span_s > 0.0 => Some((b - a) as f64 / span_s),
            _ => None,
        };
        let var = (sum_sq / n as f64 - mean * mean).max(0.0);
        Some(RateStats {
            rate_hz: if mean > 0.0 { 1e3 / mean } else { 0.0 },
            period_mean_ms: mean,
            period_min_ms: min,
            period_max_ms: max,
            period_std_ms: var.sqrt(),
            periods: n,
            seq_rate_hz,
        })
    }

    /// The newest stamp.
    pub fn newest_ns(&self) -> Option<u64> {
        self.stamps.back().copied()
    }
}

/// The `hz` line: `plant/state: 851.20 Hz  period mean 1.175 ms  min ...  seq 1000.0/s`.
pub fn text_line(topic: &str, s: &RateStats) -> String {
    let seq = s
        .seq_rate_hz
        .map_or(String::new(), |r| format!("  seq {r:.1}/s"));
    format!(
        "{topic}: {:.2} Hz  period mean {:.3} ms  min {:.3} ms  max {:.3} ms  std {:.3} ms  window {} periods{seq}",
        s.rate_hz, s.period_mean_ms, s.period_min_ms, s.period_max_ms, s.period_std_ms, s.periods
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_steady_stream_has_its_rate_and_a_jittered_one_its_spread() {
        let mut w = RateWindow::new(1_000_000_000);
        assert!(w.stats().is_none());
        for i in 0..100u64 {
            // Every other message published: numbered at 200 Hz, sent at 100 Hz.
            w.push(i * 10_000_000, Some(2 * i));
        }
        let s = w.stats().unwrap();
        assert!((s.rate_hz - 100.0).abs() < 1e-9, "{s:?}");
        assert!((s.seq_rate_hz.unwrap() - 200.0).abs() < 1e-9, "{s:?}");
        assert!(s.period_std_ms < 1e-6 && s.periods == 99);
        let mut j = RateWindow::new(1_000_000_000);
        for (i, t) in [0u64, 8, 20, 28, 40].iter().enumerate() {
            j.push(t * 1_000_000, None);
            assert_eq!(j.newest_ns(), Some(t * 1_000_000), "{i}");
        }
        let s = j.stats().unwrap();
        assert_eq!((s.period_min_ms, s.period_max_ms), (8.0, 12.0));
        assert!((s.period_std_ms - 2.0).abs() < 1e-9, "{s:?}");
        assert!((s.rate_hz - 100.0).abs() < 1e-9);
        assert_eq!(s.seq_rate_hz, None);
    }

    #[test]
    fn the_window_slides_and_a_clock_reset_starts_over() {
        let mut w = RateWindow::new(100);
        for t in [0, 50, 100, 150, 200] {
            w.push(t, None);
        }
        assert_eq!(w.stats().unwrap().periods, 2, "only the last 100 ns");
        w.push(10, None);
        assert!(w.stats().is_none());
    }
}
