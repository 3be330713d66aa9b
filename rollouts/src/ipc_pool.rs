//! Rollout workers as `sim-server` processes over iceoryx2, one controller thread each.
//!
//! [`IpcPool`] runs batches on K `sim-server serve` processes. A worker whose process dies or
//! stops answering restarts it (same instance name: its stale shared memory is cleaned on
//! creation) and runs the rollout again from its seed, so a crash changes nothing in the
//! results.

use crate::ipc_link::IpcLink;
use crate::janitor::remove_orphaned_instances;
use crate::pool::{
    observations_of, prepare, ControllerSetup, PoolError, Recorder, RolloutBackend, RolloutOutcome,
    RolloutTask,
};
use crate::rollout::{run_episode, RolloutError};
use crate::supervise::{describe_status, SimWorker};
use quadsim_ipc::WaitMode;
use std::ffi::OsString;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Duration;

/// Attempts per rollout before the batch fails.
pub const MAX_ATTEMPTS: u32 = 3;

/// Test-only fault injection: the `at`-th rollout attempt of the pool (counted from 0 over its
/// life) kills the `victim` after `after_steps` steps. Happens once.
#[derive(Clone, Copy, Debug)]
pub struct CrashInjection {
    /// Which rollout attempt.
    pub at: u64,
    /// After how many steps.
    pub after_steps: u64,
    /// Which process dies.
    pub victim: CrashVictim,
}

/// The process a [`CrashInjection`] kills (SIGKILL).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CrashVictim {
    /// The rollout's sim-server: the pool restarts it and reruns the rollout.
    SimServer,
    /// This process, mid-rollout and so mid-iteration: `--resume` must continue from the last
    /// checkpoint.
    Trainer,
}

struct Batch {
    tasks: Arc<Vec<RolloutTask>>,
    next: Arc<AtomicUsize>,
    results: mpsc::Sender<(usize, Result<RolloutOutcome, PoolError>)>,
}

/// Rollout workers as `sim-server` processes, driven by one thread each.
pub struct IpcPool {
    jobs: Vec<mpsc::Sender<Batch>>,
    threads: Vec<std::thread::JoinHandle<()>>,
    restarts: Arc<AtomicU64>,
}

impl IpcPool {
    /// Starts `n` workers; `sim_args` go to every `sim-server` (`--urdf`, `--config`); `pin`
    /// says whether a worker's two threads may be pinned ([`placement`]).
    pub fn new(
        setup: &ControllerSetup,
        n: usize,
        sim_args: Vec<OsString>,
        crash: Option<CrashInjection>,
        pin: PinWorkers,
    ) -> Result<Self, PoolError> {
        quadsim_ipc::quiet_logging();
        remove_orphaned_instances();
        let attempts = Arc::new(AtomicU64::new(0));
        let restarts = Arc::new(AtomicU64::new(0));
        let mut jobs = Vec::new();
        let mut threads = Vec::new();
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), PoolError>>();
        let waits = wait_modes(n.max(1), cores());
        let mut sim_args = sim_args;
        if !sim_args.iter().any(|a| a == "--wait") {
            sim_args.extend(["--wait".into(), waits.sim.to_string().into()]);
        }
        let policy_wait = waits.policy;
        let cpus = quadsim_ipc::rt::allowed_cpus();
        for k in 0..n.max(1) {
            let cpus = match pin {
                PinWorkers::Auto => placement(k, n.max(1), &cpus),
                PinWorkers::Off => None,
            };
            let (tx, rx) = mpsc::channel::<Batch>();
            let instance =
                quadsim_ipc::shm::claim_owned_instance(&format!("t-w{k}"), std::process::id());
            let (setup, sim_args, attempts, restarts, ready) = (
                setup.clone(),
                sim_args.clone(),
                attempts.clone(),
                restarts.clone(),
                ready_tx.clone(),
            );
            threads.push(std::thread::spawn(move || {
                worker(
                    k,
                    &instance,
                    &setup,
                    &sim_args,
                    rx,
                    &attempts,
                    &restarts,
                    crash,
                    policy_wait,
                    cpus,
                    ready,
                )
            }));
            jobs.push(tx);
        }
        drop(ready_tx);
        for _ in 0..n.max(1) {
            match ready_rx.recv() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => return Err(e),
                Err(_) => {
                    return Err(PoolError::Worker {
                        worker: 0,
                        message: "a worker thread died while starting".into(),
                    })
                }
            }
        }
        Ok(Self {
            jobs,
            threads,
            restarts,
        })
    }
}

/// The CPUs this process may use, as the pool counts them: `available_parallelism` follows its
/// affinity mask and its cgroup's CPU quota (v1 and v2), so a 2-CPU Kubernetes limit or Slurm
/// task gives 2.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |c| c.get())
}

