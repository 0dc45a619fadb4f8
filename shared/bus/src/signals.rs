//! The process-wide SIGINT/SIGTERM latch.
//!
//! iceoryx2's `SignalHandler::termination_requested()` *swaps out* the last signal, so whoever asks
//! first consumes it. Nodes and WaitSets are therefore created with signal handling disabled and
//! this module is the only place that asks; it latches the answer for everybody.

use iceoryx2_bb_posix::signal::SignalHandler;
use std::sync::atomic::{AtomicBool, Ordering};

static INSTALLED: AtomicBool = AtomicBool::new(false);
static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Installs iceoryx2's signal capture (its handler only records the signal number).
pub(crate) fn install() {
    if !INSTALLED.swap(true, Ordering::SeqCst) {
        // The first query registers the handlers; a signal already pending is latched too.
        if SignalHandler::termination_requested() {
            REQUESTED.store(true, Ordering::SeqCst);
        }
    }
}

/// True once SIGINT or SIGTERM reached this process (with signal handling installed by a
/// [`crate::Bus`]), or after [`request_termination`]. Stays true.
pub fn termination_requested() -> bool {
    if REQUESTED.load(Ordering::SeqCst) {
        return true;
    }
    if INSTALLED.load(Ordering::SeqCst) && SignalHandler::termination_requested() {
        REQUESTED.store(true, Ordering::SeqCst);
        return true;
    }
    false
}

/// Sets the latch as if SIGTERM had arrived: every blocking wait of the process returns.
/// Process-wide; meant for a service's own orderly shutdown.
pub fn request_termination() {
    REQUESTED.store(true, Ordering::SeqCst);
}
