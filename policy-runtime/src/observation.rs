//! The observation vector o_t of paper §IV, built from one sensor sample and the gait phases,
//! in the slot order of [`shared_types::observation`] (roll, pitch, ω, v, S(t), then GRFs or
//! contact bits). Stack storage (`[f64; MAX_OBS_DIM]`), so building never allocates.

use shared_types::observation::{ObservationSpace, IMU_DIM, MAX_OBS_DIM, PHASE_OFFSET};
use shared_types::sample::SensorSample;
use shared_types::NUM_LEGS;

/// An observation: the first `space.dim()` slots of `values` are used, the rest are 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    space: ObservationSpace,
    values: [f64; MAX_OBS_DIM],
}

impl Observation {
    /// All-zero observation of `space`.
    pub fn zeros(space: ObservationSpace) -> Self {
        Self {
            space,
            values: [0.0; MAX_OBS_DIM],
        }
    }

    /// Builds o_t from a sensor sample and the gait phases S(t) (`[FL, FR, BL, BR]`, cycle
    /// fractions). Units as sensed: rad, rad/s, rad/s² and N, all in the base frame; contact
    /// bits become 0.0 or 1.0 (any nonzero bit reads as 1.0).
    pub fn from_sample(
        space: ObservationSpace,
        sample: &SensorSample,
        phases: &[f64; NUM_LEGS],
    ) -> Self {
        let mut obs = Self::zeros(space);
        obs.fill(sample, phases);
        obs
    }

    /// Overwrites this observation in place (same space) from a sample and the gait phases.
    pub fn fill(&mut self, sample: &SensorSample, phases: &[f64; NUM_LEGS]) {
        let v = &mut self.values;
        let imu = &sample.imu;
        v[0] = imu.roll_rad;
        v[1] = imu.pitch_rad;
        v[2..5].copy_from_slice(&imu.omega_f_base);
        v[5..8].copy_from_slice(&imu.alpha_f_base);
        v[PHASE_OFFSET..PHASE_OFFSET + NUM_LEGS].copy_from_slice(phases);
        match self.space {
            ObservationSpace::Imu => {}
            ObservationSpace::ImuForce => {
                for (leg, f) in sample.grf_f_base.iter().enumerate() {
                    v[IMU_DIM + 3 * leg..IMU_DIM + 3 * leg + 3].copy_from_slice(f);
                }
            }
            ObservationSpace::ImuContacts => {
                for (leg, &c) in sample.contact.iter().enumerate() {
                    v[IMU_DIM + leg] = if c != 0 { 1.0 } else { 0.0 };
                }
            }
        }
    }

    /// The space.
    pub fn space(&self) -> ObservationSpace {
        self.space
    }

    /// The used slots, `space.dim()` long.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.space.dim()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
            let o = Observation::from_sample(space, &s, &phases);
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