/// How a worker's two busy threads wait for each other: its controller thread for the
/// observation, its sim-server for the action. A worker keeps them busy in turn (the sim-server
/// stepping, then the controller computing the action), and both wait on the instance's futex
/// words: a wake-up is one `FUTEX_WAKE`, with no socket on either side (`trainer bench`, 2
/// workers on 2 cores beside a training, so noisy: IPC over in-process 1.10 and 1.19 with both
/// sides on the futex, 1.24 with both on iceoryx2's event). With a core for each of the two threads, the controller thread
/// spins through the sim step (≈ 140 µs) and the sim-server through the controller's few µs
/// instead of sleeping: a blocked thread's wake-up costs tens of µs per step on a virtual
/// machine (1 worker on 2 cores: IPC 1.55× the in-process time with event waits). With fewer
/// cores than busy threads a spin would take the core the other thread needs, so they block at
/// once. The wait modes never change a result, only how soon it is seen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct WaitModes {
    /// The controller thread's wait for observations.
    policy: WaitMode,
    /// The sim-server's (`serve --wait`), unless the caller's sim args name one.
    sim: WaitMode,
}

fn wait_modes(workers: usize, cores: usize) -> WaitModes {
    if 2 * workers <= cores {
        WaitModes {
            policy: WaitMode::Futex(Duration::from_micros(500)),
            sim: WaitMode::Futex(Duration::from_micros(50)),
        }
    } else {
        WaitModes {
            policy: WaitMode::Futex(Duration::ZERO),
            sim: WaitMode::Futex(Duration::ZERO),
        }
    }
}

/// Whether the pool may pin its workers' threads ([`placement`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PinWorkers {
    /// Where this process's CPUs are exactly the workers' (see [`placement`]).
    #[default]
    Auto,
    /// Never: the OS places every thread.
    Off,
}

/// The CPUs of worker `k`'s controller thread and sim-server, given the CPUs this process may
/// run on, or `None`: leave them to the OS. Only when the process's CPUs are exactly what the
/// workers use — two per worker (each thread its own, both spinning first) or one per worker
/// (the pair shares it: a lockstep exchange is sequential, so the pair loses no parallelism,
/// and each wake-up is a switch on that core, not an interrupt to another) — so that two
/// trainers on a larger machine never pin onto the same cores. `trainer bench`, 2 workers on
/// 2 cores beside a training: IPC over in-process 1.12 and 1.03 pinned, 1.17 and 1.27 not.
pub fn placement(k: usize, workers: usize, cpus: &[usize]) -> Option<(usize, usize)> {
    if cpus.len() == 2 * workers {
        Some((cpus[2 * k], cpus[2 * k + 1]))
    } else if cpus.len() == workers {
        Some((cpus[k], cpus[k]))
    } else {
        None
    }
}

