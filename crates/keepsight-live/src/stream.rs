//! `echo` and `hz`: a topic's messages, or its rate, printed until a count is reached, the
//! run ends, the reader closes the pipe, or a stop signal arrives.

use crate::decode;
use crate::error::LiveError;
use crate::observer::Observer;
use crate::rate::{self, RateWindow};
use crate::tap::TopicTap;
use keepsight_ipc::{LoopExit, Wake, run_wait_loop};
use std::io::Write;
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// How often the queue is drained.
const POLL: Duration = Duration::from_millis(10);
/// How often the run's lock is looked at.
const LIVENESS_PERIOD: Duration = Duration::from_millis(500);

/// How a stream ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamEnd {
    /// The requested count was printed.
    Count,
    /// The run ended.
    RunEnded,
    /// Stdout was closed (`| head -1`).
    PipeClosed,
    /// SIGINT, SIGTERM or SIGHUP.
    Signal,
}

/// Writes one line to stdout; a closed pipe is reported, not an error.
fn out_line(line: &str) -> Result<(), ()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{line}")
        .and_then(|_| out.flush())
        .map_err(|_| ())
}

/// Polls `tap` every [`POLL`] and calls `each` with the queue's messages; `each` says when
/// the stream is done.
fn pump(
    observer: &Observer,
    tap: &TopicTap,
    mut each: impl FnMut(serde_json::Value) -> Option<StreamEnd>,
    mut tick: impl FnMut() -> Option<StreamEnd>,
) -> Result<StreamEnd, LiveError> {
    let mut end = None;
    let mut error = None;
    let mut last_live_check = Instant::now();
    let exit = run_wait_loop::<()>(&[], Some(POLL), |wake| {
        if wake != Wake::Tick {
            return ControlFlow::Continue(());
        }
        if let Err(e) = tap.drain(|v| {
            if end.is_none() {
                end = each(v);
            }
        }) {
            error = Some(e);
            return ControlFlow::Break(());
        }
        end = end.or_else(&mut tick);
        if end.is_none() && last_live_check.elapsed() >= LIVENESS_PERIOD {
            last_live_check = Instant::now();
            if !observer.run_live() {
                end = Some(StreamEnd::RunEnded);
            }
        }
        match end {
            Some(_) => ControlFlow::Break(()),
            None => ControlFlow::Continue(()),
        }
    })?;
    if let Some(e) = error {
        return Err(e);
    }
    Ok(match exit {
        LoopExit::Terminated => StreamEnd::Signal,
        LoopExit::Stopped => end.unwrap_or(StreamEnd::Signal),
    })
}

/// `echo`: each message as one line (JSON with `json`), up to `count` messages.
pub fn echo(
    observer: &Observer,
    tap: &TopicTap,
    count: Option<u64>,
    json: bool,
) -> Result<StreamEnd, LiveError> {
    let mut printed = 0u64;
    pump(
        observer,
        tap,
        |v| {
            let line = if json {
                v.to_string()
            } else {
                decode::text_line(&v)
            };
            if out_line(&line).is_err() {
                return Some(StreamEnd::PipeClosed);
            }
            printed += 1;
            count.filter(|&c| printed >= c).map(|_| StreamEnd::Count)
        },
        || None,
    )
}

/// `hz`: once a second, the rate over the last `window_s` (from the messages' own stamps),
/// up to `count` reports.
pub fn hz(
    observer: &Observer,
    tap: &TopicTap,
    window_s: f64,
    count: Option<u64>,
    json: bool,
) -> Result<StreamEnd, LiveError> {
    let topic = keepsight_msgs::topics::all()
        .into_iter()
        .find(|t| t.id == tap.id())
        .map_or("?", |t| t.name);
    let window = std::cell::RefCell::new(RateWindow::new((window_s * 1e9) as u64));
    let id = tap.id();
    let mut next_report = Instant::now() + Duration::from_secs(1);
    let mut reports = 0u64;
    pump(
        observer,
        tap,
        |v| {
            if let Some(t) = decode::stamp_ns(id, &v) {
                window.borrow_mut().push(t, decode::seq(id, &v));
            }
            None
        },
        || {
            if Instant::now() < next_report {
                return None;
            }
            next_report += Duration::from_secs(1);
            let s = window.borrow().stats()?;
            let line = if json {
                let mut v = serde_json::to_value(s).expect("plain numbers");
                v["topic"] = topic.into();
                v["window_s"] = window_s.into();
                v.to_string()
            } else {
                rate::text_line(topic, &s)
            };
            if out_line(&line).is_err() {
                return Some(StreamEnd::PipeClosed);
            }
            reports += 1;
            count.filter(|&c| reports >= c).map(|_| StreamEnd::Count)
        },
    )
}
