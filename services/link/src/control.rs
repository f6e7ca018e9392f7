//! The run's control plane on the link: what a ground station asks a run, on Zenoh queries
//! beside the tunnel (iceoryx2's link relays publish-subscribe and event services only, and
//! a run's info and a stop request are questions that want an answer):
//!
//! - `keepsight/run/<run id>/info` answers the run's `run-info.json`;
//! - `keepsight/run/<run id>/stop` stops the run as Ctrl-C does. It is declared only when the
//!   link has a credential: every Zenoh session to this host then authenticated, and Zenoh's
//!   access control keeps the roles that may not stop from asking (`session_config.rs`).
//!   Without a credential nobody answers, and a remote stop is refused. Only a request that
//!   names this key exactly stops: a wildcard or listing query (`keepsight/**`, what Zenoh
//!   browsers issue) reaches the queryable too, and is answered nothing.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait;

const RUN_ROOT: &str = "keepsight/run";

/// The key of run `run_id`'s info.
pub fn info_key(run_id: &str) -> String {
    format!("{RUN_ROOT}/{run_id}/info")
}

/// The key of run `run_id`'s stop request.
pub fn stop_key(run_id: &str) -> String {
    format!("{RUN_ROOT}/{run_id}/stop")
}

/// The run id in a key of [`info_key`] or [`stop_key`].
pub fn run_id_of_key(key: &str) -> Option<&str> {
    let rest = key.strip_prefix(RUN_ROOT)?.strip_prefix('/')?;
    rest.split('/').next().filter(|id| !id.is_empty())
}

/// The queryables a run member serves (dropping it withdraws them).
pub struct ControlPlane {
    _info: zenoh::query::Queryable<()>,
    _stop: Option<zenoh::query::Queryable<()>>,
}

/// Serves run `run_id`'s info (the file `run_info`) and, when `stop` is given, its stop
/// request (`stop` is called on each; its text is the answer).
pub fn serve(
    session: &zenoh::Session,
    run_id: &str,
    run_info: PathBuf,
    stop: Option<Box<dyn Fn() -> Result<String, String> + Send + Sync>>,
) -> zenoh::Result<ControlPlane> {
    let key = info_key(run_id);
    let info = session
        .declare_queryable(&key)
        .callback({
            let key = key.clone();
            move |query| match std::fs::read(&run_info) {
                Ok(bytes) => {
                    let _ = query.reply(&key, bytes).wait();
                }
                Err(e) => tracing::debug!(error = %e, "run-info not readable yet"),
            }
        })
        .wait()?;
    let stop = match stop {
        None => None,
        Some(stop) => {
            let key = stop_key(run_id);
            Some(
                session
                    .declare_queryable(&key)
                    .callback({
                        let key = key.clone();
                        let warned = AtomicBool::new(false);
                        move |query| {
                            let asked = query.key_expr().as_str();
                            if !is_request_by_name(asked, &key) {
                                if !warned.swap(true, Ordering::Relaxed) {
                                    tracing::warn!(query = asked, "ignored a query that is not a stop request by name (a stop is one request for {key}); said once");
                                }
                                return;
                            }
                            tracing::warn!(
                                "a remote stop request arrived over the authenticated link"
                            );
                            let answer = match stop() {
                                Ok(text) => text,
                                Err(text) => format!("error: {text}"),
                            };
                            let _ = query.reply(&key, answer.into_bytes()).wait();
                        }
                    })
                    .wait()?,
            )
        }
    };
    Ok(ControlPlane {
        _info: info,
        _stop: stop,
    })
}

/// Whether a query for `asked` is the stop request for `key` itself: the same key, no
/// wildcard (a wildcard query intersects the key without naming it).
pub fn is_request_by_name(asked: &str, key: &str) -> bool {
    asked == key && !asked.contains('*') && !asked.contains('$')
}

/// Every run that answers on `session` within `timeout`: (run id, run-info bytes).
pub fn query_runs(session: &zenoh::Session, timeout: Duration) -> Vec<(String, Vec<u8>)> {
    let Ok(replies) = session
        .get(format!("{RUN_ROOT}/*/info"))
        .timeout(timeout)
        .wait()
    else {
        return Vec::new();
    };
    let mut runs = Vec::new();
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result()
            && let Some(id) = run_id_of_key(sample.key_expr().as_str())
        {
            runs.push((id.to_owned(), sample.payload().to_bytes().to_vec()));
        }
    }
    runs
}

/// Asks until some run answers or `patience` is over (the session may still be
/// connecting).
pub fn wait_for_runs(session: &zenoh::Session, patience: Duration) -> Vec<(String, Vec<u8>)> {
    let start = Instant::now();
    loop {
        let runs = query_runs(session, Duration::from_millis(500));
        if !runs.is_empty() || start.elapsed() >= patience {
            return runs;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Asks run `run_id` to stop; its answer, or `None` when nobody answered within `timeout`.
pub fn request_stop(session: &zenoh::Session, run_id: &str, timeout: Duration) -> Option<String> {
    let replies = session.get(stop_key(run_id)).timeout(timeout).wait().ok()?;
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result() {
            return Some(String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned());
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_carry_the_run_id() {
        assert_eq!(run_id_of_key(&info_key("run-1-abc")), Some("run-1-abc"));
        assert_eq!(run_id_of_key(&stop_key("r")), Some("r"));
        assert_eq!(run_id_of_key("keepsight/run//info"), None);
        assert_eq!(run_id_of_key("other/run/x/info"), None);
        let key = stop_key("run-1-abc");
        assert!(is_request_by_name(&key, &key));
        for wildcard in [
            "keepsight/**",
            "**",
            "keepsight/run/*/stop",
            "keepsight/run/**",
        ] {
            assert!(!is_request_by_name(wildcard, &key), "{wildcard}");
        }
    }
}
