//! `bench.json`: one object per measurement, each with its unit (documented in
//! `docs/benchmarks.md`). The markdown tables and the SVG are drawn from this model only.

use crate::machine::Machine;
use crate::sysload::LoadSample;
use keepsight_report::stats::Stats;
use serde::{Deserialize, Serialize};

/// Version tag of the file layout.
pub const SCHEMA: &str = "keepsight-bench/1";

/// The whole `bench.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BenchFile {
    /// [`SCHEMA`].
    pub schema: String,
    /// Whether `--quick` was given (fewer samples; numbers are indicative only).
    pub quick: bool,
    /// Start of the bench, seconds since the Unix epoch.
    pub started_unix_s: u64,
    /// Wall-clock duration of the whole bench, seconds.
    pub duration_s: f64,
    /// The machine it ran on.
    pub machine: Machine,
    /// How busy the machine was before each part (other load).
    pub load: Vec<LoadSample>,
    /// Core pinning of the transport peers.
    pub pinning: Pinning,
    /// The CPU wake-up latency limit the transport cases ran under.
    pub cpu_latency: CpuLatencyInfo,
    /// Every measurement.
    pub measurements: Vec<Measurement>,
    /// The targets, evaluated from the measurements of this run.
    pub targets: Vec<Target>,
    /// This run's zero-copy hop against iceoryx2's own published latency.
    pub comparisons: Vec<Comparison>,
    /// Anything that makes numbers of this run less trustworthy (load, pinning, errors).
    pub warnings: Vec<String>,
}

/// The three parts of the bench.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Part {
    /// Publisher process to subscriber process, zero-copy vs socket.
    Transport,
    /// The real closed loop in realtime.
    Pipeline,
    /// Per-operation compute cost in one thread.
    Compute,
}

/// Whether a measurement is a distribution (`stats`) or a single number (`value`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// `stats` holds count and percentiles.
    Distribution,
    /// `value` holds the number.
    Scalar,
}

/// What a measurement was taken of; only the keys that apply are present.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// `zero-copy` or `socket`.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub transport: Option<String>,
    /// `event` (blocking wake-up) or `busy` (polling).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub wake: Option<String>,
    /// Payload size, bytes.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub payload_bytes: Option<u64>,
    /// Camera frame rate, Hz.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub fps: Option<f64>,
    /// Scheduling of the pipeline processes, e.g. `SCHED_FIFO priority 50`.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub scheduling: Option<String>,
    /// Pipeline hop, e.g. `capture_to_command`.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub hop: Option<String>,
    /// Compute operation, e.g. `detect_and_pose`.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub op: Option<String>,
    /// Image size, e.g. `640x480`.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub image: Option<String>,
}

/// One measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// Unique id, `part/...` (see `docs/benchmarks.md`).
    pub id: String,
    /// The part it belongs to.
    pub part: Part,
    /// Distribution or scalar.
    pub kind: Kind,
    /// Unit of `stats` or `value`: `ns`, `messages/s`, `frames`, `frames/s`.
    pub unit: String,
    /// What exactly was measured, in words.
    pub description: String,
    /// Parameters.
    pub params: Params,
    /// The distribution (kind `distribution`).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub stats: Option<Stats>,
    /// The number (kind `scalar`).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub value: Option<f64>,
}

impl Measurement {
    /// A distribution measurement.
    pub fn distribution(
        id: String,
        part: Part,
        unit: &str,
        description: &str,
        params: Params,
        stats: Stats,
    ) -> Self {
        Measurement {
            id,
            part,
            kind: Kind::Distribution,
            unit: unit.to_owned(),
            description: description.to_owned(),
            params,
            stats: Some(stats),
            value: None,
        }
    }

    /// A scalar measurement.
    pub fn scalar(
        id: String,
        part: Part,
        unit: &str,
        description: &str,
        params: Params,
        value: f64,
    ) -> Self {
        Measurement {
            id,
            part,
            kind: Kind::Scalar,
            unit: unit.to_owned(),
            description: description.to_owned(),
            params,
            stats: None,
            value: Some(value),
        }
    }

    /// Whether the measurement carries what its kind promises, with finite values.
    pub fn is_complete(&self) -> bool {
        !self.unit.is_empty()
            && match self.kind {
                Kind::Distribution => self.stats.is_some_and(|s| s.is_consistent()),
                Kind::Scalar => self.value.is_some_and(|v| v.is_finite()),
            }
    }
}

