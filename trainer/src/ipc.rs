//! Rollouts over iceoryx2: sim-server processes as workers, the controller in this process.
//!
//! [`run_episode_ipc`] is [`crate::rollout::run_episode`] with the sim on the far side of shared
//! memory: same controller, same samples (copied bit for bit), same end conditions, so the same
//! result and state hash. [`IpcPool`] runs batches on K `sim-server serve` processes, one
//! worker thread each; a worker whose process dies or stops answering restarts it (same
//! instance name: its stale shared memory is cleaned on creation) and runs the rollout again
//! from its seed, so a crash changes nothing in the results.

use crate::pool::{
    observations_of, prepare, ControllerSetup, PoolError, Recorder, RolloutBackend, RolloutOutcome,
    RolloutTask,
};
use crate::rollout::{EpisodeResult, EpisodeSpec, EpisodeTracker, RolloutError};
use policy_runtime::Controller;
use quadsim_ipc::{PolicySide, PublishError, RequestError, WaitError, WaitMode};
use shared_types::sample::SensorSample;
use shared_types::wire::{ControlRequest, Done, ObservationSample};
use std::collections::VecDeque;
use std::ffi::OsString;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, Command, Stdio};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How long a control request may take (a reset rebuilds a 100 m heightfield).
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(20);
/// How long an observation may take before the sim counts as unresponsive.
pub const OBSERVATION_TIMEOUT: Duration = Duration::from_secs(10);
/// Attempts per rollout before the batch fails.
pub const MAX_ATTEMPTS: u32 = 3;

