//! The retraining's threads yield the cores to the decisions: they run in the scheduler's idle
//! class (`SCHED_IDLE`), so a planner or predictor thread that wakes up takes the core at once and
//! a retraining only uses time nothing else wants. Nothing waits on a retraining's wall time: the
//! simulator holds the verdict's `apply_step` until the verdict is out, so the recording does not
//! depend on how long it took (when the control loop is blocked there, the cores are free and the
//! retraining gets them).

/// Moves the calling thread to the idle scheduling class; if the system refuses, to nice 19.
/// Returns what was applied, for the log.
pub fn yield_to_decisions() -> &'static str {
    // SAFETY: sched_setscheduler(2) with pid 0 and setpriority(2) on the calling thread's id only
    // change this thread's scheduling; the parameter struct is fully initialised.
    unsafe {
        let param = libc::sched_param { sched_priority: 0 };
        if libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) == 0 {
            return "SCHED_IDLE";
        }
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        if libc::setpriority(libc::PRIO_PROCESS, tid, 19) == 0 {
            return "nice 19";
        }
    }
    "unchanged"
}

/// The thread pool the retraining's parallel loops run on (the process's global rayon pool; the
/// trainer runs nothing else on it), every worker in the idle class.
pub fn idle_pool() {
    let built = rayon::ThreadPoolBuilder::new()
        .thread_name(|i| format!("retrain-worker-{i}"))
        .start_handler(|_| {
            yield_to_decisions();
        })
        .build_global();
    if let Err(error) = built {
        // Only if a pool was built before in this process (tests): it keeps its priority.
        tracing::debug!(%error, "the global thread pool exists already");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_yielding_thread_is_in_the_idle_class_or_at_nice_19() {
        let applied = std::thread::spawn(|| {
            let applied = yield_to_decisions();
            // SAFETY: reads this thread's scheduling class and nice value.
            let (policy, nice) = unsafe {
                let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
                (libc::sched_getscheduler(0), libc::getpriority(libc::PRIO_PROCESS, tid))
            };
            match applied {
                "SCHED_IDLE" => assert_eq!(policy, libc::SCHED_IDLE),
                "nice 19" => assert_eq!(nice, 19),
                other => panic!("neither applied: {other}"),
            }
            applied
        })
        .join()
        .unwrap();
        println!("{applied}");
        // The calling (test) thread is untouched.
        assert_ne!(unsafe { libc::sched_getscheduler(0) }, libc::SCHED_IDLE);
    }
}
