//! What the `--live` server counted: clients accepted and refused, messages sent and dropped
//! per reason, clients disconnected (summary.json `live`).

use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};

/// Why messages meant for a client were not sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropReason {
    /// The client's queue was full: the oldest message went.
    QueueFull,
    /// Still queued when the client was disconnected for being slow.
    SlowClient,
    /// Still queued when the client was disconnected for its invalid messages.
    InvalidClient,
}

impl DropReason {
    /// The key in summary.json `live.messages_dropped`.
    pub const fn name(self) -> &'static str {
        match self {
            DropReason::QueueFull => "queue_full",
            DropReason::SlowClient => "slow_client",
            DropReason::InvalidClient => "invalid_client",
        }
    }
}

/// The server's counters, updated from the relay thread and the server thread.
#[derive(Debug, Default)]
pub struct LiveStats {
    /// Clients that completed the handshake and were served.
    pub clients_accepted: AtomicU64,
    /// Clients refused: `live.max_clients` were connected, or too many handshakes pending.
    pub clients_refused: AtomicU64,
    /// Connections that did not complete a WebSocket handshake in time or correctly.
    pub handshakes_failed: AtomicU64,
    /// Clients disconnected because they took no data for `live.slow_client_timeout_ms`.
    pub clients_disconnected_slow: AtomicU64,
    /// Clients disconnected for sending too many invalid messages.
    pub clients_disconnected_invalid: AtomicU64,
    /// Invalid or unsupported client messages (malformed, unknown channel, ...).
    pub client_errors: AtomicU64,
    /// Messages sent to clients.
    pub messages_sent: AtomicU64,
    dropped_queue_full: AtomicU64,
    dropped_slow_client: AtomicU64,
    dropped_invalid_client: AtomicU64,
}

impl LiveStats {
    /// Adds `n` to a counter.
    pub fn add(counter: &AtomicU64, n: u64) {
        counter.fetch_add(n, Ordering::Relaxed);
    }

    /// Counts `n` messages dropped for `reason`.
    pub fn dropped(&self, reason: DropReason, n: u64) {
        if n > 0 {
            Self::add(self.drop_counter(reason), n);
        }
    }

    fn drop_counter(&self, reason: DropReason) -> &AtomicU64 {
        match reason {
            DropReason::QueueFull => &self.dropped_queue_full,
            DropReason::SlowClient => &self.dropped_slow_client,
            DropReason::InvalidClient => &self.dropped_invalid_client,
        }
    }

    /// The counters now, for the report.
    pub fn report(&self, server: ServerFacts, client_log_lines: u64) -> LiveReport {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        let messages_dropped = [
            DropReason::QueueFull,
            DropReason::SlowClient,
            DropReason::InvalidClient,
        ]
        .into_iter()
        .map(|r| (r.name(), get(self.drop_counter(r))))
        .collect();
        LiveReport {
            addr: server.addr,
            loopback: server.loopback,
            max_clients: server.max_clients,
            queue_messages: server.queue_messages,
            clients_accepted: get(&self.clients_accepted),
            clients_refused: get(&self.clients_refused),
            handshakes_failed: get(&self.handshakes_failed),
            clients_disconnected_slow: get(&self.clients_disconnected_slow),
            clients_disconnected_invalid: get(&self.clients_disconnected_invalid),
            client_errors: get(&self.client_errors),
            client_log_lines,
            messages_sent: get(&self.messages_sent),
            messages_dropped,
        }
    }
}

/// The server's settings, as the report states them.
#[derive(Debug, Clone)]
pub struct ServerFacts {
    /// The bound address.
    pub addr: String,
    /// Whether it is a loopback address.
    pub loopback: bool,
    /// `live.max_clients`.
    pub max_clients: u32,
    /// `live.queue_messages`.
    pub queue_messages: u32,
}

/// summary.json `live`: the `--live` server over the run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LiveReport {
    /// The address it listened on.
    pub addr: String,
    /// Whether that address was loopback (false: reachable from the network, and warned).
    pub loopback: bool,
    /// `live.max_clients`.
    pub max_clients: u32,
    /// `live.queue_messages`.
    pub queue_messages: u32,
    /// Clients served.
    pub clients_accepted: u64,
    /// Clients refused (`live.max_clients` reached, or too many pending handshakes).
    pub clients_refused: u64,
    /// Connections without a valid WebSocket handshake in time.
    pub handshakes_failed: u64,
    /// Clients disconnected for taking no data for `live.slow_client_timeout_ms`.
    pub clients_disconnected_slow: u64,
    /// Clients disconnected for too many invalid messages.
    pub clients_disconnected_invalid: u64,
    /// Invalid or unsupported messages from clients.
    pub client_errors: u64,
    /// Log lines written about clients, errors or not (at most 5 per 30 s and a line
    /// counting the rest: every event is counted here, not every one is logged).
    pub client_log_lines: u64,
    /// Messages sent to clients.
    pub messages_sent: u64,
    /// Messages not sent, per reason: `queue_full`, `slow_client`, `invalid_client`.
    pub messages_dropped: BTreeMap<&'static str, u64>,
}
