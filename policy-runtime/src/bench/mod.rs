//! Round-trip latency of one [`ObservationSample`] out and one [`ActionSample`] back, over
//! iceoryx2 (event-driven or spinning) or the Unix-socket baseline.
//!
//! The measuring side plays the sim: it stamps the clock, publishes observation `k`, waits for
//! action `k` and records the elapsed time. The echo side plays the policy: it answers every
//! observation with an action carrying the same `(episode, step)` and stops at the first
//! terminal observation. [`measure_round_trip`] runs the echo side on a thread of this process;
//! for two processes run [`run_echo_peer`] in the other process and [`measure_with_peer`] here.
//!
//! No pinning: on a busy or small machine the tail percentiles show scheduler noise, spin modes
//! most of all (two spinning threads on two shared cores preempt each other).

use std::path::PathBuf;
use std::thread;
use std::time::{Duration, Instant};

use thiserror::Error;

use crate::latency::LatencyHistogram;
use quadsim_ipc::{CreateError, PolicySide, PublishError, SimSide, WaitError, WaitMode};
use shared_types::episode::{
    run_episode, EpisodeError, EpisodeResult, EpisodeSpec, EpisodeView, PolicyEndpoint, SimEndpoint,
};
use shared_types::sample::SensorSample;
use shared_types::scenario::Scenario;
use shared_types::wire::{ActionSample, Done, ObservationSample, SampleError};
use shared_types::NUM_JOINTS;
use uds::{UdsChannel, UdsError, UdsListener};

pub mod uds;

/// The transport measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2 shared memory, both sides block on their event listener.
    IceoryxEvent,
    /// iceoryx2 shared memory, both sides busy-poll.
    IceoryxSpin,
    /// iceoryx2 shared memory, both sides busy-poll for the given time, then block.
    IceoryxHybrid(Duration),
    /// iceoryx2 shared memory, both sides busy-poll for the given time (zero: not at all), then
    /// block on the instance's futex word ([`WaitMode::Futex`]).
    IceoryxFutex(Duration),
    /// Unix stream socket carrying the same bytes, blocking reads.
    Uds,
}

impl Transport {
    /// Short label for reports.
    pub const fn label(self) -> &'static str {
        match self {
            Transport::IceoryxEvent => "iceoryx2 event",
            Transport::IceoryxSpin => "iceoryx2 spin",
            Transport::IceoryxHybrid(_) => "iceoryx2 hybrid",
            Transport::IceoryxFutex(_) => "iceoryx2 futex",
            Transport::Uds => "unix socket",
        }
    }

    /// Whether this is one of the iceoryx2 transports.
    pub const fn is_iceoryx(self) -> bool {
        !matches!(self, Transport::Uds)
    }

    fn wait_mode(self) -> WaitMode {
        match self {
            Transport::IceoryxSpin => WaitMode::Spin,
            Transport::IceoryxHybrid(spin) => WaitMode::Hybrid(spin),
            Transport::IceoryxFutex(spin) => WaitMode::Futex(spin),
            Transport::IceoryxEvent | Transport::Uds => WaitMode::Event,
        }
    }
}

/// Where the two sides meet.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Endpoint {
    /// An iceoryx2 instance name.
    Iceoryx(String),
    /// A Unix socket path.
    Uds(PathBuf),
}

impl Endpoint {
    /// The endpoint of `transport` for `instance` (the socket lives in the temp directory).
    pub fn for_transport(transport: Transport, instance: &str) -> Self {
        if transport.is_iceoryx() {
            Endpoint::Iceoryx(instance.to_owned())
        } else {
            Endpoint::Uds(std::env::temp_dir().join(format!("quadsim-{instance}.sock")))
        }
    }
}

/// Settings of one measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchConfig {
    /// Round trips recorded.
    pub round_trips: usize,
    /// Round trips run first and not recorded.
    pub warmup: usize,
    /// Iceoryx2 instance name (also names the socket).
    pub instance: String,
    /// Timeout of every single wait (and of connecting).
    pub timeout: Duration,
}

impl BenchConfig {
    /// `round_trips` recorded after 1000 warm-up round trips, 5 s timeouts.
    pub fn new(instance: &str, round_trips: usize) -> Self {
        Self {
            round_trips,
            warmup: 1000,
            instance: instance.to_owned(),
            timeout: Duration::from_secs(5),
        }
    }
}

/// Round-trip latency percentiles, in microseconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatencySummary {
    /// Transport measured.
    pub transport: Transport,
    /// Round trips recorded.
    pub round_trips: usize,
    /// Fastest.
    pub min_us: f64,
    /// Mean.
    pub mean_us: f64,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Slowest.
    pub max_us: f64,
}

