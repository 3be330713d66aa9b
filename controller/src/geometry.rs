//! Vectors, rotation matrices and rigid poses in 3-D: the few operations the kinematics and
//! the gait need, on plain arrays, in any [`Real`].

use crate::real::Real;
use core::ops::{Add, Div, Mul, Neg, Sub};

/// A 3-vector (a point or a direction; the frame is in the name of the variable holding it).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vec3<R> {
    /// x.
    pub x: R,
    /// y.
    pub y: R,
    /// z.
    pub z: R,
}

impl<R: Real> Vec3<R> {
    /// (x, y, z).
    #[inline]
    pub const fn new(x: R, y: R, z: R) -> Self {
        Self { x, y, z }
    }
    /// The zero vector.
    #[inline]
    pub fn zeros() -> Self {
        Self::new(R::ZERO, R::ZERO, R::ZERO)
    }
    /// From an array `[x, y, z]`.
    #[inline]
    pub fn from_array(a: [R; 3]) -> Self {
        Self::new(a[0], a[1], a[2])
    }
    /// As an array `[x, y, z]`.
    #[inline]
    pub fn to_array(self) -> [R; 3] {
        [self.x, self.y, self.z]
    }
    /// Component `i` (0 = x, 1 = y, 2 = z).
    #[inline]
    pub fn get(&self, i: usize) -> R {
        match i {
            0 => self.x,
            1 => self.y,
            _ => self.z,
        }
    }
    /// Dot product.
    #[inline]
    pub fn dot(&self, o: &Self) -> R {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Cross product `self × o`.
    #[inline]
    pub fn cross(&self, o: &Self) -> Self {
        Self::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    /// Euclidean norm.
    #[inline]
    pub fn norm(&self) -> R {
        self.dot(self).sqrt()
    }
    /// The largest absolute component.
    #[inline]
    pub fn amax(&self) -> R {
        self.x.abs().max(self.y.abs()).max(self.z.abs())
    }
    /// Every component finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
    /// Each component converted to another precision.
    #[inline]
    pub fn cast<S: Real>(&self) -> Vec3<S> {
        Vec3::new(
            S::of(self.x.wide()),
            S::of(self.y.wide()),
            S::of(self.z.wide()),
        )
    }
}

impl<R: Real> Add for Vec3<R> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl<R: Real> Sub for Vec3<R> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl<R: Real> Neg for Vec3<R> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y, -self.z)
    }
}

impl<R: Real> Mul<R> for Vec3<R> {
    type Output = Self;
    #[inline]
    fn mul(self, k: R) -> Self {
        Self::new(self.x * k, self.y * k, self.z * k)
    }
}

impl<R: Real> Div<R> for Vec3<R> {
    type Output = Self;
    #[inline]
    fn div(self, k: R) -> Self {
        Self::new(self.x / k, self.y / k, self.z / k)
    }
}

/// A 3 × 3 matrix, row-major (`m[row][col]`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Mat3<R> {
    /// Rows.
    pub m: [[R; 3]; 3],
}

