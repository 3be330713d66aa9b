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

pub use quadsim_controller::observation::{
    ObservationSpace, UnknownObservationSpace, IMU_DIM, MAX_OBS_DIM, PHASE_OFFSET, SENSOR_OFFSET,
};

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
