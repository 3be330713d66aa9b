//! The linear policy of paper §IV: `a = θ · normalize(o)`, θ ∈ R^{14×n}, with its online
//! observation normalizer and the scaling that turns the 14 unit-less actions into gait
//! modulations in metres.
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
//!
//! The arithmetic is the controller core's ([`quadsim_controller::policy`]); this module holds
//! what training needs around it: θ of any space in one `Vec`, and the normalizer's running
//! statistics with their merge.

use serde::{Deserialize, Serialize};
use shared_types::observation::{ObservationSpace, MAX_OBS_DIM};

pub use quadsim_controller::policy::{ActionScaling, NUM_ACTIONS};

/// A policy part that does not fit its observation space or holds a bad value.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PolicyError {
    /// θ has the wrong number of values.
    #[error("theta has {got} values but observation space {space} needs 14×{} = {}", .space.dim(), 14 * .space.dim())]
    ThetaShape {
        /// The observation space.
        space: ObservationSpace,
        /// Number of values given.
        got: usize,
    },
    /// The normalizer has the wrong dimension.
    #[error("normalizer has dimension {got} but observation space {space} needs {}", .space.dim())]
    NormalizerShape {
        /// The observation space.
        space: ObservationSpace,
        /// Dimension given.
        got: usize,
    },
    /// A value is NaN, infinite or out of its range.
    #[error("{field}: {reason}")]
    Invalid {
        /// Which value.
        field: &'static str,
        /// What it must be.
        reason: &'static str,
    },
}

/// θ ∈ R^{14×n}, row-major (`theta[row · n + col]`, row = action, col = observation slot).
#[derive(Clone, Debug, PartialEq)]
pub struct LinearPolicy {
    space: ObservationSpace,
    theta: Vec<f64>,
}

impl LinearPolicy {
    /// θ = 0 for `space`.
    pub fn zeros(space: ObservationSpace) -> Self {
        Self {
            space,
            theta: vec![0.0; NUM_ACTIONS * space.dim()],
        }
    }

    /// θ from row-major values; they must be `14 × space.dim()` finite numbers.
    pub fn from_theta(space: ObservationSpace, theta: Vec<f64>) -> Result<Self, PolicyError> {
        check_theta(space, &theta)?;
        Ok(Self { space, theta })
    }

    /// The observation space θ reads.
    pub fn space(&self) -> ObservationSpace {
        self.space
    }

    /// Number of columns n (observation dimension).
    pub fn cols(&self) -> usize {
        self.space.dim()
    }

    /// Row-major θ.
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }

    /// Replaces θ in place without allocating (the trainer perturbs θ every rollout).
    pub fn set_theta(&mut self, theta: &[f64]) -> Result<(), PolicyError> {
        check_theta(self.space, theta)?;
        self.theta.copy_from_slice(theta);
        Ok(())
    }

    /// `out = θ · x` for a normalized observation `x` of length n.
    pub fn act(&self, x: &[f64], out: &mut [f64; NUM_ACTIONS]) {
        let n = self.cols();
        let identity = [0.0; MAX_OBS_DIM];
        quadsim_controller::linear_actions(
            &self.theta,
            &identity[..n],
            &[1.0; MAX_OBS_DIM][..n],
            x,
            out,
        );
    }
}

fn check_theta(space: ObservationSpace, theta: &[f64]) -> Result<(), PolicyError> {
    if theta.len() != NUM_ACTIONS * space.dim() {
        return Err(PolicyError::ThetaShape {
            space,
            got: theta.len(),
        });
    }
    if !theta.iter().all(|t| t.is_finite()) {
        return Err(PolicyError::Invalid {
            field: "theta",
            reason: "every value must be finite",
        });
    }
    Ok(())
}

/// Default ε added to the variance before the square root.
pub const DEFAULT_NORMALIZER_EPSILON: f64 = 1e-8;
/// Default minimum standard deviation used to normalize (units of the slot).
pub const DEFAULT_NORMALIZER_MIN_STD: f64 = 1e-2;

