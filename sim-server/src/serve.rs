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
//! - **realtime**: paced by the wall clock at `rate_hz`; an action that has not arrived by the
//!   end of its period is a counted deadline miss and the last action is held; after
//!   [`SAFE_STANCE_AFTER_MISSES`] consecutive misses the servos hold the standing pose.
//!
//! A `stats` request during an episode is answered without disturbing it; a `reset` or
//! `shutdown` aborts the running episode.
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

use crate::sim::Sim;
use quadsim_ipc::{stop, ControlCall, CreateError, RespondError, SimSide, WaitError, WaitMode};
use shared_types::wire::{
    Control, ControlErrorCode, ControlKind, ControlResponse, Done, EpisodeStatsWire,
};
use shared_types::NUM_JOINTS;
use std::time::{Duration, Instant};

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
    misses_in_a_row: u64,
}

impl HeldTarget {
    /// Starts on the standing pose `stand` (rad).
    pub fn new(stand: [f64; NUM_JOINTS]) -> Self {
        Self {
            stand,
            held: stand,
            misses_in_a_row: 0,
        }
    }

    /// An action arrived in time: its targets (rad) are held from now on.
    pub fn action(&mut self, q_target: [f64; NUM_JOINTS]) {
        self.held = q_target;
        self.misses_in_a_row = 0;
    }

    /// A deadline passed without an action; returns whether this miss switched the servos to
    /// the standing pose.
    pub fn miss(&mut self) -> bool {
        self.misses_in_a_row += 1;
        let switch = self.misses_in_a_row == SAFE_STANCE_AFTER_MISSES;
        if switch {
            self.held = self.stand;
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
    /// Start episodes without control requests (see the module docs).
    pub drive: Option<DriveOptions>,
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
}

/// What the service did, for its exit report.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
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
}

/// How an episode loop ended.
// One value per episode, not per step, and moved once: boxing the call would buy nothing.
#[allow(clippy::large_enum_variant)]
enum EpisodeExit {
    /// The episode ended (horizon, fall, peer lost).
    Ended,
    /// A control request other than `stats` arrived: the main loop handles it.
    Call(ControlCall),
    /// A stop was requested.
    Stopped(i32),
}

struct Service<'a> {
    sim: &'a mut Sim,
    side: SimSide,
    opts: &'a ServeOptions,
    episode: u64,
    stats: EpisodeStatsWire,
    started: Instant,
    summary: ServeSummary,
    /// Counters of the side at the episode's start, to report per-episode counts.
    counters_at_start: quadsim_ipc::Counters,
    /// Base x at the episode's start (for the self-driving log line).
    start_x: f64,
}

