//! The scalar the controller computes in, `f64` (what trained) or `f32` (for single-precision
//! microcontrollers), and the one place its transcendental functions come from: `libm`, so
//! the results do not depend on the platform's C library or on `std`.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// A floating-point scalar with the operations the controller uses.
pub trait Real:
    Copy
    + Debug
    + Default
    + PartialEq
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// π.
    const PI: Self;
    /// The nearest value to `x` (exact for `f64`, rounded to nearest for `f32`).
    fn of(x: f64) -> Self;
    /// As `f64` (exact).
    fn wide(self) -> f64;
    /// sin x (x in rad).
    fn sin(self) -> Self;
    /// cos x (x in rad).
    fn cos(self) -> Self;
    /// atan2(self, x) in (−π, π].
    fn atan2(self, x: Self) -> Self;
    /// acos x in [0, π].
    fn acos(self) -> Self;
    /// √x.
    fn sqrt(self) -> Self;
    /// √(x² + y²) without undue overflow.
    fn hypot(self, y: Self) -> Self;
    /// tanh x in (−1, 1).
    fn tanh(self) -> Self;
    /// |x|.
    fn abs(self) -> Self;
    /// The remainder of `self / y` with the sign of `self` (C's `fmod`).
    fn fmod(self, y: Self) -> Self;
    /// Neither NaN nor ±∞.
    fn is_finite(self) -> bool;
    /// NaN.
    fn is_nan(self) -> bool;
    /// 1 with the sign bit of `self`, like `f64::signum` for numbers.
    fn signum(self) -> Self;

    /// The larger of the two; `other` if `self` is NaN.
    #[inline]
    fn max(self, other: Self) -> Self {
        if self >= other || other.is_nan() {
            self
        } else {
            other
        }
    }
    /// The smaller of the two; `other` if `self` is NaN.
    #[inline]
    fn min(self, other: Self) -> Self {
        if self <= other || other.is_nan() {
            self
        } else {
            other
        }
    }
    /// `self` limited to `[lo, hi]` (`lo ≤ hi`).
    #[inline]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        if self < lo {
            lo
        } else if self > hi {
            hi
        } else {
            self
        }
    }
    /// `self mod y` in `[0, |y|)` (Euclidean), like `f64::rem_euclid`.
    #[inline]
    fn rem_euclid(self, y: Self) -> Self {
        let r = self.fmod(y);
        if r < Self::ZERO {
            r + y.abs()
        } else {
            r
        }
    }
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const PI: Self = core::f64::consts::PI;
    #[inline]
    fn of(x: f64) -> Self {
        x
    }
    #[inline]
    fn wide(self) -> f64 {
        self
    }
    #[inline]
    fn sin(self) -> Self {
        libm::sin(self)
    }
    #[inline]
    fn cos(self) -> Self {
        libm::cos(self)
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        libm::atan2(self, x)
    }
    #[inline]
    fn acos(self) -> Self {
        libm::acos(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        libm::sqrt(self)
    }
    #[inline]
    fn hypot(self, y: Self) -> Self {
        libm::hypot(self, y)
    }
    #[inline]
    fn tanh(self) -> Self {
        libm::tanh(self)
    }
    #[inline]
    fn abs(self) -> Self {
        libm::fabs(self)
    }
    #[inline]
    fn fmod(self, y: Self) -> Self {
        libm::fmod(self, y)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline]
    fn signum(self) -> Self {
        libm::copysign(1.0, self)
    }
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const PI: Self = core::f32::consts::PI;
    #[inline]
    fn of(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn wide(self) -> f64 {
        f64::from(self)
    }
    #[inline]
    fn sin(self) -> Self {
        libm::sinf(self)
    }
    #[inline]
    fn cos(self) -> Self {
        libm::cosf(self)
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        libm::atan2f(self, x)
    }
    #[inline]
    fn acos(self) -> Self {
        libm::acosf(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        libm::sqrtf(self)
    }
    #[inline]
    fn hypot(self, y: Self) -> Self {
        libm::hypotf(self, y)
    }
    #[inline]
    fn tanh(self) -> Self {
        libm::tanhf(self)
    }
    #[inline]
    fn abs(self) -> Self {
        libm::fabsf(self)
    }
    #[inline]
    fn fmod(self, y: Self) -> Self {
        libm::fmodf(self, y)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    #[inline]
    fn is_nan(self) -> bool {
        f32::is_nan(self)
    }
    #[inline]
    fn signum(self) -> Self {
        libm::copysignf(1.0, self)
    }
}
