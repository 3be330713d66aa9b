//! `sim-server serve`: the sim as a long-running shared-memory service.
//!
//! One instance serves one policy side over iceoryx2 (`quadsim/<instance>/…`):
//! - control requests: `reset(seed, scenario, horizon)` starts an episode and publishes its
//!   step-0 observation; `stats` reports the current or last episode (with the state hash);
//!   `shutdown` ends the service;
//! - **lockstep** (default, deterministic): after each observation the sim waits for the action
//!   of exactly that `(episode, step)`, steps, and publishes the next observation. A policy
//!   side that dies or stays silent for `peer_timeout` ends the episode as `peer lost`; the
//!   service keeps serving and the next reset works with a new peer;
//! - **realtime**: paced by the wall clock at `rate_hz` (absolute deadlines on
//!   `CLOCK_MONOTONIC`, [`quadsim_ipc::rt::Pacer`]); an action that has not arrived by the
//!   end of its period is a counted deadline miss and the last action is held; after
//!   [`SAFE_STANCE_AFTER_MISSES`] consecutive misses the servos hold the standing pose. Every
//!   period (deadline wake-up to wake-up, when the servos take their targets: what the pacing
//!   controls), every observation period (publish to publish: one sim step later, so it adds
//!   the step's own variation) and every latency (observation out to its action in) is
//!   recorded ([`RealtimeStats`]); with [`ServeOptions::trace`] each episode's choices are
//!   written as a realtime trace ([`crate::rt_trace`]) that replays without a clock.
//!
//! A `stats` request during an episode is answered without disturbing it; a `reset` or
//! `shutdown` aborts the running episode.
//!
//! Every episode is one run of the one episode loop ([`run_episode`]) with the [`Sim`] as
//! the sim endpoint and the policy side over iceoryx2 (`RemotePolicy`) as the policy
//! endpoint: the trainer's `--via inproc` runs the same loop with the controller in its place.
//!
//! **Self-driving** ([`ServeOptions::drive`]): the service starts its own episodes — episode
//! `i` on the given terrain with seed `seed + i` — each as soon as a policy side is attached,
//! logs one line per episode and returns after the last. That is how `sim-server serve` and a
//! `policy-runtime run` started by hand run real episodes with no third process.
//!
//! **Stopping**: a SIGINT/SIGTERM (see [`quadsim_ipc::stop`]) ends the wait in hand; a
//! running episode is abandoned (its policy side gets a final `aborted` observation) and
//! [`serve`] returns normally with [`ServeSummary::stopped_by`] set, so the caller drops the
//! ports, which removes the instance's shared memory.

use crate::rt_trace::{Applied, RealtimeHeader, RealtimeStep, RealtimeTrace};
use crate::sim::Sim;
use quadsim_ipc::latency::LatencyHistogram;
use quadsim_ipc::rt::{monotonic_ns, Pacer, PacingOptions};
use quadsim_ipc::{stop, ControlCall, CreateError, RespondError, SimSide, WaitError, WaitMode};
use shared_types::episode::{
    run_episode, EpisodeError, EpisodeResult, EpisodeSpec, EpisodeTracker, EpisodeView,
    PolicyEndpoint,
};
use shared_types::sample::SensorSample;
use shared_types::wire::{
    Control, ControlErrorCode, ControlKind, ControlResponse, Done, EpisodeStatsWire,
};
use shared_types::NUM_JOINTS;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Periods and latencies kept exactly per run (1 M values each, 8 MB: 2.8 h at 100 Hz);
/// beyond that the percentiles are hdrhistogram's (within 0.1 %).
pub const EXACT_SAMPLES: usize = 1 << 20;

/// Consecutive realtime deadline misses after which the servos hold the standing pose (0.25 s
/// at 100 Hz): a policy that has gone quiet must not leave the robot on its last target.
pub const SAFE_STANCE_AFTER_MISSES: u64 = 25;

/// The targets the servos get in a realtime episode: the last action received, held through
/// deadline misses, until [`SAFE_STANCE_AFTER_MISSES`] misses in a row switch them to the
/// standing pose; the next action that arrives takes over again.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeldTarget {
    stand: [f64; NUM_JOINTS],
    held: [f64; NUM_JOINTS],
    /// The step whose action is held (none: the standing pose).
    held_from: Option<u64>,
    misses_in_a_row: u64,
}

impl HeldTarget {
    /// Starts on the standing pose `stand` (rad).
    pub fn new(stand: [f64; NUM_JOINTS]) -> Self {
        Self {
            stand,
            held: stand,
            held_from: None,
            misses_in_a_row: 0,
        }
    }

