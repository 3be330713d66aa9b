//! N environments stepped together across threads: the core of `quadsim.VectorEnv`.
//!
//! The environments are split into `threads` contiguous chunks. Chunk 0 is stepped by the
//! calling thread, each other chunk by its own long-lived worker thread, so one vector step is
//! one hand-off per worker (no thread is spawned per step). A worker waits for the next step by
//! spinning briefly, then polling while yielding the CPU, up to [`SPIN`] (the gap between two
//! steps from Python is tens of µs; a wake-up from sleep costs about as much on this kind of
//! virtual machine), and then parks; the caller waits for the workers the same way. Every buffer is sized at construction: a step allocates
//! nothing of its own.
//!
//! # Seeds and autoreset
//!
//! `reset(Some(s))` starts env i on seed `s + i` (Gymnasium's convention for vector envs);
//! `reset(None)` starts each env on its next seed (env i: seed i before any episode). After an
//! episode of seed `s`, env i's next seed is `s + n` (n = the number of envs), so the envs never
//! run the same seed and a run is reproducible from its first seed. An env whose episode ended is reset at the *next* step
//! (Gymnasium's `AutoresetMode.NEXT_STEP`): that step ignores its action, returns the reset
//! observation, reward 0 and neither terminated nor truncated.
//!
//! Each env is an [`EnvCore`]: its episodes have the bits of `trainer rollout` whichever thread
//! steps it, and however many threads there are.

use crate::env::{EnvCore, EnvError, EnvOptions};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};

/// How long a waiting thread spins on the CPU (the wait of a balanced step: both threads
/// finish their envs within µs of each other, and Python's gap between steps is ~10–20 µs).
pub const SPIN_HOT: Duration = Duration::from_micros(50);
/// How long a waiting thread polls, hot then yielding the CPU between polls, before it parks.
pub const SPIN: Duration = Duration::from_micros(200);

