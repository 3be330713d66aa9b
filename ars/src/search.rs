//! Augmented Random Search, V2-t (Mania et al. 2018), as the paper trains its policies.
//!
//! One iteration, from θ and the running observation normalizer N:
//! 1. draw `directions` perturbations δ_k ~ N(0, I) of θ's shape;
//! 2. roll out θ + ν δ_k and θ − ν δ_k (ν = `noise`), every rollout normalizing with the same
//!    frozen N, and collect returns r_k+ and r_k−;
//! 3. keep the `top_b` directions by max(r_k+, r_k−); σ_R = std of their 2b returns;
//! 4. θ ← θ + α / (b σ_R) Σ_k (r_k+ − r_k−) δ_k (α = `step_size`);
//! 5. merge every rollout's observation statistics into N, in (direction, sign) order.
//!
//! Every random draw is keyed by `(base seed, iteration, direction)` (see [`crate::search`]'s
//! seed functions): which worker ran a rollout, when it finished, or whether the run was resumed
//! in between changes nothing. The two rollouts of a direction share their episode seed — the
//! same terrain and dynamics — so that r_k+ − r_k− measures the policy, not the ground.

use policy_runtime::policy::DEFAULT_NORMALIZER_MIN_STD;
use policy_runtime::{ActionScaling, Normalizer, NUM_ACTIONS};
use rand::RngExt;
use rollouts::rollout::EpisodeResult;
use serde::{Deserialize, Serialize};
use shared_types::observation::ObservationSpace;
use shared_types::scenario::{DynamicsRandomization, Terrain};
use shared_types::seed::{self, Stream};

/// How a training rollout that fell is scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum FallScoring {
    /// The paper's: the reward sum divided by the steps the episode ran, whether it fell or
    /// not ("reduces the penalty for abrupt failures following an otherwise successful run").
    PerStepRun,
    /// The steps a fallen episode did not run (up to the horizon) each score the reward of the
    /// step that fell — the robot lying where it fell — and the sum is divided by the horizon.
    /// A fall then costs what lying there for the rest of the episode would (tilt ≥ the fall
    /// threshold: ≈ −10 per step), while "further before the fall" still beats "less far"
    /// under the displacement reward. The default (reasoned in `docs/training.md`; not
    /// measured against `PerStepRun` by a training run).
    #[default]
    HoldLast,
}

impl FallScoring {
    /// The training score of an episode with a horizon of `horizon_steps`.
    pub fn score(self, r: &EpisodeResult, horizon_steps: u64) -> f64 {
        match self {
            FallScoring::HoldLast if r.fallen && horizon_steps > r.steps && r.steps > 0 => {
                let ran = r.steps as f64;
                let missing = (horizon_steps - r.steps) as f64;
                (r.return_per_step * ran + missing * r.last_reward) / horizon_steps as f64
            }
            _ => r.return_per_step,
        }
    }
}

fn default_min_std() -> f64 {
    DEFAULT_NORMALIZER_MIN_STD
}

/// ARS hyperparameters (paper §IV defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArsConfig {
    /// Observation space of the policy.
    pub obs: ObservationSpace,
    /// Perturbation directions per iteration (paper 16).
    pub directions: usize,
    /// Directions kept for the update (paper 16: all).
    pub top_b: usize,
    /// Step size α (paper 0.03).
    pub step_size: f64,
    /// Exploration noise ν (paper 0.05).
    pub noise: f64,
    /// Control steps per training episode (paper 5000 = 50 s).
    pub episode_steps: u64,
    /// Training terrain (default `rough:0.104`, the paper's 0.104 m; see `docs/training.md`
    /// for why the bilinear heightfield and not ref. [9]'s blocks).
    pub terrain: Terrain,
    /// Evaluation episodes per iteration, each on its own fixed seed (default 4): the curve's
    /// evaluation figures and the choice of the best iteration are their mean.
    pub eval_episodes: usize,
    /// Randomize masses and friction per episode (paper: yes).
    pub randomize_dynamics: bool,
    /// The ranges of the randomization, when on (default: masses ×[0.8, 1.2], friction
    /// 0.6–1.0; ref. [9]: friction 0.8–1.5).
    #[serde(default)]
    pub dynamics: DynamicsRandomization,
    /// How the policy's actions become gait modulations, and the pipeline in front (default:
    /// clip, no filter, no muted start; [`ActionScaling::ref9`] is ref. [9]'s). The trained
    /// policy files carry it.
    #[serde(default)]
    pub action_scaling: ActionScaling,
    /// Pass the contact bits to the policy raw (0 / 1), not normalized, as ref. [9] does
    /// (default false: every slot normalized). Only the imu-contacts space has them.
    #[serde(default)]
    pub raw_contacts: bool,
    /// The normalizer's floor on a slot's standard deviation (default 0.01, the unit of the
    /// slot; ref. [9] floors the variance at 1e-2, i.e. the std at 0.1).
    #[serde(default = "default_min_std")]
    pub normalizer_min_std: f64,
    /// How a rollout that fell is scored (default [`FallScoring::HoldLast`]).
    pub fall_scoring: FallScoring,
    /// Base seed.
    pub seed: u64,
}

