//! The observation vector o_t of paper §IV, in the slot order of [`shared_types::observation`]
//! (roll, pitch, ω, α, S(t), then GRFs or contact bits): the controller core's
//! ([`quadsim_controller::observation`]) in f64, built from a sample's
//! [`shared_types::sample::SensorSample::sensors`]. Stack storage, so building never allocates.

/// An observation in f64: the first `space.dim()` slots are used, the rest are 0.
pub type Observation = quadsim_controller::Observation<f64>;

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::observation::ObservationSpace;
    use shared_types::sample::SensorSample;

    fn sample() -> SensorSample {
        let mut s = SensorSample::default();
        s.imu.roll_rad = 0.1;
        s.imu.pitch_rad = -0.2;
        s.imu.omega_f_base = [1.0, 2.0, 3.0];
        s.imu.alpha_f_base = [4.0, 5.0, 6.0];
        for leg in 0..4 {
            s.grf_f_base[leg] = [10.0 * leg as f64, 10.0 * leg as f64 + 1.0, 7.0 + leg as f64];
        }
        s.contact = [1, 0, 1, 0];
        s
    }

    #[test]
    fn slots_hold_what_their_names_say() {
        let phases = [0.0, 0.5, 0.5, 0.25];
        let s = sample();
        for space in ObservationSpace::ALL {
            let o = Observation::from_sensors(space, &s.sensors(), &phases);
            let names = space.slot_names();
            assert_eq!(o.as_slice().len(), names.len());
            for (name, &value) in names.iter().zip(o.as_slice()) {
                let want = match *name {
                    "roll" => 0.1,
                    "pitch" => -0.2,
                    "omega_x" => 1.0,
                    "omega_y" => 2.0,
                    "omega_z" => 3.0,
                    "alpha_x" => 4.0,
                    "alpha_y" => 5.0,
                    "alpha_z" => 6.0,
                    "phase_FL" => 0.0,
                    "phase_FR" => 0.5,
                    "phase_BL" => 0.5,
                    "phase_BR" => 0.25,
                    "grf_FR_x" => 10.0,
                    "grf_BL_y" => 21.0,
                    "grf_BR_z" => 10.0,
                    "contact_FL" | "contact_BL" => 1.0,
                    "contact_FR" | "contact_BR" => 0.0,
                    other => {
                        let leg = ["FL", "FR", "BL", "BR"]
                            .iter()
                            .position(|l| other.contains(l))
                            .unwrap();
                        let axis = ["x", "y", "z"]
                            .iter()
                            .position(|a| other.ends_with(a))
                            .unwrap();
                        s.grf_f_base[leg][axis]
                    }
                };
                assert_eq!(value, want, "{space} {name}");
            }
        }
    }
}
