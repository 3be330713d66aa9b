//! How the sides wait: the wait mode, the deadline and liveness bookkeeping, and admitting
//! received samples.

use std::fmt;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use shared_types::wire::SampleError;

use crate::error::WaitError;
use crate::names::{InstanceName, ServiceRef};
use crate::wake::Slot;
use crate::{stop, Ipc};

/// How often a wait that receives nothing checks that its peer still exists.
pub const LIVENESS_INTERVAL: Duration = Duration::from_millis(20);

/// How a wait blocks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WaitMode {
    /// Block on the event listener (a syscall each way, ≈ 8–10 µs round trip). The default:
    /// costs no CPU while waiting.
    #[default]
    Event,
    /// Busy-poll the ports (≈ 1–2 µs round trip when both sides have a core). Burns a core;
    /// with fewer free cores than spinning processes they preempt each other (ms outliers).
    Spin,
    /// Busy-poll for the given time, then block on the event listener.
    Hybrid(Duration),
    /// Busy-poll for the given time (zero: not at all), then block on the instance's futex
    /// word in shared memory ([`crate::wake`]): no socket on either side.
    Futex(Duration),
}

impl WaitMode {
    /// Whether a wait in this mode blocks on the futex word.
    pub fn is_futex(self) -> bool {
        matches!(self, WaitMode::Futex(_))
    }
}

impl std::str::FromStr for WaitMode {
    type Err = String;

    /// `event`, `spin`, `hybrid:MICROSECONDS` (spin that long, then block on the event),
    /// `futex` or `futex:MICROSECONDS` (spin that long, then block on the futex).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || {
            format!(
                "wait mode '{s}': expected event, spin, hybrid:MICROSECONDS, futex or futex:MICROSECONDS"
            )
        };
        let us = |v: &str| {
            v.parse::<u64>()
                .map(Duration::from_micros)
                .map_err(|_| bad())
        };
        match s {
            "event" => Ok(WaitMode::Event),
            "spin" => Ok(WaitMode::Spin),
            "futex" => Ok(WaitMode::Futex(Duration::ZERO)),
            _ => {
                if let Some(v) = s.strip_prefix("hybrid:") {
                    Ok(WaitMode::Hybrid(us(v)?))
                } else if let Some(v) = s.strip_prefix("futex:") {
                    Ok(WaitMode::Futex(us(v)?))
                } else {
                    Err(bad())
                }
            }
        }
    }
}

impl fmt::Display for WaitMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WaitMode::Event => f.write_str("event"),
            WaitMode::Spin => f.write_str("spin"),
            WaitMode::Hybrid(d) => write!(f, "hybrid:{}", d.as_micros()),
            WaitMode::Futex(d) if d.is_zero() => f.write_str("futex"),
            WaitMode::Futex(d) => write!(f, "futex:{}", d.as_micros()),
        }
    }
}

/// What a wait was waiting for (for timeout messages).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Waited {
    /// An observation.
    Observation,
    /// The action answering `(episode, step)`.
    Action {
        /// Episode.
        episode: u64,
        /// Step.
        step: u64,
    },
    /// A control request.
    ControlRequest,
    /// A control server to appear.
    Server,
    /// A policy side to attach.
    Policy,
    /// The response to a control request.
    ControlResponse,
}

impl fmt::Display for Waited {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Waited::Observation => f.write_str("an observation"),
            Waited::Action { episode, step } => {
                write!(f, "the action for episode {episode} step {step}")
            }
            Waited::ControlRequest => f.write_str("a control request"),
            Waited::Server => f.write_str("the control server (sim-server)"),
            Waited::Policy => f.write_str("a policy side"),
            Waited::ControlResponse => f.write_str("a control response"),
        }
    }
}

/// Counts of received samples that were not used.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Samples refused by validation (each was returned as an error once).
    pub refused_samples: u64,
    /// Samples of earlier episodes, dropped silently.
    pub stale_samples: u64,
}

/// Deadline bookkeeping of [`wait_for`]; `Duration::MAX` waits forever.
struct Deadline {
    end: Option<Instant>,
    next_liveness: Instant,
    spin_until: Option<Instant>,
}

/// What the wait loop should do after a poll found nothing.
enum Pause {
    /// Time is up.
    Expired,
    /// Time for a liveness check.
    Liveness,
    /// Poll again (after spinning or blocking on the listener).
    Again,
    /// A stop was requested ([`stop`]): end the wait with [`WaitError::Stopped`].
    Stopped(i32),
}

impl Deadline {
    fn new(timeout: Duration, mode: WaitMode) -> Self {
        let start = Instant::now();
        let spin_until = match mode {
            WaitMode::Event => None,
            WaitMode::Spin => start.checked_add(timeout).or(Some(far_future(start))),
            WaitMode::Hybrid(spin) | WaitMode::Futex(spin) => start.checked_add(spin.min(timeout)),
        };
        Self {
            end: start.checked_add(timeout),
            next_liveness: start + LIVENESS_INTERVAL,
            spin_until,
        }
    }