/// Running mean and variance of the observations (Welford's update, Chan's merge), in f64.
///
/// `normalize(o)_i = (o_i − mean_i) / max(√(var_i + epsilon), min_std)` with the population
/// variance `var = m2 / count`, except for the slots marked raw (`raw_slots`, a bit per slot),
/// which pass unchanged (centre 0, divisor 1) while their statistics are still kept: ref. [9]
/// passes the contact bits so ("Don't normalize contacts - must stay 0/1"). The floor `min_std` keeps slots that never change (a contact bit
/// always 1 on flat ground, the phase of a foot sampled at one instant) from dividing by ~0 when
/// they do change later. With no sample yet the mean is 0 and the divisor 1, so
/// `normalize(o) = o`.
///
/// Determinism: [`Normalizer::push`] and [`Normalizer::merge`] are plain f64 arithmetic with no
/// reordering, so the state depends only on the sequence of calls. Callers that gather statistics
/// from several workers merge them in a fixed order (the trainer: direction order, never arrival
/// order); the same sequence of calls gives the same bits.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalizer {
    /// Number of observations seen.
    pub count: u64,
    /// Mean of each slot.
    pub mean: Vec<f64>,
    /// Sum of squared deviations from the mean of each slot (`var = m2 / count`).
    pub m2: Vec<f64>,
    /// ε under the square root.
    pub epsilon: f64,
    /// Floor of the standard deviation.
    pub min_std: f64,
    /// Slots passed raw: bit i set = slot i is not normalized (default none).
    #[serde(default)]
    pub raw_slots: u64,
}

/// Written by hand for one field: `raw_slots` is left out of human-readable formats when 0, so
/// that policy files without raw slots keep the text (and hash) they always had, and always
/// written in binary ones (checkpoints), which read fields by position.
impl Serialize for Normalizer {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let raw = self.raw_slots != 0 || !s.is_human_readable();
        let mut st = s.serialize_struct("Normalizer", 5 + usize::from(raw))?;
        st.serialize_field("count", &self.count)?;
        st.serialize_field("mean", &self.mean)?;
        st.serialize_field("m2", &self.m2)?;
        st.serialize_field("epsilon", &self.epsilon)?;
        st.serialize_field("min_std", &self.min_std)?;
        if raw {
            st.serialize_field("raw_slots", &self.raw_slots)?;
        } else {
            st.skip_field("raw_slots")?;
        }
        st.end()
    }
}

impl Normalizer {
    /// Empty statistics of dimension `dim` with the default ε and floor.
    pub fn new(dim: usize) -> Self {
        Self {
            count: 0,
            mean: vec![0.0; dim],
            m2: vec![0.0; dim],
            epsilon: DEFAULT_NORMALIZER_EPSILON,
            min_std: DEFAULT_NORMALIZER_MIN_STD,
            raw_slots: 0,
        }
    }

    /// This normalizer with the slots of `mask` passed raw.
    pub fn with_raw_slots(mut self, mask: u64) -> Self {
        self.raw_slots = mask;
        self
    }

    /// Whether slot `i` passes raw.
    pub fn is_raw(&self, i: usize) -> bool {
        i < 64 && self.raw_slots >> i & 1 == 1
    }

    /// The centre subtracted from slot `i`: its mean, or 0 for a raw slot.
    pub fn center(&self, i: usize) -> f64 {
        if self.is_raw(i) {
            0.0
        } else {
            self.mean[i]
        }
    }

