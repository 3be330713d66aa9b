//! The linear policy of paper §IV, `a = θ · normalize(o)`, θ ∈ R^{14×n}, with the frozen
//! normalization and the scaling that turns the 14 unit-less actions into gait modulations in
//! metres. Fixed-size storage: θ holds up to `14 × MAX_OBS_DIM` values.
//!
//! # Actions
//!
//! Each raw action `a` is first bounded to a unit action `u ∈ [−1, 1]` by the pipeline's
//! [`Squash`] (`clip(a, −1, 1)` by default, `tanh(a)` as ref. [9]); the two gait-shape
//! actions are then low-pass filtered, `u ← α · u_prev + (1 − α) · u` with
//! `α = shape_filter_alpha` (0 by default: no filter; ref. [9]: 0.7, the residuals unfiltered);
//! and for the first `muted_steps` control steps of an episode every `u` is 0 (the policy is
//! muted while the robot settles; ref. [9]: 21 steps) and so is the filter's memory.
//!
//! | index | action | physical value |
//! | --- | --- | --- |
//! | 0 | clearance height | `gait.clearance_height_m + u0 · clearance_range_m`, ≥ 0 |
//! | 1 | penetration depth | `gait.penetration_depth_m + u1 · penetration_range_m`, ≥ 0 |
//! | 2 + 3k + i | Δ of foot k (FL, FR, BL, BR), axis i (x, y, z) | `u · residual_range_m[i]` (m, base frame) |
//!
//! θ = 0 gives a = 0, hence u = 0 under every pipeline: exactly the open-loop gait.

use crate::gait::StepShape;
use crate::kinematics::NUM_LEGS;
use crate::observation::{ObservationSpace, MAX_OBS_DIM};
use crate::real::Real;

/// Number of actions: clearance, penetration, and Δx, Δy, Δz of four feet.
pub const NUM_ACTIONS: usize = 2 + 3 * NUM_LEGS;
/// The most values θ can hold.
pub const MAX_THETA: usize = NUM_ACTIONS * MAX_OBS_DIM;

/// The divisor the normalizer uses for one slot: `max(√(var + ε), min_std)`, or 1 with no
/// sample yet (`count = 0`), so that `normalize(o) = o`. `var` is the population variance.
pub fn normalizer_std(count: u64, variance: f64, epsilon: f64, min_std: f64) -> f64 {
    if count == 0 {
        1.0
    } else {
        Real::max(Real::sqrt(variance + epsilon), min_std)
    }
}

/// θ, row-major (`theta[row · n + col]`, row = action, col = observation slot), and the
/// per-slot normalization `(o − mean) / std`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearPolicy<R> {
    space: ObservationSpace,
    theta: [R; MAX_THETA],
    mean: [R; MAX_OBS_DIM],
    std: [R; MAX_OBS_DIM],
}

impl<R: Real> LinearPolicy<R> {
    /// θ = 0 and the identity normalization for `space`: the open-loop gait.
    pub fn zeros(space: ObservationSpace) -> Self {
        Self {
            space,
            theta: [R::ZERO; MAX_THETA],
            mean: [R::ZERO; MAX_OBS_DIM],
            std: [R::ONE; MAX_OBS_DIM],
        }
    }

    /// The observation space θ reads.
    pub fn space(&self) -> ObservationSpace {
        self.space
    }

    /// Sets θ from `14 × n` row-major values (`n = space.dim()`); returns false (and changes
    /// nothing) when the length is wrong or a value is not finite.
    pub fn set_theta(&mut self, theta: &[f64]) -> bool {
        let n = self.space.dim();
        if theta.len() != NUM_ACTIONS * n || !theta.iter().all(|t| t.is_finite()) {
            return false;
        }
        for (dst, &src) in self.theta.iter_mut().zip(theta) {
            *dst = R::of(src);
        }
        true
    }

