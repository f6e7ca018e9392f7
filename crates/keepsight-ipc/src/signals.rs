//! Which signals mean what, in every keepsight process.
//!
//! - SIGINT, SIGTERM and SIGHUP mean *stop*: [`stop_signal`] returns the first one that
//!   arrived, and [`crate::run_wait_loop`] ends with [`crate::LoopExit::Terminated`].
//! - SIGTSTP (Ctrl-Z) is recorded as a *suspend request* ([`take_suspend_request`]); the
//!   supervisor uses it to pause the whole run, services ignore it.
//! - Every other signal that interrupts a blocking wait (SIGCONT after SIGSTOP, a debugger or
//!   `strace` attaching, SIGWINCH, ...) changes nothing: the wait resumes.
//!
//! iceoryx2 installs its own handlers for SIGINT/SIGTERM (and a few others) the first time
//! its signal handler is used, and its `termination_requested()` consumes the single "last
//! signal" it keeps, so a SIGCONT right after a SIGTERM would hide the SIGTERM from it.
//! [`install`] therefore makes iceoryx2 install its handlers first and then adds its own
//! (chained, so iceoryx2's keep working) that latch the stop signal until the process ends.

use std::sync::Once;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

/// The first stop signal received (0: none).
static STOP_SIGNAL: AtomicI32 = AtomicI32::new(0);
/// Set by SIGTSTP, cleared by [`take_suspend_request`].
static SUSPEND: AtomicBool = AtomicBool::new(false);
static INSTALL: Once = Once::new();

/// The signals that mean stop.
pub const STOP_SIGNALS: [libc::c_int; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

/// Installs the process's signal handling (idempotent; call as early as possible, before
/// anything that takes long, so a stop signal during start-up is not fatal).
pub fn install() {
    INSTALL.call_once(|| {
        // Let iceoryx2 register its handlers now, so it never overwrites ours later.
        let _ = iceoryx2_bb_posix::signal::SignalHandler::last_signal();
        for sig in STOP_SIGNALS {
            // SAFETY: the action only stores into an atomic, which is async-signal-safe.
            let r = unsafe {
                signal_hook::low_level::register(sig, move || {
                    let _ =
                        STOP_SIGNAL.compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst);
                })
            };
            if let Err(e) = r {
                tracing::warn!(signal = sig, error = %e, "cannot install a signal handler");
            }
        }
        // SAFETY: as above.
        let r = unsafe {
            signal_hook::low_level::register(libc::SIGTSTP, || {
                SUSPEND.store(true, Ordering::SeqCst);
            })
        };
        if let Err(e) = r {
            tracing::warn!(error = %e, "cannot install the SIGTSTP handler");
        }
    });
}

/// The first stop signal (SIGINT, SIGTERM or SIGHUP) this process received, if any.
pub fn stop_signal() -> Option<libc::c_int> {
    match STOP_SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// Whether a stop signal arrived.
pub fn stop_requested() -> bool {
    stop_signal().is_some()
}

/// Whether SIGTSTP arrived since the last call (and clears it).
pub fn take_suspend_request() -> bool {
    SUSPEND.swap(false, Ordering::SeqCst)
}

/// The conventional exit code of a process ended by `signal`: 128 + the signal number
/// (SIGHUP 129, SIGINT 130, SIGTERM 143).
pub fn exit_code_for(signal: libc::c_int) -> u8 {
    (128 + signal).clamp(0, 255) as u8
}

/// A short name of `signal` for messages.
pub fn signal_name(signal: libc::c_int) -> &'static str {
    match signal {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        libc::SIGHUP => "SIGHUP",
        libc::SIGTSTP => "SIGTSTP",
        libc::SIGCONT => "SIGCONT",
        _ => "signal",
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn exit_codes_follow_the_shell_convention() {
        assert_eq!(super::exit_code_for(libc::SIGHUP), 129);
        assert_eq!(super::exit_code_for(libc::SIGINT), 130);
        assert_eq!(super::exit_code_for(libc::SIGTERM), 143);
    }
}
