//! A one-way wake-up signal between the EnergyPlus thread and the controller: spin briefly, then park.
//!
//! A rendezvous through a channel costs about 100 µs per hand-off when the two threads sit on
//! different cores of these machines (the kernel's wake-up latency), about 85 µs being what
//! EnergyPlus needs for a whole 15-minute step. Spinning for a few tens of microseconds catches
//! the common case (the other side answers quickly) without a system call; parking afterwards
//! keeps a slow controller (a planner taking tens of milliseconds) from losing a core to the spin.
//! `Thread::unpark` makes no system call unless the thread is really parked.

use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::{self, Thread};

/// A counter the sender bumps and the receiver waits on.
#[derive(Debug, Default)]
pub(crate) struct Signal {
    sequence: AtomicU64,
    /// The thread to unpark: registered by the receiver before it parks.
    waiter: Mutex<Option<Thread>>,
}

impl Signal {
    /// The current sequence number (pass it to `wait_past`).
    pub(crate) fn current(&self) -> u64 {
        self.sequence.load(Ordering::Acquire)
    }

    /// Publishes everything written before it (Release) and wakes the receiver.
    pub(crate) fn notify(&self) {
        self.sequence.fetch_add(1, Ordering::Release);
        // The lock orders this read after the receiver's registration or its registration after
        // our increment (which it then sees): no lost wake-up.
        let waiter = self.waiter.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(thread) = waiter.as_ref() {
            thread.unpark();
        }
    }

    /// Waits until the sequence number differs from `seen`; returns the new one. Spins for
    /// `spin_iterations` pause instructions first.
    pub(crate) fn wait_past(&self, seen: u64, spin_iterations: u32) -> u64 {
        for _ in 0..spin_iterations {
            let now = self.sequence.load(Ordering::Acquire);
            if now != seen {
                return now;
            }
            std::hint::spin_loop();
        }
        {
            let mut waiter = self.waiter.lock().unwrap_or_else(|p| p.into_inner());
            let me = thread::current();
            if waiter.as_ref().map(Thread::id) != Some(me.id()) {
                *waiter = Some(me);
            }
        }
        loop {
            let now = self.sequence.load(Ordering::Acquire);
            if now != seen {
                return now;
            }
            // Spurious or stale wake-ups (an unpark that arrived while spinning) only loop again.
            thread::park();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn ping_pong_delivers_every_message_in_order() {
        let ping = Arc::new(Signal::default());
        let pong = Arc::new(Signal::default());
        let value = Arc::new(AtomicU64::new(0));
        let (p, q, v) = (ping.clone(), pong.clone(), value.clone());
        let other = thread::spawn(move || {
            let mut seen = 0;
            for i in 1..=2000u64 {
                // Alternate spinning and parking so that both paths are exercised.
                seen = p.wait_past(seen, if i % 2 == 0 { 0 } else { 1000 });
                assert_eq!(v.load(Ordering::Relaxed), 2 * i - 1);
                v.store(2 * i, Ordering::Relaxed);
                q.notify();
            }
        });
        let mut seen = 0;
        for i in 1..=2000u64 {
            value.store(2 * i - 1, Ordering::Relaxed);
            ping.notify();
            seen = pong.wait_past(seen, if i % 3 == 0 { 0 } else { 500 });
            assert_eq!(value.load(Ordering::Relaxed), 2 * i);
        }
        other.join().unwrap();
    }
}
