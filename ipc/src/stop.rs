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
//! The handlers are `signal-hook`'s (installed with `SA_RESTART`): a blocking wait of this
//! crate is not cut short by the signal, but no wait blocks longer than
//! [`crate::LIVENESS_INTERVAL`] before it looks again, so the flag is seen within 20 ms. An
//! interrupted wait (`EINTR`, e.g. after SIGSTOP / SIGCONT from a debugger, job control or a
//! paused container) is always retried, never fatal.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

/// The stop state the handlers write: whether a stop was requested, and by which signal.
struct StopState {
    requested: Arc<AtomicBool>,
    /// The signal (0: none, or a stop requested by [`request_stop`] before any signal).
    signal: Arc<AtomicUsize>,
}

fn state() -> &'static StopState {
    static STATE: OnceLock<StopState> = OnceLock::new();
    STATE.get_or_init(|| StopState {
        requested: Arc::new(AtomicBool::new(false)),
        signal: Arc::new(AtomicUsize::new(0)),
    })
}

/// Installs the SIGINT and SIGTERM handlers (see the module docs). Idempotent: installing
/// twice would make the first signal look like a second one.
pub fn install_handlers() -> std::io::Result<()> {
    static INSTALLED: OnceLock<Result<(), (std::io::ErrorKind, String)>> = OnceLock::new();
    INSTALLED
        .get_or_init(|| {
            let st = state();
            for sig in [libc::SIGINT, libc::SIGTERM] {
                let install = || -> std::io::Result<()> {
                    // In registration order: a second signal (the flag already set) exits at
                    // once with 128 + signal; the first records which signal and sets the flag.
                    signal_hook::flag::register_conditional_shutdown(
                        sig,
                        128 + sig,
                        st.requested.clone(),
                    )?;
                    signal_hook::flag::register_usize(sig, st.signal.clone(), sig as usize)?;
                    signal_hook::flag::register(sig, st.requested.clone())?;
                    Ok(())
                };
                install().map_err(|e| (e.kind(), e.to_string()))?;
            }
            Ok(())
        })
        .clone()
        .map_err(|(kind, message)| std::io::Error::new(kind, message))
}

/// The signal that requested a stop, if one did.
pub fn stop_signal() -> Option<i32> {
    let st = state();
    if !st.requested.load(Ordering::SeqCst) {
        return None;
    }
    // The handler writes the signal before it sets the flag.
    Some(match st.signal.load(Ordering::SeqCst) {
        0 => 1,
        s => s as i32,
    })
}

/// Whether a stop was requested.
pub fn stop_requested() -> bool {
    state().requested.load(Ordering::SeqCst)
}

/// Requests a stop as if `signal` had arrived once (for callers that stop for other reasons).
pub fn request_stop(signal: i32) {
    let st = state();
    let _ = st.signal.compare_exchange(
        0,
        signal.max(1) as usize,
        Ordering::SeqCst,
        Ordering::SeqCst,
    );
    st.requested.store(true, Ordering::SeqCst);
}

/// `SIGINT`, `SIGTERM` or `signal N`, for messages.
pub fn signal_name(signal: i32) -> String {
    match signal {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        s => format!("signal {s}"),
    }
}