impl<R: Real> Mat3<R> {
    /// The identity.
    #[inline]
    pub fn identity() -> Self {
        let (o, l) = (R::ZERO, R::ONE);
        Self {
            m: [[l, o, o], [o, l, o], [o, o, l]],
        }
    }
    /// From three columns.
    #[inline]
    pub fn from_columns(c: [Vec3<R>; 3]) -> Self {
        Self {
            m: [
                [c[0].x, c[1].x, c[2].x],
                [c[0].y, c[1].y, c[2].y],
                [c[0].z, c[1].z, c[2].z],
            ],
        }
    }
    /// The rotation by `angle` (rad) about the unit `axis` (Rodrigues' formula).
    pub fn from_axis_angle(axis: &Vec3<R>, angle: R) -> Self {
        let (s, c) = (angle.sin(), angle.cos());
        let t = R::ONE - c;
        let (x, y, z) = (axis.x, axis.y, axis.z);
        Self {
            m: [
                [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
                [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
                [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
            ],
        }
    }
    /// `self · v`.
    #[inline]
    pub fn mul_vec(&self, v: &Vec3<R>) -> Vec3<R> {
        let r = |i: usize| self.m[i][0] * v.x + self.m[i][1] * v.y + self.m[i][2] * v.z;
        Vec3::new(r(0), r(1), r(2))
    }
    /// `self · o`.
    pub fn mul_mat(&self, o: &Self) -> Self {
        let mut m = [[R::ZERO; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = self.m[i][0] * o.m[0][j] + self.m[i][1] * o.m[1][j] + self.m[i][2] * o.m[2][j];
            }
        }
        Self { m }
    }
    /// The transpose.
    pub fn transpose(&self) -> Self {
        let m = &self.m;
        Self {
            m: [
                [m[0][0], m[1][0], m[2][0]],
                [m[0][1], m[1][1], m[2][1]],
                [m[0][2], m[1][2], m[2][2]],
            ],
        }
    }
    /// `self + k · I`.
    pub fn add_diagonal(&self, k: R) -> Self {
        let mut out = *self;
        for (i, row) in out.m.iter_mut().enumerate() {
            row[i] += k;
        }
        out
    }
    /// The inverse by cofactors, or `None` when the determinant is 0 or not finite.
    pub fn try_inverse(&self) -> Option<Self> {
        let m = &self.m;
        let c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
        let c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
        let c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
        let det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
        if det == R::ZERO || !det.is_finite() {
            return None;
        }
        let inv = R::ONE / det;
        Some(Self {
            m: [
                [
                    c00 * inv,
                    (m[0][2] * m[2][1] - m[0][1] * m[2][2]) * inv,
                    (m[0][1] * m[1][2] - m[0][2] * m[1][1]) * inv,
                ],
                [
                    c01 * inv,
                    (m[0][0] * m[2][2] - m[0][2] * m[2][0]) * inv,
                    (m[0][2] * m[1][0] - m[0][0] * m[1][2]) * inv,
                ],
                [
                    c02 * inv,
                    (m[0][1] * m[2][0] - m[0][0] * m[2][1]) * inv,
                    (m[0][0] * m[1][1] - m[0][1] * m[1][0]) * inv,
                ],
            ],
        })
    }
    /// Each entry converted to another precision.
    pub fn cast<S: Real>(&self) -> Mat3<S> {
        Mat3 {
            m: self.m.map(|row| row.map(|v| S::of(v.wide()))),
        }
    }
}

/// A rigid pose `child_f_parent`: a point `p` of the child frame is `rotation · p +
/// translation` in the parent frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose<R> {
    /// Rotation of the child frame's axes in the parent frame.
    pub rotation: Mat3<R>,
    /// Origin of the child frame in the parent frame (m).
    pub translation: Vec3<R>,
}

impl<R: Real> Pose<R> {
    /// The identity pose.
    #[inline]
    pub fn identity() -> Self {
        Self {
            rotation: Mat3::identity(),
            translation: Vec3::zeros(),
        }
    }
    /// `self ∘ o`: `o` is a pose in `self`'s child frame; the result is in `self`'s parent.
    #[inline]
    pub fn compose(&self, o: &Self) -> Self {
        Self {
            rotation: self.rotation.mul_mat(&o.rotation),
            translation: self.rotation.mul_vec(&o.translation) + self.translation,
        }
    }
    /// A point of the child frame in the parent frame.
    #[inline]
    pub fn transform_point(&self, p: &Vec3<R>) -> Vec3<R> {
        self.rotation.mul_vec(p) + self.translation
    }
    /// A point of the parent frame in the child frame.
    #[inline]
    pub fn inverse_transform_point(&self, p: &Vec3<R>) -> Vec3<R> {
        self.rotation.transpose().mul_vec(&(*p - self.translation))
    }
    /// Each entry converted to another precision.
    pub fn cast<S: Real>(&self) -> Pose<S> {
        Pose {
            rotation: self.rotation.cast(),
            translation: self.translation.cast(),
        }
    }
    /// Every entry finite.
    pub fn is_finite(&self) -> bool {
        self.translation.is_finite() && self.rotation.m.iter().flatten().all(|v| v.is_finite())
    }
}