/// Core pinning of the two transport processes.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Pinning {
    /// Core of the publisher (the bench process), if pinning was attempted.
    pub publisher_core: Option<usize>,
    /// Core of the subscriber (the peer process), if pinning was attempted.
    pub subscriber_core: Option<usize>,
    /// Whether the publisher was pinned.
    pub publisher_pinned: bool,
    /// Whether every subscriber process reported itself pinned.
    pub subscriber_pinned: bool,
    /// Why pinning was skipped or failed, if it was.
    pub note: String,
}

/// The PM QoS CPU wake-up latency limit (`/dev/cpu_dma_latency`) of the transport part.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CpuLatencyInfo {
    /// Limit held during the `event` and `busy` cases, µs (`None`: not permitted, so no
    /// `event` cases ran); never held during `event-cpu-sleep` cases.
    pub limit_us: Option<u32>,
    /// The limit in force before the bench (the kernel's default, 2000000000 µs meaning
    /// none, unless another process holds one), µs.
    pub kernel_default_us: Option<i64>,
}

/// One of the targets, evaluated on this run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Target {
    /// Short id, e.g. `zero-copy-flat-event`.
    pub id: String,
    /// The target in words.
    pub description: String,
    /// Measured value (absent when an input measurement is missing).
    pub measured: Option<f64>,
    /// Unit of `measured` and `threshold` (`ratio`, `ns`).
    pub unit: String,
    /// `<=` or `>=`.
    pub comparison: String,
    /// The threshold.
    pub threshold: f64,
    /// Whether the target was met (absent when not measured).
    pub met: Option<bool>,
}

impl Target {
    /// Evaluates `measured` against `threshold` with `comparison` (`<=` or `>=`).
    pub fn evaluate(
        id: &str,
        description: String,
        measured: Option<f64>,
        unit: &str,
        comparison: &str,
        threshold: f64,
    ) -> Self {
        let met = measured.filter(|m| m.is_finite()).map(|m| {
            if comparison == "<=" {
                m <= threshold
            } else {
                m >= threshold
            }
        });
        Target {
            id: id.to_owned(),
            description,
            measured,
            unit: unit.to_owned(),
            comparison: comparison.to_owned(),
            threshold,
            met,
        }
    }
}

/// A measured number next to a published one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Short id, e.g. `iceoryx2-busy-poll`.
    pub id: String,
    /// What the published number is and how it was measured.
    pub published: String,
    /// The published value, ns.
    pub published_ns: f64,
    /// Where it was published.
    pub source: String,
    /// The measurement of this run compared with it.
    pub measured_id: String,
    /// Its median, ns (absent when not measured).
    pub measured_ns: Option<f64>,
    /// measured / published.
    pub ratio: Option<f64>,
}

impl BenchFile {
    /// The measurement with `id`.
    pub fn get(&self, id: &str) -> Option<&Measurement> {
        self.measurements.iter().find(|m| m.id == id)
    }

    /// The distribution of measurement `id`.
    pub fn stats(&self, id: &str) -> Option<&Stats> {
        self.get(id).and_then(|m| m.stats.as_ref())
    }

    /// The value of scalar measurement `id`.
    pub fn value(&self, id: &str) -> Option<f64> {
        self.get(id).and_then(|m| m.value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_compare_both_ways_and_missing_is_unknown() {
        let le = Target::evaluate("a", "x".into(), Some(1.5), "ratio", "<=", 2.0);
        let ge = Target::evaluate("b", "x".into(), Some(15.0), "ratio", ">=", 20.0);
        let none = Target::evaluate("c", "x".into(), None, "ns", "<=", 1.0);
        assert_eq!((le.met, ge.met, none.met), (Some(true), Some(false), None));
    }

    #[test]
    fn scalar_with_nan_is_incomplete() {
        let m = Measurement::scalar(
            "x".into(),
            Part::Pipeline,
            "frames",
            "d",
            Params::default(),
            f64::NAN,
        );
        assert!(!m.is_complete());
        let m = Measurement::scalar(
            "x".into(),
            Part::Pipeline,
            "frames",
            "d",
            Params::default(),
            3.0,
        );
        assert!(m.is_complete());
        let json = serde_json::to_value(&m).unwrap();
        assert_eq!(json["kind"], "scalar");
        assert!(json.get("stats").is_none());
    }
}
