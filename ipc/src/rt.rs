//! Real-time pacing and scheduling: absolute deadlines on `CLOCK_MONOTONIC`, the timer slack,
//! a final spin, and the `--rt` requests (`SCHED_FIFO`, `mlockall`, a CPU pin).
//!
//! [`Pacer`] is the one pacing loop: `sim-server serve --mode realtime` and the bare loop of
//! `policy-runtime bench --realtime` both run it, so the bare loop is the floor of the real one.
//! Each period ends at an absolute deadline `start + k · period` (never `now + period`, which
//! would add every wake-up's lateness to all later periods); the thread sleeps with
//! `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` to `spin` before the deadline and spins
//! the rest, because this virtual machine's wake-ups are tens to hundreds of µs late while a
//! spinning thread sees the deadline within a clock read.
//!
//! What the OS refuses (no privilege for `SCHED_FIFO`, a memory-lock limit, a CPU outside the
//! cgroup) is said in one line each and the process carries on: a benchmark on a laptop must
//! still run, and [`Scheduling::in_force`] reports what was actually granted.

use std::time::{Duration, Instant};

/// The timer slack the pacing thread asks for (ns): the kernel may otherwise fire a timer up to
/// 50 µs late to batch wake-ups.
pub const TIMER_SLACK_NS: u64 = 1_000;

/// `CLOCK_MONOTONIC` now, in ns (the clock [`Instant`] reads on Linux).
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until `CLOCK_MONOTONIC` reads `deadline_ns` (absolute), resuming after signals.
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; with TIMER_ABSTIME the remainder pointer is unused.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        // An absolute sleep interrupted by a signal is simply resumed: the deadline stays put.
        if rc != libc::EINTR {
            return;
        }
    }
}

/// Sets this thread's timer slack to [`TIMER_SLACK_NS`].
pub fn set_timer_slack() -> std::io::Result<()> {
    // SAFETY: PR_SET_TIMERSLACK takes one integer argument; no memory is passed.
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, TIMER_SLACK_NS as libc::c_ulong) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// This thread's timer slack (ns).
pub fn timer_slack_ns() -> u64 {
    // SAFETY: PR_GET_TIMERSLACK takes no argument and returns the slack.
    let rc = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK) };
    rc.max(0) as u64
}

/// How a pacing loop sleeps to each deadline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PacingOptions {
    /// The period.
    pub period: Duration,
    /// Sleep to this long before the deadline, then spin to it (zero: sleep to the deadline).
    pub spin: Duration,
}

/// Absolute-deadline pacing on `CLOCK_MONOTONIC` (see the module docs). Allocation-free.
#[derive(Clone, Copy, Debug)]
pub struct Pacer {
    period_ns: u64,
    spin_ns: u64,
    /// The deadline that ends the current period (ns, `CLOCK_MONOTONIC`).
    deadline_ns: u64,
    /// The same clock as an `Instant` and as ns, read together, to turn deadlines into
    /// `Instant`s for the IPC waits.
    origin: Instant,
    origin_ns: u64,
}

impl Pacer {
    /// Starts the first period now; it ends one period from now.
    pub fn start(opts: PacingOptions) -> Self {
        let origin = Instant::now();
        let origin_ns = monotonic_ns();
        let period_ns = opts.period.as_nanos().max(1) as u64;
        Self {
            period_ns,
            spin_ns: (opts.spin.as_nanos() as u64).min(period_ns),
            deadline_ns: origin_ns + period_ns,
            origin,
            origin_ns,
        }
    }

    /// The end of the current period as an `Instant`.
    pub fn deadline(&self) -> Instant {
        self.origin + Duration::from_nanos(self.deadline_ns.saturating_sub(self.origin_ns))
    }

    /// The end of the current period (ns, `CLOCK_MONOTONIC`).
    pub fn deadline_ns(&self) -> u64 {
        self.deadline_ns
    }

    /// The period (ns).
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Waits for the end of the current period (sleep, then spin), starts the next one and
    /// returns the time it woke (ns, `CLOCK_MONOTONIC`). A deadline already past is not
    /// waited for, and the next one stays on the grid: the loop catches up rather than drifts.
    pub fn wait(&mut self) -> u64 {
        let deadline = self.deadline_ns;
        let mut now = monotonic_ns();
        if now < deadline {
            let sleep_to = deadline - self.spin_ns;
            if now < sleep_to {
                sleep_until_ns(sleep_to);
            }
            now = monotonic_ns();
            while now < deadline {
                std::hint::spin_loop();
                now = monotonic_ns();
            }
        }
        self.deadline_ns += self.period_ns;
        now
    }
}

