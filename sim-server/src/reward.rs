//! The per-step reward of paper eq. (4) and the fall detector.

use shared_types::config::{FallConfig, RewardConfig};
use shared_types::sample::Imu;

/// `r_t = Δx − w_tilt (|r| + |p|) − w_ω Σ|ω|`, with Δx the base's forward (world +x) progress
/// over the step (m), roll/pitch in rad and ω the base-frame angular velocity (rad/s).
pub fn step_reward(cfg: &RewardConfig, dx_m: f64, imu: &Imu) -> f64 {
    let tilt = imu.roll_rad.abs() + imu.pitch_rad.abs();
    let spin: f64 = imu.omega_f_base.iter().map(|w| w.abs()).sum();
    dx_m - cfg.tilt_weight * tilt - cfg.angular_velocity_weight * spin
}

/// Whether the robot has fallen: its base z axis more than `max_tilt_rad` from world up, or its
/// base origin lower than `min_base_height_m` above the ground under it.
///
/// `base_up_z` is the world z component of the base's z axis (cos of the tilt).
pub fn has_fallen(cfg: &FallConfig, base_up_z: f64, base_height_m: f64) -> bool {
    base_up_z < cfg.max_tilt_rad.cos() || base_height_m < cfg.min_base_height_m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reward_terms() {
        let imu = Imu {
            roll_rad: 0.1,
            pitch_rad: -0.2,
            omega_f_base: [1.0, -1.0, 2.0],
            alpha_f_base: [0.0; 3],
        };
        let r = step_reward(&RewardConfig::default(), 0.003, &imu);
        assert!((r - (0.003 - 10.0 * 0.3 - 0.03 * 4.0)).abs() < 1e-12);
    }

    #[test]
    fn fall_thresholds() {
        let c = FallConfig::default();
        assert!(!has_fallen(&c, 1.0, 0.19));
        assert!(has_fallen(&c, 0.3, 0.19));
        assert!(has_fallen(&c, 1.0, 0.05));
    }
}