impl LatencySummary {
    /// Summarizes round-trip times in nanoseconds (percentiles from a
    /// [`LatencyHistogram`]: within 0.1 %; minimum, mean and maximum exact). `None` when empty.
    pub fn from_nanos(transport: Transport, samples_ns: &[u64]) -> Option<Self> {
        if samples_ns.is_empty() {
            return None;
        }
        let mut h = LatencyHistogram::new();
        for &ns in samples_ns {
            h.record_ns(ns);
        }
        Some(Self {
            transport,
            round_trips: samples_ns.len(),
            min_us: h.min_us(),
            mean_us: h.mean_us(),
            p50_us: h.quantile_us(0.5),
            p99_us: h.quantile_us(0.99),
            p999_us: h.quantile_us(0.999),
            max_us: h.quantile_us(1.0),
        })
    }
}

impl std::fmt::Display for LatencySummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:<15} n={:<7} min {:>7.2} µs  mean {:>7.2}  p50 {:>7.2}  p99 {:>7.2}  p99.9 {:>8.2}  max {:>9.2}",
            self.transport.label(),
            self.round_trips,
            self.min_us,
            self.mean_us,
            self.p50_us,
            self.p99_us,
            self.p999_us,
            self.max_us
        )
    }
}

/// Why a measurement failed.
#[derive(Debug, Error)]
pub enum BenchError {
    /// An endpoint could not be created.
    #[error(transparent)]
    Create(#[from] CreateError),
    /// Publishing failed.
    #[error(transparent)]
    Publish(#[from] PublishError),
    /// Waiting failed.
    #[error(transparent)]
    Wait(#[from] WaitError),
    /// The socket failed.
    #[error(transparent)]
    Uds(#[from] UdsError),
    /// An echoed sample is wrong.
    #[error("echoed sample refused: {0}")]
    Sample(#[from] SampleError),
    /// The endpoint does not fit the transport.
    #[error("endpoint {endpoint:?} cannot carry transport {transport:?}")]
    Endpoint {
        /// The transport.
        transport: Transport,
        /// The endpoint.
        endpoint: Endpoint,
    },
    /// The echo thread panicked.
    #[error("the echo thread panicked")]
    EchoPanicked,
    /// Nothing was recorded (`round_trips` is 0).
    #[error("no round trips recorded")]
    Empty,
}

const EPISODE: u64 = 1;

/// Measures with the echo side on a thread of this process.
pub fn measure_round_trip(
    transport: Transport,
    config: &BenchConfig,
) -> Result<LatencySummary, BenchError> {
    let endpoint = Endpoint::for_transport(transport, &config.instance);
    let peer = {
        let endpoint = endpoint.clone();
        let timeout = config.timeout;
        thread::spawn(move || run_echo_peer(transport, &endpoint, timeout))
    };
    let measured = measure_with_peer(transport, &endpoint, config);
    let echoed = peer.join().map_err(|_| BenchError::EchoPanicked)?;
    let summary = measured?;
    echoed?;
    Ok(summary)
}

/// Measures against an echo side that runs [`run_echo_peer`] on the same endpoint (in another
/// process or thread, started before or after this call).
///
/// The measurement is an episode of the one episode loop
/// ([`shared_types::episode::run_episode`]): a [`MirrorSim`] in this process, and the echo side
/// reached over the transport ([`PolicyOver`] an [`IceoryxLink`] or a [`UdsLink`]) as its policy endpoint,
/// each `act` timed.
pub fn measure_with_peer(
    transport: Transport,
    endpoint: &Endpoint,
    config: &BenchConfig,
) -> Result<LatencySummary, BenchError> {
    let samples = round_trips_with_peer(transport, endpoint, config)?;
    LatencySummary::from_nanos(transport, &samples).ok_or(BenchError::Empty)
}

/// [`measure_with_peer`]'s round-trip times themselves (ns, in order), for a caller that pools
/// several runs into one summary.
pub fn round_trips_with_peer(
    transport: Transport,
    endpoint: &Endpoint,
    config: &BenchConfig,
) -> Result<Vec<u64>, BenchError> {
    let mut samples = Vec::with_capacity(config.round_trips);
    match (transport, endpoint) {
        (
            Transport::IceoryxEvent
            | Transport::IceoryxSpin
            | Transport::IceoryxHybrid(_)
            | Transport::IceoryxFutex(_),
            Endpoint::Iceoryx(instance),
        ) => {
            let link = IceoryxLink {
                side: SimSide::create(instance)?,
                mode: transport.wait_mode(),
                timeout: config.timeout,
            };
            time_episode(PolicyOver(link), config, &mut samples)?;
        }
        (Transport::Uds, Endpoint::Uds(path)) => {
            let listener = UdsListener::bind(path)?;
            let channel = listener.accept(config.timeout)?;
            channel.set_timeout(Some(config.timeout))?;
            time_episode(PolicyOver(UdsLink { channel }), config, &mut samples)?;
        }
        _ => {
            return Err(BenchError::Endpoint {
                transport,
                endpoint: endpoint.clone(),
            })
        }
    }
    Ok(samples)
}

/// Runs `warmup + round_trips` steps against `policy`, recording the round trips after the
/// warm-up into `samples` (ns).
fn time_episode<P: PolicyEndpoint<MirrorSim, Error = BenchError>>(
    policy: P,
    config: &BenchConfig,
    samples: &mut Vec<u64>,
) -> Result<(), BenchError> {
    let spec = EpisodeSpec {
        scenario: Scenario::flat(),
        seed: 0,
        horizon_steps: (config.warmup + config.round_trips) as u64,
        stop_at_distance_m: None,
    };
    let mut timed = Timed {
        inner: policy,
        warmup: config.warmup as u64,
        samples,
    };
    match run_episode(&mut MirrorSim::default(), &mut timed, &spec, |_, _| {}) {
        Ok(_) => Ok(()),
        Err(EpisodeError::Policy { source, .. }) => Err(source),
        Err(EpisodeError::Sim { source, .. }) => match source {},
    }
}

/// The measuring side's sim: nothing moves but the joint angles, which are the targets just
/// received (so the echo side's next answer carries them back).
#[derive(Clone, Copy, Debug, Default)]
pub struct MirrorSim {
    sample: SensorSample,
}

impl SimEndpoint for MirrorSim {
    type Error = std::convert::Infallible;

    fn reset(&mut self, _spec: &EpisodeSpec) -> Result<SensorSample, Self::Error> {
        self.sample = SensorSample::default();
        Ok(self.sample)
    }

    fn step(
        &mut self,
        _last: &SensorSample,
        q_target: &[f64; NUM_JOINTS],
    ) -> Result<SensorSample, Self::Error> {
        self.sample.step += 1;
        self.sample.q_joint = *q_target;
        Ok(self.sample)
    }

    /// The step count: the joint angles are the peer's, nothing else has state.
    fn state_hash(&mut self) -> Result<u64, Self::Error> {
        Ok(self.sample.step)
    }
}

/// A policy endpoint whose every `act` after the first `warmup` steps is timed (ns).
struct Timed<'a, P> {
    inner: P,
    warmup: u64,
    samples: &'a mut Vec<u64>,
}

impl<S, P: PolicyEndpoint<S>> PolicyEndpoint<S> for Timed<'_, P> {
    type Error = P::Error;

    fn begin(&mut self, episode: &EpisodeView<'_, S>) -> Result<(), P::Error> {
        self.inner.begin(episode)
    }

    fn act(
        &mut self,
        sample: &SensorSample,
        episode: &EpisodeView<'_, S>,
    ) -> Result<[f64; NUM_JOINTS], P::Error> {
        let t0 = Instant::now();
        let q_target = self.inner.act(sample, episode)?;
        let dt = t0.elapsed();
        if sample.step >= self.warmup {
            self.samples.push(dt.as_nanos() as u64);
        }
        Ok(q_target)
    }

    fn finish(
        &mut self,
        episode: &EpisodeView<'_, S>,
        result: &EpisodeResult,
    ) -> Result<(), P::Error> {
        self.inner.finish(episode, result)
    }
}

/// One way to reach the echo side: send an observation, receive the action of a step. The
/// benchmark's transports, under one [`PolicyOver`] endpoint.
pub trait EchoLink {
    /// Waits for the peer to be there before the first observation.
    fn attach(&mut self) -> Result<(), BenchError> {
        Ok(())
    }
    /// Sends one observation.
    fn send(&mut self, obs: &ObservationSample) -> Result<(), BenchError>;
    /// Receives the action answering `step` and returns its targets (rad).
    fn receive(&mut self, step: u64) -> Result<[f64; NUM_JOINTS], BenchError>;
}

/// iceoryx2 shared memory: the sim side's ports, waiting as `mode` says.
pub struct IceoryxLink {
    side: SimSide,
    mode: WaitMode,
    timeout: Duration,
}

impl EchoLink for IceoryxLink {
    fn attach(&mut self) -> Result<(), BenchError> {
        Ok(self.side.wait_policy(self.timeout)?)
    }

    fn send(&mut self, obs: &ObservationSample) -> Result<(), BenchError> {
        self.side.publish_observation(|o| *o = *obs)?;
        Ok(())
    }

    fn receive(&mut self, step: u64) -> Result<[f64; NUM_JOINTS], BenchError> {
        let action = self
            .side
            .wait_action(EPISODE, step, self.timeout, self.mode)?;
        Ok(action.q_target)
    }
}

/// A Unix socket carrying the same bytes: the baseline transport.
pub struct UdsLink {
    channel: UdsChannel,
}

impl EchoLink for UdsLink {
    fn send(&mut self, obs: &ObservationSample) -> Result<(), BenchError> {
        Ok(self.channel.send(obs)?)
    }

    fn receive(&mut self, step: u64) -> Result<[f64; NUM_JOINTS], BenchError> {
        let action: ActionSample = self.channel.recv()?;
        action.admit(EPISODE, step)?;
        Ok(action.q_target)
    }
}

/// The echo side reached over `L`, as the sim's [`PolicyEndpoint`]: each `act` sends the
/// sample as the observation of its step and waits for the action of that step; `finish`
/// sends the terminal observation. The benchmark's counterpart of the sim-server's own
/// endpoint (which adds control requests and realtime pacing).
pub struct PolicyOver<L>(pub L);

impl<S: ?Sized, L: EchoLink> PolicyEndpoint<S> for PolicyOver<L> {
    type Error = BenchError;

    fn begin(&mut self, _episode: &EpisodeView<'_, S>) -> Result<(), BenchError> {
        self.0.attach()
    }

    fn act(
        &mut self,
        sample: &SensorSample,
        _episode: &EpisodeView<'_, S>,
    ) -> Result<[f64; NUM_JOINTS], BenchError> {
        let obs = ObservationSample::new(EPISODE, sample.step, Done::Running, *sample);
        self.0.send(&obs)?;
        self.0.receive(sample.step)
    }

    fn finish(
        &mut self,
        episode: &EpisodeView<'_, S>,
        _: &EpisodeResult,
    ) -> Result<(), BenchError> {
        let last = episode.tracker.last();
        self.0.send(&ObservationSample::new(
            EPISODE,
            last.step,
            Done::Horizon,
            *last,
        ))
    }
}

/// The echo side: answers each observation with an action of the same `(episode, step)` whose
/// targets are the observed joint angles, until a terminal observation; returns the number of
/// actions sent.
pub fn run_echo_peer(
    transport: Transport,
    endpoint: &Endpoint,
    timeout: Duration,
) -> Result<u64, BenchError> {
    let mut answered = 0;
    match (transport, endpoint) {
        (
            Transport::IceoryxEvent
            | Transport::IceoryxSpin
            | Transport::IceoryxHybrid(_)
            | Transport::IceoryxFutex(_),
            Endpoint::Iceoryx(instance),
        ) => {
            let mode = transport.wait_mode();
            let mut policy = PolicySide::create(instance)?;
            // The sim side may start later; without its publisher a wait reports PeerGone.
            policy.wait_for_server(timeout)?;
            loop {
                let obs = policy.wait_observation(timeout, mode)?;
                if obs.done.is_terminal() {
                    return Ok(answered);
                }
                policy.publish_action(|a| {
                    a.episode = obs.episode;
                    a.step = obs.step;
                    a.q_target = obs.sensor.q_joint;
                })?;
                answered += 1;
            }
        }
        (Transport::Uds, Endpoint::Uds(path)) => {
            let mut channel = UdsChannel::connect(path, timeout)?;
            channel.set_timeout(Some(timeout))?;
            loop {
                let obs: ObservationSample = channel.recv()?;
                if obs.validate()?.is_terminal() {
                    return Ok(answered);
                }
                channel.send(&ActionSample::new(
                    obs.episode,
                    obs.step,
                    obs.sensor.q_joint,
                ))?;
                answered += 1;
            }
        }
        _ => Err(BenchError::Endpoint {
            transport,
            endpoint: endpoint.clone(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank_within_a_tenth_of_a_percent() {
        let mut v: Vec<u64> = (1..=1000).map(|i| i * 1000).collect();
        v.reverse();
        let s = LatencySummary::from_nanos(Transport::Uds, &v).expect("non-empty");
        let near = |got: f64, want: f64| (got - want).abs() <= want * 1e-3;
        assert_eq!(s.min_us, 1.0);
        assert!(near(s.p50_us, 500.0), "{}", s.p50_us);
        assert!(near(s.p99_us, 990.0), "{}", s.p99_us);
        assert!(near(s.p999_us, 999.0), "{}", s.p999_us);
        assert_eq!(s.max_us, 1000.0);
        assert!((s.mean_us - 500.5).abs() < 1e-9);
        assert!(LatencySummary::from_nanos(Transport::Uds, &[]).is_none());
    }
}