/// Runs the service until a shutdown request, a stop signal, or (self-driving) the last
/// episode. `log` receives one line per notable event.
pub fn serve(
    sim: &mut Sim,
    opts: &ServeOptions,
    mut log: impl FnMut(&str),
) -> Result<ServeSummary, ServeError> {
    let side = SimSide::create(&opts.instance)?;
    let mut s = Service {
        sim,
        side,
        opts,
        episode: 0,
        stats: EpisodeStatsWire::default(),
        started: Instant::now(),
        summary: ServeSummary::default(),
        counters_at_start: Default::default(),
        start_x: 0.0,
    };
    log(&format!(
        "serving instance '{}' ({:?}, pid {})",
        opts.instance,
        opts.pacing,
        std::process::id()
    ));
    let mut pending: Option<ControlCall> = None;
    let mut driven = 0u64;
    loop {
        if let Some(signal) = stop::stop_signal() {
            s.summary.stopped_by = Some(signal);
            return Ok(s.summary);
        }
        let call = match pending.take() {
            Some(c) => c,
            None => {
                if let Some(d) = &opts.drive {
                    if driven >= d.episodes {
                        log(&format!("{driven} episodes driven; done"));
                        return Ok(s.summary);
                    }
                    // Serve what came in meanwhile (stats, shutdown) before the next episode.
                    if let Some(c) = s.side.poll_control()? {
                        pending = Some(c);
                        continue;
                    }
                    match s.side.wait_policy(d.attach_timeout) {
                        Ok(()) => {}
                        Err(WaitError::Stopped { signal, .. }) => {
                            s.summary.stopped_by = Some(signal);
                            return Ok(s.summary);
                        }
                        Err(e) => {
                            log(&format!("no policy side attached: {e}"));
                            return Err(e.into());
                        }
                    }
                    let seed = d.seed.wrapping_add(driven);
                    driven += 1;
                    match s.run_episode(seed, d.scenario, d.horizon_steps, None, &mut log)? {
                        EpisodeExit::Ended => {
                            let st = s.stats_now();
                            log(&format!(
                                "episode {} ({}, seed {seed}): {} steps, {}, {:+.3} m, return/step {:+.4}, {} deadline misses, state hash {}",
                                s.episode,
                                d.scenario.terrain,
                                st.steps,
                                done_name(st.done),
                                st.base_pos_f_world[0] - s.start_x,
                                if st.steps > 0 { st.total_reward / st.steps as f64 } else { 0.0 },
                                st.deadline_misses,
                                shared_types::hash::hex(st.state_hash),
                            ));
                        }
                        EpisodeExit::Call(c) => pending = Some(c),
                        EpisodeExit::Stopped(signal) => {
                            s.summary.stopped_by = Some(signal);
                            return Ok(s.summary);
                        }
                    }
                    continue;
                }
                match s.side.wait_control(Duration::from_secs(3600), opts.wait) {
                    Ok(c) => c,
                    Err(WaitError::Timeout { .. }) => continue,
                    Err(WaitError::Stopped { signal, .. }) => {
                        s.summary.stopped_by = Some(signal);
                        return Ok(s.summary);
                    }
                    Err(e) => return Err(e.into()),
                }
            }
        };
        match call.decode() {
            Err(e) => {
                let kind = call.request().kind;
                log(&format!("refused control request: {e}"));
                s.side.respond(
                    call,
                    &ControlResponse::refused(kind, e.control_error(), s.episode, s.stats_now()),
                )?;
            }
            Ok(Control::Stats) => {
                let r = ControlResponse::ok(ControlKind::Stats, s.episode, s.stats_now());
                s.side.respond(call, &r)?;
            }
            Ok(Control::Shutdown) => {
                let r = ControlResponse::ok(ControlKind::Shutdown, s.episode, s.stats_now());
                s.side.respond(call, &r)?;
                log("shutdown requested");
                return Ok(s.summary);
            }
            Ok(Control::Reset {
                seed,
                scenario,
                horizon_steps,
            }) => match s.run_episode(seed, scenario, horizon_steps, Some(call), &mut log)? {
                EpisodeExit::Ended => {}
                EpisodeExit::Call(c) => pending = Some(c),
                EpisodeExit::Stopped(signal) => {
                    s.summary.stopped_by = Some(signal);
                    return Ok(s.summary);
                }
            },
        }
    }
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
        .map_err(|reason| format!("{} terrain: {reason}", s.terrain))
}

