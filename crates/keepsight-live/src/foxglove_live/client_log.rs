//! Log lines caused by clients, rate-limited: anyone who can reach the server can make them,
//! so at most [`BURST`] lines per [`WINDOW`] go to the log, then one line counting the rest
//! (summary.json `live` counts every event).

use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Client lines logged per window.
pub const BURST: u64 = 5;
/// The window.
pub const WINDOW: Duration = Duration::from_secs(30);

#[derive(Debug, Default)]
struct State {
    window_start: Option<Instant>,
    in_window: u64,
    suppressed: u64,
    logged: u64,
}

/// What to do with one client event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Log it; `suppressed` events since the last line were not logged (mention them).
    Log {
        /// Events counted but not logged since the last line.
        suppressed: u64,
    },
    /// Count it, do not log it.
    Suppress,
}

/// The limiter (shared by every client of one server).
#[derive(Debug, Default)]
pub struct ClientLog {
    state: Mutex<State>,
}

impl ClientLog {
    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Decides about one event at `now`.
    pub fn note(&self, now: Instant) -> Verdict {
        let mut s = self.lock();
        let fresh = s
            .window_start
            .is_none_or(|start| now.duration_since(start) >= WINDOW);
        if fresh {
            s.window_start = Some(now);
            s.in_window = 0;
        }
        if s.in_window < BURST {
            s.in_window += 1;
            s.logged += 1;
            let suppressed = std::mem::take(&mut s.suppressed);
            Verdict::Log { suppressed }
        } else {
            s.suppressed += 1;
            Verdict::Suppress
        }
    }

    /// Events not logged since the last line (taken: the caller logs them now).
    pub fn take_suppressed(&self) -> u64 {
        let mut s = self.lock();
        let n = std::mem::take(&mut s.suppressed);
        if n > 0 {
            s.logged += 1;
        }
        n
    }

    /// Lines logged so far (including the counting lines).
    pub fn lines_logged(&self) -> u64 {
        self.lock().logged
    }

    /// Logs `line` at WARN unless the limiter says not to.
    pub fn warn(&self, line: std::fmt::Arguments<'_>) {
        if let Verdict::Log { suppressed } = self.note(Instant::now()) {
            if suppressed > 0 {
                tracing::warn!(
                    "live: {line} ({suppressed} more client events since the last line were \
                     counted, not logged: summary.json live)"
                );
            } else {
                tracing::warn!("live: {line}");
            }
        }
    }

    /// Logs `line` at INFO unless the limiter says not to.
    pub fn info(&self, line: std::fmt::Arguments<'_>) {
        if let Verdict::Log { suppressed } = self.note(Instant::now()) {
            if suppressed > 0 {
                tracing::info!("live: {line} ({suppressed} more client events not logged)");
            } else {
                tracing::info!("live: {line}");
            }
        }
    }

    /// At the end: one line counting the events not logged, if any.
    pub fn finish(&self) {
        let n = self.take_suppressed();
        if n > 0 {
            tracing::warn!(
                "live: {n} more client events were counted, not logged (summary.json live)"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_burst_per_window_then_counted_silence() {
        let log = ClientLog::default();
        let t0 = Instant::now();
        let verdicts: Vec<Verdict> = (0..1111).map(|_| log.note(t0)).collect();
        let logged = verdicts
            .iter()
            .filter(|v| matches!(v, Verdict::Log { .. }))
            .count();
        assert_eq!(logged as u64, BURST);
        // The next window logs again and reports what it did not log.
        assert_eq!(
            log.note(t0 + WINDOW),
            Verdict::Log {
                suppressed: 1111 - BURST
            }
        );
        assert_eq!(log.take_suppressed(), 0);
        assert_eq!(log.lines_logged(), BURST + 1);
    }

    #[test]
    fn the_final_line_counts_the_rest() {
        let log = ClientLog::default();
        let t0 = Instant::now();
        for _ in 0..(BURST + 7) {
            log.note(t0);
        }
        assert_eq!(log.take_suppressed(), 7);
        assert_eq!(log.lines_logged(), BURST + 1);
    }
}