    /// The action of `step` arrived in time: its targets (rad) are held from now on.
    pub fn action(&mut self, step: u64, q_target: [f64; NUM_JOINTS]) {
        self.held = q_target;
        self.held_from = Some(step);
        self.misses_in_a_row = 0;
    }

    /// Where the current targets come from, at `step`.
    pub fn applied(&self, step: u64) -> Applied {
        match self.held_from {
            Some(from) if from == step => Applied::Own,
            Some(from) => Applied::Held { from },
            None => Applied::Stand,
        }
    }

    /// A deadline passed without an action; returns whether this miss switched the servos to
    /// the standing pose.
    pub fn miss(&mut self) -> bool {
        self.misses_in_a_row += 1;
        let switch = self.misses_in_a_row == SAFE_STANCE_AFTER_MISSES;
        if switch {
            self.held = self.stand;
            self.held_from = None;
        }
        switch
    }

    /// The targets for this step (rad).
    pub fn target(&self) -> &[f64; NUM_JOINTS] {
        &self.held
    }

    /// Misses since the last action.
    pub fn misses_in_a_row(&self) -> u64 {
        self.misses_in_a_row
    }
}

/// How the service paces episodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Pacing {
    /// Step when the action for the step arrives (deterministic).
    Lockstep,
    /// Step on the wall clock at the configured rate.
    Realtime,
}

/// Service settings.
#[derive(Clone, Debug)]
pub struct ServeOptions {
    /// Instance name (`quadsim/<instance>/…`).
    pub instance: String,
    /// Lockstep or realtime.
    pub pacing: Pacing,
    /// Realtime control rate (Hz).
    pub rate_hz: f64,
    /// Lockstep: how long to wait for an action before declaring the peer lost.
    pub peer_timeout: Duration,
    /// How to wait.
    pub wait: WaitMode,
    /// Realtime: spin this long before each deadline instead of sleeping (zero: sleep to it).
    pub spin: Duration,
    /// Start episodes without control requests (see the module docs).
    pub drive: Option<DriveOptions>,
    /// Realtime: write a trace of each episode.
    pub trace: Option<TraceOptions>,
    /// The scheduling in force, as one line (for traces).
    pub scheduling: String,
}

/// Where realtime traces go and the inputs they record beside the sim's own.
#[derive(Clone, Debug)]
pub struct TraceOptions {
    /// The folder: episode `i` goes to `episode-<i>.trace`.
    pub dir: PathBuf,
    /// The robot's URDF text.
    pub robot_urdf: String,
    /// Where the robot came from.
    pub robot_source: String,
}

/// Realtime timing of the whole run, every value recorded (see [`EXACT_SAMPLES`]).
#[derive(Clone)]
pub struct RealtimeStats {
    /// Periods between the pacer's wake-ups of one episode (ns): the instants the servos take
    /// their targets, the pacing's own output and what `policy-runtime bench --realtime`
    /// compares with the bare pacing loop.
    pub period: LatencyHistogram,
    /// Periods between observations of one episode (ns): a wake-up plus one sim step, so the
    /// step's variation (contacts) adds to the pacing's.
    pub observation_period: LatencyHistogram,
    /// Observation published → its action received.
    pub latency: LatencyHistogram,
}

impl Default for RealtimeStats {
    fn default() -> Self {
        Self {
            period: LatencyHistogram::with_exact(EXACT_SAMPLES),
            observation_period: LatencyHistogram::with_exact(EXACT_SAMPLES),
            latency: LatencyHistogram::with_exact(EXACT_SAMPLES),
        }
    }
}

/// The episodes a self-driving service runs.
#[derive(Clone, Debug)]
pub struct DriveOptions {
    /// How many.
    pub episodes: u64,
    /// Scenario of every episode.
    pub scenario: shared_types::scenario::Scenario,
    /// Seed of the first; episode `i` uses `seed + i`.
    pub seed: u64,
    /// Steps per episode (0: until a fall).
    pub horizon_steps: u64,
    /// How long to wait for a policy side before each episode.
    pub attach_timeout: Duration,
}

