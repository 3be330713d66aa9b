//! The `#[repr(C)]` samples exchanged over shared memory (and, for benchmarks, a Unix socket).
//!
//! Four payloads cross the process boundary, all plain data (`u32`/`u64`/`f64` and arrays of
//! them) deriving iceoryx2's `ZeroCopySend`:
//!
//! | payload | direction | service |
//! | --- | --- | --- |
//! | [`ObservationSample`] | sim → policy, every control step | publish-subscribe |
//! | [`ActionSample`] | policy → sim, every control step | publish-subscribe |
//! | [`ControlRequest`] | policy → sim: reset / stats / shutdown | request-response |
//! | [`ControlResponse`] | sim → policy, one per request | request-response |
//!
//! Every payload starts with `layout_version` ([`LAYOUT_VERSION`]); a receiver refuses a sample
//! whose version differs, so two binaries built from different revisions of this file never
//! misread each other silently. Bump [`LAYOUT_VERSION`] whenever any field of any payload here or
//! in [`crate::sample`] changes meaning, order or size.
//!
//! The layouts have **no padding** (checked at compile time): every byte is a field, so the bytes
//! of a sample are fully defined and [`WireBytes`] can hand them to a socket as they are.
//!
//! Validation happens on receipt, never on send: [`ObservationSample::validate`],
//! [`ActionSample::admit`], [`ObservationOrder::admit`], [`ControlRequest::decode`] and
//! [`ControlResponse::validate`] refuse bad samples with a [`SampleError`].

use bytemuck::{Pod, Zeroable};
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;
use thiserror::Error;

use crate::sample::SensorSample;
use crate::scenario::{BallLaunch, DynamicsRandomization, Scenario, Terrain};
use crate::NUM_JOINTS;

/// Version of the wire layout of every payload in this module (and of [`SensorSample`]).
pub const LAYOUT_VERSION: u32 = 3;

