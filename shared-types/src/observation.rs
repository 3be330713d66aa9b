//! The policy's observation spaces (paper §IV).
//!
//! The sim, the trainer and the controller agree here on what each slot of an observation vector
//! holds, so a policy trained on one side reads the same numbers on the other. Every space starts
//! with the same 12 IMU-and-phase slots; the two sensor-augmented spaces append after them:
//!
//! | slots | content | unit | frame |
//! | --- | --- | --- | --- |
//! | 0, 1 | roll r, pitch p | rad | base orientation in world |
//! | 2–4 | angular velocity ω (x, y, z) | rad/s | base |
//! | 5–7 | angular acceleration v (x, y, z) | rad/s² | base |
//! | 8–11 | gait phase S(t) of FL, FR, BL, BR | cycle fraction in [0, 1) | — |
//! | 12–23 (`imu-force`) | GRF of FL, FR, BL, BR, each x, y, z | N | base |
//! | 12–15 (`imu-contacts`) | contact bits of FL, FR, BL, BR | 0 or 1 | — |
//!
//! The gait phase is the controller's own clock (see `policy_runtime::gait`), not a sensor; the
//! observation builder takes it beside the sensor sample.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Largest observation dimension of any space (`imu-force`); builders use `[f64; MAX_OBS_DIM]`
/// stack arrays and a length.
pub const MAX_OBS_DIM: usize = 24;

/// Slots shared by every space: roll, pitch, ω, v, S(t).
pub const IMU_DIM: usize = 12;

/// First slot of the gait phases S(t) (FL, FR, BL, BR follow).
pub const PHASE_OFFSET: usize = 8;

/// First slot after the IMU block, where GRFs or contact bits start.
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

/// One of the paper's three observation spaces (§IV, items 1–3).
///
/// Serialized in kebab-case (`"imu"`, `"imu-force"`, `"imu-contacts"`), the same spelling the
/// CLIs accept through [`FromStr`] and print through [`fmt::Display`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObservationSpace {
    /// `[r, p, ω, v, S(t)]` ∈ R¹², the baseline.
    Imu,
    /// IMU + the 12 base-frame GRF components ∈ R²⁴.
    ImuForce,
    /// IMU + the 4 contact bits ∈ R¹⁶.
    ImuContacts,
}

/// A string that names no observation space.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown observation space '{0}' (expected imu, imu-force or imu-contacts)")]
pub struct UnknownObservationSpace(pub String);

impl ObservationSpace {
    /// All spaces, in the paper's order.
    pub const ALL: [ObservationSpace; 3] = [
        ObservationSpace::Imu,
        ObservationSpace::ImuForce,
        ObservationSpace::ImuContacts,
    ];

    /// The kebab-case name used in files and on command lines.
    pub fn name(self) -> &'static str {
        match self {
            ObservationSpace::Imu => "imu",
            ObservationSpace::ImuForce => "imu-force",
            ObservationSpace::ImuContacts => "imu-contacts",
        }
    }

    /// Number of slots: 12, 24 or 16.
    pub fn dim(self) -> usize {
        self.slot_names().len()
    }

    /// The name of every slot, in order (see the module table).
    pub fn slot_names(self) -> &'static [&'static str] {
        match self {
            ObservationSpace::Imu => &IMU_SLOTS,
            ObservationSpace::ImuForce => &IMU_FORCE_SLOTS,
            ObservationSpace::ImuContacts => &IMU_CONTACTS_SLOTS,
        }
    }

    /// Whether the space holds the 12 GRF components.
    pub fn has_force(self) -> bool {
        self == ObservationSpace::ImuForce
    }

    /// Whether the space holds the 4 contact bits.
    pub fn has_contacts(self) -> bool {
        self == ObservationSpace::ImuContacts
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
            .ok_or_else(|| UnknownObservationSpace(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dims_are_the_papers() {
        assert_eq!(ObservationSpace::Imu.dim(), 12);
        assert_eq!(ObservationSpace::ImuForce.dim(), 24);
        assert_eq!(ObservationSpace::ImuContacts.dim(), 16);
        let max = ObservationSpace::ALL.map(|s| s.dim()).into_iter().max();
        assert_eq!(max, Some(MAX_OBS_DIM));
    }

    #[test]
    fn every_slot_is_named() {
        let imu = [
            "roll", "pitch", "omega_x", "omega_y", "omega_z", "alpha_x", "alpha_y", "alpha_z",
            "phase_FL", "phase_FR", "phase_BL", "phase_BR",
        ];
        let mut force: Vec<String> = imu.iter().map(|s| s.to_string()).collect();
        let mut contacts = force.clone();
        for leg in ["FL", "FR", "BL", "BR"] {
            for axis in ["x", "y", "z"] {
                force.push(format!("grf_{leg}_{axis}"));
            }
            contacts.push(format!("contact_{leg}"));
        }
        assert_eq!(ObservationSpace::Imu.slot_names(), imu);
        assert_eq!(ObservationSpace::ImuForce.slot_names(), force);
        assert_eq!(ObservationSpace::ImuContacts.slot_names(), contacts);
        assert_eq!(
            ObservationSpace::ImuForce.slot_names()[PHASE_OFFSET],
            "phase_FL"
        );
        assert_eq!(
            ObservationSpace::ImuForce.slot_names()[SENSOR_OFFSET],
            "grf_FL_x"
        );
        assert_eq!(
            ObservationSpace::ImuContacts.slot_names()[SENSOR_OFFSET],
            "contact_FL"
        );
    }

    #[test]
    fn names_round_trip_through_serde_and_from_str() {
        for space in ObservationSpace::ALL {
            let json = serde_json::to_string(&space).unwrap();
            assert_eq!(json, format!("\"{}\"", space.name()));
            assert_eq!(
                serde_json::from_str::<ObservationSpace>(&json).unwrap(),
                space
            );
            assert_eq!(space.to_string().parse::<ObservationSpace>(), Ok(space));
        }
        let e = "imu_force".parse::<ObservationSpace>().unwrap_err();
        assert!(e.to_string().contains("imu_force"), "{e}");
        assert!(serde_json::from_str::<ObservationSpace>("\"IMU\"").is_err());
    }
}