impl Default for ArsConfig {
    fn default() -> Self {
        Self {
            obs: ObservationSpace::ImuContacts,
            directions: 16,
            top_b: 16,
            step_size: 0.03,
            noise: 0.05,
            episode_steps: 5000,
            terrain: Terrain::Rough {
                max_height_m: 0.104,
            },
            eval_episodes: 4,
            randomize_dynamics: true,
            dynamics: DynamicsRandomization::default(),
            action_scaling: ActionScaling::default(),
            raw_contacts: false,
            normalizer_min_std: DEFAULT_NORMALIZER_MIN_STD,
            fall_scoring: FallScoring::HoldLast,
            seed: 0,
        }
    }
}

/// A hyperparameter that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("ARS setting '{field}' = {value}: {reason}")]
pub struct ArsConfigError {
    /// The setting.
    pub field: &'static str,
    /// Its value.
    pub value: String,
    /// Why not.
    pub reason: &'static str,
}

impl ArsConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), ArsConfigError> {
        let bad = |field, value: String, reason| {
            Err(ArsConfigError {
                field,
                value,
                reason,
            })
        };
        if self.directions == 0 {
            return bad("directions", "0".into(), "must be ≥ 1");
        }
        if self.top_b == 0 || self.top_b > self.directions {
            return bad(
                "top_b",
                self.top_b.to_string(),
                "must be within 1..=directions",
            );
        }
        if !(self.step_size.is_finite() && self.step_size > 0.0) {
            return bad("step_size", self.step_size.to_string(), "must be > 0");
        }
        if !(self.noise.is_finite() && self.noise > 0.0) {
            return bad("noise", self.noise.to_string(), "must be > 0");
        }
        if self.episode_steps == 0 {
            return bad("episode_steps", "0".into(), "must be ≥ 1");
        }
        if let Err(reason) = self.terrain.validate() {
            return bad("terrain", self.terrain.to_string(), reason);
        }
        if self.eval_episodes == 0 {
            return bad("eval_episodes", "0".into(), "must be ≥ 1");
        }
        if let Err((field, value, rule)) = self.dynamics.validate() {
            let field = match field {
                "friction_range" => "dynamics.friction_range",
                _ => "dynamics.mass_scale",
            };
            return bad(field, value, rule);
        }
        let s = self.normalizer_min_std;
        if !(s.is_finite() && s > 0.0) {
            return bad(
                "normalizer_min_std",
                s.to_string(),
                "must be finite and > 0",
            );
        }
        if !self.action_scaling.is_valid() {
            return bad(
                "action_scaling",
                format!("{:?}", self.action_scaling),
                "ranges must be finite and ≥ 0, shape_filter_alpha in [0, 1)",
            );
        }
        Ok(())
    }

    /// The normalizer a training starts from: empty, with the contact slots raw if asked for.
    pub fn initial_normalizer(&self) -> Normalizer {
        let n = Normalizer {
            min_std: self.normalizer_min_std,
            ..Normalizer::new(self.obs.dim())
        };
        if self.raw_contacts && self.obs.has_contacts() {
            let first = shared_types::observation::SENSOR_OFFSET;
            let mask = (first..self.obs.dim()).fold(0u64, |m, i| m | 1 << i);
            n.with_raw_slots(mask)
        } else {
            n
        }
    }

    /// Number of θ entries: 14 × observation dimension.
    pub fn theta_len(&self) -> usize {
        NUM_ACTIONS * self.obs.dim()
    }
}

/// Which of a direction's two rollouts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Sign {
    /// θ + ν δ.
    Plus,
    /// θ − ν δ.
    Minus,
}

/// Episode seed of direction `k` of `iteration` (both signs share it).
pub fn direction_episode_seed(base: u64, iteration: u64, direction: u64) -> u64 {
    seed::derive(base, Stream::Scenario, &[iteration, direction])
}

/// Episode seed of evaluation rollout `j` of every iteration: a fixed set of terrains for the
/// whole run, so that the curve's rows differ by the policy alone (the training rollouts never
/// see these seeds, nor does `trainer eval`, whose seeds are keyed by one index).
pub fn evaluation_episode_seed(base: u64, j: u64) -> u64 {
    seed::derive(base, Stream::Scenario, &[u64::MAX, j])
}

