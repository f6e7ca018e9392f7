//! `[live]`: the limits of the `keepsight run --live ADDR` Foxglove WebSocket server, which
//! anyone who can reach ADDR may connect to (docs/live.md).

use crate::validate::Validator;
use serde::{Deserialize, Serialize};

/// Upper bound of `live.max_clients` (each client may hold one message in flight, e.g. a
/// 300 KB frame, which bounds the server's memory).
pub const MAX_LIVE_CLIENTS: u32 = 32;
/// Upper bound of `live.queue_messages`.
pub const MAX_LIVE_QUEUE_MESSAGES: u32 = 65_536;
/// Upper bound of `live.slow_client_timeout_ms`.
pub const MAX_SLOW_CLIENT_TIMEOUT_MS: u32 = 600_000;

/// `[live]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveConfig {
    /// Clients served at once; one more is refused with a WebSocket close frame naming the
    /// limit (code 1013, "try again later").
    pub max_clients: u32,
    /// Messages queued for each client; when its queue is full the oldest message is
    /// dropped (counted in summary.json `live.messages_dropped.queue_full`).
    pub queue_messages: u32,
    /// A client whose connection takes no data for this long while messages wait for it is
    /// disconnected as slow (summary.json `live.clients_disconnected_slow`), ms.
    pub slow_client_timeout_ms: u32,
}

impl Default for LiveConfig {
    fn default() -> Self {
        LiveConfig {
            max_clients: 4,
            queue_messages: 256,
            slow_client_timeout_ms: 5_000,
        }
    }
}

impl LiveConfig {
    pub(crate) fn validate(&self, v: &mut Validator) {
        v.count_in(
            "live.max_clients",
            u64::from(self.max_clients),
            1,
            u64::from(MAX_LIVE_CLIENTS),
        );
        v.count_in(
            "live.queue_messages",
            u64::from(self.queue_messages),
            1,
            u64::from(MAX_LIVE_QUEUE_MESSAGES),
        );
        v.count_in(
            "live.slow_client_timeout_ms",
            u64::from(self.slow_client_timeout_ms),
            100,
            u64::from(MAX_SLOW_CLIENT_TIMEOUT_MS),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(c: &LiveConfig) -> Result<(), (String, String)> {
        let mut v = Validator::default();
        c.validate(&mut v);
        v.finish()
    }

    #[test]
    fn the_defaults_are_small_and_valid() {
        let c = LiveConfig::default();
        assert!(check(&c).is_ok());
        assert!(c.max_clients <= 8, "a small default: {}", c.max_clients);
    }

    #[test]
    fn every_limit_has_a_range_naming_its_key() {
        for (c, key) in [
            (
                LiveConfig {
                    max_clients: 0,
                    ..LiveConfig::default()
                },
                "live.max_clients",
            ),
            (
                LiveConfig {
                    max_clients: MAX_LIVE_CLIENTS + 1,
                    ..LiveConfig::default()
                },
                "live.max_clients",
            ),
            (
                LiveConfig {
                    queue_messages: 0,
                    ..LiveConfig::default()
                },
                "live.queue_messages",
            ),
            (
                LiveConfig {
                    slow_client_timeout_ms: 10,
                    ..LiveConfig::default()
                },
                "live.slow_client_timeout_ms",
            ),
        ] {
            let (k, reason) = check(&c).unwrap_err();
            assert_eq!(k, key);
            assert!(reason.contains("must be within"), "{reason}");
        }
    }
}
