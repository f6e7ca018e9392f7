//! What crossed the link, per service: frames and bytes each way, as the carrier put them on
//! the wire and took them off it (Zenoh's own framing not counted).

use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

/// Frames and bytes one service moved each way.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Frames sent to the peers.
    pub frames_out: u64,
    /// Bytes sent to the peers.
    pub bytes_out: u64,
    /// Frames received from the peers.
    pub frames_in: u64,
    /// Bytes received from the peers.
    pub bytes_in: u64,
}

/// The link's counters, shared by its channels (cheap to clone).
#[derive(Debug, Default, Clone)]
pub struct Traffic(Arc<Mutex<BTreeMap<String, Counts>>>);

impl Traffic {
    fn with(&self, label: &str, f: impl FnOnce(&mut Counts)) {
        let mut map = self.0.lock().expect("not poisoned");
        f(map.entry(label.to_owned()).or_default());
    }

    /// Counts a frame of `bytes` sent on `label`'s channel.
    pub fn sent(&self, label: &str, bytes: usize) {
        self.with(label, |c| {
            c.frames_out += 1;
            c.bytes_out += bytes as u64;
        });
    }

    /// Counts a frame of `bytes` received on `label`'s channel.
    pub fn received(&self, label: &str, bytes: usize) {
        self.with(label, |c| {
            c.frames_in += 1;
            c.bytes_in += bytes as u64;
        });
    }

    /// The counts so far, by service.
    pub fn snapshot(&self) -> BTreeMap<String, Counts> {
        self.0.lock().expect("not poisoned").clone()
    }
}

/// One line per service of what it moved over `seconds`: frames and bytes per second each
/// way.
pub fn rate_lines(counts: &BTreeMap<String, Counts>, seconds: f64) -> Vec<String> {
    let s = seconds.max(1e-9);
    counts
        .iter()
        .map(|(label, c)| {
            format!(
                "{label}: out {:.1} msg/s {:.0} B/s, in {:.1} msg/s {:.0} B/s",
                c.frames_out as f64 / s,
                c.bytes_out as f64 / s,
                c.frames_in as f64 / s,
                c.bytes_in as f64 / s
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_add_up_per_service_and_rates_divide_by_time() {
        let t = Traffic::default();
        for _ in 0..30 {
            t.sent("vision/pose", 200);
        }
        t.received("control/command", 100);
        let snap = t.snapshot();
        assert_eq!(snap["vision/pose"].frames_out, 30);
        assert_eq!(snap["vision/pose"].bytes_out, 6000);
        assert_eq!(snap["control/command"].frames_in, 1);
        let lines = rate_lines(&snap, 2.0);
        assert!(
            lines
                .iter()
                .any(|l| l.starts_with("vision/pose: out 15.0 msg/s 3000 B/s")),
            "{lines:?}"
        );
    }
}