/// Why the service stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The iceoryx2 ports could not be created.
    #[error(transparent)]
    Create(#[from] CreateError),
    /// A wait failed in a way that is not a peer's fault.
    #[error(transparent)]
    Wait(#[from] WaitError),
    /// A response could not be sent.
    #[error(transparent)]
    Respond(#[from] RespondError),
    /// An observation could not be published.
    #[error(transparent)]
    Publish(#[from] quadsim_ipc::PublishError),
    /// A realtime trace could not be written.
    #[error(transparent)]
    Trace(#[from] crate::rt_trace::TraceWriteError),
}

/// What the service did, for its exit report.
#[derive(Clone, Default)]
pub struct ServeSummary {
    /// Episodes started.
    pub episodes: u64,
    /// Episodes that ended because the peer was lost.
    pub peer_lost: u64,
    /// Control steps taken.
    pub steps: u64,
    /// Realtime deadline misses.
    pub deadline_misses: u64,
    /// The signal that stopped the service, if one did.
    pub stopped_by: Option<i32>,
    /// Realtime timing (empty in lockstep).
    pub realtime: RealtimeStats,
}

/// How a served episode ended, for the main loop.
// One value per episode, not per step, and moved once: boxing the call would buy nothing.
#[allow(clippy::large_enum_variant)]
enum EpisodeExit {
    /// The episode ended (horizon, fall, peer lost, refused scenario).
    Ended,
    /// A control request other than `stats` arrived: the main loop handles it.
    Call(ControlCall),
    /// A stop was requested.
    Stopped(i32),
}

/// Why the policy endpoint ended an episode before the sim did.
#[derive(thiserror::Error)]
enum Cut {
    /// The policy side is gone or silent; `attached` says whether it was there for this
    /// episode (and so waits for a final observation).
    #[error("the policy side was lost")]
    PeerLost { attached: bool },
    /// A stop signal arrived.
    #[error("stopped by {}", stop::signal_name(*signal))]
    Stopped { signal: i32, attached: bool },
    /// A control request other than `stats` arrived (boxed: it is rare, and the per-step
    /// result stays small).
    #[error("a control request arrived")]
    Call(Box<ControlCall>),
    /// The service itself failed.
    #[error(transparent)]
    Serve(#[from] ServeError),
}

impl std::fmt::Debug for Cut {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Cut::PeerLost { attached } => write!(f, "PeerLost {{ attached: {attached} }}"),
            Cut::Stopped { signal, attached } => {
                write!(f, "Stopped {{ signal: {signal}, attached: {attached} }}")
            }
            Cut::Call(c) => write!(f, "Call({:?})", c.request()),
            Cut::Serve(e) => write!(f, "Serve({e:?})"),
        }
    }
}

/// The policy side of this instance over iceoryx2: the policy endpoint of the sim-server's
/// episode loop. Each [`PolicyEndpoint::act`] publishes the sample as an observation and waits
/// for the action of its `(episode, step)`, lockstep or on the realtime clock; `stats`
/// requests that arrive meanwhile are answered in place.
struct RemotePolicy<'a> {
    side: SimSide,
    opts: &'a ServeOptions,
    log: &'a mut dyn FnMut(&str),
    /// The reset request to answer once the sim is reset (none when self-driving).
    reset_call: Option<ControlCall>,
    episode: u64,
    /// The current or last episode's statistics, as of its last sample.
    stats: EpisodeStatsWire,
    started: Instant,
    summary: ServeSummary,
    /// Counters of the side at the episode's start, to report per-episode counts.
    counters_at_start: quadsim_ipc::Counters,
    /// Base x at the episode's start (for the self-driving log line).
    start_x: f64,
    /// Realtime: the targets the servos get, and the period clock.
    held: HeldTarget,
    pacer: Option<Pacer>,
    /// Realtime: when the current step's observation went out (ns, `CLOCK_MONOTONIC`; 0
    /// before the episode's first).
    published_ns: u64,
    /// Realtime: the pacer's last wake-up (ns, `CLOCK_MONOTONIC`; 0 before the episode's first).
    woke_ns: u64,
    /// Realtime with traces: the episode's steps so far (capacity kept across episodes).
    trace_steps: Vec<RealtimeStep>,
    /// The robot and config this server simulates, published with every observation so that
    /// a controller built for another refuses to act.
    robot_fingerprint: u64,
}

impl RemotePolicy<'_> {
    fn log(&mut self, line: &str) {
        (self.log)(line);
    }

    /// The statistics as a `stats` answer gives them, with the sim's `state_hash` now.
    fn stats_now(&self, state_hash: u64) -> EpisodeStatsWire {
        let c = self.side.counters();
        let mut st = self.stats;
        st.refused_samples = c.refused_samples - self.counters_at_start.refused_samples;
        st.stale_samples = c.stale_samples - self.counters_at_start.stale_samples;
        st.wall_time_s = if self.episode > 0 {
            self.started.elapsed().as_secs_f64()
        } else {
            0.0
        };
        st.state_hash = state_hash;
        st
    }

    /// Takes the episode's totals from the loop's tracker (keeping this side's counts).
    fn snapshot(&mut self, tracker: &EpisodeTracker) {
        self.stats = EpisodeStatsWire {
            episode: self.episode,
            deadline_misses: self.stats.deadline_misses,
            ..tracker.stats()
        };
    }

    /// Publishes `sensor` as the observation of this episode with `done`.
    fn publish(&mut self, sensor: &SensorSample, done: Done) -> Result<(), ServeError> {
        let episode = self.episode;
        let robot_fingerprint = self.robot_fingerprint;
        self.side.publish_observation(|o| {
            o.episode = episode;
            o.robot_fingerprint = robot_fingerprint;
            o.step = sensor.step;
            o.done = done.code();
            o.sensor = *sensor;
        })?;
        Ok(())
    }

    /// Marks the episode ended with `done` and tells the policy side with a final observation
    /// of `sensor`.
    fn end_for_peer(&mut self, sensor: &SensorSample, done: Done) -> Result<(), ServeError> {
        self.stats.done = done.code();
        self.publish(sensor, done)
    }

    /// Answers control calls that arrived mid-episode: `stats` is served in place (the episode
    /// goes on); anything else ends the episode and is handed back.
    fn interrupt(&mut self, sim: &Sim) -> Result<(), Cut> {
        while let Some(call) = self.side.poll_control().map_err(ServeError::from)? {
            if matches!(call.decode(), Ok(Control::Stats)) {
                let st = self.stats_now(sim.state_hash());
                let r = ControlResponse::ok(ControlKind::Stats, self.episode, st);
                self.side.respond(call, &r).map_err(ServeError::from)?;
            } else {
                self.stats.done = Done::Aborted.code();
                return Err(Cut::Call(Box::new(call)));
            }
        }
        Ok(())
    }

    /// Lockstep: the action of exactly `step`, however long it takes up to the peer timeout.
    fn lockstep(&mut self, step: u64, sim: &Sim) -> Result<[f64; NUM_JOINTS], Cut> {
        loop {
            match self
                .side
                .wait_action(self.episode, step, self.opts.peer_timeout, self.opts.wait)
            {
                Ok(action) => return Ok(action.q_target),
                Err(WaitError::Stopped { signal, .. }) => {
                    return Err(Cut::Stopped {
                        signal,
                        attached: true,
                    })
                }
                Err(WaitError::Refused { source, .. }) => {
                    let line = format!(
                        "episode {} step {step}: refused action: {source}",
                        self.episode
                    );
                    self.log(&line);
                }
                Err(WaitError::ControlPending { .. }) => self.interrupt(sim)?,
                Err(e @ (WaitError::Timeout { .. } | WaitError::PeerGone { .. })) => {
                    let line = format!("episode {} step {step}: peer lost: {e}", self.episode);
                    self.log(&line);
                    self.summary.peer_lost += 1;
                    return Err(Cut::PeerLost { attached: true });
                }
                Err(e) => return Err(ServeError::from(e).into()),
            }
        }
    }

    /// Realtime: whatever action arrived by the end of this period (or the held one), then
    /// waits for the period's end (sleep, then the final spin).
    fn realtime(&mut self, sample: &SensorSample, sim: &Sim) -> Result<[f64; NUM_JOINTS], Cut> {
        let step = sample.step;
        let Some(mut pacer) = self.pacer else {
            unreachable!("realtime act before begin");
        };
        loop {
            let budget = pacer.deadline().saturating_duration_since(Instant::now());
            match self
                .side
                .wait_action(self.episode, step, budget, self.opts.wait)
            {
                Ok(action) => {
                    let took = monotonic_ns().saturating_sub(self.published_ns);
                    self.summary.realtime.latency.record_ns(took);
                    self.held.action(step, action.q_target);
                    break;
                }
                Err(WaitError::Refused { .. }) => continue,
                Err(WaitError::Stopped { signal, .. }) => {
                    return Err(Cut::Stopped {
                        signal,
                        attached: true,
                    })
                }
                Err(WaitError::ControlPending { .. }) => self.interrupt(sim)?,
                Err(WaitError::Timeout { .. } | WaitError::PeerGone { .. }) => {
                    self.stats.deadline_misses += 1;
                    self.summary.deadline_misses += 1;
                    if self.held.miss() {
                        let line = format!(
                            "episode {}: {} deadline misses in a row, holding the standing pose",
                            self.episode,
                            self.held.misses_in_a_row()
                        );
                        self.log(&line);
                    }
                    break;
                }
                Err(e) => return Err(ServeError::from(e).into()),
            }
        }
        let woke = pacer.wait();
        if self.woke_ns != 0 {
            let period = woke.saturating_sub(self.woke_ns);
            self.summary.realtime.period.record_ns(period);
        }
        self.woke_ns = woke;
        self.pacer = Some(pacer);
        if self.opts.trace.is_some() {
            self.trace_steps.push(RealtimeStep {
                sample: *sample,
                applied: self.held.applied(step),
                q_target: *self.held.target(),
            });
        }
        Ok(*self.held.target())
    }

    /// Writes the episode's realtime trace, if traces are on.
    fn write_trace(
        &mut self,
        sim: &Sim,
        spec: &EpisodeSpec,
        result: &EpisodeResult,
    ) -> Result<(), ServeError> {
        let Some(t) = &self.opts.trace else {
            return Ok(());
        };
        let file = t.dir.join(format!("episode-{}.trace", self.episode));
        let trace = RealtimeTrace {
            header: RealtimeHeader {
                quadsim_version: env!("CARGO_PKG_VERSION").to_string(),
                spec: *spec,
                sim: sim.config().clone(),
                robot_urdf: t.robot_urdf.clone(),
                robot_source: t.robot_source.clone(),
                rate_hz: self.opts.rate_hz,
                wait_mode: self.opts.wait.to_string(),
                scheduling: self.opts.scheduling.clone(),
                state_hash: result.state_hash,
            },
            steps: std::mem::take(&mut self.trace_steps),
            result: *result,
        };
        crate::rt_trace::save(&trace, &file)?;
        let line = format!(
            "episode {}: wrote {} ({} steps, {} deadline misses)",
            self.episode,
            file.display(),
            trace.steps.len(),
            trace.misses()
        );
        self.trace_steps = trace.steps;
        self.trace_steps.clear();
        self.log(&line);
        Ok(())
    }
}

impl PolicyEndpoint<Sim> for RemotePolicy<'_> {
    type Error = Cut;

    /// Counts the episode, answers its reset request and waits for the policy side: the
    /// step-0 observation reaches only subscribers that exist when it is sent.
    fn begin(&mut self, episode: &EpisodeView<'_, Sim>) -> Result<(), Cut> {
        self.episode += 1;
        self.summary.episodes += 1;
        self.started = Instant::now();
        self.counters_at_start = self.side.counters();
        let first = episode.tracker.last();
        self.start_x = first.truth.base_pos_f_world[0];
        self.stats = EpisodeStatsWire::default();
        self.snapshot(episode.tracker);
        if let Some(call) = self.reset_call.take() {
            let st = self.stats_now(episode.sim.state_hash());
            let r = ControlResponse::ok(ControlKind::Reset, self.episode, st);
            self.side.respond(call, &r).map_err(ServeError::from)?;
        }
        match self.side.wait_policy(self.opts.peer_timeout) {
            Ok(()) => {}
            Err(WaitError::Stopped { signal, .. }) => {
                self.stats.done = Done::Aborted.code();
                return Err(Cut::Stopped {
                    signal,
                    attached: false,
                });
            }
            Err(e) => {
                let line = format!("episode {}: no policy side: {e}", self.episode);
                self.log(&line);
                self.stats.done = Done::PeerLost.code();
                self.summary.peer_lost += 1;
                return Err(Cut::PeerLost { attached: false });
            }
        }
        self.held = HeldTarget::new(episode.sim.stand_targets());
        self.trace_steps.clear();
        if self.opts.pacing == Pacing::Realtime {
            self.published_ns = 0;
            self.woke_ns = 0;
            self.pacer = Some(Pacer::start(PacingOptions {
                period: Duration::from_secs_f64(1.0 / self.opts.rate_hz.max(1e-3)),
                spin: self.opts.spin,
            }));
        }
        Ok(())
    }

    fn act(
        &mut self,
        sample: &SensorSample,
        episode: &EpisodeView<'_, Sim>,
    ) -> Result<[f64; NUM_JOINTS], Cut> {
        self.snapshot(episode.tracker);
        self.publish(sample, Done::Running)?;
        match self.opts.pacing {
            Pacing::Lockstep => self.lockstep(sample.step, episode.sim),
            Pacing::Realtime => {
                let now = monotonic_ns();
                if self.published_ns != 0 {
                    let period = now.saturating_sub(self.published_ns);
                    self.summary.realtime.observation_period.record_ns(period);
                }
                self.published_ns = now;
                self.realtime(sample, episode.sim)
            }
        }
    }

    /// Tells the policy side how the episode ended, with its last observation.
    fn finish(
        &mut self,
        episode: &EpisodeView<'_, Sim>,
        result: &EpisodeResult,
    ) -> Result<(), Cut> {
        self.snapshot(episode.tracker);
        self.publish(episode.tracker.last(), result.end.done())?;
        if self.opts.pacing == Pacing::Realtime {
            self.write_trace(episode.sim, episode.tracker.spec(), result)?;
        }
        Ok(())
    }
}