/// Why an episode over IPC failed.
#[derive(Debug, thiserror::Error)]
pub enum IpcRolloutError {
    /// A control request failed.
    #[error(transparent)]
    Request(#[from] RequestError),
    /// The sim refused a control request.
    #[error("instance `{instance}`: the sim refused the {what} request (error code {code})")]
    Refused {
        instance: String,
        what: &'static str,
        code: u32,
    },
    /// Waiting for an observation failed.
    #[error(transparent)]
    Wait(#[from] WaitError),
    /// An action could not be published.
    #[error(transparent)]
    Publish(#[from] PublishError),
    /// The sim ended the episode on its side (peer lost, aborted).
    #[error("instance `{instance}`: the sim ended the episode ({done:?})")]
    Ended { instance: String, done: Done },
    /// The controller failed.
    #[error(transparent)]
    Rollout(#[from] RolloutError),
}

impl IpcRolloutError {
    /// Whether restarting the sim and running again can help (the sim died, hung, or lost
    /// us), as opposed to a deterministic failure that would recur.
    pub fn retryable(&self) -> bool {
        !matches!(
            self,
            IpcRolloutError::Rollout(_)
                | IpcRolloutError::Refused { .. }
                | IpcRolloutError::Wait(WaitError::Stopped { .. })
                | IpcRolloutError::Request(RequestError::Wait(WaitError::Stopped { .. }))
        )
    }
}

fn next_observation(
    side: &mut PolicySide,
    mode: WaitMode,
) -> Result<ObservationSample, IpcRolloutError> {
    loop {
        match side.wait_observation(OBSERVATION_TIMEOUT, mode) {
            Ok(o) => return Ok(o),
            // Counted by the side; an invalid sample is skipped, the next one may be fine.
            Err(WaitError::Refused { .. }) => continue,
            Err(e) => return Err(e.into()),
        }
    }
}

/// Sends the episode's reset through `request` and checks that the sim accepted it.
fn reset_sim(
    instance: &str,
    spec: &EpisodeSpec,
    request: impl FnOnce(&ControlRequest) -> Result<shared_types::wire::ControlResponse, RequestError>,
) -> Result<shared_types::wire::ControlResponse, IpcRolloutError> {
    let reset = request(&ControlRequest::reset(
        spec.seed,
        &spec.scenario,
        spec.horizon_steps,
    ))?;
    if reset.is_ok() {
        Ok(reset)
    } else {
        Err(IpcRolloutError::Refused {
            instance: instance.to_string(),
            what: "reset",
            code: reset.error_code,
        })
    }
}

/// Runs one episode with the sim behind `side`. `kill_after` (tests) makes the episode kill
/// the sim process after that many steps, to exercise the restart path.
pub fn run_episode_ipc(
    side: &mut PolicySide,
    controller: &mut Controller,
    spec: &EpisodeSpec,
    mode: WaitMode,
    mut on_step: impl FnMut(&SensorSample, &[f64; 12]),
    mut kill_after: Option<(u64, &mut dyn FnMut())>,
) -> Result<EpisodeResult, IpcRolloutError> {
    let instance = side.instance().as_str().to_string();
    controller.reset();
    reset_sim(&instance, spec, |r| side.request(r, REQUEST_TIMEOUT))?;
    let mut obs = next_observation(side, mode)?;
    let mut tracker = EpisodeTracker::new(*spec, &obs.sensor);
    while !tracker.ended() {
        let step = obs.step;
        let q = controller
            .step(&obs.sensor)
            .map_err(|source| RolloutError::Controller { step, source })?;
        let episode = obs.episode;
        side.publish_action(|a| {
            a.episode = episode;
            a.step = step;
            a.q_target = q;
        })?;
        if let Some((n, kill)) = kill_after.as_mut() {
            if step + 1 == *n {
                kill();
            }
        }
        obs = next_observation(side, mode)?;
        let done = Done::from_code(obs.done).unwrap_or(Done::Aborted);
        if matches!(done, Done::PeerLost | Done::Aborted) {
            return Err(IpcRolloutError::Ended { instance, done });
        }
        on_step(&obs.sensor, &q);
        tracker.observe(&obs.sensor);
    }
    let stats = side.request(&ControlRequest::stats(), REQUEST_TIMEOUT)?;
    if !stats.is_ok() {
        return Err(IpcRolloutError::Refused {
            instance,
            what: "stats",
            code: stats.error_code,
        });
    }
    Ok(tracker.result(stats.stats.state_hash))
}

/// Removes what the instances of dead processes left in shared memory: a trainer killed with
/// `kill -9` takes its sim-servers with it (`PR_SET_PDEATHSIG`), and their instance names,
/// which carry its process id, are never reused. Lists the quadsim instances
/// ([`quadsim_ipc::instances`]) and cleans those whose name carries the pid of a dead
/// process and that no live process uses; returns how many were cleaned. Instances named by
/// hand are left to `sim-server instances --clean`.
pub fn remove_orphaned_instances() -> usize {
    use quadsim_ipc::instances;
    let Ok(list) = instances::list() else {
        return 0;
    };
    let mut cleaned = 0;
    // A best-effort janitor: what it cannot remove (a segment left half-written by a process
    // killed mid-creation) it leaves, silently, rather than warn on every start.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Fatal);
    for info in list {
        let Some(pid) = quadsim_ipc::owner_pid(&info.name) else {
            continue;
        };
        if info.alive() || pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists()
        {
            continue;
        }
        if instances::clean(&info).left.is_empty() {
            cleaned += 1;
        }
    }
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    cleaned
}

/// Path of a sibling binary (`sim-server`, `policy-runtime`): next to this executable, or as
/// the environment variable `QUADSIM_<NAME>` (upper case, `-` → `_`) says.
pub fn sibling_binary(name: &str) -> PathBuf {
    let var = format!("QUADSIM_{}", name.to_uppercase().replace('-', "_"));
    if let Some(p) = std::env::var_os(&var) {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().unwrap_or_default();
    let dir = exe.parent().map(PathBuf::from).unwrap_or_default();
    // Test binaries live in target/<profile>/deps; the binaries one level up.
    let candidates = [dir.join(name), dir.join("..").join(name)];
    candidates
        .iter()
        .find(|p| p.exists())
        .cloned()
        .unwrap_or_else(|| candidates[0].clone())
}

/// The last lines a child wrote to its stderr, kept for error messages.
#[derive(Clone, Default)]
pub struct StderrTail(Arc<Mutex<VecDeque<String>>>);

/// Lines of a child's stderr kept for messages.
const STDERR_LINES: usize = 40;

impl StderrTail {
    /// Reads `stderr` on a thread until it closes, keeping the last [`STDERR_LINES`] lines.
    fn capture(stderr: ChildStderr) -> Self {
        let tail = Self::default();
        let keep = tail.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                let Ok(mut q) = keep.0.lock() else { break };
                if q.len() == STDERR_LINES {
                    q.pop_front();
                }
                q.push_back(line);
            }
        });
        tail
    }

    /// The kept lines, each indented, after a newline; empty when there are none.
    pub fn text(&self) -> String {
        let q = match self.0.lock() {
            Ok(q) => q,
            Err(p) => p.into_inner(),
        };
        q.iter().map(|l| format!("\n    {l}")).collect()
    }
}

/// A child process (started by [`spawn_guarded`]), stopped and reaped on drop: SIGTERM, so
/// that it removes its shared memory, then SIGKILL if it has not exited within
/// [`TERMINATE_GRACE`].
pub struct ChildGuard {
    /// The process.
    pub child: Child,
    /// What it wrote to stderr.
    pub stderr: StderrTail,
}

/// How long a child may take to exit after SIGTERM before it is killed.
pub const TERMINATE_GRACE: Duration = Duration::from_secs(3);

impl ChildGuard {
    /// Waits up to `timeout` for the process to exit by itself; returns whether it did.
    pub fn wait_timeout(&mut self, timeout: Duration) -> bool {
        let start = std::time::Instant::now();
        loop {
            if let Ok(Some(_)) = self.child.try_wait() {
                return true;
            }
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The exit status, if the process has exited.
    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.child.try_wait().ok().flatten()
    }

    /// Kills the process now (SIGKILL) and reaps it.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// Asks the process to stop (SIGTERM), waits up to `grace`, then kills it.
    pub fn terminate(&mut self, grace: Duration) {
        if self.exited().is_some() {
            return;
        }
        // SAFETY: kill with a pid we started and have not reaped (so it is not reused).
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        if !self.wait_timeout(grace) {
            self.kill();
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        self.terminate(TERMINATE_GRACE);
    }
}

/// Starts `sim-server serve --instance NAME` with extra arguments (`--urdf`, `--config`).
pub fn spawn_sim_server(instance: &str, sim_args: &[OsString]) -> std::io::Result<ChildGuard> {
    // Serve options (`--wait`) follow the subcommand; `--urdf`/`--config` are global.
    let (global, serve): (Vec<&OsString>, Vec<&OsString>) = {
        let mut g = Vec::new();
        let mut s = Vec::new();
        let mut it = sim_args.iter();
        while let Some(a) = it.next() {
            let target = if a == "--wait" { &mut s } else { &mut g };
            target.push(a);
            if let Some(v) = it.next() {
                target.push(v);
            }
        }
        (g, s)
    };
    let mut cmd = Command::new(sibling_binary("sim-server"));
    cmd.args(global)
        .args(["serve", "--instance", instance])
        .args(serve);
    spawn_guarded(cmd)
}

/// Starts a child that dies with this process (`PR_SET_PDEATHSIG`), in its own process group,
/// with no stdin or stdout and its stderr captured ([`ChildGuard::stderr`]).
///
/// Its own process group: a Ctrl-C in the terminal signals the foreground group, and this
/// process, not each of its children, decides how the work stops (children get SIGTERM when
/// their guard drops).
pub fn spawn_guarded(mut cmd: Command) -> std::io::Result<ChildGuard> {
    // SAFETY: prctl and setpgid are async-signal-safe and touch no memory of the parent.
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::setpgid(0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()?;
    let stderr = child
        .stderr
        .take()
        .map(StderrTail::capture)
        .unwrap_or_default();
    Ok(ChildGuard { child, stderr })
}

/// Waits until `instance`'s server is present, the child exits (an error naming its status and
/// stderr), a stop is requested, or `timeout` passes.
pub fn wait_for_child_server(
    side: &PolicySide,
    process: &mut ChildGuard,
    what: &str,
    timeout: Duration,
) -> Result<(), String> {
    let start = std::time::Instant::now();
    loop {
        match side.wait_for_server(Duration::from_millis(50)) {
            Ok(()) => return Ok(()),
            Err(WaitError::Timeout { .. }) => {}
            Err(e) => return Err(e.to_string()),
        }
        if let Some(status) = process.exited() {
            // Let the reader thread take the last lines.
            std::thread::sleep(Duration::from_millis(20));
            return Err(format!(
                "{what} exited with {} before serving instance `{}`{}",
                describe_status(status),
                side.instance(),
                process.stderr.text()
            ));
        }
        if start.elapsed() >= timeout {
            return Err(format!(
                "{what} did not serve instance `{}` within {timeout:?}{}",
                side.instance(),
                process.stderr.text()
            ));
        }
    }
}

/// `status 1` or `signal 9 (SIGKILL)`.
pub fn describe_status(status: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("status {c}"),
        (None, Some(libc::SIGKILL)) => "signal 9 (SIGKILL)".into(),
        (None, Some(s)) => format!("signal {s}"),
        _ => status.to_string(),
    }
}

/// A sim-server process and our policy side of its instance.
pub struct SimWorker {
    /// The process.
    pub process: ChildGuard,
    /// Our end.
    pub side: PolicySide,
}

impl SimWorker {
    /// Starts the process and connects to it.
    pub fn start(instance: &str, sim_args: &[OsString]) -> Result<Self, String> {
        quadsim_ipc::quiet_logging();
        let bin = sibling_binary("sim-server");
        if !bin.exists() {
            return Err(format!(
                "{} not found: build it (`cargo build --release` builds all three binaries), set \
                 QUADSIM_SIM_SERVER to its path, or run the rollouts in process with --via inproc",
                bin.display()
            ));
        }
        let mut process = spawn_sim_server(instance, sim_args)
            .map_err(|e| format!("cannot start {}: {e}", bin.display()))?;
        let side = PolicySide::create(instance).map_err(|e| e.to_string())?;
        wait_for_child_server(&side, &mut process, "sim-server", REQUEST_TIMEOUT)?;
        Ok(Self { process, side })
    }

    /// Asks the server to shut down and reaps it (killing it if it does not exit in 5 s).
    pub fn shutdown(self) {
        let SimWorker {
            mut process,
            mut side,
        } = self;
        // After a stop request every wait ends at once: skip the request, SIGTERM does it.
        if !quadsim_ipc::stop::stop_requested() {
            let _ = side.request(&ControlRequest::shutdown(), Duration::from_secs(2));
        }
        drop(side);
        if !process.wait_timeout(Duration::from_secs(5)) {
            process.terminate(TERMINATE_GRACE);
        }
    }
}

/// Test-only fault injection: the `at`-th rollout attempt of the pool (counted from 0 over its
/// life) kills its sim-server after `after_steps` steps. Happens once.
#[derive(Clone, Copy, Debug)]
pub struct CrashInjection {
    /// Which rollout attempt.
    pub at: u64,
    /// After how many steps.
    pub after_steps: u64,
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
    /// Starts `n` workers; `sim_args` go to every `sim-server` (`--urdf`, `--config`).
    pub fn new(
        setup: &ControllerSetup,
        n: usize,
        sim_args: Vec<OsString>,
        crash: Option<CrashInjection>,
    ) -> Result<Self, PoolError> {
        quadsim_ipc::quiet_logging();
        remove_orphaned_instances();
        let attempts = Arc::new(AtomicU64::new(0));
        let restarts = Arc::new(AtomicU64::new(0));
        let mut jobs = Vec::new();
        let mut threads = Vec::new();
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), PoolError>>();
        let policy_wait = policy_wait_mode(n.max(1));
        for k in 0..n.max(1) {
            let (tx, rx) = mpsc::channel::<Batch>();
            let instance = quadsim_ipc::owned_instance(&format!("t-w{k}"), std::process::id());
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

/// How a worker thread waits for its sim-server's observation. Each worker keeps two threads
/// busy in turn (its sim-server stepping, then this thread computing the action). With a core
/// for each of them, the controller thread spins through the sim step (≈ 140 µs) instead of
/// sleeping: a blocked thread's wake-up costs tens of µs per step on a virtual machine
/// (measured in `trainer bench`, 1 worker on 2 cores: IPC 1.55× the in-process time with event
/// waits). With fewer cores than busy threads spinning would take the core a sim needs, so it
/// blocks. The wait mode never changes a result, only how soon it is seen.
fn policy_wait_mode(workers: usize) -> WaitMode {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if 2 * workers <= cores {
        WaitMode::Hybrid(Duration::from_micros(500))
    } else {
        WaitMode::Event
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
    ready: mpsc::Sender<Result<(), PoolError>>,
) {
    let fail = |message: String| PoolError::Worker { worker: k, message };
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
                let mut kill = || process.kill();
                let kill_after = inject.map(|c| (c.after_steps, &mut kill as &mut dyn FnMut()));
                let r = run_episode_ipc(
                    &mut w.side,
                    &mut controller,
                    &task.spec,
                    policy_wait,
                    |s, q| recorded.push(task.record, s, q),
                    kill_after,
                );
                match r {
                    Ok(result) => {
                        outcome = Some(Ok(RolloutOutcome {
                            result,
                            observations: observations_of(&controller, task),
                            recorded,
                        }));
                        break;
                    }
                    Err(e) if e.retryable() => {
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
        for (ended, (i, r)) in rx.iter().enumerate() {
            finished(ended + 1);
            match r {
                Ok(o) => slots[i] = Some(o),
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

/// A backend that starts no batch once a stop was requested (SIGINT / SIGTERM, see
/// [`quadsim_ipc::stop`]). With IPC workers a batch in hand is abandoned (their waits
/// end); an in-process batch runs to its end. Either way training stops between iterations,
/// after the last checkpoint, so the run folder stays consistent and `--resume` continues it.
pub struct StopAware(pub Box<dyn RolloutBackend>);

impl RolloutBackend for StopAware {
    fn run_batch_observed(
        &mut self,
        tasks: &[RolloutTask],
        finished: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RolloutOutcome>, PoolError> {
        let stopped = |signal| PoolError::Worker {
            worker: 0,
            message: format!("stopped by {}", quadsim_ipc::stop::signal_name(signal)),
        };
        if let Some(signal) = quadsim_ipc::stop::stop_signal() {
            return Err(stopped(signal));
        }
        let r = self.0.run_batch_observed(tasks, finished);
        match quadsim_ipc::stop::stop_signal() {
            Some(signal) if r.is_err() => Err(stopped(signal)),
            _ => r,
        }
    }

    fn workers(&self) -> usize {
        self.0.workers()
    }

    fn restarts(&self) -> u64 {
        self.0.restarts()
    }
}

/// Runs one episode with both the sim and the controller in other processes (`sim-server
/// serve` and `policy-runtime run` on the same instance): this process only resets the sim and
/// polls its statistics until the episode ends. Ends at the horizon or a fall (the sim does not
/// know `stop_at_distance_m`).
pub fn run_episode_runtime(
    client: &mut quadsim_ipc::ControlClient,
    spec: &EpisodeSpec,
) -> Result<EpisodeResult, IpcRolloutError> {
    use crate::rollout::EpisodeEnd;
    let instance = client.instance().as_str().to_string();
    let reset = reset_sim(&instance, spec, |r| client.request(r, REQUEST_TIMEOUT))?;
    let start = reset.stats.base_pos_f_world;
    let mut last_steps = 0;
    let mut last_progress = std::time::Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(5));
        let r = client.request(&ControlRequest::stats(), REQUEST_TIMEOUT)?;
        let st = r.stats;
        let done = Done::from_code(st.done).unwrap_or(Done::Aborted);
        match done {
            Done::Running => {
                if st.steps != last_steps {
                    last_steps = st.steps;
                    last_progress = std::time::Instant::now();
                } else if last_progress.elapsed() > OBSERVATION_TIMEOUT {
                    return Err(IpcRolloutError::Ended {
                        instance,
                        done: Done::PeerLost,
                    });
                }
            }
            Done::Fallen | Done::Horizon => {
                return Ok(EpisodeResult {
                    distance_m: st.base_pos_f_world[0] - start[0],
                    lateral_m: st.base_pos_f_world[1] - start[1],
                    steps: st.steps,
                    fallen: done == Done::Fallen,
                    end: if done == Done::Fallen {
                        EpisodeEnd::Fallen
                    } else {
                        EpisodeEnd::Horizon
                    },
                    return_per_step: if st.steps > 0 {
                        st.total_reward / st.steps as f64
                    } else {
                        0.0
                    },
                    last_reward: if st.steps > 0 { st.last_reward } else { 0.0 },
                    state_hash: st.state_hash,
                })
            }
            other => {
                return Err(IpcRolloutError::Ended {
                    instance,
                    done: other,
                })
            }
        }
    }
}