    /// Sets the normalization from per-slot means and divisors (`n` each); returns false (and
    /// changes nothing) when a length is wrong, a value is not finite or a divisor is not > 0.
    pub fn set_normalization(&mut self, mean: &[f64], std: &[f64]) -> bool {
        let n = self.space.dim();
        let ok = mean.len() == n
            && std.len() == n
            && mean.iter().all(|m| m.is_finite())
            && std.iter().all(|s| s.is_finite() && *s > 0.0);
        if !ok {
            return false;
        }
        for i in 0..n {
            self.mean[i] = R::of(mean[i]);
            self.std[i] = R::of(std[i]);
        }
        true
    }

    /// The raw (unclipped) actions `θ · normalize(o)` for an observation of this space.
    pub fn raw_actions(&self, o: &[R], out: &mut [R; NUM_ACTIONS]) {
        let n = self.space.dim();
        linear_actions(
            &self.theta[..NUM_ACTIONS * n],
            &self.mean[..n],
            &self.std[..n],
            o,
            out,
        );
    }
}

/// `out = θ · ((o − mean) / std)` for θ row-major with `mean.len()` columns (the one
/// implementation of the policy's arithmetic: the controller and the host's batch evaluation
/// both call it). Slots past `o.len()` read as 0.
pub fn linear_actions<R: Real>(
    theta: &[R],
    mean: &[R],
    std: &[R],
    o: &[R],
    out: &mut [R; NUM_ACTIONS],
) {
    let n = mean.len().min(MAX_OBS_DIM);
    let mut x = [R::ZERO; MAX_OBS_DIM];
    for i in 0..n.min(o.len()).min(std.len()) {
        x[i] = (o[i] - mean[i]) / std[i];
    }
    if n == 0 {
        out.fill(R::ZERO);
        return;
    }
    for (row, a) in theta.chunks_exact(n).zip(out.iter_mut()) {
        let mut sum = R::ZERO;
        for (t, xi) in row.iter().zip(&x[..n]) {
            sum += *t * *xi;
        }
        *a = sum;
    }
}

/// How a raw action is bounded to [−1, 1].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum Squash {
    /// `clip(a, −1, 1)`: flat beyond |a| = 1 (the default).
    #[default]
    Clip,
    /// `tanh(a)`: smooth everywhere (ref. [9]'s `np.tanh(action)`).
    Tanh,
}

/// How the 14 unit-less actions become metres (see the module's table), and the pipeline in
/// front of the scaling: squash, filter of the gait-shape actions, muted start.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct ActionScaling {
    /// Clearance height change at |u0| = 1 (m, default 0.02: 0.04 ± 0.02 with the default gait).
    pub clearance_range_m: f64,
    /// Penetration depth change at |u1| = 1 (m, default 0.005: 0.005 ± 0.005).
    pub penetration_range_m: f64,
    /// Foot residual Δ at |u| = 1 along base x, y, z (m, default 0.03, 0.02, 0.02; ref. [9]:
    /// 0.03 on each axis).
    pub residual_range_m: [f64; 3],
    /// How raw actions are bounded (default [`Squash::Clip`]).
    pub squash: Squash,
    /// α of the exponential filter on actions 0 and 1, in [0, 1) (default 0: unfiltered).
    pub shape_filter_alpha: f64,
    /// Control steps from an episode's step 0 during which every unit action is 0 (default 0).
    pub muted_steps: u64,
}

impl Default for ActionScaling {
    fn default() -> Self {
        Self {
            clearance_range_m: 0.02,
            penetration_range_m: 0.005,
            residual_range_m: [0.03, 0.02, 0.02],
            squash: Squash::Clip,
            shape_filter_alpha: 0.0,
            muted_steps: 0,
        }
    }
}

impl ActionScaling {
    /// Ref. [9]'s action pipeline (`spot_bullet/src/ars_lib/ars.py`, `_EXPLORE_TG`): tanh, the
    /// 0.7 filter on the two gait-shape actions, the residuals at 0.03 m on every axis, the
    /// policy muted while `timesteps ≤ 20`. The clearance and penetration ranges stay ours
    /// (ref. [9]'s second action drives body height, the paper's drives penetration depth).
    pub fn ref9() -> Self {
        Self {
            residual_range_m: [0.03; 3],
            squash: Squash::Tanh,
            shape_filter_alpha: 0.7,
            muted_steps: 21,
            ..Self::default()
        }
    }

