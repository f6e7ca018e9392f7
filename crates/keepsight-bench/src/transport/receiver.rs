//! The subscriber's side of a case: records one-way latency of each new message after the
//! warm-up, checks the bytes the publisher wrote, and says what to acknowledge. No I/O.

use crate::transport::PeerReport;
use keepsight_report::stats::NsHistogram;

/// The byte the publisher writes into every payload byte of message `seq` (never 0, and
/// different for consecutive messages, so a stale buffer is detected).
pub fn fill_byte(seq: u64) -> u8 {
    (seq % 251) as u8 + 1
}

/// Subscriber state of one case.
#[derive(Debug, Default)]
pub struct Receiver {
    warmup: u64,
    last_seq: Option<u64>,
    latency: NsHistogram,
    received: u64,
    duplicates: u64,
    corrupt: u64,
}

impl Receiver {
    /// A receiver that does not record sequence numbers below `warmup`.
    pub fn new(warmup: u64) -> Self {
        Receiver {
            warmup,
            ..Receiver::default()
        }
    }

    /// Message `seq`, stamped `sent_ns` by the publisher, was in hand at `received_ns` with
    /// payload `first`..`last` bytes; returns the sequence number to acknowledge.
    pub fn on_message(
        &mut self,
        seq: u64,
        sent_ns: u64,
        received_ns: u64,
        first: u8,
        last: u8,
    ) -> u64 {
        if self.last_seq.is_some_and(|l| seq <= l) {
            self.duplicates += 1;
            return seq;
        }
        self.last_seq = Some(seq);
        self.received += 1;
        let expected = fill_byte(seq);
        if first != expected || last != expected {
            self.corrupt += 1;
        } else if seq >= self.warmup {
            self.latency.record_between(sent_ns, received_ns);
        }
        seq
    }

    /// Messages recorded.
    pub fn recorded(&self) -> u64 {
        self.latency.count()
    }

    /// The report for the publisher.
    pub fn report(&self, pinned_core: Option<usize>, pin_error: Option<String>) -> PeerReport {
        PeerReport {
            pinned_core,
            pin_error,
            received: self.received,
            duplicates: self.duplicates,
            corrupt: self.corrupt,
            latency_ns: self.latency.stats(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_after_warmup_skips_duplicates_and_flags_corruption() {
        let mut r = Receiver::new(2);
        for seq in 0..5 {
            let b = fill_byte(seq);
            assert_eq!(r.on_message(seq, 1_000, 1_000 + 100 * (seq + 1), b, b), seq);
        }
        assert_eq!(r.on_message(4, 0, 9_999_999, fill_byte(4), fill_byte(4)), 4);
        r.on_message(5, 0, 10, fill_byte(5), fill_byte(4));
        let rep = r.report(Some(1), None);
        assert_eq!((rep.received, rep.duplicates, rep.corrupt), (6, 1, 1));
        let s = rep.latency_ns.unwrap();
        assert_eq!((s.count, s.min, s.max), (3, Some(300.0), 500.0));
        assert_ne!(fill_byte(0), fill_byte(1));
        assert!((0..1000).all(|s| fill_byte(s) != 0));
    }
}
