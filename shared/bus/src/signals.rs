//! The process-wide SIGINT/SIGTERM latch.
//!
//! iceoryx2's `SignalHandler::termination_requested()` *swaps out* the last signal, so whoever asks
//! first consumes it. Nodes and WaitSets are therefore created with signal handling disabled and
//! this module is the only place that asks; it latches the answer (and which signal it was, for
//! the exit code a shell expects: 130 after SIGINT, 143 after SIGTERM) for everybody.

use iceoryx2_bb_posix::signal::{NonFatalFetchableSignal, SignalHandler};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static INSTALLED: AtomicBool = AtomicBool::new(false);
/// 0 = none yet; otherwise the signal number (SIGTERM for [`request_termination`]).
static REQUESTED: AtomicI32 = AtomicI32::new(0);

const SIGINT: i32 = 2;
const SIGTERM: i32 = 15;

/// Installs iceoryx2's signal capture (its handler only records the signal number).
pub(crate) fn install() {
    if !INSTALLED.swap(true, Ordering::SeqCst) {
        // The first query registers the handlers; a signal already pending is latched too.
        poll();
    }
}

/// Latches a termination signal iceoryx2 recorded since the last look.
fn poll() {
    let number = match SignalHandler::last_signal() {
        Some(NonFatalFetchableSignal::Interrupt) => SIGINT,
        Some(NonFatalFetchableSignal::Terminate) => SIGTERM,
        _ => return,
    };
    let _ = REQUESTED.compare_exchange(0, number, Ordering::SeqCst, Ordering::SeqCst);
}

/// True once SIGINT or SIGTERM reached this process (with signal handling installed by a
/// [`crate::Bus`]), or after [`request_termination`]. Stays true.
pub fn termination_requested() -> bool {
    termination_signal().is_some()
}

/// The signal that requested termination (2 = SIGINT, 15 = SIGTERM; [`request_termination`]
/// counts as SIGTERM), once one did. The first one wins.
pub fn termination_signal() -> Option<i32> {
    if REQUESTED.load(Ordering::SeqCst) == 0 && INSTALLED.load(Ordering::SeqCst) {
        poll();
    }
    match REQUESTED.load(Ordering::SeqCst) {
        0 => None,
        n => Some(n),
    }
}

/// The exit code a shell reports for a process ended by `signal`: 128 + its number (130 after
/// Ctrl-C, 143 after SIGTERM).
pub fn signal_exit_code(signal: i32) -> i32 {
    128 + signal
}

/// Sets the latch as if SIGTERM had arrived: every blocking wait of the process returns.
/// Process-wide; meant for a service's own orderly shutdown.
pub fn request_termination() {
    let _ = REQUESTED.compare_exchange(0, SIGTERM, Ordering::SeqCst, Ordering::SeqCst);
}
