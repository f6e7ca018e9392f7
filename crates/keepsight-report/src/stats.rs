//! Latency distributions in nanoseconds: an HDR histogram (3 significant digits, no sample
//! dropped: values beyond the range are clamped) and its summary. One module for every
//! latency keepsight reports: a run's per-hop latency in `summary.json` and the benchmark.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Largest value recorded, nanoseconds (60 s); larger values are clamped, not dropped.
const MAX_NS: u64 = 60_000_000_000;

/// A latency distribution being recorded, nanoseconds.
#[derive(Debug, Clone)]
pub struct NsHistogram {
    hist: Histogram<u64>,
    sum_ns: u128,
}

impl Default for NsHistogram {
    fn default() -> Self {
        NsHistogram {
            hist: Histogram::new_with_bounds(1, MAX_NS, 3).expect("valid histogram bounds"),
            sum_ns: 0,
        }
    }
}

impl NsHistogram {
    /// Records one sample (0 counts as 1 ns, the histogram's floor).
    pub fn record_ns(&mut self, value_ns: u64) {
        let v = value_ns.clamp(1, MAX_NS);
        self.hist.record(v).expect("value within bounds");
        self.sum_ns += u128::from(v);
    }

    /// Records `to_ns - from_ns` (a negative difference, impossible on one clock, counts as 0).
    pub fn record_between(&mut self, from_ns: u64, to_ns: u64) {
        self.record_ns(to_ns.saturating_sub(from_ns));
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.hist.len()
    }

    /// The summary, or `None` when nothing was recorded.
    pub fn stats(&self) -> Option<Stats> {
        if self.hist.is_empty() {
            return None;
        }
        let q = |p: f64| self.hist.value_at_quantile(p) as f64;
        Some(Stats {
            count: self.hist.len(),
            min: Some(self.hist.min() as f64),
            p50: q(0.5),
            p90: Some(q(0.9)),
            p99: q(0.99),
            p99_9: q(0.999),
            max: self.hist.max() as f64,
            mean: Some(self.sum_ns as f64 / self.hist.len() as f64),
        })
    }
}

/// Summary of a distribution, in the unit of its measurement (`ns` for latencies).
/// Percentiles are HDR-histogram values (within 0.1 % of the exact sample).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Samples.
    pub count: u64,
    /// Smallest sample (absent when the source reports no minimum).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub min: Option<f64>,
    /// Median.
    pub p50: f64,
    /// 90th percentile (absent when the source reports none).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub p90: Option<f64>,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p99_9: f64,
    /// Largest sample (never dropped).
    pub max: f64,
    /// Arithmetic mean (absent when the source reports none).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub mean: Option<f64>,
}

impl Stats {
    /// Every value multiplied by `factor` (unit conversion, e.g. ms to ns).
    pub fn scaled(&self, factor: f64) -> Stats {
        let s = |v: f64| v * factor;
        Stats {
            count: self.count,
            min: self.min.map(s),
            p50: s(self.p50),
            p90: self.p90.map(s),
            p99: s(self.p99),
            p99_9: s(self.p99_9),
            max: s(self.max),
            mean: self.mean.map(s),
        }
    }

    /// Whether every present value is finite and the percentiles are ordered.
    pub fn is_consistent(&self) -> bool {
        let values = [
            self.min,
            Some(self.p50),
            self.p90,
            Some(self.p99),
            Some(self.p99_9),
            Some(self.max),
            self.mean,
        ];
        let finite = values.iter().flatten().all(|v| v.is_finite() && *v >= 0.0);
        let ordered = self.p50 <= self.p99 && self.p99 <= self.p99_9 && self.p99_9 <= self.max;
        finite && ordered && self.count > 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_outlier_and_orders_percentiles() {
        let mut h = NsHistogram::default();
        for i in 0..10_000u64 {
            h.record_ns(1_000 + i % 10);
        }
        h.record_ns(5_000_000);
        let s = h.stats().unwrap();
        assert_eq!(s.count, 10_001);
        assert!((s.p50 - 1_005.0).abs() <= 2.0, "{s:?}");
        assert!((s.max - 5_000_000.0).abs() / 5e6 < 1e-3, "{s:?}");
        assert!(s.mean.unwrap() > 1_400.0);
        assert!(s.is_consistent());
        assert!(NsHistogram::default().stats().is_none());
    }

    #[test]
    fn negative_and_zero_differences_floor_at_one_ns() {
        let mut h = NsHistogram::default();
        h.record_between(10, 5);
        h.record_ns(0);
        let s = h.stats().unwrap();
        assert_eq!((s.count, s.max), (2, 1.0));
    }

    #[test]
    fn scaling_converts_every_value() {
        let s = Stats {
            count: 3,
            min: None,
            p50: 1.0,
            p90: None,
            p99: 2.0,
            p99_9: 3.0,
            max: 4.0,
            mean: Some(2.0),
        }
        .scaled(1e6);
        assert_eq!((s.p50, s.max, s.mean), (1e6, 4e6, Some(2e6)));
        assert!(s.is_consistent());
    }
}