/// Why a received sample was refused.
#[derive(Clone, Copy, Debug, PartialEq, Error)]
pub enum SampleError {
    /// The sample was written by a binary with another wire layout.
    #[error("wire layout version {got}, this binary speaks version {want}")]
    LayoutVersion {
        /// Version found in the sample.
        got: u32,
        /// [`LAYOUT_VERSION`].
        want: u32,
    },
    /// A joint position target is NaN or infinite.
    #[error("joint {joint} target is not finite ({value})")]
    NonFiniteTarget {
        /// Joint index in `[FL, FR, BL, BR] × [hip, upper, lower]` order.
        joint: usize,
        /// The offending value.
        value: f64,
    },
    /// The step number is not the one expected (an action for another step, or an observation
    /// that does not advance the episode).
    #[error("step {got} out of order, expected step {want}")]
    StepOutOfOrder {
        /// Step found in the sample.
        got: u64,
        /// Step expected (for observations: the lowest step accepted).
        want: u64,
    },
    /// An observation of an episode that already ended (after its terminal observation).
    #[error("step {got} of episode {episode}, which has already ended")]
    AfterEnd {
        /// The episode.
        episode: u64,
        /// Step found in the sample.
        got: u64,
    },
    /// The sample belongs to a later episode than the one expected.
    #[error("episode {got} where episode {want} was expected")]
    EpisodeMismatch {
        /// Episode found in the sample.
        got: u64,
        /// Episode expected.
        want: u64,
    },
    /// `ObservationSample::done` holds no [`Done`] code.
    #[error("unknown done code {0}")]
    UnknownDone(u32),
    /// `ControlRequest::kind` holds no [`ControlKind`] code.
    #[error("unknown control request kind {0}")]
    UnknownControlKind(u32),
    /// `ScenarioWire::terrain` holds no terrain tag.
    #[error("unknown terrain tag {0}")]
    UnknownTerrain(u32),
    /// `ScenarioWire::flags` has bits that name nothing.
    #[error("unknown scenario flag bits {0:#x}")]
    UnknownScenarioFlags(u32),
    /// A `ScenarioWire` field that the tag or flags leave unused is not zero, so the scenario
    /// would not survive a round trip.
    #[error("scenario field `{0}` is set but unused by its terrain tag or flags")]
    UnusedScenarioField(&'static str),
    /// A byte buffer has the wrong length for the payload.
    #[error("{got} bytes where a {what} needs {want}")]
    Size {
        /// Payload type name.
        what: &'static str,
        /// Length of the buffer.
        got: usize,
        /// Size of the payload.
        want: usize,
    },
}

impl SampleError {
    /// The code a [`ControlResponse`] carries in `error_code` when a request is refused for this
    /// reason.
    pub const fn control_error(&self) -> ControlErrorCode {
        match self {
            SampleError::LayoutVersion { .. } | SampleError::Size { .. } => {
                ControlErrorCode::LayoutVersion
            }
            SampleError::UnknownControlKind(_) => ControlErrorCode::UnknownKind,
            SampleError::UnknownTerrain(_)
            | SampleError::UnknownScenarioFlags(_)
            | SampleError::UnusedScenarioField(_) => ControlErrorCode::InvalidScenario,
            SampleError::NonFiniteTarget { .. }
            | SampleError::StepOutOfOrder { .. }
            | SampleError::AfterEnd { .. }
            | SampleError::EpisodeMismatch { .. }
            | SampleError::UnknownDone(_) => ControlErrorCode::InvalidRequest,
        }
    }
}

/// Defines a `#[repr(u32)]` enum carried as a `u32` on the wire, with `code()` and `decode()`:
/// the one number ↔ variant table of each such enum, written once as its declaration.
macro_rules! wire_code {
    (
        $(#[$meta:meta])*
        pub enum $name:ident {
            $( $(#[$vmeta:meta])* $variant:ident = $code:expr, )+
        }
        unknown => $unknown:path;
    ) => {
        wire_code! {
            $(#[$meta])*
            pub enum $name {
                $( $(#[$vmeta])* $variant = $code, )+
            }
        }

        impl $name {
            /// The variant a wire code stands for, or the error that names the unknown code.
            pub const fn from_code(code: u32) -> Result<Self, SampleError> {
                match Self::decode(code) {
                    Some(v) => Ok(v),
                    None => Err($unknown(code)),
                }
            }
        }
    };
    (
        $(#[$meta:meta])*
        pub enum $name:ident {
            $( $(#[$vmeta:meta])* $variant:ident = $code:expr, )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name {
            $( $(#[$vmeta])* $variant = $code, )+
        }

        impl $name {
            /// Every variant, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The `u32` code carried on the wire.
            pub const fn code(self) -> u32 {
                self as u32
            }

            /// The variant a wire code stands for, if any.
            pub const fn decode(code: u32) -> Option<Self> {
                $( if code == $code { return Some($name::$variant); } )+
                None
            }
        }
    };
}

wire_code! {
    /// Whether an episode goes on after an observation, and why not.
    pub enum Done {
        /// The episode goes on: the sim waits for (lockstep) or expects (realtime) an action.
        Running = 0,
        /// The robot fell (see `FallConfig`); this is the episode's last observation.
        Fallen = 1,
        /// The episode reached its horizon (`ControlRequest::horizon_steps`).
        Horizon = 2,
        /// The sim lost its policy peer (dead or gone) and ended the episode.
        PeerLost = 3,
        /// A control request (reset or shutdown) ended the episode early.
        Aborted = 4,
    }
    unknown => SampleError::UnknownDone;
}

impl Done {
    /// Whether the episode has ended.
    pub const fn is_terminal(self) -> bool {
        !matches!(self, Done::Running)
    }
}

/// One control step's observation, published by the sim after it stepped (or reset).
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("quadsim::ObservationSample"))]
#[repr(C)]
pub struct ObservationSample {
    /// [`LAYOUT_VERSION`] of the writer.
    pub layout_version: u32,
    /// [`Done`] code: 0 running, 1 fallen, 2 horizon, 3 peer lost, 4 aborted.
    pub done: u32,
    /// Episode number: the sim's reset counter, 1 for the first episode after start-up.
    pub episode: u64,
    /// Control steps taken since reset: 0 is the observation right after reset. The action
    /// answering this observation carries the same `(episode, step)`.
    pub step: u64,
    /// The sim's [`crate::kinematics::controller_fingerprint`] of its robot and config: a
    /// policy side built for another robot, control period or standing pose refuses the
    /// observation. 0 states none (benchmarks and tests that stand in for a sim).
    pub robot_fingerprint: u64,
    /// The sensor reading (with `sensor.step == step`).
    pub sensor: SensorSample,
}

impl Default for ObservationSample {
    fn default() -> Self {
        Self {
            layout_version: LAYOUT_VERSION,
            done: Done::Running.code(),
            episode: 0,
            step: 0,
            robot_fingerprint: 0,
            sensor: SensorSample::default(),
        }
    }
}

impl ObservationSample {
    /// An observation of the current layout.
    pub fn new(episode: u64, step: u64, done: Done, sensor: SensorSample) -> Self {
        Self {
            layout_version: LAYOUT_VERSION,
            done: done.code(),
            episode,
            step,
            robot_fingerprint: 0,
            sensor,
        }
    }

    /// Checks the layout version and the done code; returns the [`Done`].
    pub fn validate(&self) -> Result<Done, SampleError> {
        check_layout(self.layout_version)?;
        Done::from_code(self.done)
    }

    /// Checks and decodes the observation.
    pub fn decode(&self) -> Result<Observed, SampleError> {
        Ok(Observed {
            episode: self.episode,
            step: self.step,
            done: self.validate()?,
            sensor: self.sensor,
        })
    }
}

/// An observation as received: checked, its done code decoded
/// ([`ObservationSample::decode`]; what the policy side's wait returns).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observed {
    /// Episode number (see [`ObservationSample::episode`]).
    pub episode: u64,
    /// Control steps since reset (see [`ObservationSample::step`]).
    pub step: u64,
    /// Whether and how the episode ended.
    pub done: Done,
    /// The sensor reading.
    pub sensor: SensorSample,
}

/// The joint position targets that answer one observation.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("quadsim::ActionSample"))]
#[repr(C)]
pub struct ActionSample {
    /// [`LAYOUT_VERSION`] of the writer.
    pub layout_version: u32,
    /// Reserved, written as 0 (keeps the layout free of padding).
    pub reserved: u32,
    /// Episode of the observation this action answers.
    pub episode: u64,
    /// Step of the observation this action answers.
    pub step: u64,
    /// The 12 joint position targets in `[FL, FR, BL, BR] × [hip, upper, lower]` order (rad).
    pub q_target: [f64; NUM_JOINTS],
}

impl Default for ActionSample {
    fn default() -> Self {
        Self {
            layout_version: LAYOUT_VERSION,
            reserved: 0,
            episode: 0,
            step: 0,
            q_target: [0.0; NUM_JOINTS],
        }
    }
}

/// What a receiver does with a sample that passed validation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Admit {
    /// The sample is the one expected: use it.
    Fresh,
    /// The sample belongs to an episode that is over (sent before a reset, read after it):
    /// drop it silently and count it.
    Stale,
}

impl ActionSample {
    /// An action of the current layout.
    pub fn new(episode: u64, step: u64, q_target: [f64; NUM_JOINTS]) -> Self {
        Self {
            layout_version: LAYOUT_VERSION,
            reserved: 0,
            episode,
            step,
            q_target,
        }
    }

    /// Checks the layout version and that every target is finite.
    pub fn validate(&self) -> Result<(), SampleError> {
        check_layout(self.layout_version)?;
        self.check_finite()
    }

    /// Decides about an action received while the sim waits for the answer to observation
    /// `(want_episode, want_step)`: [`Admit::Fresh`] for exactly that observation,
    /// [`Admit::Stale`] for an earlier episode, an error for another layout, a later episode, any
    /// other step of this episode, or a non-finite target.
    pub fn admit(&self, want_episode: u64, want_step: u64) -> Result<Admit, SampleError> {
        check_layout(self.layout_version)?;
        if self.episode < want_episode {
            return Ok(Admit::Stale);
        }
        if self.episode > want_episode {
            return Err(SampleError::EpisodeMismatch {
                got: self.episode,
                want: want_episode,
            });
        }
        if self.step != want_step {
            return Err(SampleError::StepOutOfOrder {
                got: self.step,
                want: want_step,
            });
        }
        self.check_finite()?;
        Ok(Admit::Fresh)
    }

    fn check_finite(&self) -> Result<(), SampleError> {
        match self.q_target.iter().position(|q| !q.is_finite()) {
            Some(joint) => Err(SampleError::NonFiniteTarget {
                joint,
                value: self.q_target[joint],
            }),
            None => Ok(()),
        }
    }
}

/// The policy side's record of which observations it has seen, to refuse out-of-order ones.
///
/// Within an episode steps must strictly increase (lockstep gives every step; realtime may skip
/// some). Observations of episodes before the current one are [`Admit::Stale`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ObservationOrder {
    /// Lowest episode accepted (set by a reset response).
    min_episode: u64,
    /// `(episode, step)` of the last admitted observation.
    last: Option<(u64, u64)>,
    /// Whether the last admitted observation ended its episode.
    last_terminal: bool,
}

impl ObservationOrder {
    /// Accepts any first observation.
    pub const fn new() -> Self {
        Self {
            min_episode: 0,
            last: None,
            last_terminal: false,
        }
    }

    /// From now on observations of episodes before `episode` are stale (call it with the
    /// episode a reset response announced).
    pub fn expect_episode(&mut self, episode: u64) {
        self.min_episode = self.min_episode.max(episode);
    }

    /// `(episode, step)` of the last admitted observation.
    pub fn last(&self) -> Option<(u64, u64)> {
        self.last
    }

    /// Validates `obs` (layout, done code) and its place in the sequence; records it when fresh.
    ///
    /// Steps must advance within an episode, with one exception: a terminal observation may
    /// repeat the step of the last one, once. That is how the sim tells its policy side that it
    /// ended the episode while waiting for the action of that step (`peer lost`, `aborted`).
    /// Nothing of an episode is admitted after its terminal observation.
    pub fn admit(&mut self, obs: &ObservationSample) -> Result<Admit, SampleError> {
        let done = obs.validate()?;
        let floor = match self.last {
            Some((episode, _)) => episode.max(self.min_episode),
            None => self.min_episode,
        };
        if obs.episode < floor {
            return Ok(Admit::Stale);
        }
        if let Some((episode, step)) = self.last.filter(|(e, _)| *e == obs.episode) {
            if self.last_terminal {
                return Err(SampleError::AfterEnd {
                    episode,
                    got: obs.step,
                });
            }
            if obs.step < step || (obs.step == step && !done.is_terminal()) {
                return Err(SampleError::StepOutOfOrder {
                    got: obs.step,
                    want: step + 1,
                });
            }
        }
        self.last = Some((obs.episode, obs.step));
        self.last_terminal = done.is_terminal();
        Ok(Admit::Fresh)
    }
}

wire_code! {
    /// The terrain tag of [`ScenarioWire::terrain`]: which [`Terrain`] variant it carries.
    pub enum TerrainTag {
        /// [`Terrain::Flat`].
        Flat = 0,
        /// [`Terrain::Incline`]; `terrain_param` is `slope_rad`.
        Incline = 1,
        /// [`Terrain::Rough`]; `terrain_param` is `max_height_m`.
        Rough = 2,
        /// [`Terrain::Slope`].
        Slope = 3,
        /// [`Terrain::Blocks`]; `terrain_param` is `max_height_m`.
        Blocks = 4,
        /// [`Terrain::Ref9`]; `terrain_param` is `height_m`.
        Ref9 = 5,
    }
}

/// Bits of [`ScenarioWire::flags`].
pub mod scenario_flag {
    /// The `ball_*` fields hold a [`crate::scenario::BallLaunch`].
    pub const BALL: u32 = 1;
    /// The `dynamics_*` fields hold a [`crate::scenario::DynamicsRandomization`].
    pub const DYNAMICS: u32 = 2;
    /// All defined bits.
    pub const ALL: u32 = BALL | DYNAMICS;
}

/// A [`Scenario`] as plain data. `From<&Scenario>` and `TryFrom<&ScenarioWire>` are lossless
/// inverses: every `f64` is carried bit for bit, and fields that the tag or flags leave unused
/// must be zero (bit pattern) so that no wire value maps to the same scenario as another.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("quadsim::ScenarioWire"))]
#[repr(C)]
pub struct ScenarioWire {
    /// Terrain tag, a [`TerrainTag`] code.
    pub terrain: u32,
    /// Presence bits, see [`scenario_flag`].
    pub flags: u32,
    /// `slope_rad` (incline) or `max_height_m` (rough); 0 for flat and slope.
    pub terrain_param: f64,
    /// `BallLaunch::time_s` (s).
    pub ball_time_s: f64,
    /// `BallLaunch::mass_kg` (kg).
    pub ball_mass_kg: f64,
    /// `BallLaunch::radius_m` (m).
    pub ball_radius_m: f64,
    /// `BallLaunch::speed_m_s` (m/s).
    pub ball_speed_m_s: f64,
    /// `BallLaunch::distance_m` (m).
    pub ball_distance_m: f64,
    /// `BallLaunch::aim_height_m` (m).
    pub ball_aim_height_m: f64,
    /// `DynamicsRandomization::mass_scale`.
    pub dynamics_mass_scale: f64,
    /// `DynamicsRandomization::friction_range`.
    pub dynamics_friction_range: [f64; 2],
}

impl From<&Scenario> for ScenarioWire {
    fn from(s: &Scenario) -> Self {
        let (terrain, terrain_param) = match s.terrain {
            Terrain::Flat => (TerrainTag::Flat, 0.0),
            Terrain::Incline { slope_rad } => (TerrainTag::Incline, slope_rad),
            Terrain::Rough { max_height_m } => (TerrainTag::Rough, max_height_m),
            Terrain::Slope => (TerrainTag::Slope, 0.0),
            Terrain::Blocks { max_height_m } => (TerrainTag::Blocks, max_height_m),
            Terrain::Ref9 { height_m } => (TerrainTag::Ref9, height_m),
        };
        let mut w = ScenarioWire {
            terrain: terrain.code(),
            terrain_param,
            ..ScenarioWire::default()
        };
        if let Some(b) = s.ball {
            w.flags |= scenario_flag::BALL;
            w.ball_time_s = b.time_s;
            w.ball_mass_kg = b.mass_kg;
            w.ball_radius_m = b.radius_m;
            w.ball_speed_m_s = b.speed_m_s;
            w.ball_distance_m = b.distance_m;
            w.ball_aim_height_m = b.aim_height_m;
        }
        if let Some(d) = s.dynamics {
            w.flags |= scenario_flag::DYNAMICS;
            w.dynamics_mass_scale = d.mass_scale;
            w.dynamics_friction_range = d.friction_range;
        }
        w
    }
}

impl From<Scenario> for ScenarioWire {
    fn from(s: Scenario) -> Self {
        ScenarioWire::from(&s)
    }
}

fn require_zero(field: &'static str, v: f64) -> Result<(), SampleError> {
    if v.to_bits() == 0 {
        Ok(())
    } else {
        Err(SampleError::UnusedScenarioField(field))
    }
}

impl TryFrom<&ScenarioWire> for Scenario {
    type Error = SampleError;

    fn try_from(w: &ScenarioWire) -> Result<Self, SampleError> {
        if w.flags & !scenario_flag::ALL != 0 {
            return Err(SampleError::UnknownScenarioFlags(
                w.flags & !scenario_flag::ALL,
            ));
        }
        let tag = TerrainTag::decode(w.terrain).ok_or(SampleError::UnknownTerrain(w.terrain))?;
        let terrain = match tag {
            TerrainTag::Flat => {
                require_zero("terrain_param", w.terrain_param)?;
                Terrain::Flat
            }
            TerrainTag::Incline => Terrain::Incline {
                slope_rad: w.terrain_param,
            },
            TerrainTag::Rough => Terrain::Rough {
                max_height_m: w.terrain_param,
            },
            TerrainTag::Slope => {
                require_zero("terrain_param", w.terrain_param)?;
                Terrain::Slope
            }
            TerrainTag::Blocks => Terrain::Blocks {
                max_height_m: w.terrain_param,
            },
            TerrainTag::Ref9 => Terrain::Ref9 {
                height_m: w.terrain_param,
            },
        };
        let ball = if w.flags & scenario_flag::BALL != 0 {
            Some(BallLaunch {
                time_s: w.ball_time_s,
                mass_kg: w.ball_mass_kg,
                radius_m: w.ball_radius_m,
                speed_m_s: w.ball_speed_m_s,
                distance_m: w.ball_distance_m,
                aim_height_m: w.ball_aim_height_m,
            })
        } else {
            require_zero("ball_time_s", w.ball_time_s)?;
            require_zero("ball_mass_kg", w.ball_mass_kg)?;
            require_zero("ball_radius_m", w.ball_radius_m)?;
            require_zero("ball_speed_m_s", w.ball_speed_m_s)?;
            require_zero("ball_distance_m", w.ball_distance_m)?;
            require_zero("ball_aim_height_m", w.ball_aim_height_m)?;
            None
        };
        let dynamics = if w.flags & scenario_flag::DYNAMICS != 0 {
            Some(DynamicsRandomization {
                mass_scale: w.dynamics_mass_scale,
                friction_range: w.dynamics_friction_range,
            })
        } else {
            require_zero("dynamics_mass_scale", w.dynamics_mass_scale)?;
            require_zero("dynamics_friction_range[0]", w.dynamics_friction_range[0])?;
            require_zero("dynamics_friction_range[1]", w.dynamics_friction_range[1])?;
            None
        };
        Ok(Scenario {
            terrain,
            ball,
            dynamics,
        })
    }
}

impl TryFrom<ScenarioWire> for Scenario {
    type Error = SampleError;

    fn try_from(w: ScenarioWire) -> Result<Self, SampleError> {
        Scenario::try_from(&w)
    }
}

wire_code! {
    /// What a [`ControlRequest`] asks for.
    pub enum ControlKind {
        /// End the current episode (if any) and start a new one from `seed`, `scenario` and
        /// `horizon_steps`; the sim then publishes the new episode's step-0 observation.
        Reset = 1,
        /// Report the statistics of the current (or last) episode.
        Stats = 2,
        /// End the current episode and let the sim process exit after responding.
        Shutdown = 3,
    }
    unknown => SampleError::UnknownControlKind;
}

/// A control request, policy side → sim (iceoryx2 request-response).
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("quadsim::ControlRequest"))]
#[repr(C)]
pub struct ControlRequest {
    /// [`LAYOUT_VERSION`] of the writer.
    pub layout_version: u32,
    /// [`ControlKind`] code: 1 reset, 2 stats, 3 shutdown.
    pub kind: u32,
    /// Reset: the episode's seed (every random draw of the episode derives from it). Else 0.
    pub seed: u64,
    /// Reset: the episode ends with [`Done::Horizon`] after this many steps; 0 means no step
    /// limit. Else 0.
    pub horizon_steps: u64,
    /// Reset: the episode's world. Else zero (flat, nothing else).
    pub scenario: ScenarioWire,
}

/// A decoded, validated [`ControlRequest`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Control {
    /// See [`ControlKind::Reset`].
    Reset {
        /// The episode's seed.
        seed: u64,
        /// The episode's world.
        scenario: Scenario,
        /// Step limit, 0 for none.
        horizon_steps: u64,
    },
    /// See [`ControlKind::Stats`].
    Stats,
    /// See [`ControlKind::Shutdown`].
    Shutdown,
}

impl Control {
    /// The request's kind.
    pub const fn kind(&self) -> ControlKind {
        match self {
            Control::Reset { .. } => ControlKind::Reset,
            Control::Stats => ControlKind::Stats,
            Control::Shutdown => ControlKind::Shutdown,
        }
    }
}

impl From<&Control> for ControlRequest {
    fn from(c: &Control) -> Self {
        match *c {
            Control::Reset {
                seed,
                ref scenario,
                horizon_steps,
            } => ControlRequest {
                layout_version: LAYOUT_VERSION,
                kind: ControlKind::Reset.code(),
                seed,
                horizon_steps,
                scenario: ScenarioWire::from(scenario),
            },
            Control::Stats | Control::Shutdown => ControlRequest {
                layout_version: LAYOUT_VERSION,
                kind: c.kind().code(),
                seed: 0,
                horizon_steps: 0,
                scenario: ScenarioWire::default(),
            },
        }
    }
}

impl ControlRequest {
    /// A reset request.
    pub fn reset(seed: u64, scenario: &Scenario, horizon_steps: u64) -> Self {
        ControlRequest::from(&Control::Reset {
            seed,
            scenario: *scenario,
            horizon_steps,
        })
    }

    /// A stats request.
    pub fn stats() -> Self {
        ControlRequest::from(&Control::Stats)
    }

    /// A shutdown request.
    pub fn shutdown() -> Self {
        ControlRequest::from(&Control::Shutdown)
    }

    /// Validates (layout, kind, scenario) and decodes the request.
    pub fn decode(&self) -> Result<Control, SampleError> {
        check_layout(self.layout_version)?;
        Ok(match ControlKind::from_code(self.kind)? {
            ControlKind::Reset => Control::Reset {
                seed: self.seed,
                scenario: Scenario::try_from(&self.scenario)?,
                horizon_steps: self.horizon_steps,
            },
            ControlKind::Stats => Control::Stats,
            ControlKind::Shutdown => Control::Shutdown,
        })
    }
}

wire_code! {
    /// Why the sim refused a control request (`ControlResponse::error_code`).
    pub enum ControlErrorCode {
        /// Not refused.
        None = 0,
        /// The request has another wire layout version.
        LayoutVersion = 1,
        /// Unknown `kind`.
        UnknownKind = 2,
        /// The scenario does not decode, or the sim cannot build it.
        InvalidScenario = 3,
        /// Another field is invalid for this kind.
        InvalidRequest = 4,
        /// The sim cannot serve the request in its current state.
        Busy = 5,
        /// The sim failed while serving the request.
        Internal = 6,
        /// A code this binary does not know (a newer peer).
        Unknown = u32::MAX,
    }
}

impl ControlErrorCode {
    /// The code for a wire value (`error_code`); unknown values map to
    /// [`ControlErrorCode::Unknown`].
    pub const fn from_code(code: u32) -> Self {
        match Self::decode(code) {
            Some(c) => c,
            None => ControlErrorCode::Unknown,
        }
    }
}

/// The statistics of one episode, as the sim counted them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("quadsim::EpisodeStatsWire"))]
#[repr(C)]
pub struct EpisodeStatsWire {
    /// Episode number (0: no episode yet).
    pub episode: u64,
    /// Control steps taken.
    pub steps: u64,
    /// [`Done`] code at the time of the report ([`Done::Running`] for a live episode).
    pub done: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// Sum of the per-step rewards (paper eq. 4).
    pub total_reward: f64,
    /// The reward of the last step (a fallen episode's remaining steps score it, see
    /// `rollouts::rollout::return_per_step`).
    pub last_reward: f64,
    /// Base origin in the world frame at the last step (m): the distance walked is `[0]`.
    pub base_pos_f_world: [f64; 3],
    /// Realtime mode: steps whose action came late (the last action was held).
    pub deadline_misses: u64,
    /// Samples refused by validation (layout, non-finite target, step or episode out of order).
    pub refused_samples: u64,
    /// Samples of earlier episodes dropped after a reset.
    pub stale_samples: u64,
    /// Joint targets clipped to the URDF limits, summed over the episode.
    pub clipped_targets: u64,
    /// Wall-clock time of the episode (s).
    pub wall_time_s: f64,
    /// The sim's state hash (bits of every body's pose and velocity) at the time of the report:
    /// after an episode ends, the hash its in-process twin must match.
    pub state_hash: u64,
}

/// The answer to a [`ControlRequest`], sim → policy side.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("quadsim::ControlResponse"))]
#[repr(C)]
pub struct ControlResponse {
    /// [`LAYOUT_VERSION`] of the writer.
    pub layout_version: u32,
    /// The request's `kind`, echoed as received (even when unknown).
    pub kind: u32,
    /// 1 when the request was carried out, 0 when refused.
    pub ok: u32,
    /// [`ControlErrorCode`]: 0 when `ok`, the reason otherwise.
    pub error_code: u32,
    /// The sim's episode number after the request (reset: the new episode, whose step-0
    /// observation follows; 0 before the first reset).
    pub episode: u64,
    /// Reset and shutdown: the episode that just ended; stats: the current (or last) episode.
    pub stats: EpisodeStatsWire,
}

impl Default for ControlResponse {
    fn default() -> Self {
        Self {
            layout_version: LAYOUT_VERSION,
            kind: 0,
            ok: 0,
            error_code: ControlErrorCode::None.code(),
            episode: 0,
            stats: EpisodeStatsWire::default(),
        }
    }
}

impl ControlResponse {
    /// The request was carried out.
    pub fn ok(kind: ControlKind, episode: u64, stats: EpisodeStatsWire) -> Self {
        Self {
            layout_version: LAYOUT_VERSION,
            kind: kind.code(),
            ok: 1,
            error_code: ControlErrorCode::None.code(),
            episode,
            stats,
        }
    }

    /// The request (whose raw `kind` is echoed) was refused.
    pub fn refused(
        request_kind: u32,
        error: ControlErrorCode,
        episode: u64,
        stats: EpisodeStatsWire,
    ) -> Self {
        Self {
            layout_version: LAYOUT_VERSION,
            kind: request_kind,
            ok: 0,
            error_code: error.code(),
            episode,
            stats,
        }
    }

    /// Checks the layout version.
    pub fn validate(&self) -> Result<(), SampleError> {
        check_layout(self.layout_version)
    }

    /// Whether the request was carried out.
    pub fn is_ok(&self) -> bool {
        self.ok != 0
    }

    /// Why the request was refused ([`ControlErrorCode::None`] when it was not).
    pub fn error(&self) -> ControlErrorCode {
        ControlErrorCode::from_code(self.error_code)
    }
}

fn check_layout(got: u32) -> Result<(), SampleError> {
    if got == LAYOUT_VERSION {
        Ok(())
    } else {
        Err(SampleError::LayoutVersion {
            got,
            want: LAYOUT_VERSION,
        })
    }
}

mod sealed {
    pub trait Sealed {}
}

/// A wire payload viewed as its bytes, for transports other than iceoryx2 (the Unix socket
/// baseline of `policy-runtime bench`). Implemented for the four payloads only. They are
/// [`Pod`]: `bytemuck`'s derive proves at compile time that their `#[repr(C)]` layouts have no
/// padding and that every byte pattern is a valid value, so no `unsafe` is needed here.
pub trait WireBytes: Pod + sealed::Sealed {
    /// Type name used in errors.
    const NAME: &'static str;

    /// The payload's bytes (native endianness: both ends run on one machine).
    fn as_bytes(&self) -> &[u8] {
        bytemuck::bytes_of(self)
    }

    /// Reads a payload from exactly `size_of::<Self>()` bytes, at any alignment. No validation
    /// beyond the length: call the payload's own validation afterwards.
    fn from_bytes(bytes: &[u8]) -> Result<Self, SampleError> {
        bytemuck::try_pod_read_unaligned(bytes).map_err(|_| SampleError::Size {
            what: Self::NAME,
            got: bytes.len(),
            want: size_of::<Self>(),
        })
    }
}

macro_rules! wire_bytes {
    ($($t:ty),*) => {$(
        impl sealed::Sealed for $t {}
        impl WireBytes for $t {
            const NAME: &'static str = stringify!($t);
        }
    )*};
}

wire_bytes!(
    ObservationSample,
    ActionSample,
    ControlRequest,
    ControlResponse
);

#[cfg(test)]
mod tests {
    use super::*;

    fn scenarios() -> Vec<Scenario> {
        let ball = BallLaunch::default();
        let dynamics = DynamicsRandomization::default();
        vec![
            Scenario::flat(),
            Scenario::on(Terrain::Incline {
                slope_rad: 5f64.to_radians(),
            }),
            Scenario::on(Terrain::Rough {
                max_height_m: 0.104,
            }),
            Scenario::on(Terrain::Slope),
            Scenario::on(Terrain::Blocks { max_height_m: 0.08 }),
            Scenario::on(Terrain::Ref9 { height_m: 0.104 }),
            Scenario {
                terrain: Terrain::Flat,
                ball: Some(ball),
                dynamics: None,
            },
            Scenario {
                terrain: Terrain::Rough {
                    max_height_m: 0.128,
                },
                ball: Some(BallLaunch {
                    time_s: 1.25,
                    ..ball
                }),
                dynamics: Some(dynamics),
            },
            Scenario {
                terrain: Terrain::Incline { slope_rad: -0.0 },
                ball: None,
                dynamics: Some(DynamicsRandomization {
                    mass_scale: 0.0,
                    friction_range: [0.7, 0.7],
                }),
            },
        ]
    }

    #[test]
    fn scenario_round_trip_is_lossless() {
        for s in scenarios() {
            let w = ScenarioWire::from(&s);
            let back = Scenario::try_from(&w).expect("valid wire scenario");
            assert_eq!(back, s);
            assert_eq!(ScenarioWire::from(&back).as_bits(), w.as_bits());
            assert_eq!(
                ScenarioWire::from(s).as_bits(),
                w.as_bits(),
                "by value = by reference"
            );
        }
    }

    impl ScenarioWire {
        fn as_bits(&self) -> Vec<u64> {
            let mut v = vec![u64::from(self.terrain), u64::from(self.flags)];
            v.extend(
                [
                    self.terrain_param,
                    self.ball_time_s,
                    self.ball_mass_kg,
                    self.ball_radius_m,
                    self.ball_speed_m_s,
                    self.ball_distance_m,
                    self.ball_aim_height_m,
                    self.dynamics_mass_scale,
                    self.dynamics_friction_range[0],
                    self.dynamics_friction_range[1],
                ]
                .iter()
                .map(|f| f.to_bits()),
            );
            v
        }
    }

    #[test]
    fn scenario_wire_refuses_unknown_tags_flags_and_unused_fields() {
        let mut w = ScenarioWire::from(&Scenario::flat());
        w.terrain = 9;
        assert_eq!(Scenario::try_from(&w), Err(SampleError::UnknownTerrain(9)));

        let mut w = ScenarioWire::from(&Scenario::flat());
        w.flags = 0x10 | scenario_flag::BALL;
        assert_eq!(
            Scenario::try_from(&w),
            Err(SampleError::UnknownScenarioFlags(0x10))
        );

        let mut w = ScenarioWire::from(&Scenario::flat());
        w.terrain_param = 0.3;
        assert_eq!(
            Scenario::try_from(&w),
            Err(SampleError::UnusedScenarioField("terrain_param"))
        );

        let mut w = ScenarioWire::from(&Scenario::on(Terrain::Slope));
        w.ball_mass_kg = 0.5;
        assert_eq!(
            Scenario::try_from(&w),
            Err(SampleError::UnusedScenarioField("ball_mass_kg"))
        );
    }

    #[test]
    fn a_response_of_another_layout_is_refused() {
        let mut r = ControlResponse::ok(ControlKind::Stats, 1, EpisodeStatsWire::default());
        assert_eq!(r.validate(), Ok(()));
        r.layout_version = LAYOUT_VERSION + 1;
        assert_eq!(
            r.validate(),
            Err(SampleError::LayoutVersion {
                got: LAYOUT_VERSION + 1,
                want: LAYOUT_VERSION
            })
        );
    }

    #[test]
    fn control_request_round_trip() {
        for s in scenarios() {
            let req = ControlRequest::reset(42, &s, 5000);
            assert_eq!(
                req.decode(),
                Ok(Control::Reset {
                    seed: 42,
                    scenario: s,
                    horizon_steps: 5000
                })
            );
        }
        assert_eq!(ControlRequest::stats().decode(), Ok(Control::Stats));
        assert_eq!(ControlRequest::shutdown().decode(), Ok(Control::Shutdown));

        let mut bad = ControlRequest::stats();
        bad.kind = 0;
        assert_eq!(bad.decode(), Err(SampleError::UnknownControlKind(0)));
        assert_eq!(
            bad.decode().map_err(|e| e.control_error()),
            Err(ControlErrorCode::UnknownKind)
        );
        bad.kind = ControlKind::Stats.code();
        bad.layout_version = LAYOUT_VERSION + 1;
        assert_eq!(
            bad.decode(),
            Err(SampleError::LayoutVersion {
                got: LAYOUT_VERSION + 1,
                want: LAYOUT_VERSION
            })
        );
    }

    #[test]
    fn action_admission() {
        let a = ActionSample::new(3, 7, [0.1; NUM_JOINTS]);
        assert_eq!(a.admit(3, 7), Ok(Admit::Fresh));
        assert_eq!(a.admit(4, 0), Ok(Admit::Stale));
        assert_eq!(
            a.admit(2, 7),
            Err(SampleError::EpisodeMismatch { got: 3, want: 2 })
        );
        assert_eq!(
            a.admit(3, 8),
            Err(SampleError::StepOutOfOrder { got: 7, want: 8 })
        );

        let mut nan = a;
        nan.q_target[5] = f64::NAN;
        assert!(matches!(
            nan.admit(3, 7),
            Err(SampleError::NonFiniteTarget { joint: 5, value }) if value.is_nan()
        ));
        let mut inf = a;
        inf.q_target[11] = f64::NEG_INFINITY;
        assert_eq!(
            inf.validate(),
            Err(SampleError::NonFiniteTarget {
                joint: 11,
                value: f64::NEG_INFINITY
            })
        );

        let mut old = a;
        old.layout_version = 0;
        assert_eq!(
            old.admit(3, 7),
            Err(SampleError::LayoutVersion {
                got: 0,
                want: LAYOUT_VERSION
            })
        );
    }

    #[test]
    fn observation_order() {
        let obs = |episode, step| {
            ObservationSample::new(episode, step, Done::Running, SensorSample::default())
        };
        let mut order = ObservationOrder::new();
        assert_eq!(order.admit(&obs(1, 0)), Ok(Admit::Fresh));
        assert_eq!(order.admit(&obs(1, 1)), Ok(Admit::Fresh));
        assert_eq!(order.admit(&obs(1, 3)), Ok(Admit::Fresh));
        assert_eq!(
            order.admit(&obs(1, 3)),
            Err(SampleError::StepOutOfOrder { got: 3, want: 4 })
        );
        assert_eq!(
            order.admit(&obs(1, 2)),
            Err(SampleError::StepOutOfOrder { got: 2, want: 4 })
        );
        // The sim ending the episode while it waits for step 3's action: the terminal
        // observation repeats step 3, once; nothing of the episode follows it.
        let mut lost = obs(1, 3);
        lost.done = Done::PeerLost.code();
        assert_eq!(order.admit(&lost), Ok(Admit::Fresh));
        assert_eq!(
            order.admit(&lost),
            Err(SampleError::AfterEnd { episode: 1, got: 3 })
        );
        assert_eq!(
            order.admit(&obs(1, 4)),
            Err(SampleError::AfterEnd { episode: 1, got: 4 })
        );
        order.expect_episode(2);
        assert_eq!(order.admit(&obs(1, 4)), Ok(Admit::Stale));
        assert_eq!(order.admit(&obs(2, 0)), Ok(Admit::Fresh));
        assert_eq!(order.last(), Some((2, 0)));

        let mut bad = obs(2, 1);
        bad.done = 17;
        assert_eq!(order.admit(&bad), Err(SampleError::UnknownDone(17)));
        bad.done = Done::Horizon.code();
        bad.layout_version = LAYOUT_VERSION + 1;
        assert_eq!(
            order.admit(&bad),
            Err(SampleError::LayoutVersion {
                got: LAYOUT_VERSION + 1,
                want: LAYOUT_VERSION
            })
        );
    }

    #[test]
    fn wire_bytes_round_trip() {
        let mut obs = ObservationSample::new(5, 9, Done::Fallen, SensorSample::default());
        obs.sensor.q_joint[4] = -0.25;
        obs.sensor.contact = [1, 0, 1, 1];
        let bytes = obs.as_bytes().to_vec();
        assert_eq!(bytes.len(), size_of::<ObservationSample>());
        assert_eq!(ObservationSample::from_bytes(&bytes), Ok(obs));
        assert_eq!(
            ActionSample::from_bytes(&bytes[..3]),
            Err(SampleError::Size {
                what: "ActionSample",
                got: 3,
                want: size_of::<ActionSample>()
            })
        );
        let resp = ControlResponse::ok(ControlKind::Reset, 2, EpisodeStatsWire::default());
        assert_eq!(ControlResponse::from_bytes(resp.as_bytes()), Ok(resp));
    }

    #[test]
    fn wire_codes_round_trip_and_unknown_codes_are_refused() {
        // The codes are part of the wire layout: a peer of another revision must read them
        // the same way.
        let done: Vec<u32> = Done::ALL.iter().map(|d| d.code()).collect();
        assert_eq!(done, [0, 1, 2, 3, 4]);
        for &d in Done::ALL {
            assert_eq!(Done::from_code(d.code()), Ok(d));
        }
        assert_eq!(Done::from_code(5), Err(SampleError::UnknownDone(5)));
        let kinds: Vec<u32> = ControlKind::ALL.iter().map(|k| k.code()).collect();
        assert_eq!(kinds, [1, 2, 3]);
        for &k in ControlKind::ALL {
            assert_eq!(ControlKind::from_code(k.code()), Ok(k));
        }
        assert_eq!(
            ControlKind::from_code(0),
            Err(SampleError::UnknownControlKind(0))
        );
        let errors: Vec<u32> = ControlErrorCode::ALL.iter().map(|c| c.code()).collect();
        assert_eq!(errors, [0, 1, 2, 3, 4, 5, 6, u32::MAX]);
        for &c in ControlErrorCode::ALL {
            assert_eq!(ControlErrorCode::from_code(c.code()), c);
        }
        assert_eq!(ControlErrorCode::from_code(7), ControlErrorCode::Unknown);
        let tags: Vec<u32> = TerrainTag::ALL.iter().map(|t| t.code()).collect();
        assert_eq!(tags, [0, 1, 2, 3, 4, 5]);
        for &t in TerrainTag::ALL {
            assert_eq!(TerrainTag::decode(t.code()), Some(t));
        }
        assert_eq!(TerrainTag::decode(6), None);
        assert!(!Done::Running.is_terminal());
        assert!(Done::Horizon.is_terminal());
    }
}