/// Why a vector step or reset failed.
#[derive(Debug, thiserror::Error)]
pub enum VectorError {
    /// An env could not be built.
    #[error("env {index}: {source}")]
    Build {
        /// The env.
        index: usize,
        /// Why.
        #[source]
        source: EnvError,
    },
    /// An env refused its step or reset.
    #[error("env {index}: {source}")]
    Env {
        /// The env.
        index: usize,
        /// Why.
        #[source]
        source: EnvError,
    },
    /// The actions array has the wrong number of values.
    #[error("actions has {got} values; {n} envs × {dim} actions = {} expected", n * dim)]
    ActionShape {
        /// Values given.
        got: usize,
        /// Envs.
        n: usize,
        /// Actions per env.
        dim: usize,
    },
    /// An action value is NaN or infinite.
    #[error("actions[{env}, {index}] is {value}: every action value must be finite")]
    NonFiniteAction {
        /// The env.
        env: usize,
        /// The action index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// An output buffer has the wrong length.
    #[error("output buffer `{name}` has {got} values, {want} expected")]
    OutputShape {
        /// Which buffer.
        name: &'static str,
        /// Its length.
        got: usize,
        /// The length needed.
        want: usize,
    },
    /// `threads` is 0 or more than the envs.
    #[error("threads = {threads}: must be between 1 and the number of envs ({n})")]
    Threads {
        /// Asked for.
        threads: usize,
        /// Envs.
        n: usize,
    },
    /// No envs.
    #[error("num_envs = 0: a vector env needs at least 1 env")]
    Empty,
    /// A worker thread panicked (a bug); the vector env cannot go on.
    #[error("a worker thread panicked: {0}")]
    WorkerPanicked(String),
    /// A worker thread could not be started.
    #[error("cannot start a worker thread: {0}")]
    Spawn(std::io::Error),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Job {
    Step,
    Reset(Option<u64>),
}

/// One chunk's envs and its input and output buffers.
struct ChunkState {
    envs: Vec<EnvCore>,
    first: usize,
    num_envs: u64,
    job: Job,
    actions: Vec<f64>,
    obs: Vec<f64>,
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    autoreset: Vec<bool>,
    next_seed: Vec<u64>,
    error: Option<(usize, EnvError)>,
}

impl ChunkState {
    fn run(&mut self) {
        self.error = None;
        let adim = self.envs.first().map_or(0, |e| e.action_mode().dim());
        let odim = self.envs.first().map_or(0, |e| e.space().dim());
        for (k, env) in self.envs.iter_mut().enumerate() {
            let result = match self.job {
                Job::Reset(seed) => {
                    let seed = seed.map_or(self.next_seed[k], |s| {
                        s.wrapping_add((self.first + k) as u64)
                    });
                    self.autoreset[k] = false;
                    self.reward[k] = 0.0;
                    self.terminated[k] = false;
                    self.truncated[k] = false;
                    env.reset(seed)
                }
                Job::Step if self.autoreset[k] => {
                    self.autoreset[k] = false;
                    self.reward[k] = 0.0;
                    self.terminated[k] = false;
                    self.truncated[k] = false;
                    env.reset(self.next_seed[k])
                }
                Job::Step => env
                    .step(&self.actions[k * adim..(k + 1) * adim])
                    .map(|out| {
                        self.reward[k] = out.reward;
                        self.terminated[k] = out.terminated;
                        self.truncated[k] = out.truncated;
                        self.autoreset[k] = out.terminated || out.truncated;
                    }),
            };
            if let Err(e) = result {
                if self.error.is_none() {
                    self.error = Some((self.first + k, e));
                }
                continue;
            }
            self.next_seed[k] = env.seed().wrapping_add(self.num_envs);
            self.obs[k * odim..(k + 1) * odim].copy_from_slice(env.observation());
        }
    }
}

/// A chunk shared between the caller and its worker.
struct Chunk {
    state: Mutex<ChunkState>,
    /// Incremented by the caller to start a job.
    go: AtomicU64,
    /// Set by the worker to the `go` value it finished.
    done: AtomicU64,
    /// The thread waiting for `done` (the caller of the current job).
    waiter: Mutex<Option<Thread>>,
    stop: AtomicBool,
    panicked: Mutex<Option<String>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panicking worker records its panic and the caller reports it; the data itself is
    // plain buffers, so a poisoned lock is still usable for that report.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Until `ready()`: spins for [`SPIN_HOT`], then polls yielding the CPU between polls up to
/// [`SPIN`], then parks (woken by `unpark`, or every 1 ms to re-check).
///
/// Why three phases, measured on this 2-core machine: with another process busy at the same
/// priority, a long bare spin kept the thread it waited for off the CPU until the spin ran out
/// (2 threads took 2.3× the time of 1 with a 200 µs spin, 4.6× with 2 ms); yielding from the
/// first poll instead hands the CPU to any runnable process, a `nice 19` build included, for a
/// scheduler slice (no gain from the second thread then). A short hot spin catches the usual
/// case; the yielding polls bound what a busy machine costs.
fn wait_until(ready: impl Fn() -> bool) {
    let start = Instant::now();
    while !ready() {
        let waited = start.elapsed();
        if waited < SPIN_HOT {
            std::hint::spin_loop();
        } else if waited < SPIN {
            thread::yield_now();
        } else {
            thread::park_timeout(Duration::from_millis(1));
        }
    }
}

fn worker(chunk: Arc<Chunk>) {
    let mut seen = 0;
    loop {
        wait_until(|| {
            chunk.go.load(Ordering::Acquire) != seen || chunk.stop.load(Ordering::Acquire)
        });
        if chunk.stop.load(Ordering::Acquire) {
            return;
        }
        seen = chunk.go.load(Ordering::Acquire);
        let run =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| lock(&chunk.state).run()));
        if let Err(p) = run {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            *lock(&chunk.panicked) = Some(msg);
        }
        chunk.done.store(seen, Ordering::Release);
        if let Some(t) = lock(&chunk.waiter).as_ref() {
            t.unpark();
        }
    }
}

/// N environments and the threads that step them.
pub struct VectorCore {
    chunks: Vec<Arc<Chunk>>,
    workers: Vec<JoinHandle<()>>,
    num_envs: usize,
    obs_dim: usize,
    action_dim: usize,
}

/// Where a vector step writes its results: one row of `obs_dim` per env in `obs`, one value
/// per env in the others.
pub struct Outputs<'a, O> {
    /// `num_envs × obs_dim` observations, row-major.
    pub obs: &'a mut [O],
    /// Rewards.
    pub reward: &'a mut [f64],
    /// Fell.
    pub terminated: &'a mut [bool],
    /// Reached the horizon.
    pub truncated: &'a mut [bool],
}

/// An observation element type the outputs can hold (float32 or float64 numpy arrays).
pub trait ObsElement: Copy {
    /// From the controller's f64 value (f32: rounded to nearest).
    fn from_f64(v: f64) -> Self;
}

