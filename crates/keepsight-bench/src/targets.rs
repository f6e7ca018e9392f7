//! The targets and the comparison with iceoryx2's published numbers, evaluated on
//! the measurements of one run (never asserted anywhere: they are reported).

use crate::ids;
use crate::model::{BenchFile, Comparison, Target};
use crate::transport::{PAYLOADS, TransportKind, WakeMode};

const SMALLEST: usize = PAYLOADS[0].1;
const LARGEST: usize = PAYLOADS[4].1;
/// Payloads at and above 900 KB.
const LARGE: [usize; 2] = [PAYLOADS[3].1, PAYLOADS[4].1];

fn p50(b: &BenchFile, t: TransportKind, w: WakeMode, bytes: usize) -> Option<f64> {
    b.stats(&ids::transport_latency(t, w, bytes)).map(|s| s.p50)
}

fn ratio(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => Some(a / b),
        _ => None,
    }
}

/// Evaluates every target on `b`'s measurements.
pub fn evaluate(b: &BenchFile) -> Vec<Target> {
    let mut v = Vec::new();
    for w in WakeMode::ALL {
        let zc = |bytes| p50(b, TransportKind::ZeroCopy, w, bytes);
        v.push(Target::evaluate(
            &format!("zero-copy-flat-{}", w.name()),
            format!(
                "zero-copy p50 at 2.7 MB / p50 at 64 B, {}: within 2x (flat in size)",
                w.describe()
            ),
            ratio(zc(LARGEST), zc(SMALLEST)),
            "ratio",
            "<=",
            2.0,
        ));
        for bytes in LARGE {
            let sock = p50(b, TransportKind::Socket, w, bytes);
            v.push(Target::evaluate(
                &format!("zero-copy-speedup-{}-{bytes}", w.name()),
                format!(
                    "socket p50 / zero-copy p50 at {bytes} B, {}: at least 20x",
                    w.describe()
                ),
                ratio(sock, zc(bytes)),
                "ratio",
                ">=",
                20.0,
            ));
        }
    }
    // Out of the box the target is 1 ms; the tuned variants show what tuning adds.
    for (label, how, max_ms) in [
        (
            "30fps",
            "default scheduler, idle CPUs may sleep (as configured out of the box)",
            1.0,
        ),
        (
            "30fps-cpu-poll",
            "CPU latency limit 0 (supervisor.cpu_latency_limit_us = 0)",
            2.0,
        ),
        (
            "30fps-rt",
            "every process SCHED_FIFO 50 (supervisor.realtime_priority = 50)",
            2.0,
        ),
    ] {
        let p99 = b
            .stats(&ids::pipeline_hop(label, "capture_to_command"))
            .map(|s| s.p99);
        if p99.is_none() && label != "30fps" {
            continue; // not permitted here: the warnings say so
        }
        v.push(Target::evaluate(
            &format!("end-to-end-p99-{label}"),
            format!(
                "capture -> command p99 at 640x480, 30 fps, realtime closed loop, {how}: at most {max_ms} ms"
            ),
            p99,
            "ns",
            "<=",
            max_ms * 1e6,
        ));
    }
    v.push(Target::evaluate(
        "recording-overhead-30fps",
        format!(
            "capture -> command p99 at 30 fps with --record / without, same bench run: at most {}x",
            crate::recorded::MAX_P99_RATIO
        ),
        b.get(&crate::recorded::ratio_id()).and_then(|m| m.value),
        "ratio",
        "<=",
        crate::recorded::MAX_P99_RATIO,
    ));
    v.extend(crate::versus::targets(b));
    v.extend(crate::versus::time_targets(b));
    v
}

/// The zero-copy hop of this run against iceoryx2's published latency.
pub fn compare_with_iceoryx2(b: &BenchFile) -> Vec<Comparison> {
    let refs = [
        (
            "iceoryx2-busy-poll-same-core",
            "iceoryx2 README benchmark: two busy-polling threads in one process, same core (HT), payload not written, round trip / 2; i7-13700H",
            95.0,
            WakeMode::Busy,
        ),
        (
            "iceoryx2-busy-poll-cross-core",
            "iceoryx2 architecture comparison: same benchmark, threads on different cores; i7-13700H",
            326.0,
            WakeMode::Busy,
        ),
        (
            "iceoryx2-busy-poll-2core-vm",
            "iceoryx2 pub-sub benchmark (--bench-ipc, 8 KB) rebuilt on a 2-core Xeon VM like this one (reference notes)",
            440.0,
            WakeMode::Busy,
        ),
        (
            "iceoryx2-event-2core-vm",
            "iceoryx2 event benchmark (listener blocking_wait, one-way) on a 2-core Xeon VM, idle CPUs may sleep (reference notes)",
            37_000.0,
            WakeMode::EventCpuSleep,
        ),
    ];
    refs.into_iter()
        .map(|(id, published, published_ns, wake)| {
            let measured_id = ids::transport_latency(TransportKind::ZeroCopy, wake, SMALLEST);
            let measured_ns = b.stats(&measured_id).map(|s| s.p50);
            Comparison {
                id: id.into(),
                published: published.into(),
                published_ns,
                source: "iceoryx2 v0.10 README, internal/plots/*.dat, benchmarks/ (eclipse-iceoryx/iceoryx2)".into(),
                measured_id,
                measured_ns,
                ratio: measured_ns.map(|m| m / published_ns),
            }
        })
        .collect()
}
