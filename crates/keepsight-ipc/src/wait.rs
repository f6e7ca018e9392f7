//! The wait loop: blocks on several inputs' listeners (never spins), with an optional
//! deadline per input (for watchdogs) and an optional interval tick; returns cleanly on
//! SIGINT/SIGTERM/SIGHUP and resumes after any other signal (SIGSTOP + SIGCONT, a debugger
//! attaching): an interrupted wait is not a stop request.

use crate::error::IpcError;
use crate::ports::{Ipc, PUBLISHER_DEAD_EVENT, REHEARSAL_EVENT, Wakeable};
use crate::{heartbeat, signals};
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use std::ops::ControlFlow;
use std::time::Duration;

/// One input of the wait loop, named by the caller's key `K` (typically a small `Copy` enum
/// of the node's inputs), which every [`Wake`] of this input carries.
pub struct WaitInput<'a, K> {
    /// The caller's name for this input.
    pub key: K,
    /// The port to block on.
    pub source: &'a dyn Wakeable,
    /// Report [`Wake::Deadline`] when this input is silent for this long.
    pub deadline: Option<Duration>,
}

impl<'a, K> WaitInput<'a, K> {
    /// An input without a deadline.
    pub fn new(key: K, source: &'a dyn Wakeable) -> Self {
        WaitInput {
            key,
            source,
            deadline: None,
        }
    }

    /// An input that reports [`Wake::Deadline`] after `deadline` of silence.
    pub fn with_deadline(key: K, source: &'a dyn Wakeable, deadline: Duration) -> Self {
        WaitInput {
            key,
            source,
            deadline: Some(deadline),
        }
    }
}

/// Why the loop woke up; `K` names the input (see [`WaitInput::key`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake<K> {
    /// The input was notified: new samples are queued (drain them all).
    Data(K),
    /// The input was silent for longer than its deadline.
    Deadline(K),
    /// A publisher of the input died and its resources were cleaned up.
    PublisherDied(K),
    /// The interval tick fired.
    Tick,
    /// The input's publisher announced that its next sample is due soon
    /// ([`crate::REHEARSAL_EVENT`]): run the hot path without effects, so that its code and
    /// data are in the caches when the sample comes. Reported only when no data came with
    /// it.
    Rehearse(K),
}

/// How the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopExit {
    /// The callback returned `ControlFlow::Break`.
    Stopped,
    /// SIGINT, SIGTERM or SIGHUP arrived (see [`crate::signals`]).
    Terminated,
}

/// Longest single block of the wait: bounds how late a stop signal that lands just before
/// the wait blocks is noticed, and keeps the heartbeat going while the inputs are idle.
pub const MAX_BLOCK: Duration = Duration::from_millis(200);

/// Blocks on `inputs` (and the optional `tick`) and calls `on_wake` for every wake-up until it
/// breaks or a stop signal (SIGINT/SIGTERM/SIGHUP) arrives. Listener notifications are
/// consumed before `on_wake` runs, so the loop never busy-waits. A wait interrupted by any
/// other signal (EINTR after SIGSTOP/SIGCONT, ptrace) simply resumes. Every pass beats the
/// process's [`heartbeat`], so the supervisor can tell a hung process from a busy one.
pub fn run_wait_loop<K: Copy>(
    inputs: &[WaitInput<'_, K>],
    tick: Option<Duration>,
    mut on_wake: impl FnMut(Wake<K>) -> ControlFlow<()>,
) -> Result<LoopExit, IpcError> {
    let waitset = WaitSetBuilder::new()
        .create::<Ipc>()
        .map_err(|e| IpcError::port("waitset", "create waitset", e))?;
    let mut guards = Vec::with_capacity(inputs.len());
    let mut listeners = Vec::with_capacity(inputs.len());
    for input in inputs {
        let listener = input.source.listener().ok_or_else(|| {
            IpcError::port(
                input.source.topic_name(),
                "attach to waitset",
                "a polled subscriber has no listener to wait on",
            )
        })?;
        listeners.push(listener);
        let guard = match input.deadline {
            Some(d) => waitset.attach_deadline(listener, d),
            None => waitset.attach_notification(listener),
        }
        .map_err(|e| IpcError::port(input.source.topic_name(), "attach to waitset", e))?;
        guards.push(guard);
    }
    let tick_guard = match tick {
        Some(t) => Some(
            waitset
                .attach_interval(t)
                .map_err(|e| IpcError::port("waitset", "attach interval", e))?,
        ),
        None => None,
    };
    signals::install();
    let error = std::cell::Cell::new(None);
    let mut on_event = |id: WaitSetAttachmentId<Ipc>| {
        let mut flow = ControlFlow::Continue(());
        if let Some(g) = &tick_guard
            && id.has_event_from(g)
        {
            flow = on_wake(Wake::Tick);
        }
        for (i, guard) in guards.iter().enumerate() {
            if flow.is_break() {
                break;
            }
            if id.has_event_from(guard) {
                let mut data = false;
                let mut died = false;
                let mut rehearse = false;
                if let Err(e) = listeners[i].try_wait(|ev| {
                    if ev.id == PUBLISHER_DEAD_EVENT {
                        died = true;
                    } else if ev.id == REHEARSAL_EVENT {
                        rehearse = true;
                    } else {
                        data = true;
                    }
                }) {
                    error.set(Some(IpcError::port(
                        inputs[i].source.topic_name(),
                        "wait",
                        e,
                    )));
                    flow = ControlFlow::Break(());
                    break;
                }
                if died {
                    flow = on_wake(Wake::PublisherDied(inputs[i].key));
                }
                if data && flow.is_continue() {
                    flow = on_wake(Wake::Data(inputs[i].key));
                } else if rehearse && flow.is_continue() {
                    flow = on_wake(Wake::Rehearse(inputs[i].key));
                }
            } else if id.has_missed_deadline(guard) {
                flow = on_wake(Wake::Deadline(inputs[i].key));
            }
        }
        if flow.is_break() {
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    };
    loop {
        heartbeat::beat();
        if signals::stop_requested() {
            return Ok(LoopExit::Terminated);
        }
        let result = waitset.wait_and_process_once_with_timeout(&mut on_event, MAX_BLOCK);
        if let Some(e) = error.take() {
            return Err(e);
        }
        match result {
            Ok(WaitSetRunResult::StopRequest) => return Ok(LoopExit::Stopped),
            Ok(WaitSetRunResult::AllEventsHandled) => {}
            // iceoryx2 reports any signal that interrupted the wait, and its own view of
            // SIGINT/SIGTERM; only our latched stop signals end the loop (checked above).
            Ok(WaitSetRunResult::TerminationRequest) | Ok(WaitSetRunResult::Interrupt) => {}
            Err(e) => return Err(IpcError::port("waitset", "wait", e)),
        }
    }
}

/// Like [`run_wait_loop`], for callbacks that can fail: the first error ends the loop and is
/// returned (IPC errors of the loop itself convert into `E`).
pub fn try_run_wait_loop<K: Copy, E: From<IpcError>>(
    inputs: &[WaitInput<'_, K>],
    tick: Option<Duration>,
    mut on_wake: impl FnMut(Wake<K>) -> Result<ControlFlow<()>, E>,
) -> Result<LoopExit, E> {
    let mut error = None;
    let exit = run_wait_loop(inputs, tick, |wake| match on_wake(wake) {
        Ok(flow) => flow,
        Err(e) => {
            error = Some(e);
            ControlFlow::Break(())
        }
    })?;
    match error {
        Some(e) => Err(e),
        None => Ok(exit),
    }
}