impl ObsElement for f32 {
    fn from_f64(v: f64) -> Self {
        v as f32
    }
}

impl ObsElement for f64 {
    fn from_f64(v: f64) -> Self {
        v
    }
}

impl VectorCore {
    /// `num_envs` envs built from `opts`, stepped by `threads` threads (the caller's and
    /// `threads − 1` workers), reset to seeds 0, 1, …
    pub fn new(opts: &EnvOptions, num_envs: usize, threads: usize) -> Result<Self, VectorError> {
        if num_envs == 0 {
            return Err(VectorError::Empty);
        }
        if threads == 0 || threads > num_envs {
            return Err(VectorError::Threads {
                threads,
                n: num_envs,
            });
        }
        let mut envs = (0..num_envs)
            .map(|index| {
                EnvCore::new(opts.clone()).map_err(|source| VectorError::Build { index, source })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let obs_dim = envs[0].space().dim();
        let action_dim = envs[0].action_mode().dim();
        let mut chunks = Vec::with_capacity(threads);
        let mut first = 0;
        for t in 0..threads {
            // Sizes differ by at most one: the first `num_envs % threads` chunks take one more.
            let size = num_envs / threads + usize::from(t < num_envs % threads);
            let rest = envs.split_off(size);
            let chunk_envs = std::mem::replace(&mut envs, rest);
            chunks.push(Arc::new(Chunk {
                state: Mutex::new(ChunkState {
                    envs: chunk_envs,
                    first,
                    num_envs: num_envs as u64,
                    job: Job::Step,
                    actions: vec![0.0; size * action_dim],
                    obs: vec![0.0; size * obs_dim],
                    reward: vec![0.0; size],
                    terminated: vec![false; size],
                    truncated: vec![false; size],
                    autoreset: vec![false; size],
                    next_seed: vec![0; size],
                    error: None,
                }),
                go: AtomicU64::new(0),
                done: AtomicU64::new(0),
                waiter: Mutex::new(None),
                stop: AtomicBool::new(false),
                panicked: Mutex::new(None),
            }));
            first += size;
        }
        let mut workers = Vec::with_capacity(threads - 1);
        for (t, chunk) in chunks.iter().enumerate().skip(1) {
            let chunk = Arc::clone(chunk);
            let h = thread::Builder::new()
                .name(format!("quadsim-vec-{t}"))
                .spawn(move || worker(chunk))
                .map_err(VectorError::Spawn)?;
            workers.push(h);
        }
        let mut v = Self {
            chunks,
            workers,
            num_envs,
            obs_dim,
            action_dim,
        };
        // Seeds 0..n, as `reset(Some(0))`; the outputs go nowhere, and this reset does not
        // count: a first `reset(None)` runs seeds 0..n too (as the single env's runs seed 0).
        v.dispatch(Job::Reset(Some(0)))?;
        for chunk in &v.chunks {
            let mut s = lock(&chunk.state);
            let first = s.first as u64;
            for (k, seed) in s.next_seed.iter_mut().enumerate() {
                *seed = first + k as u64;
            }
        }
        Ok(v)
    }

    /// Number of envs.
    pub fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// Threads that step them (the caller's included).
    pub fn threads(&self) -> usize {
        self.chunks.len()
    }

    /// Observation values per env.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action values per env.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Resets every env (see the module's "Seeds and autoreset") and writes the observations:
    /// [`VectorCore::run_reset`] then [`VectorCore::write_outputs`].
    pub fn reset<O: ObsElement>(
        &mut self,
        seed: Option<u64>,
        out: Outputs<'_, O>,
    ) -> Result<(), VectorError> {
        self.check_outputs(&out)?;
        self.run_reset(seed)?;
        self.write_outputs(out)
    }

    /// One step of every env with `actions` (`num_envs × action_dim`, row-major; an env due
    /// for its autoreset ignores its row): [`VectorCore::set_actions`],
    /// [`VectorCore::run_step`], [`VectorCore::write_outputs`]. Every value is checked before
    /// anything steps.
    pub fn step<O: ObsElement>(
        &mut self,
        actions: &[f64],
        out: Outputs<'_, O>,
    ) -> Result<(), VectorError> {
        self.check_outputs(&out)?;
        self.set_actions(actions)?;
        self.run_step()?;
        self.write_outputs(out)
    }

    /// Checks `actions` (shape, finiteness; see [`VectorCore::step`]) and copies them into the
    /// envs' own buffers, so the caller's array need not outlive this call (the Python side
    /// copies under the GIL, then steps without it).
    pub fn set_actions(&mut self, actions: &[f64]) -> Result<(), VectorError> {
        let (n, dim) = (self.num_envs, self.action_dim);
        if actions.len() != n * dim {
            return Err(VectorError::ActionShape {
                got: actions.len(),
                n,
                dim,
            });
        }
        if let Some((i, &value)) = actions.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(VectorError::NonFiniteAction {
                env: i / dim,
                index: i % dim,
                value,
            });
        }
        for chunk in &self.chunks {
            let mut s = lock(&chunk.state);
            let a = s.first * dim;
            let len = s.actions.len();
            s.actions.copy_from_slice(&actions[a..a + len]);
        }
        Ok(())
    }

    /// Steps every env with the actions of the last [`VectorCore::set_actions`], across the
    /// threads; the results stay in the envs' buffers until [`VectorCore::write_outputs`].
    pub fn run_step(&mut self) -> Result<(), VectorError> {
        self.dispatch(Job::Step)
    }

    /// Resets every env (see [`VectorCore::reset`]) across the threads.
    pub fn run_reset(&mut self, seed: Option<u64>) -> Result<(), VectorError> {
        self.dispatch(Job::Reset(seed))
    }

    /// Writes the last step's or reset's observations (rounded to `O`), rewards and flags.
    pub fn write_outputs<O: ObsElement>(&self, out: Outputs<'_, O>) -> Result<(), VectorError> {
        self.check_outputs(&out)?;
        self.collect(out);
        Ok(())
    }

    /// Runs `f` on each env in order, on the calling thread (between steps).
    pub fn for_each_env(&self, mut f: impl FnMut(usize, &EnvCore)) {
        for chunk in &self.chunks {
            let s = lock(&chunk.state);
            for (k, env) in s.envs.iter().enumerate() {
                f(s.first + k, env);
            }
        }
    }

    fn check_outputs<O>(&self, out: &Outputs<'_, O>) -> Result<(), VectorError> {
        let n = self.num_envs;
        let lens = [
            ("obs", out.obs.len(), n * self.obs_dim),
            ("reward", out.reward.len(), n),
            ("terminated", out.terminated.len(), n),
            ("truncated", out.truncated.len(), n),
        ];
        for (name, got, want) in lens {
            if got != want {
                return Err(VectorError::OutputShape { name, got, want });
            }
        }
        Ok(())
    }

    /// Hands `job` to every chunk, runs chunk 0 here, waits for the others.
    fn dispatch(&mut self, job: Job) -> Result<(), VectorError> {
        let me = thread::current();
        for (t, chunk) in self.chunks.iter().enumerate() {
            lock(&chunk.state).job = job;
            if t > 0 {
                *lock(&chunk.waiter) = Some(me.clone());
                chunk.go.fetch_add(1, Ordering::AcqRel);
                if let Some(w) = self.workers.get(t - 1) {
                    w.thread().unpark();
                }
            }
        }
        lock(&self.chunks[0].state).run();
        for chunk in self.chunks.iter().skip(1) {
            let ticket = chunk.go.load(Ordering::Acquire);
            wait_until(|| chunk.done.load(Ordering::Acquire) == ticket);
            if let Some(msg) = lock(&chunk.panicked).clone() {
                return Err(VectorError::WorkerPanicked(msg));
            }
        }
        for chunk in &self.chunks {
            let mut s = lock(&chunk.state);
            if let Some((index, source)) = s.error.take() {
                return Err(VectorError::Env { index, source });
            }
        }
        Ok(())
    }

    fn collect<O: ObsElement>(&self, out: Outputs<'_, O>) {
        for chunk in &self.chunks {
            let s = lock(&chunk.state);
            let (a, b) = (s.first, s.first + s.envs.len());
            for (o, v) in out.obs[a * self.obs_dim..b * self.obs_dim]
                .iter_mut()
                .zip(&s.obs)
            {
                *o = O::from_f64(*v);
            }
            out.reward[a..b].copy_from_slice(&s.reward);
            out.terminated[a..b].copy_from_slice(&s.terminated);
            out.truncated[a..b].copy_from_slice(&s.truncated);
        }
    }
}

impl Drop for VectorCore {
    fn drop(&mut self) {
        for chunk in &self.chunks {
            chunk.stop.store(true, Ordering::Release);
        }
        for w in self.workers.drain(..) {
            w.thread().unpark();
            let _ = w.join();
        }
    }
}