    /// The centres of every slot, into `out[..dim()]`.
    pub fn centers(&self, out: &mut [f64]) {
        for (i, c) in out.iter_mut().take(self.dim()).enumerate() {
            *c = self.center(i);
        }
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Forgets every sample (keeps ε, floor and the allocation).
    pub fn clear(&mut self) {
        self.count = 0;
        self.mean.fill(0.0);
        self.m2.fill(0.0);
    }

    /// Adds one observation (Welford). `o` must have length `dim()`; extra values are ignored.
    pub fn push(&mut self, o: &[f64]) {
        self.count += 1;
        let n = self.count as f64;
        for ((mean, m2), &x) in self.mean.iter_mut().zip(self.m2.iter_mut()).zip(o) {
            let d = x - *mean;
            *mean += d / n;
            *m2 += d * (x - *mean);
        }
    }

    /// Adds `other`'s samples as if they had been pushed after this one's (Chan et al.). The
    /// result depends on the order of merges; see the type's documentation.
    pub fn merge(&mut self, other: &Normalizer) {
        if other.count == 0 {
            return;
        }
        if self.count == 0 {
            self.count = other.count;
            self.mean.copy_from_slice(&other.mean);
            self.m2.copy_from_slice(&other.m2);
            return;
        }
        let na = self.count as f64;
        let nb = other.count as f64;
        let n = na + nb;
        for i in 0..self.mean.len() {
            let d = other.mean[i] - self.mean[i];
            self.mean[i] += d * (nb / n);
            self.m2[i] += other.m2[i] + d * d * (na * nb / n);
        }
        self.count += other.count;
    }

    /// Population variance of slot `i` (0 with fewer than one sample).
    pub fn variance(&self, i: usize) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.m2[i] / self.count as f64
        }
    }

    /// The divisor used for slot `i` ([`quadsim_controller::normalizer_std`]; 1 for a raw slot).
    pub fn std(&self, i: usize) -> f64 {
        if self.is_raw(i) {
            return 1.0;
        }
        quadsim_controller::normalizer_std(self.count, self.variance(i), self.epsilon, self.min_std)
    }

    /// The divisors of every slot, into `out[..dim()]`.
    pub fn stds(&self, out: &mut [f64]) {
        for (i, s) in out.iter_mut().take(self.dim()).enumerate() {
            *s = self.std(i);
        }
    }

    /// Writes `normalize(o)` into `out[..dim()]`.
    pub fn normalize(&self, o: &[f64], out: &mut [f64]) {
        for (i, (x, y)) in o.iter().zip(out.iter_mut()).take(self.dim()).enumerate() {
            *y = (x - self.center(i)) / self.std(i);
        }
    }

    /// Checks dimension and finiteness against `space`.
    pub fn validate(&self, space: ObservationSpace) -> Result<(), PolicyError> {
        // The length that differs is the one reported: a `max` of the two named the right
        // dimension when only one of them was short.
        for len in [self.mean.len(), self.m2.len()] {
            if len != space.dim() {
                return Err(PolicyError::NormalizerShape { space, got: len });
            }
        }
        if !self.mean.iter().chain(&self.m2).all(|v| v.is_finite()) {
            return Err(PolicyError::Invalid {
                field: "normalizer",
                reason: "mean and m2 must be finite",
            });
        }
        if self.m2.iter().any(|&v| v < 0.0) {
            return Err(PolicyError::Invalid {
                field: "normalizer.m2",
                reason: "must be ≥ 0",
            });
        }
        if !(self.epsilon.is_finite() && self.epsilon >= 0.0) {
            return Err(PolicyError::Invalid {
                field: "normalizer.epsilon",
                reason: "must be finite and ≥ 0",
            });
        }
        if !(self.min_std.is_finite() && self.min_std > 0.0) {
            return Err(PolicyError::Invalid {
                field: "normalizer.min_std",
                reason: "must be finite and > 0",
            });
        }
        if space.dim() < 64 && self.raw_slots >> space.dim() != 0 {
            return Err(PolicyError::Invalid {
                field: "normalizer.raw_slots",
                reason: "marks a slot beyond the observation space",
            });
        }
        Ok(())
    }
}

/// Checks that every action range is finite and ≥ 0.
pub fn validate_scaling(scaling: &ActionScaling) -> Result<(), PolicyError> {
    if scaling.is_valid() {
        Ok(())
    } else {
        Err(PolicyError::Invalid {
            field: "action_scaling",
            reason: "every range must be finite and ≥ 0",
        })
    }
}

/// θ, the normalizer and the action scaling: everything the controller needs besides the gait.
#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    /// θ.
    pub linear: LinearPolicy,
    /// Observation statistics used to normalize (frozen while the controller runs).
    pub normalizer: Normalizer,
    /// Action scaling.
    pub scaling: ActionScaling,
}

impl Policy {
    /// θ = 0, empty normalizer, default scaling: the open-loop gait.
    pub fn zero(space: ObservationSpace) -> Self {
        Self {
            linear: LinearPolicy::zeros(space),
            normalizer: Normalizer::new(space.dim()),
            scaling: ActionScaling::default(),
        }
    }

