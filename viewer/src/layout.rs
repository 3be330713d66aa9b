//! Where a recording puts things: application id, timelines, entity paths. Available without
//! the `rerun` feature, so readers and tests agree with the writer without building Rerun.

/// Rerun application id of every quadsim recording; the viewer keys blueprints by it.
pub const APPLICATION_ID: &str = "quadsim";

/// Sequence timeline of control steps ([`StepFrame::step`](crate::StepFrame::step)).
pub const TIMELINE_STEP: &str = "step";

/// Duration timeline of simulated time ([`StepFrame::time_s`](crate::StepFrame::time_s)).
pub const TIMELINE_SIM_TIME: &str = "sim_time";

/// Entity paths, so readers and tests need not guess them.
pub mod paths {
    /// Root of everything in `f_world`; carries the view coordinates (x forward, y left, z up).
    pub const WORLD: &str = "world";
    /// Parent of the link entities `world/robot/<link>`.
    pub const ROBOT: &str = "world/robot";
    /// The terrain mesh.
    pub const TERRAIN: &str = "world/terrain";
    /// The ball (if any).
    pub const BALL: &str = "world/ball";
    /// Parent of the foot entities `world/feet/<FL|FR|BL|BR>` (with `…/grf` and `…/target`).
    pub const FEET: &str = "world/feet";
    /// Roll and pitch (rad), two series.
    pub const ATTITUDE: &str = "plots/attitude";
    /// Base height (m).
    pub const BASE_HEIGHT: &str = "plots/base_height";
    /// Forward distance (m).
    pub const DISTANCE: &str = "plots/distance";
    /// Reward per step.
    pub const REWARD: &str = "plots/reward";
    /// |GRF| per foot (N), four series.
    pub const GRF_NORM: &str = "plots/grf_norm";
    /// Contact per foot as 0/1, four series.
    pub const CONTACT: &str = "plots/contact";
    /// Parent of `plots/contact_state/<foot>`: stance/swing lanes for the state timeline view.
    pub const CONTACT_STATE: &str = "plots/contact_state";
    /// The 14 raw actions, fourteen series.
    pub const ACTIONS: &str = "plots/actions";
    /// A realtime recording's lane of where each step's servo targets came from: `own action`,
    /// `held action`, `standing pose`.
    pub const SERVO_TARGETS: &str = "plots/servo_targets";
    /// A realtime recording's deadline misses: 1 on a step whose servos did not get its own
    /// action, 0 otherwise (one series).
    pub const DEADLINE_MISS: &str = "plots/deadline_miss";
    /// A realtime recording's misses as text: one warning where each run of misses begins.
    pub const DEADLINE_LOG: &str = "plots/deadline_log";
    /// The Markdown description of the recording.
    pub const DESCRIPTION: &str = "description";
    /// Recording property (under `__properties`) holding [`RecordingInfo`](crate::RecordingInfo).
    pub const PROPERTY: &str = "quadsim";
}