impl Service<'_> {
    /// Resets the sim and runs one episode; `call` is the reset request to answer (none when
    /// self-driving).
    fn run_episode(
        &mut self,
        seed: u64,
        scenario: shared_types::scenario::Scenario,
        horizon_steps: u64,
        call: Option<ControlCall>,
        log: &mut impl FnMut(&str),
    ) -> Result<EpisodeExit, ServeError> {
        if let Err(reason) = check_scenario(&scenario) {
            log(&format!("refused reset: {reason}"));
            if let Some(call) = call {
                let r = ControlResponse::refused(
                    call.request().kind,
                    ControlErrorCode::InvalidScenario,
                    self.episode,
                    self.stats_now(),
                );
                self.side.respond(call, &r)?;
            }
            return Ok(EpisodeExit::Ended);
        }
        let first = *self.sim.reset(&scenario, seed);
        self.episode += 1;
        self.summary.episodes += 1;
        self.started = Instant::now();
        self.counters_at_start = self.side.counters();
        self.start_x = first.truth.base_pos_f_world[0];
        self.stats = EpisodeStatsWire {
            episode: self.episode,
            base_pos_f_world: first.truth.base_pos_f_world,
            ..EpisodeStatsWire::default()
        };
        if let Some(call) = call {
            let r = ControlResponse::ok(ControlKind::Reset, self.episode, self.stats_now());
            self.side.respond(call, &r)?;
        }
        // The step-0 observation reaches only subscribers that exist when it is sent: wait for
        // the policy side to be there.
        match self.side.wait_policy(self.opts.peer_timeout) {
            Ok(()) => {}
            Err(WaitError::Stopped { signal, .. }) => {
                self.stats.done = Done::Aborted.code();
                return Ok(EpisodeExit::Stopped(signal));
            }
            Err(e) => {
                log(&format!("episode {}: no policy side: {e}", self.episode));
                self.stats.done = Done::PeerLost.code();
                self.summary.peer_lost += 1;
                return Ok(EpisodeExit::Ended);
            }
        }
        let episode = self.episode;
        self.side.publish_observation(|o| {
            o.episode = episode;
            o.step = 0;
            o.sensor = first;
        })?;
        let exit = match self.opts.pacing {
            Pacing::Lockstep => self.lockstep(horizon_steps, log)?,
            Pacing::Realtime => self.realtime(horizon_steps, log)?,
        };
        if let EpisodeExit::Stopped(signal) = exit {
            log(&format!(
                "episode {}: abandoned at step {} ({})",
                self.episode,
                self.stats.steps,
                stop::signal_name(signal)
            ));
            self.end_for_peer(Done::Aborted)?;
        }
        Ok(exit)
    }

    /// Marks the episode ended with `done` and tells the policy side with a final observation.
    fn end_for_peer(&mut self, done: Done) -> Result<(), ServeError> {
        self.stats.done = done.code();
        let (episode, sensor) = (self.episode, *self.sim.sample());
        self.side.publish_observation(|o| {
            o.episode = episode;
            o.step = sensor.step;
            o.done = done.code();
            o.sensor = sensor;
        })?;
        Ok(())
    }

    fn stats_now(&self) -> EpisodeStatsWire {
        let c = self.side.counters();
        let mut st = self.stats;
        st.refused_samples = c.refused_samples - self.counters_at_start.refused_samples;
        st.stale_samples = c.stale_samples - self.counters_at_start.stale_samples;
        st.wall_time_s = if self.episode > 0 {
            self.started.elapsed().as_secs_f64()
        } else {
            0.0
        };
        st.state_hash = self.sim.state_hash();
        st
    }

    /// Steps with `q_target`, updates the stats and publishes the next observation; returns
    /// the episode's end, if this step ended it.
    fn advance(
        &mut self,
        q_target: &[f64; NUM_JOINTS],
        horizon: u64,
    ) -> Result<Option<Done>, ServeError> {
        // Targets were checked finite on receipt (`ActionSample::admit`); a refusal here would
        // be the sim's own limit check, reported as an aborted episode rather than a panic.
        let sample = match self.sim.step(q_target) {
            Ok(s) => *s,
            Err(_) => return Ok(Some(Done::Aborted)),
        };
        self.stats.steps = sample.step;
        self.stats.total_reward += sample.reward;
        self.stats.last_reward = sample.reward;
        self.stats.base_pos_f_world = sample.truth.base_pos_f_world;
        self.stats.clipped_targets += u64::from(sample.clipped_targets);
        self.summary.steps += 1;
        let done = if sample.has_fallen() {
            Done::Fallen
        } else if horizon > 0 && sample.step >= horizon {
            Done::Horizon
        } else {
            Done::Running
        };
        let episode = self.episode;
        self.side.publish_observation(|o| {
            o.episode = episode;
            o.step = sample.step;
            o.done = done.code();
            o.sensor = sample;
        })?;
        if done.is_terminal() {
            self.stats.done = done.code();
            Ok(Some(done))
        } else {
            Ok(None)
        }
    }

    /// Answers a control call that arrived mid-episode: `stats` is served in place (the episode
    /// goes on); anything else ends the episode and is handed back to the main loop.
    fn interrupt(&mut self) -> Result<Option<ControlCall>, ServeError> {
        while let Some(call) = self.side.poll_control()? {
            if matches!(call.decode(), Ok(Control::Stats)) {
                let r = ControlResponse::ok(ControlKind::Stats, self.episode, self.stats_now());
                self.side.respond(call, &r)?;
            } else {
                self.stats.done = Done::Aborted.code();
                return Ok(Some(call));
            }
        }
        Ok(None)
    }

    fn lockstep(
        &mut self,
        horizon: u64,
        log: &mut impl FnMut(&str),
    ) -> Result<EpisodeExit, ServeError> {
        let mut step = 0u64;
        loop {
            match self
                .side
                .wait_action(self.episode, step, self.opts.peer_timeout, self.opts.wait)
            {
                Ok(action) => {
                    if self.advance(&action.q_target, horizon)?.is_some() {
                        return Ok(EpisodeExit::Ended);
                    }
                    step += 1;
                }
                Err(WaitError::Stopped { signal, .. }) => return Ok(EpisodeExit::Stopped(signal)),
                Err(WaitError::Refused { source, .. }) => {
                    log(&format!(
                        "episode {} step {step}: refused action: {source}",
                        self.episode
                    ));
                }
                Err(WaitError::ControlPending { .. }) => {
                    if let Some(call) = self.interrupt()? {
                        return Ok(EpisodeExit::Call(call));
                    }
                }
                Err(e @ (WaitError::Timeout { .. } | WaitError::PeerGone { .. })) => {
                    log(&format!(
                        "episode {} step {step}: peer lost: {e}",
                        self.episode
                    ));
                    self.summary.peer_lost += 1;
                    self.end_for_peer(Done::PeerLost)?;
                    return Ok(EpisodeExit::Ended);
                }
                Err(e) => return Err(e.into()),
            }
        }
    }

    fn realtime(
        &mut self,
        horizon: u64,
        log: &mut impl FnMut(&str),
    ) -> Result<EpisodeExit, ServeError> {
        let period = Duration::from_secs_f64(1.0 / self.opts.rate_hz.max(1e-3));
        let mut held = HeldTarget::new(self.sim.stand_targets());
        let mut next = Instant::now() + period;
        let mut step = 0u64;
        loop {
            let budget = next.saturating_duration_since(Instant::now());
            match self
                .side
                .wait_action(self.episode, step, budget, self.opts.wait)
            {
                Ok(action) => held.action(action.q_target),
                Err(WaitError::Refused { .. }) => continue,
                Err(WaitError::Stopped { signal, .. }) => return Ok(EpisodeExit::Stopped(signal)),
                Err(WaitError::ControlPending { .. }) => {
                    if let Some(call) = self.interrupt()? {
                        return Ok(EpisodeExit::Call(call));
                    }
                    continue;
                }
                Err(WaitError::Timeout { .. } | WaitError::PeerGone { .. }) => {
                    self.stats.deadline_misses += 1;
                    self.summary.deadline_misses += 1;
                    if held.miss() {
                        log(&format!(
                            "episode {}: {} deadline misses in a row, holding the standing pose",
                            self.episode,
                            held.misses_in_a_row()
                        ));
                    }
                }
                Err(e) => return Err(e.into()),
            }
            let now = Instant::now();
            if now < next {
                std::thread::sleep(next - now);
            }
            next += period;
            if self.advance(held.target(), horizon)?.is_some() {
                return Ok(EpisodeExit::Ended);
            }
            step += 1;
        }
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
        h.action(action);
        for _ in 1..SAFE_STANCE_AFTER_MISSES {
            assert!(!h.miss());
            assert_eq!(h.target(), &action, "a late policy's action is held");
        }
        assert!(h.miss(), "the 25th miss in a row switches");
        assert_eq!(h.target(), &stand);
        assert!(!h.miss(), "it switches once");
        assert_eq!(h.target(), &stand);
        let back = [0.2; NUM_JOINTS];
        h.action(back);
        assert_eq!(h.target(), &back);
        assert_eq!(h.misses_in_a_row(), 0);
        // Misses that are not in a row never switch.
        for _ in 0..3 * SAFE_STANCE_AFTER_MISSES {
            assert!(!h.miss() || h.misses_in_a_row() == SAFE_STANCE_AFTER_MISSES);
            if h.misses_in_a_row() == SAFE_STANCE_AFTER_MISSES - 1 {
                h.action(back);
            }
        }
        assert_eq!(h.target(), &back);
    }
}