    /// Assembles and validates the parts.
    pub fn new(
        linear: LinearPolicy,
        normalizer: Normalizer,
        scaling: ActionScaling,
    ) -> Result<Self, PolicyError> {
        normalizer.validate(linear.space())?;
        validate_scaling(&scaling)?;
        Ok(Self {
            linear,
            normalizer,
            scaling,
        })
    }

    /// The observation space.
    pub fn space(&self) -> ObservationSpace {
        self.linear.space()
    }

    /// Raw actions `θ · normalize(o)` for an observation of the policy's space (no
    /// allocation): the controller core's arithmetic, so the same bits as the controller's.
    pub fn raw_actions(&self, o: &[f64], out: &mut [f64; NUM_ACTIONS]) {
        let n = self.linear.cols();
        let mut std = [1.0; MAX_OBS_DIM];
        self.normalizer.stds(&mut std[..n]);
        let mut center = [0.0; MAX_OBS_DIM];
        self.normalizer.centers(&mut center[..n]);
        quadsim_controller::linear_actions(self.linear.theta(), &center[..n], &std[..n], o, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::{BezierGait, GaitConfig};
    use quadsim_controller::policy::{ScaledActions, Scaling};

    fn scale(s: &ActionScaling, raw: &[f64; NUM_ACTIONS], gait: &GaitConfig) -> ScaledActions<f64> {
        let nominal = BezierGait::new(gait).unwrap().nominal_shape();
        Scaling::new(s).apply(raw, &nominal, 0, [0.0; 2])
    }

    /// A deterministic, badly-centred sequence (offset 1e3 tests the conditioning of the update).
    fn samples(n: usize, dim: usize, seed: u64) -> Vec<Vec<f64>> {
        let mut state = seed;
        (0..n)
            .map(|_| {
                (0..dim)
                    .map(|i| {
                        state = state
                            .wrapping_mul(6_364_136_223_846_793_005)
                            .wrapping_add(1_442_695_040_888_963_407);
                        let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                        1e3 * (i as f64) + (u - 0.5) * (1.0 + i as f64)
                    })
                    .collect()
            })
            .collect()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300)
    }

    #[test]
    fn raw_slots_pass_unchanged_and_keep_their_statistics() {
        let space = ObservationSpace::ImuContacts;
        let mut n = Normalizer::new(space.dim()).with_raw_slots(0b1111 << 12);
        for s in samples(50, space.dim(), 3) {
            n.push(&s);
        }
        assert!(n.variance(13) > 0.0, "statistics are still kept");
        let o: Vec<f64> = (0..space.dim()).map(|i| i as f64 * 0.5).collect();
        let mut x = vec![0.0; space.dim()];
        n.normalize(&o, &mut x);
        for i in 0..space.dim() {
            if i >= 12 {
                assert_eq!(x[i], o[i], "slot {i} raw");
                assert_eq!((n.center(i), n.std(i)), (0.0, 1.0));
            } else {
                assert_eq!(x[i], (o[i] - n.mean[i]) / n.std(i), "slot {i} normalized");
            }
        }
        // The policy's arithmetic sees the same: θ = unit rows on slots 3 and 14.
        let mut theta = vec![0.0; NUM_ACTIONS * space.dim()];
        theta[3] = 1.0;
        theta[space.dim() + 14] = 1.0;
        let p = Policy::new(
            LinearPolicy::from_theta(space, theta).unwrap(),
            n.clone(),
            ActionScaling::default(),
        )
        .unwrap();
        let mut a = [0.0; NUM_ACTIONS];
        p.raw_actions(&o, &mut a);
        assert_eq!(a[0], x[3]);
        assert_eq!(a[1], o[14]);
        // JSON: written when set, absent (old files unchanged) when not.
        let json = serde_json::to_string(&n).unwrap();
        assert!(json.contains("\"raw_slots\":61440"), "{json}");
        assert_eq!(serde_json::from_str::<Normalizer>(&json).unwrap(), n);
        let plain = serde_json::to_string(&Normalizer::new(4)).unwrap();
        assert!(!plain.contains("raw_slots"), "{plain}");
        // A slot beyond the space is refused.
        let bad = Normalizer::new(12).with_raw_slots(1 << 12);
        assert!(bad.validate(ObservationSpace::Imu).is_err());
    }

    #[test]
    fn merge_equals_pushing_in_order() {
        let xs = samples(1000, 5, 7);
        let mut all = Normalizer::new(5);
        xs.iter().for_each(|x| all.push(x));
        let mut a = Normalizer::new(5);
        let mut b = Normalizer::new(5);
        let mut c = Normalizer::new(5);
        xs[..300].iter().for_each(|x| a.push(x));
        xs[300..301].iter().for_each(|x| b.push(x));
        xs[301..].iter().for_each(|x| c.push(x));
        let mut merged = Normalizer::new(5);
        merged.merge(&a);
        merged.merge(&b);
        merged.merge(&c);
        merged.merge(&Normalizer::new(5));
        assert_eq!(merged.count, all.count);
        for i in 0..5 {
            assert!(close(merged.mean[i], all.mean[i]), "mean {i}");
            assert!(close(merged.variance(i), all.variance(i)), "var {i}");
        }
    }

    /// Known numbers (from cargo-mutants: the tests above compare two variances, so a wrong
    /// variance formula passed them): slot 0 sees 1, 3, 5, 7 (mean 4, population variance 5),
    /// slot 1 sees 2, 2, 2, 4 (mean 2.5, variance 0.75); the divisor is sqrt(variance + ε).
    #[test]
    fn variance_and_normalize_match_hand_computed_values() {
        let mut n = Normalizer::new(2);
        for x in [[1.0, 2.0], [3.0, 2.0], [5.0, 2.0], [7.0, 4.0]] {
            n.push(&x);
        }
        assert_eq!((n.variance(0), n.variance(1)), (5.0, 0.75));
        let eps = DEFAULT_NORMALIZER_EPSILON;
        assert_eq!(n.std(0), (5.0 + eps).sqrt());
        let mut out = [0.0; 2];
        n.normalize(&[9.0, 1.0], &mut out);
        assert!(close(out[0], 5.0 / (5.0 + eps).sqrt()), "{out:?}");
        assert!(close(out[1], -1.5 / (0.75 + eps).sqrt()), "{out:?}");
        assert_eq!(Normalizer::new(2).variance(1), 0.0, "no samples: 0");
    }

    #[test]
    fn same_sequence_gives_identical_bits() {
        let run = || {
            let mut parts = Vec::new();
            for (k, chunk) in samples(500, 4, 3).chunks(37).enumerate() {
                let mut n = Normalizer::new(4);
                chunk.iter().for_each(|x| n.push(x));
                if k % 2 == 0 {
                    n.push(&[1.0, 2.0, 3.0, 4.0]);
                }
                parts.push(n);
            }
            let mut total = Normalizer::new(4);
            parts.iter().for_each(|p| total.merge(p));
            total
        };
        let (a, b) = (run(), run());
        let bits = |n: &Normalizer| -> Vec<u64> {
            n.mean.iter().chain(&n.m2).map(|v| v.to_bits()).collect()
        };
        assert_eq!(bits(&a), bits(&b));
        assert_eq!(a.count, b.count);
    }

    #[test]
    fn constant_slot_is_floored_and_empty_normalizer_is_identity() {
        let mut n = Normalizer::new(2);
        let mut out = [0.0; 2];
        n.normalize(&[3.0, -4.0], &mut out);
        assert_eq!(out, [3.0, -4.0]);
        for k in 0..10 {
            n.push(&[1.0, k as f64]);
        }
        assert_eq!(n.std(0), DEFAULT_NORMALIZER_MIN_STD);
        n.normalize(&[0.0, 4.5], &mut out);
        assert!((out[0] + 1.0 / DEFAULT_NORMALIZER_MIN_STD).abs() < 1e-9);
        assert!(out[1].abs() < 1e-12);
    }

    /// Each rule of `validate` on its own (from cargo-mutants: a normalizer with only `m2` the
    /// wrong length, a negative ε, and `min_std` = 0 or < 0 had passed every test; a short
    /// `mean` was reported with the dimension the space needs).
    #[test]
    fn validate_refuses_each_bad_field_alone() {
        let space = ObservationSpace::Imu;
        let good = Normalizer::new(space.dim());
        assert!(good.validate(space).is_ok());
        let refused = |change: fn(&mut Normalizer)| {
            let mut n = good.clone();
            change(&mut n);
            n.validate(space).unwrap_err().to_string()
        };
        assert_eq!(
            refused(|n| n.m2.push(0.0)),
            "normalizer has dimension 13 but observation space imu needs 12"
        );
        assert_eq!(
            refused(|n| {
                n.mean.pop();
            }),
            "normalizer has dimension 11 but observation space imu needs 12"
        );
        assert!(refused(|n| n.m2[0] = f64::NAN).contains("finite"));
        assert!(refused(|n| n.m2[0] = -1e-9).contains("normalizer.m2"));
        for epsilon in [-1e-9, f64::INFINITY, f64::NAN] {
            let mut n = good.clone();
            n.epsilon = epsilon;
            let e = n.validate(space).unwrap_err().to_string();
            assert!(e.contains("normalizer.epsilon"), "ε = {epsilon}: {e}");
        }
        for min_std in [0.0, -1e-3, f64::INFINITY, f64::NAN] {
            let mut n = good.clone();
            n.min_std = min_std;
            let e = n.validate(space).unwrap_err().to_string();
            assert!(e.contains("normalizer.min_std"), "min_std = {min_std}: {e}");
        }
        let mut n = good.clone();
        n.epsilon = 0.0;
        assert!(n.validate(space).is_ok(), "ε = 0 is allowed");
    }

    #[test]
    fn zero_theta_gives_the_nominal_gait() {
        for space in ObservationSpace::ALL {
            let p = Policy::zero(space);
            let mut raw = [1.0; NUM_ACTIONS];
            p.raw_actions(&[5.0; MAX_OBS_DIM][..space.dim()], &mut raw);
            assert_eq!(raw, [0.0; NUM_ACTIONS]);
            let gait = GaitConfig::default();
            let s = scale(&p.scaling, &raw, &gait);
            assert_eq!(s.shape.clearance_height_m, gait.clearance_height_m);
            assert_eq!(s.shape.penetration_depth_m, gait.penetration_depth_m);
            assert_eq!(s.residual_f_base, [[0.0; 3]; 4]);
            assert_eq!(s.clipped, 0);
        }
    }

    #[test]
    fn actions_are_clipped_to_their_ranges() {
        let scaling = ActionScaling::default();
        let gait = GaitConfig::default();
        let mut raw = [0.0; NUM_ACTIONS];
        raw[0] = 5.0;
        raw[1] = -5.0;
        raw[2] = 0.5;
        raw[NUM_ACTIONS - 1] = -3.0;
        let s = scale(&scaling, &raw, &gait);
        assert_eq!(s.clipped, 3);
        assert!((s.shape.clearance_height_m - 0.06).abs() < 1e-15);
        assert_eq!(s.shape.penetration_depth_m, 0.0);
        assert!((s.residual_f_base[0][0] - 0.015).abs() < 1e-15);
        assert_eq!(s.residual_f_base[3][2], -0.02);
    }

    #[test]
    fn theta_row_major_and_shape_checked() {
        let space = ObservationSpace::Imu;
        let mut theta = vec![0.0; 14 * 12];
        theta[12 + 3] = 2.0; // row 1 (penetration), column 3 (omega_y)
        let p = LinearPolicy::from_theta(space, theta).unwrap();
        let mut x = [0.0; 12];
        x[3] = 0.25;
        let mut out = [0.0; NUM_ACTIONS];
        p.act(&x, &mut out);
        assert_eq!(out[1], 0.5);
        assert_eq!(out.iter().filter(|&&a| a != 0.0).count(), 1);
        let e = LinearPolicy::from_theta(ObservationSpace::ImuForce, vec![0.0; 168]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "theta has 168 values but observation space imu-force needs 14×24 = 336"
        );
        let e = LinearPolicy::from_theta(space, vec![f64::NAN; 168]).unwrap_err();
        assert!(matches!(e, PolicyError::Invalid { field: "theta", .. }));
    }
}
