//! The observation vector o_t of paper §IV: the three observation spaces, their slot layout,
//! the sensor reading the controller is given, and the observation built from it without
//! allocating.
//!
//! Slots, in order: roll, pitch (rad); ω_x, ω_y, ω_z (rad/s) and α_x, α_y, α_z (rad/s²) of the
//! base in the base frame; the gait phases S(t) of FL, FR, BL, BR (cycle fractions); then, by
//! space, nothing (`imu`, 12 slots), the four ground reaction forces in the base frame, x, y, z
//! per foot (N, `imu-force`, 24), or the four contact bits as 0.0 / 1.0 (`imu-contacts`, 16).

use crate::kinematics::{NUM_JOINTS, NUM_LEGS};
use crate::real::Real;
use core::fmt;
use core::str::FromStr;

/// The largest observation dimension (the `imu-force` space): fixes the size of θ's storage.
pub const MAX_OBS_DIM: usize = 24;
/// Slots of the IMU part (orientation, rates, accelerations, phases).
pub const IMU_DIM: usize = 12;
/// Index of the first gait phase slot.
pub const PHASE_OFFSET: usize = 8;
/// Index of the first force or contact slot.
pub const SENSOR_OFFSET: usize = IMU_DIM;

const IMU_SLOTS: [&str; IMU_DIM] = [
    "roll", "pitch", "omega_x", "omega_y", "omega_z", "alpha_x", "alpha_y", "alpha_z", "phase_FL",
    "phase_FR", "phase_BL", "phase_BR",
];

const IMU_FORCE_SLOTS: [&str; 24] = [
    "roll", "pitch", "omega_x", "omega_y", "omega_z", "alpha_x", "alpha_y", "alpha_z", "phase_FL",
    "phase_FR", "phase_BL", "phase_BR", "grf_FL_x", "grf_FL_y", "grf_FL_z", "grf_FR_x", "grf_FR_y",
    "grf_FR_z", "grf_BL_x", "grf_BL_y", "grf_BL_z", "grf_BR_x", "grf_BR_y", "grf_BR_z",
];

const IMU_CONTACTS_SLOTS: [&str; 16] = [
    "roll",
    "pitch",
    "omega_x",
    "omega_y",
    "omega_z",
    "alpha_x",
    "alpha_y",
    "alpha_z",
    "phase_FL",
    "phase_FR",
    "phase_BL",
    "phase_BR",
    "contact_FL",
    "contact_FR",
    "contact_BL",
    "contact_BR",
];

/// The paper's three observation spaces.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum ObservationSpace {
    /// IMU and gait phases (12).
    Imu,
    /// IMU, phases and the four GRF vectors (24).
    ImuForce,
    /// IMU, phases and the four contact bits (16).
    ImuContacts,
}

/// A name that is not an observation space (the first 32 bytes of it are kept for the message).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct UnknownObservationSpace {
    given: [u8; 32],
    len: usize,
    truncated: bool,
}

impl UnknownObservationSpace {
    fn new(s: &str) -> Self {
        let mut given = [0u8; 32];
        // Cut at a char boundary so the kept bytes are valid UTF-8.
        let mut len = s.len().min(given.len());
        while !s.is_char_boundary(len) {
            len -= 1;
        }
        given[..len].copy_from_slice(&s.as_bytes()[..len]);
        Self {
            given,
            len,
            truncated: len < s.len(),
        }
    }

    /// The name given (at most its first 32 bytes).
    pub fn given(&self) -> &str {
        core::str::from_utf8(&self.given[..self.len]).unwrap_or("")
    }
}

impl fmt::Debug for UnknownObservationSpace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "UnknownObservationSpace({:?})", self.given())
    }
}

impl fmt::Display for UnknownObservationSpace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let more = if self.truncated { "…" } else { "" };
        write!(
            f,
            "unknown observation space '{}{more}' (expected imu, imu-force or imu-contacts)",
            self.given()
        )
    }
}

impl core::error::Error for UnknownObservationSpace {}

impl ObservationSpace {
    /// The three spaces.
    pub const ALL: [ObservationSpace; 3] = [
        ObservationSpace::Imu,
        ObservationSpace::ImuForce,
        ObservationSpace::ImuContacts,
    ];

    /// The name used on command lines and in files.
    pub fn name(self) -> &'static str {
        match self {
            ObservationSpace::Imu => "imu",
            ObservationSpace::ImuForce => "imu-force",
            ObservationSpace::ImuContacts => "imu-contacts",
        }
    }

    /// Dimension n of o_t.
    pub fn dim(self) -> usize {
        self.slot_names().len()
    }

    /// The slot names in order.
    pub fn slot_names(self) -> &'static [&'static str] {
        match self {
            ObservationSpace::Imu => &IMU_SLOTS,
            ObservationSpace::ImuForce => &IMU_FORCE_SLOTS,
            ObservationSpace::ImuContacts => &IMU_CONTACTS_SLOTS,
        }
    }

    /// Whether o_t holds the GRFs.
    pub fn has_force(self) -> bool {
        self == ObservationSpace::ImuForce
    }

    /// Whether o_t holds the contact bits.
    pub fn has_contacts(self) -> bool {
        self == ObservationSpace::ImuContacts
    }

    /// The code in the policy blob and the C API (0, 1, 2).
    pub const fn code(self) -> u8 {
        match self {
            ObservationSpace::Imu => 0,
            ObservationSpace::ImuForce => 1,
            ObservationSpace::ImuContacts => 2,
        }
    }

    /// The space of a code, if any.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(ObservationSpace::Imu),
            1 => Some(ObservationSpace::ImuForce),
            2 => Some(ObservationSpace::ImuContacts),
            _ => None,
        }
    }
}