struct Service<'a> {
    sim: &'a mut Sim,
    remote: RemotePolicy<'a>,
}

/// Runs the service until a shutdown request, a stop signal, or (self-driving) the last
/// episode. `log` receives one line per notable event.
pub fn serve(
    sim: &mut Sim,
    opts: &ServeOptions,
    mut log: impl FnMut(&str),
) -> Result<ServeSummary, ServeError> {
    let side = SimSide::create(&opts.instance)?;
    let stand = sim.stand_targets();
    let robot_fingerprint =
        shared_types::kinematics::controller_fingerprint(sim.kinematics(), sim.config());
    let mut s = Service {
        sim,
        remote: RemotePolicy {
            side,
            opts,
            log: &mut log,
            reset_call: None,
            episode: 0,
            stats: EpisodeStatsWire::default(),
            started: Instant::now(),
            summary: ServeSummary::default(),
            counters_at_start: Default::default(),
            start_x: 0.0,
            held: HeldTarget::new(stand),
            pacer: None,
            published_ns: 0,
            woke_ns: 0,
            trace_steps: Vec::with_capacity(if opts.trace.is_some() {
                opts.drive.as_ref().map_or(100_000, |d| {
                    d.horizon_steps.clamp(1, 1_000_000) as usize + 1
                })
            } else {
                0
            }),
            robot_fingerprint,
        },
    };
    let line = format!(
        "serving instance '{}' ({:?}, pid {})",
        opts.instance,
        opts.pacing,
        std::process::id()
    );
    s.remote.log(&line);
    let mut pending: Option<ControlCall> = None;
    let mut driven = 0u64;
    loop {
        if let Some(signal) = stop::stop_signal() {
            s.remote.summary.stopped_by = Some(signal);
            return Ok(s.remote.summary.clone());
        }
        let call = match pending.take() {
            Some(c) => c,
            None => {
                if let Some(d) = &opts.drive {
                    if driven >= d.episodes {
                        s.remote.log(&format!("{driven} episodes driven; done"));
                        return Ok(s.remote.summary.clone());
                    }
                    // Serve what came in meanwhile (stats, shutdown) before the next episode.
                    if let Some(c) = s.remote.side.poll_control()? {
                        pending = Some(c);
                        continue;
                    }
                    match s.remote.side.wait_policy(d.attach_timeout) {
                        Ok(()) => {}
                        Err(WaitError::Stopped { signal, .. }) => {
                            s.remote.summary.stopped_by = Some(signal);
                            return Ok(s.remote.summary.clone());
                        }
                        Err(e) => {
                            s.remote.log(&format!("no policy side attached: {e}"));
                            return Err(e.into());
                        }
                    }
                    let seed = d.seed.wrapping_add(driven);
                    driven += 1;
                    match s.run_episode(seed, d.scenario, d.horizon_steps, None)? {
                        EpisodeExit::Ended => {
                            let st = s.remote.stats;
                            let line = format!(
                                "episode {} ({}, seed {seed}): {} steps, {}, {:+.3} m, return/step {:+.4}, {} deadline misses, state hash {}",
                                s.remote.episode,
                                d.scenario.terrain,
                                st.steps,
                                done_name(st.done),
                                st.base_pos_f_world[0] - s.remote.start_x,
                                if st.steps > 0 { st.total_reward / st.steps as f64 } else { 0.0 },
                                st.deadline_misses,
                                shared_types::hash::hex(s.sim.state_hash()),
                            );
                            s.remote.log(&line);
                        }
                        EpisodeExit::Call(c) => pending = Some(c),
                        EpisodeExit::Stopped(signal) => {
                            s.remote.summary.stopped_by = Some(signal);
                            return Ok(s.remote.summary.clone());
                        }
                    }
                    continue;
                }
                match s
                    .remote
                    .side
                    .wait_control(Duration::from_secs(3600), opts.wait)
                {
                    Ok(c) => c,
                    Err(WaitError::Timeout { .. }) => continue,
                    Err(WaitError::Stopped { signal, .. }) => {
                        s.remote.summary.stopped_by = Some(signal);
                        return Ok(s.remote.summary.clone());
                    }
                    Err(e) => return Err(e.into()),
                }
            }
        };
        match call.decode() {
            Err(e) => {
                let kind = call.request().kind;
                s.remote.log(&format!("refused control request: {e}"));
                let r =
                    ControlResponse::refused(kind, e.control_error(), s.remote.episode, s.stats());
                s.remote.side.respond(call, &r)?;
            }
            Ok(Control::Stats) => {
                let r = ControlResponse::ok(ControlKind::Stats, s.remote.episode, s.stats());
                s.remote.side.respond(call, &r)?;
            }
            Ok(Control::Shutdown) => {
                let r = ControlResponse::ok(ControlKind::Shutdown, s.remote.episode, s.stats());
                s.remote.side.respond(call, &r)?;
                s.remote.log("shutdown requested");
                return Ok(s.remote.summary.clone());
            }
            Ok(Control::Reset {
                seed,
                scenario,
                horizon_steps,
            }) => match s.run_episode(seed, scenario, horizon_steps, Some(call))? {
                EpisodeExit::Ended => {}
                EpisodeExit::Call(c) => pending = Some(c),
                EpisodeExit::Stopped(signal) => {
                    s.remote.summary.stopped_by = Some(signal);
                    return Ok(s.remote.summary.clone());
                }
            },
        }
    }
}

