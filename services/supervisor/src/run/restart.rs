//! The restart policy of one service: `never` / `on-failure` / `always`, at most
//! `max_restarts` within `window_s`, with a backoff that doubles per restart in the window.

use keepsight_config::{RestartConfig, RestartPolicy};
use std::time::Duration;

/// How a service process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// Exit code 0.
    Success,
    /// Exit code 2: the service rejected its input; restarting cannot help.
    BadInput,
    /// Any other exit code, or killed by a signal.
    Failure,
}

/// What to do after a service ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// Start it again after this delay.
    Restart(Duration),
    /// Stop the run: the service is needed and will not come back.
    GiveUp(&'static str),
}

/// Restart bookkeeping of one service.
#[derive(Debug, Clone)]
pub struct RestartTracker {
    config: RestartConfig,
    recent_s: Vec<f64>,
    /// Restarts so far in the whole run.
    pub total: u32,
}

impl RestartTracker {
    /// A tracker for `config`.
    pub fn new(config: &RestartConfig) -> Self {
        RestartTracker {
            config: config.clone(),
            recent_s: Vec::new(),
            total: 0,
        }
    }

    /// Decides on the end `exit` at run time `now_s` (seconds, any monotonic clock).
    pub fn on_exit(&mut self, exit: Exit, now_s: f64) -> Decision {
        let wanted = match (self.config.policy, exit) {
            (_, Exit::BadInput) => return Decision::GiveUp("it rejected its input (exit code 2)"),
            (RestartPolicy::Never, _) => false,
            (RestartPolicy::OnFailure, Exit::Success) => false,
            (RestartPolicy::OnFailure, Exit::Failure) | (RestartPolicy::Always, _) => true,
        };
        if !wanted {
            return Decision::GiveUp("its restart policy does not restart it");
        }
        self.recent_s.retain(|&t| now_s - t < self.config.window_s);
        if self.recent_s.len() as u32 >= self.config.max_restarts {
            return Decision::GiveUp("it exceeded max_restarts within window_s");
        }
        let backoff_ms = self.config.backoff_ms * 2f64.powi(self.recent_s.len() as i32);
        self.recent_s.push(now_s);
        self.total += 1;
        // Doubling is capped so that `now + backoff` cannot overflow.
        Decision::Restart(keepsight_config::duration_from_ms(
            backoff_ms.min(keepsight_config::MAX_SUPERVISOR_TIMEOUT_MS),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(policy: RestartPolicy) -> RestartConfig {
        RestartConfig {
            policy,
            max_restarts: 2,
            window_s: 10.0,
            backoff_ms: 100.0,
        }
    }

    #[test]
    fn on_failure_restarts_with_doubling_backoff_until_the_budget_is_spent() {
        let mut t = RestartTracker::new(&cfg(RestartPolicy::OnFailure));
        assert_eq!(
            t.on_exit(Exit::Failure, 0.0),
            Decision::Restart(Duration::from_millis(100))
        );
        assert_eq!(
            t.on_exit(Exit::Failure, 1.0),
            Decision::Restart(Duration::from_millis(200))
        );
        assert!(matches!(t.on_exit(Exit::Failure, 2.0), Decision::GiveUp(_)));
        assert_eq!(t.total, 2);
    }

    #[test]
    fn the_window_forgets_old_restarts() {
        let mut t = RestartTracker::new(&cfg(RestartPolicy::OnFailure));
        t.on_exit(Exit::Failure, 0.0);
        t.on_exit(Exit::Failure, 1.0);
        assert_eq!(
            t.on_exit(Exit::Failure, 30.0),
            Decision::Restart(Duration::from_millis(100))
        );
    }

    #[test]
    fn policies() {
        let mut never = RestartTracker::new(&cfg(RestartPolicy::Never));
        assert!(matches!(
            never.on_exit(Exit::Failure, 0.0),
            Decision::GiveUp(_)
        ));
        let mut on_failure = RestartTracker::new(&cfg(RestartPolicy::OnFailure));
        assert!(matches!(
            on_failure.on_exit(Exit::Success, 0.0),
            Decision::GiveUp(_)
        ));
        let mut always = RestartTracker::new(&cfg(RestartPolicy::Always));
        assert!(matches!(
            always.on_exit(Exit::Success, 0.0),
            Decision::Restart(_)
        ));
        assert!(matches!(
            always.on_exit(Exit::BadInput, 0.0),
            Decision::GiveUp(_)
        ));
    }
}
