//! The linear policy of paper §IV, `a = θ · normalize(o)`, θ ∈ R^{14×n}, with the frozen
//! normalization and the scaling that turns the 14 unit-less actions into gait modulations in
//! metres. Fixed-size storage: θ holds up to `14 × MAX_OBS_DIM` values.
//!
//! # Actions
//!
//! | index | action | physical value |
//! | --- | --- | --- |
//! | 0 | clearance height | `gait.clearance_height_m + clip(a0, −1, 1) · clearance_range_m`, ≥ 0 |
//! | 1 | penetration depth | `gait.penetration_depth_m + clip(a1, −1, 1) · penetration_range_m`, ≥ 0 |
//! | 2 + 3k + i | Δ of foot k (FL, FR, BL, BR), axis i (x, y, z) | `clip(a, −1, 1) · residual_range_m[i]` (m, base frame) |
//!
//! θ = 0 gives a = 0, hence exactly the open-loop gait.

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

/// How the 14 unit-less actions become metres (see the module's table).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct ActionScaling {
    /// Clearance height change at |a0| = 1 (m, default 0.02: 0.04 ± 0.02 with the default gait).
    pub clearance_range_m: f64,
    /// Penetration depth change at |a1| = 1 (m, default 0.005: 0.005 ± 0.005).
    pub penetration_range_m: f64,
    /// Foot residual Δ at |a| = 1 along base x, y, z (m, default 0.03, 0.02, 0.02).
    pub residual_range_m: [f64; 3],
}

impl Default for ActionScaling {
    fn default() -> Self {
        Self {
            clearance_range_m: 0.02,
            penetration_range_m: 0.005,
            residual_range_m: [0.03, 0.02, 0.02],
        }
    }
}

impl ActionScaling {
    /// Every range finite and ≥ 0.
    pub fn is_valid(&self) -> bool {
        let ranges = [self.clearance_range_m, self.penetration_range_m];
        ranges
            .iter()
            .chain(&self.residual_range_m)
            .all(|r| r.is_finite() && *r >= 0.0)
    }
}

/// [`ActionScaling`] in the compute precision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scaling<R> {
    clearance_range_m: R,
    penetration_range_m: R,
    residual_range_m: [R; 3],
}

/// The 14 actions turned into gait modulations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaledActions<R> {
    /// Clearance height and penetration depth for the gait (m).
    pub shape: StepShape<R>,
    /// Residual Δ of each foot, base frame (m).
    pub residual_f_base: [[R; 3]; NUM_LEGS],
    /// How many raw actions were outside [−1, 1] and clipped.
    pub clipped: u32,
}

impl<R: Real> Scaling<R> {
    /// The ranges in the compute precision.
    pub fn new(s: &ActionScaling) -> Self {
        Self {
            clearance_range_m: R::of(s.clearance_range_m),
            penetration_range_m: R::of(s.penetration_range_m),
            residual_range_m: s.residual_range_m.map(R::of),
        }
    }

    /// Clips and scales raw actions around the gait's nominal shape.
    pub fn apply(&self, raw: &[R; NUM_ACTIONS], nominal: &StepShape<R>) -> ScaledActions<R> {
        let mut clipped = 0;
        let mut unit = [R::ZERO; NUM_ACTIONS];
        for (u, &a) in unit.iter_mut().zip(raw) {
            if !(a >= -R::ONE && a <= R::ONE) {
                clipped += 1;
            }
            *u = a.clamp(-R::ONE, R::ONE);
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
        }
    }
}
