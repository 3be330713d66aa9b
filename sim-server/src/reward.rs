//! The per-step reward of paper eq. (4) and the fall detector.

use shared_types::config::{FallConfig, ForwardTerm, RateAxes, RewardConfig};
use shared_types::sample::Imu;

/// `r_t = w_fwd · forward − w_tilt (|r| + |p|) − w_ω Σ|ω|` ([`RewardConfig`]).
///
/// `x_m`, `x_prev_m` and `x_start_m` are the base origin's world x now, one control step ago
/// and at reset (m); the forward term is `x − x_start` ([`ForwardTerm::Displacement`]) or
/// `x − x_prev` ([`ForwardTerm::Step`]). Roll and pitch in rad, ω the base-frame angular
/// velocity (rad/s), summed over x, y (and z with [`RateAxes::Xyz`]).
pub fn step_reward(cfg: &RewardConfig, x_m: f64, x_prev_m: f64, x_start_m: f64, imu: &Imu) -> f64 {
    let forward = match cfg.forward_term {
        ForwardTerm::Displacement => x_m - x_start_m,
        ForwardTerm::Step => x_m - x_prev_m,
    };
    let tilt = imu.roll_rad.abs() + imu.pitch_rad.abs();
    let [wx, wy, wz] = imu.omega_f_base;
    let spin = wx.abs()
        + wy.abs()
        + match cfg.rate_axes {
            RateAxes::Xy => 0.0,
            RateAxes::Xyz => wz.abs(),
        };
    cfg.forward_weight * forward - cfg.tilt_weight * tilt - cfg.angular_velocity_weight * spin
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
            ..Imu::default()
        };
        // As printed: Δx over the step, all three rates.
        let printed = RewardConfig::as_printed();
        let r = step_reward(&printed, 1.503, 1.5, 0.0, &imu);
        assert!((r - (0.003 - 10.0 * 0.3 - 0.03 * 4.0)).abs() < 1e-12, "{r}");
        // Ref. [9]: displacement from the start, roll and pitch rates only.
        let r = step_reward(&RewardConfig::default(), 1.503, 1.5, 0.5, &imu);
        assert!((r - (1.003 - 10.0 * 0.3 - 0.03 * 2.0)).abs() < 1e-12, "{r}");
        let weighted = RewardConfig {
            forward_weight: 2.0,
            ..RewardConfig::default()
        };
        let r = step_reward(&weighted, 1.503, 1.5, 0.5, &imu);
        assert!((r - (2.006 - 10.0 * 0.3 - 0.03 * 2.0)).abs() < 1e-12, "{r}");
    }

    #[test]
    fn fall_thresholds() {
        let c = FallConfig::default();
        assert!(!has_fallen(&c, 1.0, 0.19));
        assert!(has_fallen(&c, 0.3, 0.19));
        assert!(has_fallen(&c, 1.0, 0.05));
        // The thresholds themselves are not a fall ("more than", "lower than"); the next
        // float beyond each is.
        let at_tilt = c.max_tilt_rad.cos();
        assert!(!has_fallen(&c, at_tilt, 0.19));
        assert!(has_fallen(&c, at_tilt.next_down(), 0.19));
        assert!(!has_fallen(&c, 1.0, c.min_base_height_m));
        assert!(has_fallen(&c, 1.0, c.min_base_height_m.next_down()));
    }
}