/// What a run was asked to be, for its report.
#[derive(Clone, Copy, Debug)]
pub struct RunShape {
    /// Lockstep or realtime.
    pub mode: Pacing,
    /// The realtime rate (Hz).
    pub rate_hz: f64,
    /// How the server waited.
    pub wait: WaitMode,
    /// The final spin before each deadline (µs).
    pub spin_us: u64,
}

/// The scheduling in force as JSON: policy, priority, CPUs, memory lock, timer slack.
pub fn scheduling_json(s: &quadsim_ipc::rt::Scheduling) -> serde_json::Value {
    serde_json::json!({
        "policy": s.policy,
        "priority": s.priority,
        "cpus": s.cpus,
        "memory_locked": s.memory_locked,
        "timer_slack_ns": s.timer_slack_ns,
    })
}

/// Percentiles as the reports spell them: `p50`, `p99`, `p999`, `max` (µs).
pub fn percentiles_json(q: &quadsim_ipc::latency::Percentiles) -> serde_json::Value {
    serde_json::json!({"p50": q.p50, "p99": q.p99, "p999": q.p999, "max": q.max})
}

/// The exit report of `serve` as one JSON object: counts, the realtime period and latency
/// percentiles (`period_us`, `latency_us`, `jitter_us` = period p99 − p50), misses, the wait
/// mode and the scheduling in force.
pub fn report_json(
    summary: &ServeSummary,
    shape: &RunShape,
    scheduling: &quadsim_ipc::rt::Scheduling,
) -> serde_json::Value {
    let p = summary.realtime.period.percentiles_us();
    let l = summary.realtime.latency.percentiles_us();
    let o = summary.realtime.observation_period.percentiles_us();
    serde_json::json!({
        "episodes": summary.episodes,
        "steps": summary.steps,
        "peer_lost": summary.peer_lost,
        "deadline_misses": summary.deadline_misses,
        "mode": match shape.mode { Pacing::Lockstep => "lockstep", Pacing::Realtime => "realtime" },
        "rate_hz": shape.rate_hz,
        "period_us": percentiles_json(&p),
        "observation_period_us": percentiles_json(&o),
        "latency_us": percentiles_json(&l),
        "jitter_us": p.jitter_us(),
        "jitter_p999_us": p.jitter_p999_us(),
        "exact_percentiles": summary.realtime.period.is_exact(),
        "wait": shape.wait.to_string(),
        "spin_us": shape.spin_us,
        "scheduling": scheduling_json(scheduling),
        "histograms": {
            "period": summary.realtime.period.buckets_us(),
            "observation_period": summary.realtime.observation_period.buckets_us(),
            "latency": summary.realtime.latency.buckets_us(),
        },
    })
}

