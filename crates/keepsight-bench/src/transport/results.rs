//! Transport outcomes as `bench.json` measurements.

use crate::ids;
use crate::model::{Measurement, Params, Part};
use crate::transport::CaseOutcome;

/// The latency and rate measurements of every case that produced them.
pub fn measurements(outcomes: &[CaseOutcome]) -> Vec<Measurement> {
    let mut v = Vec::new();
    for o in outcomes {
        let c = o.case;
        let params = Params {
            transport: Some(c.transport.name().into()),
            wake: Some(c.wake.name().into()),
            payload_bytes: Some(c.payload_bytes as u64),
            ..Params::default()
        };
        if let Some(stats) = o.peer.latency_ns {
            v.push(Measurement::distribution(
                ids::transport_latency(c.transport, c.wake, c.payload_bytes),
                Part::Transport,
                "ns",
                "one-way latency, publisher stamp after filling the payload to the message in hand at the subscriber (CLOCK_MONOTONIC, separate processes)",
                params.clone(),
                stats,
            ));
        }
        if let Some(rate) = o.messages_per_s {
            v.push(Measurement::scalar(
                ids::transport_rate(c.transport, c.wake, c.payload_bytes),
                Part::Transport,
                "messages/s",
                "messages per second with one message in flight (send, receive, acknowledge)",
                params,
                rate,
            ));
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transport::{Case, PeerReport, TransportKind, WakeMode};
    use keepsight_report::stats::NsHistogram;

    #[test]
    fn one_latency_and_one_rate_per_case() {
        let mut h = NsHistogram::default();
        h.record_ns(1_000);
        let outcome = CaseOutcome {
            case: Case {
                transport: TransportKind::Socket,
                wake: WakeMode::Event,
                payload_bytes: 4096,
            },
            peer: PeerReport {
                pinned_core: Some(1),
                pin_error: None,
                received: 2,
                duplicates: 0,
                corrupt: 0,
                latency_ns: h.stats(),
            },
            messages_per_s: Some(5_000.0),
            measured: 1,
            resends: 0,
        };
        let m = measurements(&[outcome]);
        assert_eq!(m.len(), 2);
        assert_eq!(m[0].id, "transport/socket/event/4096/latency");
        assert_eq!(
            (m[0].unit.as_str(), m[1].unit.as_str()),
            ("ns", "messages/s")
        );
        assert!(m.iter().all(|x| x.is_complete()));
    }
}
