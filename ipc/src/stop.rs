//! Requested stops: SIGINT / SIGTERM handling shared by the three binaries.
//!
//! [`install_handlers`] makes the first SIGINT or SIGTERM set a process-wide flag and nothing
//! else; every wait of this crate ([`crate::SimSide`], [`crate::PolicySide`],
//! [`crate::ControlClient`]) checks the flag each time it wakes up and ends with
//! [`crate::WaitError::Stopped`], so a process blocked on shared memory notices the signal
//! within one wake-up and can finish cleanly (drop its ports, which removes its shared memory,
//! and write what it owes). A second SIGINT or SIGTERM exits at once with `128 + signal`
//! (`_exit`, no cleanup): the way out when a clean stop hangs.
//!
//! The handlers are installed without `SA_RESTART`, so a blocking wait returns `EINTR`
//! (iceoryx2's `ListenerWaitError::InterruptSignal`) and the flag is seen at once. Interrupted
//! waits are always retried, never fatal: the same `EINTR` arrives after SIGSTOP / SIGCONT
//! (a debugger, a job-control stop, a paused container) with no handler involved.

use std::sync::atomic::{AtomicI32, Ordering};

/// The signal that requested the stop (0: none).
static STOP_SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(signal: libc::c_int) {
    // Only atomics and `_exit`: both async-signal-safe.
    if STOP_SIGNAL.swap(signal, Ordering::SeqCst) != 0 {
        // SAFETY: `_exit` is async-signal-safe and never returns.
        unsafe { libc::_exit(128 + signal) };
    }
}

/// Installs the SIGINT and SIGTERM handlers (see the module docs). Idempotent.
pub fn install_handlers() -> std::io::Result<()> {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: `sigaction` is plain data, zero is a valid bit pattern for it; the handler
        // only touches an atomic and calls `_exit`.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as *const () as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            // No SA_RESTART: blocking waits must return EINTR so the flag is seen.
            action.sa_flags = 0;
            if libc::sigaction(signal, &action, std::ptr::null_mut()) != 0 {
                return Err(std::io::Error::last_os_error());
            }
        }
    }
    Ok(())
}

/// The signal that requested a stop, if one did.
pub fn stop_signal() -> Option<i32> {
    match STOP_SIGNAL.load(Ordering::Relaxed) {
        0 => None,
        s => Some(s),
    }
}

/// Whether a stop was requested.
pub fn stop_requested() -> bool {
    STOP_SIGNAL.load(Ordering::Relaxed) != 0
}

/// Requests a stop as if `signal` had arrived once (for callers that stop for other reasons).
pub fn request_stop(signal: i32) {
    let _ = STOP_SIGNAL.compare_exchange(0, signal.max(1), Ordering::SeqCst, Ordering::SeqCst);
}

/// `SIGINT`, `SIGTERM` or `signal N`, for messages.
pub fn signal_name(signal: i32) -> String {
    match signal {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        s => format!("signal {s}"),
    }
}