/// How an episode ended, for log lines.
fn done_name(code: u32) -> &'static str {
    match Done::from_code(code) {
        Ok(Done::Running) => "running",
        Ok(Done::Fallen) => "fallen",
        Ok(Done::Horizon) => "horizon",
        Ok(Done::PeerLost) => "peer lost",
        Ok(Done::Aborted) => "aborted",
        Err(_) => "unknown",
    }
}

/// Scenario values the wire format carries but the sim cannot build.
fn check_scenario(s: &shared_types::scenario::Scenario) -> Result<(), String> {
    s.terrain
        .validate()
        .map_err(|reason| format!("{} terrain: {reason}", s.terrain))?;
    let named = |what: &str, (field, value, rule): (&str, String, &str)| {
        format!("{what}.{field} {value}: {rule}")
    };
    if let Some(b) = s.ball {
        b.validate().map_err(|e| named("ball", e))?;
    }
    if let Some(d) = s.dynamics {
        d.validate().map_err(|e| named("dynamics", e))?;
    }
    Ok(())
}

impl Service<'_> {
    /// The statistics of the current or last episode, with the sim's state hash now.
    fn stats(&self) -> EpisodeStatsWire {
        self.remote.stats_now(self.sim.state_hash())
    }

    /// Resets the sim and runs one episode over the one episode loop, with the policy side as
    /// its policy endpoint; `call` is the reset request to answer (none when self-driving).
    /// A wire horizon of 0 means "until a fall".
    fn run_episode(
        &mut self,
        seed: u64,
        scenario: shared_types::scenario::Scenario,
        horizon_steps: u64,
        call: Option<ControlCall>,
    ) -> Result<EpisodeExit, ServeError> {
        if let Err(reason) = check_scenario(&scenario) {
            self.remote.log(&format!("refused reset: {reason}"));
            if let Some(call) = call {
                let r = ControlResponse::refused(
                    call.request().kind,
                    ControlErrorCode::InvalidScenario,
                    self.remote.episode,
                    self.stats(),
                );
                self.remote.side.respond(call, &r)?;
            }
            return Ok(EpisodeExit::Ended);
        }
        self.remote.reset_call = call;
        let spec = EpisodeSpec {
            scenario,
            seed,
            horizon_steps: if horizon_steps == 0 {
                u64::MAX
            } else {
                horizon_steps
            },
            stop_at_distance_m: None,
        };
        let outcome = run_episode(&mut *self.sim, &mut self.remote, &spec, |_, _| {});
        let exit = match outcome {
            Ok(_) => EpisodeExit::Ended,
            Err(EpisodeError::Policy { source, .. }) => match source {
                Cut::PeerLost { attached } => {
                    if attached {
                        self.remote
                            .end_for_peer(self.sim.sample(), Done::PeerLost)?;
                    }
                    EpisodeExit::Ended
                }
                Cut::Stopped { signal, attached } => {
                    if attached {
                        let line = format!(
                            "episode {}: abandoned at step {} ({})",
                            self.remote.episode,
                            self.remote.stats.steps,
                            stop::signal_name(signal)
                        );
                        self.remote.log(&line);
                        self.remote.end_for_peer(self.sim.sample(), Done::Aborted)?;
                    }
                    EpisodeExit::Stopped(signal)
                }
                Cut::Call(call) => EpisodeExit::Call(*call),
                Cut::Serve(e) => return Err(e),
            },
            // Targets were checked finite on receipt (`ActionSample::admit`); a refusal here
            // would be the sim's own limit check, reported as an aborted episode, not a panic.
            Err(EpisodeError::Sim { step, source }) => {
                let line = format!(
                    "episode {} step {step}: the sim refused the targets: {source}",
                    self.remote.episode
                );
                self.remote.log(&line);
                self.remote.end_for_peer(self.sim.sample(), Done::Aborted)?;
                EpisodeExit::Ended
            }
        };
        self.remote.summary.steps += self.remote.stats.steps;
        Ok(exit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A late policy's last action is held; a dead one's robot gets the standing pose after
    /// `SAFE_STANCE_AFTER_MISSES` misses in a row; a policy that comes back takes over.
    #[test]
    fn late_actions_are_held_and_a_silent_policy_gets_the_standing_pose() {
        let stand = [0.1; NUM_JOINTS];
        let action = [0.3; NUM_JOINTS];
        let mut h = HeldTarget::new(stand);
        assert_eq!(h.target(), &stand);
        h.action(4, action);
        assert_eq!(h.applied(4), Applied::Own);
        assert_eq!(h.applied(5), Applied::Held { from: 4 });
        for _ in 1..SAFE_STANCE_AFTER_MISSES {
            assert!(!h.miss());
            assert_eq!(h.target(), &action, "a late policy's action is held");
        }
        assert!(h.miss(), "the 25th miss in a row switches");
        assert_eq!(h.target(), &stand);
        assert_eq!(h.applied(30), Applied::Stand);
        assert!(!h.miss(), "it switches once");
        assert_eq!(h.target(), &stand);
        let back = [0.2; NUM_JOINTS];
        h.action(40, back);
        assert_eq!(h.target(), &back);
        assert_eq!(h.misses_in_a_row(), 0);
        // Misses that are not in a row never switch.
        for _ in 0..3 * SAFE_STANCE_AFTER_MISSES {
            assert!(!h.miss() || h.misses_in_a_row() == SAFE_STANCE_AFTER_MISSES);
            if h.misses_in_a_row() == SAFE_STANCE_AFTER_MISSES - 1 {
                h.action(40, back);
            }
        }
        assert_eq!(h.target(), &back);
    }
}