impl fmt::Display for ObservationSpace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ObservationSpace {
    type Err = UnknownObservationSpace;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|space| space.name() == s)
            .ok_or_else(|| UnknownObservationSpace::new(s))
    }
}

/// What the robot's sensors give the controller each control step. SI, base frame (x forward,
/// y left, z up).
///
/// - `step`: control steps since the episode began (0 at the first); the gait time is
///   `step × control_dt_s`, so no clock is read.
/// - `roll_rad`, `pitch_rad`, `yaw_rad`: the base's orientation (rad, ZYX Euler angles of
///   base in world: yaw about world z, then pitch, then roll); yaw feeds only the heading hold.
/// - `omega_f_base`: the base's angular velocity (rad/s); `alpha_f_base`: its angular
///   acceleration (rad/s²), both in the base frame.
/// - `q_joint`: the 12 joint angles `[leg][hip, upper, lower]` in `[FL, FR, BL, BR]` order
///   (rad); checked for finiteness, not read by the policy.
/// - `grf_f_base`: each foot's ground reaction force, the force the ground exerts on the foot,
///   in the base frame (N).
/// - `contact`: each foot's contact bit, `|F| > F_threshold` (the sim's threshold is
///   `sensors.contact_threshold_n`); any nonzero value reads as 1.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct Sensors {
    /// Control steps since the episode began.
    pub step: u64,
    /// Roll (rad).
    pub roll_rad: f64,
    /// Pitch (rad).
    pub pitch_rad: f64,
    /// Yaw (rad).
    pub yaw_rad: f64,
    /// Angular velocity, base frame (rad/s).
    pub omega_f_base: [f64; 3],
    /// Angular acceleration, base frame (rad/s²).
    pub alpha_f_base: [f64; 3],
    /// Joint angles (rad).
    pub q_joint: [f64; NUM_JOINTS],
    /// Ground reaction forces, base frame (N).
    pub grf_f_base: [[f64; 3]; NUM_LEGS],
    /// Contact bits.
    pub contact: [u32; NUM_LEGS],
}

/// A sensor field holding NaN or ±∞.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NonFinite {
    /// The field (`imu.roll_rad`, `q_joint`, `grf_f_base`, ...).
    pub field: &'static str,
    /// Index in the field (0 for scalars; `3 · leg + axis` for GRFs).
    pub index: usize,
    /// The value.
    pub value: f64,
}

impl Sensors {
    /// The first field holding NaN or ±∞, in declaration order. Every field is checked, not only
    /// those the observation space reads: a NaN in any sensor means the sensor chain is broken.
    pub fn first_non_finite(&self) -> Option<NonFinite> {
        let scalars = [
            ("imu.roll_rad", self.roll_rad),
            ("imu.pitch_rad", self.pitch_rad),
            ("imu.yaw_rad", self.yaw_rad),
        ];
        for (field, value) in scalars {
            if !value.is_finite() {
                return Some(NonFinite {
                    field,
                    index: 0,
                    value,
                });
            }
        }
        let arrays: [(&'static str, &[f64]); 4] = [
            ("imu.omega_f_base", &self.omega_f_base),
            ("imu.alpha_f_base", &self.alpha_f_base),
            ("q_joint", &self.q_joint),
            ("grf_f_base", self.grf_f_base.as_flattened()),
        ];
        for (field, values) in arrays {
            if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Some(NonFinite {
                    field,
                    index,
                    value,
                });
            }
        }
        None
    }
}

/// An observation: the first `space.dim()` slots of `values` are used, the rest are 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation<R> {
    space: ObservationSpace,
    values: [R; MAX_OBS_DIM],
}

impl<R: Real> Observation<R> {
    /// All-zero observation of `space`.
    pub fn zeros(space: ObservationSpace) -> Self {
        Self {
            space,
            values: [R::ZERO; MAX_OBS_DIM],
        }
    }

    /// Builds o_t from a sensor reading and the gait phases S(t) (`[FL, FR, BL, BR]`).
    pub fn from_sensors(space: ObservationSpace, s: &Sensors, phases: &[R; NUM_LEGS]) -> Self {
        let mut obs = Self::zeros(space);
        let v = &mut obs.values;
        v[0] = R::of(s.roll_rad);
        v[1] = R::of(s.pitch_rad);
        for i in 0..3 {
            v[2 + i] = R::of(s.omega_f_base[i]);
            v[5 + i] = R::of(s.alpha_f_base[i]);
        }
        v[PHASE_OFFSET..PHASE_OFFSET + NUM_LEGS].copy_from_slice(phases);
        match space {
            ObservationSpace::Imu => {}
            ObservationSpace::ImuForce => {
                for (leg, f) in s.grf_f_base.iter().enumerate() {
                    for (axis, &value) in f.iter().enumerate() {
                        v[SENSOR_OFFSET + 3 * leg + axis] = R::of(value);
                    }
                }
            }
            ObservationSpace::ImuContacts => {
                for (leg, &c) in s.contact.iter().enumerate() {
                    v[SENSOR_OFFSET + leg] = if c != 0 { R::ONE } else { R::ZERO };
                }
            }
        }
        obs
    }

    /// The space.
    pub fn space(&self) -> ObservationSpace {
        self.space
    }

    /// The used slots, `space.dim()` long.
    pub fn as_slice(&self) -> &[R] {
        &self.values[..self.space.dim()]
    }
}