/// What `--rt` asks of the OS.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RtRequest {
    /// `SCHED_FIFO` at this priority (1–99).
    pub fifo_priority: Option<i32>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`: no page fault in the loop.
    pub lock_memory: bool,
    /// Run on this CPU only.
    pub cpu: Option<usize>,
}

impl RtRequest {
    /// What `--rt` means: `SCHED_FIFO` at `priority`, memory locked, pinned to `cpu`.
    pub fn full(priority: i32, cpu: Option<usize>) -> Self {
        Self {
            fifo_priority: Some(priority),
            lock_memory: true,
            cpu,
        }
    }
}

/// The scheduling actually in force for the calling thread.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Scheduling {
    /// `SCHED_OTHER`, `SCHED_FIFO`, `SCHED_RR`, … as the kernel reports it.
    pub policy: String,
    /// Its real-time priority (0 for `SCHED_OTHER`).
    pub priority: i32,
    /// The CPUs the thread may run on.
    pub cpus: Vec<usize>,
    /// Whether `mlockall` succeeded in this process.
    pub memory_locked: bool,
    /// The thread's timer slack (ns).
    pub timer_slack_ns: u64,
}

impl Scheduling {
    /// Reads the calling thread's policy, priority, CPUs and timer slack; `memory_locked` is
    /// what [`apply`] achieved.
    pub fn in_force(memory_locked: bool) -> Self {
        // SAFETY: sched_getscheduler(0) queries the calling thread; no memory is passed.
        let policy = unsafe { libc::sched_getscheduler(0) };
        let mut param = libc::sched_param { sched_priority: 0 };
        // SAFETY: `param` is a valid, writable sched_param.
        unsafe { libc::sched_getparam(0, &mut param) };
        Self {
            policy: match policy & !libc::SCHED_RESET_ON_FORK {
                libc::SCHED_OTHER => "SCHED_OTHER",
                libc::SCHED_FIFO => "SCHED_FIFO",
                libc::SCHED_RR => "SCHED_RR",
                libc::SCHED_BATCH => "SCHED_BATCH",
                libc::SCHED_IDLE => "SCHED_IDLE",
                _ => "unknown",
            }
            .to_string(),
            priority: param.sched_priority,
            cpus: allowed_cpus(),
            memory_locked,
            timer_slack_ns: timer_slack_ns(),
        }
    }

    /// One line: `SCHED_FIFO 80, cpu 1, memory locked, timer slack 1 µs`.
    pub fn describe(&self) -> String {
        let prio = if self.priority > 0 {
            format!(" {}", self.priority)
        } else {
            String::new()
        };
        let cpus = match self.cpus.as_slice() {
            [one] => format!("cpu {one}"),
            many => format!(
                "cpus {}",
                many.iter()
                    .map(usize::to_string)
                    .collect::<Vec<_>>()
                    .join(",")
            ),
        };
        format!(
            "{}{prio}, {cpus}, memory {}, timer slack {} ns",
            self.policy,
            if self.memory_locked {
                "locked"
            } else {
                "not locked"
            },
            self.timer_slack_ns
        )
    }
}

/// The CPUs the calling thread may run on.
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: an all-zero cpu_set_t is a valid empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: `set` is a valid, writable cpu_set_t of the size passed.
    let rc =
        unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if rc != 0 {
        return Vec::new();
    }
    (0..libc::CPU_SETSIZE as usize)
        // SAFETY: `i` is below CPU_SETSIZE and `set` is initialized.
        .filter(|&i| unsafe { libc::CPU_ISSET(i, &set) })
        .collect()
}

/// Pins the calling thread to `cpu`.
pub fn pin_to_cpu(cpu: usize) -> std::io::Result<()> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(std::io::Error::from_raw_os_error(libc::EINVAL));
    }
    // SAFETY: an all-zero cpu_set_t is a valid empty set; `cpu` is below CPU_SETSIZE.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: as above.
    unsafe { libc::CPU_SET(cpu, &mut set) };
    // SAFETY: `set` is a valid cpu_set_t of the size passed.
    let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Sets the timer slack and applies `req` to the calling thread (and, for the memory lock, the
/// process). Each refusal is one line to `say`; the rest still applies. Returns what is in force.
pub fn apply(req: &RtRequest, mut say: impl FnMut(&str)) -> Scheduling {
    if let Err(e) = set_timer_slack() {
        say(&format!(
            "timer slack of {TIMER_SLACK_NS} ns refused ({e}); keeping {} ns",
            timer_slack_ns()
        ));
    }
    if let Some(cpu) = req.cpu {
        if let Err(e) = pin_to_cpu(cpu) {
            say(&format!(
                "pinning to cpu {cpu} refused ({e}); running on cpus {:?}",
                allowed_cpus()
            ));
        }
    }
    let mut locked = false;
    if req.lock_memory {
        // SAFETY: mlockall takes flags only.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            locked = true;
        } else {
            say(&format!(
                "mlockall refused ({}); memory stays pageable (raise `ulimit -l` or run with CAP_IPC_LOCK)",
                std::io::Error::last_os_error()
            ));
        }
    }
    if let Some(priority) = req.fifo_priority {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: `param` is a valid sched_param; 0 is the calling thread.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if rc != 0 {
            say(&format!(
                "SCHED_FIFO at priority {priority} refused ({}); staying on SCHED_OTHER (needs root or CAP_SYS_NICE and an RLIMIT_RTPRIO)",
                std::io::Error::last_os_error()
            ));
        }
    }
    Scheduling::in_force(locked)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pacer_keeps_an_absolute_grid() {
        let period = Duration::from_millis(2);
        let mut p = Pacer::start(PacingOptions {
            period,
            spin: Duration::from_micros(200),
        });
        let first = p.deadline_ns();
        for k in 0..5u64 {
            let woke = p.wait();
            assert!(woke >= first + k * 2_000_000, "never before the deadline");
        }
        assert_eq!(
            p.deadline_ns(),
            first + 5 * 2_000_000,
            "deadlines on the grid"
        );
        // A late loop does not move the grid: after a stall the next deadline is still on it.
        std::thread::sleep(Duration::from_millis(5));
        p.wait();
        assert_eq!(p.deadline_ns(), first + 6 * 2_000_000);
    }

    #[test]
    fn timer_slack_is_set_to_one_microsecond() {
        std::thread::spawn(|| {
            set_timer_slack().unwrap();
            assert_eq!(timer_slack_ns(), TIMER_SLACK_NS);
        })
        .join()
        .unwrap();
    }

    #[test]
    fn scheduling_describes_what_is_in_force() {
        let s = Scheduling::in_force(false);
        assert!(!s.cpus.is_empty());
        assert!(
            s.describe().contains("memory not locked"),
            "{}",
            s.describe()
        );
    }
}