/// Standard normal draws by Box–Muller from the direction's ChaCha stream.
pub fn direction_noise(base: u64, iteration: u64, direction: u64, out: &mut [f64]) {
    let mut rng = seed::rng(base, Stream::Exploration, &[iteration, direction]);
    let mut i = 0;
    while i < out.len() {
        // u1 in (0, 1]: ln(u1) is finite.
        let u1: f64 = 1.0 - rng.random_range(0.0..1.0);
        let u2: f64 = rng.random_range(0.0..1.0);
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        out[i] = r * c;
        if i + 1 < out.len() {
            out[i + 1] = r * s;
        }
        i += 2;
    }
}

/// The returns of one direction's pair of rollouts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DirectionReturns {
    /// Return per step of θ + ν δ.
    pub plus: f64,
    /// Return per step of θ − ν δ.
    pub minus: f64,
}

/// What an update did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Std of the kept directions' returns (σ_R).
    pub reward_std: f64,
    /// Mean of all 2 × directions returns.
    pub mean_return: f64,
    /// Max of all returns.
    pub max_return: f64,
}

/// Step 3–4: applies the V2-t update to `theta` in place. `noise[k]` is δ_k.
pub fn update(
    cfg: &ArsConfig,
    theta: &mut [f64],
    noise: &[Vec<f64>],
    returns: &[DirectionReturns],
) -> UpdateStats {
    let n = returns.len();
    let all: Vec<f64> = returns.iter().flat_map(|r| [r.plus, r.minus]).collect();
    let mean_return = all.iter().sum::<f64>() / all.len().max(1) as f64;
    let max_return = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // Rank directions by their better rollout; ties keep direction order (stable sort), so the
    // choice never depends on anything but the returns.
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        let ka = returns[a].plus.max(returns[a].minus);
        let kb = returns[b].plus.max(returns[b].minus);
        kb.total_cmp(&ka)
    });
    let kept = &order[..cfg.top_b.min(n)];
    let kept_returns: Vec<f64> = kept
        .iter()
        .flat_map(|&k| [returns[k].plus, returns[k].minus])
        .collect();
    let m = kept_returns.iter().sum::<f64>() / kept_returns.len() as f64;
    let var =
        kept_returns.iter().map(|r| (r - m) * (r - m)).sum::<f64>() / kept_returns.len() as f64;
    let reward_std = var.sqrt();
    // A flat batch (all returns equal) carries no gradient; guard the division.
    let scale = cfg.step_size / (kept.len() as f64 * reward_std.max(1e-8));
    // Sum in direction order, not rank order, so the floating-point sum is order-fixed.
    let mut kept_sorted = kept.to_vec();
    kept_sorted.sort_unstable();
    for &k in &kept_sorted {
        let w = scale * (returns[k].plus - returns[k].minus);
        for (t, d) in theta.iter_mut().zip(&noise[k]) {
            *t += w * d;
        }
    }
    UpdateStats {
        reward_std,
        mean_return,
        max_return,
    }
}