    /// Every range finite and ≥ 0, the filter's α in [0, 1).
    pub fn is_valid(&self) -> bool {
        let ranges = [self.clearance_range_m, self.penetration_range_m];
        ranges
            .iter()
            .chain(&self.residual_range_m)
            .all(|r| r.is_finite() && *r >= 0.0)
            && (0.0..1.0).contains(&self.shape_filter_alpha)
    }
}

/// [`ActionScaling`] in the compute precision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scaling<R> {
    clearance_range_m: R,
    penetration_range_m: R,
    residual_range_m: [R; 3],
    squash: Squash,
    shape_filter_alpha: R,
    muted_steps: u64,
}

/// The 14 actions turned into gait modulations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaledActions<R> {
    /// Clearance height and penetration depth for the gait (m).
    pub shape: StepShape<R>,
    /// Residual Δ of each foot, base frame (m).
    pub residual_f_base: [[R; 3]; NUM_LEGS],
    /// How many raw actions were outside [−1, 1] and clipped (0 under [`Squash::Tanh`]).
    pub clipped: u32,
    /// The filtered unit actions 0 and 1: the filter's memory for the next step.
    pub shape_unit: [R; 2],
}

impl<R: Real> Scaling<R> {
    /// The ranges in the compute precision.
    pub fn new(s: &ActionScaling) -> Self {
        Self {
            clearance_range_m: R::of(s.clearance_range_m),
            penetration_range_m: R::of(s.penetration_range_m),
            residual_range_m: s.residual_range_m.map(R::of),
            squash: s.squash,
            shape_filter_alpha: R::of(s.shape_filter_alpha),
            muted_steps: s.muted_steps,
        }
    }