    /// Spins or blocks — on `futex` when given (with the sequence word `seen` before the last
    /// poll), else on `listener` — until the next event, liveness check or the deadline.
    fn pause(
        &mut self,
        listener: &Listener<Ipc>,
        futex: Option<(&Slot, u32)>,
    ) -> Result<Pause, ListenerWaitError> {
        if let Some(signal) = stop::stop_signal() {
            return Ok(Pause::Stopped(signal));
        }
        let now = Instant::now();
        if self.end.is_some_and(|end| now >= end) {
            return Ok(Pause::Expired);
        }
        if now >= self.next_liveness {
            self.next_liveness = now + LIVENESS_INTERVAL;
            return Ok(Pause::Liveness);
        }
        if self.spin_until.is_some_and(|until| now < until) {
            std::hint::spin_loop();
            return Ok(Pause::Again);
        }
        let mut wake = self.next_liveness;
        if let Some(end) = self.end {
            wake = wake.min(end);
        }
        if let Some((slot, seen)) = futex {
            slot.sleep(seen, wake.saturating_duration_since(now));
            return Ok(Pause::Again);
        }
        match listener.timed_wait(|_| {}, wake.saturating_duration_since(now)) {
            // A signal interrupted the wait (a stop request, or SIGSTOP/SIGCONT): never fatal;
            // the caller polls its inputs again and the next pause sees a stop flag.
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(Pause::Again),
            Err(e) => Err(e),
        }
    }
}

/// Takes the next sample of `subscriber` and admits it: a fresh one is returned, stale ones are
/// counted and skipped, a refused one is counted and returned as [`WaitError::Refused`].
/// `Ok(None)` when there is nothing to receive. Shared by both sides' waits.
pub(crate) fn receive_admitted<T>(
    subscriber: &iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>,
    counters: &mut Counters,
    service: impl Fn() -> ServiceRef,
    mut admit: impl FnMut(&T) -> Result<shared_types::wire::Admit, SampleError>,
) -> Result<Option<T>, WaitError>
where
    T: Copy + fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
{
    loop {
        match subscriber.receive() {
            Ok(Some(sample)) => {
                let value = *sample.payload();
                drop(sample);
                match admit(&value) {
                    Ok(shared_types::wire::Admit::Fresh) => return Ok(Some(value)),
                    Ok(shared_types::wire::Admit::Stale) => counters.stale_samples += 1,
                    Err(source) => {
                        counters.refused_samples += 1;
                        return Err(WaitError::Refused {
                            service: service(),
                            source,
                        });
                    }
                }
            }
            Ok(None) => return Ok(None),
            Err(source) => {
                return Err(WaitError::Receive {
                    service: service(),
                    source,
                })
            }
        }
    }
}

fn far_future(start: Instant) -> Instant {
    start + Duration::from_secs(100 * 365 * 24 * 3600)
}

/// What a wait is about, for its errors: the instance, what is awaited, and the event service
/// whose listener it blocks on.
pub(crate) struct WaitFor<'a> {
    /// The instance.
    pub instance: &'a InstanceName,
    /// What is awaited.
    pub what: Waited,
    /// The listener's event service (named when blocking on it fails).
    pub listener_service: ServiceRef,
}

/// The one wait loop of both sides: polls its inputs with `poll` until it yields a value; in
/// between, spins or blocks on `listener` as `mode` says. Every [`LIVENESS_INTERVAL`] without
/// a value it runs `alive` (which ends the wait with `PeerGone` when the peer's port vanished);
/// after `timeout` it ends with [`WaitError::Timeout`]; on a stop request with
/// [`WaitError::Stopped`].
///
/// `poll` runs before every block, so a wake-up that raced the poll is never lost: a
/// notification only means "look at your inputs". In [`WaitMode::Futex`] with the instance's
/// wake `slot` open, the block is on its futex word (read before each poll), and the slot is
/// told so; in any other mode the slot is told the wait is iceoryx2's. Allocates nothing
/// unless `alive` does.
pub(crate) fn wait_for<T>(
    about: WaitFor<'_>,
    listener: &Listener<Ipc>,
    slot: Option<&Slot>,
    timeout: Duration,
    mode: WaitMode,
    mut poll: impl FnMut() -> Result<Option<T>, WaitError>,
    mut alive: impl FnMut() -> Result<(), WaitError>,
) -> Result<T, WaitError> {
    let mut deadline = Deadline::new(timeout, mode);
    let futex = slot.filter(|_| mode.is_futex());
    if let Some(s) = slot {
        s.declare(futex.is_some());
    }
    loop {
        let seen = futex.map(|s| (s, s.seq()));
        if let Some(value) = poll()? {
            return Ok(value);
        }
        match deadline.pause(listener, seen) {
            Ok(Pause::Again) => {}
            Ok(Pause::Liveness) => alive()?,
            Ok(Pause::Stopped(signal)) => {
                return Err(WaitError::Stopped {
                    instance: about.instance.clone(),
                    what: about.what,
                    signal,
                })
            }
            Ok(Pause::Expired) => {
                return Err(WaitError::Timeout {
                    instance: about.instance.clone(),
                    what: about.what,
                    after: timeout,
                })
            }
            Err(source) => {
                return Err(WaitError::Listener {
                    service: about.listener_service,
                    source,
                })
            }
        }
    }
}

/// Waits (checking every millisecond, at most) until `present()` holds: for a peer to appear,
/// which no event announces. Ends with [`WaitError::Timeout`] after `timeout` and with
/// [`WaitError::Stopped`] on a stop request.
pub(crate) fn poll_until(
    instance: &InstanceName,
    what: Waited,
    timeout: Duration,
    mut present: impl FnMut() -> bool,
) -> Result<(), WaitError> {
    let start = Instant::now();
    while !present() {
        if let Some(signal) = stop::stop_signal() {
            return Err(WaitError::Stopped {
                instance: instance.clone(),
                what,
                signal,
            });
        }
        if start.elapsed() >= timeout {
            return Err(WaitError::Timeout {
                instance: instance.clone(),
                what,
                after: timeout,
            });
        }
        std::thread::sleep(Duration::from_millis(1).min(timeout));
    }
    Ok(())
}