/// Step 5: merges per-rollout observation statistics into the running normalizer, in the given
/// (direction, sign) order.
pub fn merge_observations(running: &mut Normalizer, batch: &[Normalizer]) {
    for b in batch {
        running.merge(b);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rollouts::rollout::EpisodeEnd;

    /// `steps` steps, fell or not, at `return_per_step`, the last step scoring `last_reward`.
    fn result(steps: u64, fallen: bool, return_per_step: f64, last_reward: f64) -> EpisodeResult {
        rollouts::fixtures::result(0.0, steps, fallen, return_per_step, last_reward)
    }

    #[test]
    fn raw_contacts_mark_the_contact_slots_of_imu_contacts_only() {
        let cfg = |obs| ArsConfig {
            obs,
            raw_contacts: true,
            ..ArsConfig::default()
        };
        assert_eq!(
            cfg(ObservationSpace::ImuContacts)
                .initial_normalizer()
                .raw_slots,
            0b1111 << 12
        );
        assert_eq!(
            cfg(ObservationSpace::ImuForce)
                .initial_normalizer()
                .raw_slots,
            0
        );
        assert_eq!(cfg(ObservationSpace::Imu).initial_normalizer().raw_slots, 0);
        assert_eq!(ArsConfig::default().initial_normalizer().raw_slots, 0);
        let floor = ArsConfig {
            normalizer_min_std: 0.1,
            ..ArsConfig::default()
        };
        assert_eq!(floor.initial_normalizer().min_std, 0.1);
        assert_eq!(ArsConfig::default().initial_normalizer().min_std, 0.01);
        let bad = ArsConfig {
            normalizer_min_std: 0.0,
            ..ArsConfig::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("normalizer_min_std"));
    }

    #[test]
    fn a_fall_scores_its_last_reward_for_the_missing_steps() {
        // 100 steps at −2 per step, then a fall scoring −11: 900 missing steps at −11.
        let fell = result(100, true, -2.0, -11.0);
        let held = FallScoring::HoldLast.score(&fell, 1000);
        assert!((held - (100.0 * -2.0 + 900.0 * -11.0) / 1000.0).abs() < 1e-12);
        // The paper's normalization ignores the fall.
        assert_eq!(FallScoring::PerStepRun.score(&fell, 1000), -2.0);
        // Surviving at −2 per step now beats falling early.
        let lived = result(1000, false, -2.0, -2.0);
        assert!(FallScoring::HoldLast.score(&lived, 1000) > held);
        assert_eq!(FallScoring::HoldLast.score(&lived, 1000), -2.0);
        // Further before the fall is better than less far (displacement reward).
        let far = result(100, true, -1.0, -8.0);
        assert!(FallScoring::HoldLast.score(&far, 1000) > held);
        // An episode that ended early alive (the distance stop) is not a fall: no held steps.
        let mut stopped = result(100, false, -2.0, -11.0);
        stopped.end = EpisodeEnd::Distance;
        assert_eq!(FallScoring::HoldLast.score(&stopped, 1000), -2.0);
    }

    #[test]
    fn step_size_and_noise_must_be_finite_and_positive() {
        for bad in [0.0, -0.01, f64::INFINITY, f64::NAN] {
            let c = ArsConfig {
                step_size: bad,
                ..ArsConfig::default()
            };
            assert_eq!(c.validate().unwrap_err().field, "step_size", "{bad}");
            let c = ArsConfig {
                noise: bad,
                ..ArsConfig::default()
            };
            assert_eq!(c.validate().unwrap_err().field, "noise", "{bad}");
        }
        assert!(ArsConfig::default().validate().is_ok());
    }

    #[test]
    fn odd_length_noise_is_the_even_draw_cut_short() {
        let mut odd = [0.0; 5];
        let mut even = [0.0; 6];
        direction_noise(3, 1, 2, &mut odd);
        direction_noise(3, 1, 2, &mut even);
        assert_eq!(
            odd,
            even[..5],
            "the same stream, the last pair's second value dropped"
        );
    }

    #[test]
    fn noise_is_standard_normal_and_keyed() {
        let mut a = vec![0.0; 20000];
        direction_noise(3, 1, 2, &mut a);
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        let var = a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / a.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
        let mut b = vec![0.0; 20000];
        direction_noise(3, 1, 2, &mut b);
        assert_eq!(a, b);
        direction_noise(3, 1, 3, &mut b);
        assert_ne!(a, b);
    }

    #[test]
    fn update_moves_theta_toward_the_better_side() {
        let cfg = ArsConfig {
            directions: 2,
            top_b: 2,
            ..ArsConfig::default()
        };
        let mut theta = vec![0.0; 2];
        let noise = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
        let returns = [
            DirectionReturns {
                plus: 1.0,
                minus: 0.0,
            },
            DirectionReturns {
                plus: 0.0,
                minus: 1.0,
            },
        ];
        let s = update(&cfg, &mut theta, &noise, &returns);
        assert!(theta[0] > 0.0 && theta[1] < 0.0, "{theta:?}");
        assert!((s.reward_std - 0.5).abs() < 1e-12);
        // The curve's columns: the mean and best of all 2 × 2 returns.
        assert_eq!((s.mean_return, s.max_return), (0.5, 1.0));
        // α / (b σ) (r+ − r−) = 0.03 / (2 · 0.5) · 1.
        assert!((theta[0] - 0.03).abs() < 1e-12);
    }

    #[test]
    fn top_b_keeps_the_best_directions() {
        let cfg = ArsConfig {
            directions: 3,
            top_b: 1,
            ..ArsConfig::default()
        };
        let mut theta = vec![0.0; 3];
        let noise = vec![
            vec![1.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0],
            vec![0.0, 0.0, 1.0],
        ];
        let returns = [
            DirectionReturns {
                plus: 0.1,
                minus: 0.0,
            },
            DirectionReturns {
                plus: 5.0,
                minus: 1.0,
            },
            DirectionReturns {
                plus: 0.2,
                minus: 0.3,
            },
        ];
        update(&cfg, &mut theta, &noise, &returns);
        assert_eq!(theta[0], 0.0);
        assert!(theta[1] > 0.0);
        assert_eq!(theta[2], 0.0);
    }

    #[test]
    fn bad_settings_are_named() {
        let cfg = ArsConfig {
            top_b: 20,
            ..ArsConfig::default()
        };
        let e = cfg.validate().unwrap_err();
        assert_eq!(e.field, "top_b");
    }
}