    /// Squashes, filters and scales raw actions around the gait's nominal shape at an episode's
    /// control step `step`; `prev_shape_unit` is the last step's
    /// [`ScaledActions::shape_unit`] (ignored at step 0, where the filter starts from 0).
    pub fn apply(
        &self,
        raw: &[R; NUM_ACTIONS],
        nominal: &StepShape<R>,
        step: u64,
        prev_shape_unit: [R; 2],
    ) -> ScaledActions<R> {
        let mut clipped = 0;
        let mut unit = [R::ZERO; NUM_ACTIONS];
        if step >= self.muted_steps {
            for (u, &a) in unit.iter_mut().zip(raw) {
                *u = match self.squash {
                    Squash::Clip => {
                        if !(a >= -R::ONE && a <= R::ONE) {
                            clipped += 1;
                        }
                        a.clamp(-R::ONE, R::ONE)
                    }
                    Squash::Tanh => a.tanh(),
                };
            }
            // α = 0 is no filter: u is left as it is, bit for bit.
            if self.shape_filter_alpha != R::ZERO {
                let prev = if step == 0 {
                    [R::ZERO; 2]
                } else {
                    prev_shape_unit
                };
                let alpha = self.shape_filter_alpha;
                for (u, p) in unit[..2].iter_mut().zip(prev) {
                    *u = alpha * p + (R::ONE - alpha) * *u;
                }
            }
        }
        let shape = StepShape {
            clearance_height_m: (nominal.clearance_height_m + unit[0] * self.clearance_range_m)
                .max(R::ZERO),
            penetration_depth_m: (nominal.penetration_depth_m + unit[1] * self.penetration_range_m)
                .max(R::ZERO),
        };
        let mut residual_f_base = [[R::ZERO; 3]; NUM_LEGS];
        for (leg, r) in residual_f_base.iter_mut().enumerate() {
            for (axis, v) in r.iter_mut().enumerate() {
                *v = unit[2 + 3 * leg + axis] * self.residual_range_m[axis];
            }
        }
        ScaledActions {
            shape,
            residual_f_base,
            clipped,
            shape_unit: [unit[0], unit[1]],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nominal() -> StepShape<f64> {
        StepShape {
            clearance_height_m: 0.04,
            penetration_depth_m: 0.005,
        }
    }

    fn raw(v: f64) -> [f64; NUM_ACTIONS] {
        core::array::from_fn(|i| v * (1.0 + i as f64 / 4.0))
    }

    #[test]
    fn the_default_pipeline_clips_and_counts() {
        let s = Scaling::new(&ActionScaling::default());
        let a = s.apply(&raw(0.9), &nominal(), 5, [0.3, 0.3]);
        // 0.9 · (1 + i/4) > 1 from i = 1 on: 13 clipped; u0 = 0.9 unfiltered.
        assert_eq!(a.clipped, 13);
        assert_eq!(a.shape_unit, [0.9, 1.0]);
        assert_eq!(a.shape.clearance_height_m, 0.04 + 0.9 * 0.02);
        assert_eq!(a.residual_f_base[3][2], 0.02);
    }

    #[test]
    fn ref9_squashes_with_tanh_filters_the_shape_pair_and_mutes_the_start() {
        let cfg = ActionScaling::ref9();
        assert!(cfg.is_valid());
        let s = Scaling::new(&cfg);
        let r = raw(0.9);
        // Muted: every unit action 0, the filter's memory 0 whatever it held.
        let m = s.apply(&r, &nominal(), 20, [0.5, 0.5]);
        assert_eq!(m.shape_unit, [0.0, 0.0]);
        assert_eq!(m.shape, nominal());
        assert_eq!(m.residual_f_base, [[0.0; 3]; NUM_LEGS]);
        // The first step after: u = 0.7 · 0 + 0.3 · tanh(a) for the pair, tanh(a) · 0.03 for
        // the residuals, nothing counted as clipped (1 − 0.7 is not 0.3 in f64: written as computed).
        let a = s.apply(&r, &nominal(), 21, m.shape_unit);
        assert_eq!(a.clipped, 0);
        assert_eq!(a.shape_unit[0], 0.7 * 0.0 + (1.0 - 0.7) * libm::tanh(r[0]));
        assert_eq!(a.shape_unit[1], 0.7 * 0.0 + (1.0 - 0.7) * libm::tanh(r[1]));
        assert_eq!(a.residual_f_base[3][2], libm::tanh(r[13]) * 0.03);
        // And the next carries the memory.
        let b = s.apply(&r, &nominal(), 22, a.shape_unit);
        assert_eq!(
            b.shape_unit[0],
            0.7 * a.shape_unit[0] + (1.0 - 0.7) * libm::tanh(r[0])
        );
    }

    #[test]
    fn the_filter_restarts_at_step_0() {
        let cfg = ActionScaling {
            muted_steps: 0,
            ..ActionScaling::ref9()
        };
        let s = Scaling::new(&cfg);
        let a = s.apply(&raw(0.5), &nominal(), 0, [0.9, -0.9]);
        assert_eq!(a.shape_unit[0], 0.7 * 0.0 + (1.0 - 0.7) * libm::tanh(0.5));
    }

    #[test]
    fn theta_zero_is_the_open_loop_under_every_pipeline() {
        for cfg in [ActionScaling::default(), ActionScaling::ref9()] {
            let s = Scaling::new(&cfg);
            for step in [0, 3, 21, 400] {
                let a = s.apply(&[0.0; NUM_ACTIONS], &nominal(), step, [0.0; 2]);
                assert_eq!(a.shape, nominal());
                assert_eq!(a.residual_f_base, [[0.0; 3]; NUM_LEGS]);
            }
        }
    }

    #[test]
    fn an_alpha_outside_0_1_is_invalid() {
        for alpha in [-0.1, 1.0, f64::NAN] {
            let cfg = ActionScaling {
                shape_filter_alpha: alpha,
                ..ActionScaling::ref9()
            };
            assert!(!cfg.is_valid(), "{alpha}");
        }
    }
}