impl Drop for IpcPool {
    fn drop(&mut self) {
        self.jobs.clear();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn worker(
    k: usize,
    instance: &str,
    setup: &ControllerSetup,
    sim_args: &[OsString],
    jobs: mpsc::Receiver<Batch>,
    attempts: &AtomicU64,
    restarts: &AtomicU64,
    crash: Option<CrashInjection>,
    policy_wait: WaitMode,
    cpus: Option<(usize, usize)>,
    ready: mpsc::Sender<Result<(), PoolError>>,
) {
    let fail = |message: String| PoolError::Worker { worker: k, message };
    let mut sim_args = sim_args.to_vec();
    if let Some((controller_cpu, sim_cpu)) = cpus {
        // Best effort: a refused pin leaves the thread where the OS puts it.
        let _ = quadsim_ipc::rt::pin_to_cpu(controller_cpu);
        sim_args.extend(["--cpu".into(), sim_cpu.to_string().into()]);
    }
    let sim_args = &sim_args[..];
    let mut controller = match setup.controller() {
        Ok(c) => c,
        Err(m) => {
            let _ = ready.send(Err(fail(m)));
            return;
        }
    };
    let mut sim = match SimWorker::start(instance, sim_args) {
        Ok(w) => Some(w),
        Err(m) => {
            let _ = ready.send(Err(fail(m)));
            return;
        }
    };
    let _ = ready.send(Ok(()));
    drop(ready);
    while let Ok(batch) = jobs.recv() {
        loop {
            let i = batch.next.fetch_add(1, Ordering::Relaxed);
            let Some(task) = batch.tasks.get(i) else {
                break;
            };
            let mut last_error = String::new();
            let mut outcome = None;
            for _attempt in 0..MAX_ATTEMPTS {
                if let Some(signal) = quadsim_ipc::stop::stop_signal() {
                    last_error = format!("stopped by {}", quadsim_ipc::stop::signal_name(signal));
                    break;
                }
                if sim.is_none() {
                    restarts.fetch_add(1, Ordering::Relaxed);
                    match SimWorker::start(instance, sim_args) {
                        Ok(w) => sim = Some(w),
                        Err(m) => {
                            last_error = m;
                            continue;
                        }
                    }
                }
                let Some(w) = sim.as_mut() else { continue };
                if let Err(e) = prepare(&mut controller, task, i) {
                    outcome = Some(Err(e));
                    break;
                }
                let n = attempts.fetch_add(1, Ordering::Relaxed);
                let inject = crash.filter(|c| c.at == n);
                let mut recorded = Recorder::default();
                let process = &mut w.process;
                let mut kill = || match inject.map(|c| c.victim) {
                    Some(CrashVictim::Trainer) => {
                        // SAFETY: kill(2) on this process's own pid has no memory effects.
                        unsafe { libc::kill(libc::getpid(), libc::SIGKILL) };
                    }
                    _ => process.kill(),
                };
                let mut link = IpcLink::new(&mut w.side, policy_wait);
                if let Some(c) = inject {
                    link = link.kill_after(c.after_steps, &mut kill);
                }
                let r = run_episode(&mut link, &mut controller, &task.spec, |s, q| {
                    recorded.push(task.record, s, q)
                });
                match r {
                    Ok(result) => {
                        outcome = Some(Ok(RolloutOutcome {
                            result,
                            observations: observations_of(&controller, task),
                            recorded,
                        }));
                        break;
                    }
                    Err(RolloutError::Sim { source, .. }) if source.retryable() => {
                        let e = source;
                        last_error = e.to_string();
                        // Drop the side before the process so the next start cleans up a
                        // dead instance, not a half-open one.
                        if let Some(w) = sim.take() {
                            let SimWorker { mut process, side } = w;
                            drop(side);
                            if let Some(status) = process.exited() {
                                last_error += &format!(
                                    " (sim-server exited with {})",
                                    describe_status(status)
                                );
                            }
                            process.kill();
                            last_error += &process.stderr.text();
                        }
                    }
                    Err(e) => {
                        outcome = Some(Err(fail(format!("rollout {i}: {e}"))));
                        break;
                    }
                }
            }
            let outcome = outcome.unwrap_or_else(|| {
                Err(fail(format!(
                    "rollout {i} failed {MAX_ATTEMPTS} times; last error: {last_error}"
                )))
            });
            if batch.results.send((i, outcome)).is_err() {
                break;
            }
        }
    }
    if let Some(w) = sim.take() {
        w.shutdown();
    }
}

impl RolloutBackend for IpcPool {
    fn run_batch_observed(
        &mut self,
        tasks: &[RolloutTask],
        finished: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RolloutOutcome>, PoolError> {
        let tasks = Arc::new(tasks.to_vec());
        let next = Arc::new(AtomicUsize::new(0));
        let (tx, rx) = mpsc::channel();
        for job in &self.jobs {
            job.send(Batch {
                tasks: tasks.clone(),
                next: next.clone(),
                results: tx.clone(),
            })
            .map_err(|_| PoolError::Worker {
                worker: 0,
                message: "a worker thread has exited".into(),
            })?;
        }
        drop(tx);
        let mut slots: Vec<Option<RolloutOutcome>> = (0..tasks.len()).map(|_| None).collect();
        let mut first_error = None;
        // Only episodes that ran to their end count: one cut short by a stop or a lost worker
        // is not "finished" (an interrupted evaluation said 4/4 episodes).
        let mut ended = 0;
        for (i, r) in rx.iter() {
            match r {
                Ok(o) => {
                    slots[i] = Some(o);
                    ended += 1;
                    finished(ended);
                }
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        if let Some(e) = first_error {
            return Err(e);
        }
        slots
            .into_iter()
            .enumerate()
            .map(|(i, s)| {
                s.ok_or(PoolError::Worker {
                    worker: 0,
                    message: format!("rollout {i} got no result (a worker thread died)"),
                })
            })
            .collect()
    }

    fn workers(&self) -> usize {
        self.jobs.len()
    }

    fn restarts(&self) -> u64 {
        self.restarts.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Workers are pinned only when the process's CPUs are exactly theirs.
    #[test]
    fn workers_are_pinned_only_onto_cpus_that_are_all_theirs() {
        assert_eq!(placement(0, 1, &[4, 6]), Some((4, 6)));
        assert_eq!(placement(1, 2, &[0, 1, 2, 3]), Some((2, 3)));
        assert_eq!(placement(1, 2, &[0, 1]), Some((1, 1)));
        assert_eq!(placement(0, 2, &[0, 1, 2]), None);
        assert_eq!(placement(0, 2, &(0..8).collect::<Vec<_>>()), None);
    }

    /// A worker's two threads spin before they block only when each has a core of its own.
    #[test]
    fn workers_spin_only_with_two_cores_per_worker() {
        let spin = WaitModes {
            policy: WaitMode::Futex(Duration::from_micros(500)),
            sim: WaitMode::Futex(Duration::from_micros(50)),
        };
        let block = WaitModes {
            policy: WaitMode::Futex(Duration::ZERO),
            sim: WaitMode::Futex(Duration::ZERO),
        };
        assert_eq!(wait_modes(1, 2), spin);
        assert_eq!(wait_modes(2, 4), spin);
        assert_eq!(wait_modes(2, 2), block);
        assert_eq!(wait_modes(1, 1), block);
        assert_eq!(wait_modes(3, 5), block);
    }
}
