//! Small, `Copy` 3-vector and quaternion types used in the engine's hot loops.
//!
//! The engine keeps its own tiny types (rather than nalgebra's generic ones) so that debug
//! builds of the hot loops stay fast and the arithmetic order is explicit, which keeps results
//! bit-for-bit reproducible. nalgebra is used only for the symmetric eigen-decomposition of
//! inertia tensors.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// A 3-vector of `f64`. `repr(C)`: a slice of them is read as its components in a row by the
/// integrator's vectorised passes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct Vec3 {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
}

impl Vec3 {
    /// The zero vector.
    pub const ZERO: Vec3 = Vec3 {
        x: 0.0,
        y: 0.0,
        z: 0.0,
    };

    /// Builds a vector from components.
    #[inline]
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Vec3 { x, y, z }
    }

    /// Builds a vector from an array.
    #[inline]
    pub const fn from_array(a: [f64; 3]) -> Self {
        Vec3 {
            x: a[0],
            y: a[1],
            z: a[2],
        }
    }

    /// The components as an array.
    #[inline]
    pub const fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }

    /// Dot product.
    #[inline]
    pub fn dot(self, o: Vec3) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// Cross product.
    #[inline]
    pub fn cross(self, o: Vec3) -> Vec3 {
        Vec3::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }

    /// Squared length.
    #[inline]
    pub fn norm2(self) -> f64 {
        self.dot(self)
    }

    /// Length.
    #[inline]
    pub fn norm(self) -> f64 {
        self.norm2().sqrt()
    }

    /// Component by index (0, 1, 2).
    #[inline]
    pub fn get(self, axis: usize) -> f64 {
        match axis {
            0 => self.x,
            1 => self.y,
            _ => self.z,
        }
    }

    /// Sets the component by index (0, 1, 2).
    #[inline]
    pub fn set(&mut self, axis: usize, v: f64) {
        match axis {
            0 => self.x = v,
            1 => self.y = v,
            _ => self.z = v,
        }
    }

    /// Component-wise product.
    #[inline]
    pub fn mul_elem(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x * o.x, self.y * o.y, self.z * o.z)
    }

    /// Whether every component is finite.
    #[inline]
    pub fn is_finite(self) -> bool {
        // `&`, not `&&`: no branches in the scans over every particle.
        self.x.is_finite() & self.y.is_finite() & self.z.is_finite()
    }

    /// Largest component.
    #[inline]
    pub fn max_elem(self) -> f64 {
        self.x.max(self.y).max(self.z)
    }

    /// Smallest component.
    #[inline]
    pub fn min_elem(self) -> f64 {
        self.x.min(self.y).min(self.z)
    }
}

impl Add for Vec3 {
    type Output = Vec3;
    #[inline]
    fn add(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl Sub for Vec3 {
    type Output = Vec3;
    #[inline]
    fn sub(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl Neg for Vec3 {
    type Output = Vec3;
    #[inline]
    fn neg(self) -> Vec3 {
        Vec3::new(-self.x, -self.y, -self.z)
    }
}

impl Mul<f64> for Vec3 {
    type Output = Vec3;
    #[inline]
    fn mul(self, s: f64) -> Vec3 {
        Vec3::new(self.x * s, self.y * s, self.z * s)
    }
}

impl Mul<Vec3> for f64 {
    type Output = Vec3;
    #[inline]
    fn mul(self, v: Vec3) -> Vec3 {
        v * self
    }
}

impl Div<f64> for Vec3 {
    type Output = Vec3;
    #[inline]
    fn div(self, s: f64) -> Vec3 {
        Vec3::new(self.x / s, self.y / s, self.z / s)
    }
}

impl AddAssign for Vec3 {
    #[inline]
    fn add_assign(&mut self, o: Vec3) {
        self.x += o.x;
        self.y += o.y;
        self.z += o.z;
    }
}

impl SubAssign for Vec3 {
    #[inline]
    fn sub_assign(&mut self, o: Vec3) {
        self.x -= o.x;
        self.y -= o.y;
        self.z -= o.z;
    }
}

/// A quaternion `w + xi + yj + zk`; unit quaternions represent rotations (body → space).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quat {
    /// Scalar part.
    pub w: f64,
    /// i component.
    pub x: f64,
    /// j component.
    pub y: f64,
    /// k component.
    pub z: f64,
}

impl Default for Quat {
    fn default() -> Self {
        Quat::IDENTITY
    }
}

impl Quat {
    /// The identity rotation.
    pub const IDENTITY: Quat = Quat {
        w: 1.0,
        x: 0.0,
        y: 0.0,
        z: 0.0,
    };

    /// Builds a quaternion from (w, x, y, z).
    #[inline]
    pub const fn new(w: f64, x: f64, y: f64, z: f64) -> Self {
        Quat { w, x, y, z }
    }

    /// The rotation by `angle` (rad) about the unit `axis`.
    #[inline]
    pub fn from_axis_angle(axis: Vec3, angle: f64) -> Quat {
        let (s, c) = (0.5 * angle).sin_cos();
        Quat::new(c, axis.x * s, axis.y * s, axis.z * s)
    }

    /// The rotation by the rotation vector `v` (axis `v/|v|`, angle `|v|`).
    #[inline]
    pub fn from_rotation_vector(v: Vec3) -> Quat {
        let angle = v.norm();
        if angle < 1e-300 {
            return Quat::IDENTITY;
        }
        Quat::from_axis_angle(v / angle, angle)
    }

    /// The rotation by the rotation vector `v`, as [`Quat::from_rotation_vector`] but without
    /// `sin`, `cos`, square root or division when the angle is small (|v| < 0.02 rad, the
    /// rotation of a particle in one time step): `cos(θ/2)` and `sin(θ/2)/θ` from their
    /// Taylor series in θ², truncated where the next term is below 10⁻²⁰ (relative). The
    /// result equals the sin/cos form to within an ulp or two; the caller renormalises the
    /// product it is composed into.
    #[inline]
    pub fn from_small_rotation_vector(v: Vec3) -> Quat {
        let t2 = v.norm2();
        // (θ/2)² < 10⁻⁴: the first dropped terms are (θ/2)⁸/9! and (θ/2)¹⁰/10! < 10⁻²¹.
        if t2 >= 4e-4 {
            return Quat::from_rotation_vector(v);
        }
        let x2 = 0.25 * t2;
        // cos x = 1 − x²/2 + x⁴/24 − x⁶/720 + x⁸/40320, x = θ/2.
        let c = 1.0
            + x2 * (-1.0 / 2.0 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40320.0))));
        // sin x / θ = ½ (1 − x²/6 + x⁴/120 − x⁶/5040).
        let s = 0.5 * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0))));
        Quat::new(c, v.x * s, v.y * s, v.z * s)
    }

    /// The quaternion scaled back to unit norm after a product of unit quaternions, whose
    /// norm is 1 + ε with ε of round-off size: one Newton step for 1/√(n²), `(3 − n²)/2`,
    /// leaves a norm error of order ε² (below round-off), with no square root or division.
    /// Farther from unit norm (|n² − 1| ≥ 10⁻⁸) it is [`Quat::normalized`]. Differs from
    /// [`Quat::normalized`] by round-off only.
    #[inline]
    pub fn renormalized(self) -> Quat {
        let n2 = self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z;
        let e = n2 - 1.0;
        if e.is_nan() || e.abs() >= 1e-8 {
            return self.normalized();
        }
        let r = 1.0 - 0.5 * e;
        Quat::new(self.w * r, self.x * r, self.y * r, self.z * r)
    }

    /// Hamilton product `self ⊗ o`.
    #[inline]
    pub fn compose(self, o: Quat) -> Quat {
        Quat::new(
            self.w * o.w - self.x * o.x - self.y * o.y - self.z * o.z,
            self.w * o.x + self.x * o.w + self.y * o.z - self.z * o.y,
            self.w * o.y - self.x * o.z + self.y * o.w + self.z * o.x,
            self.w * o.z + self.x * o.y - self.y * o.x + self.z * o.w,
        )
    }

    /// Conjugate (the inverse for unit quaternions).
    #[inline]
    pub fn conj(self) -> Quat {
        Quat::new(self.w, -self.x, -self.y, -self.z)
    }

    /// Norm.
    #[inline]
    pub fn norm(self) -> f64 {
        (self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z).sqrt()
    }

    /// The quaternion scaled to unit norm (identity if the norm is zero or not finite).
    #[inline]
    pub fn normalized(self) -> Quat {
        let n = self.norm();
        if !(n > 0.0 && n.is_finite()) {
            return Quat::IDENTITY;
        }
        Quat::new(self.w / n, self.x / n, self.y / n, self.z / n)
    }

    /// Rotates a vector from the body frame to space: `q v q*`.
    #[inline]
    pub fn rotate(self, v: Vec3) -> Vec3 {
        // v + 2 u × (u × v + w v), u = vector part.
        let u = Vec3::new(self.x, self.y, self.z);
        let t = u.cross(v) * 2.0;
        v + t * self.w + u.cross(t)
    }

    /// Rotates a vector from space to the body frame: `q* v q`.
    #[inline]
    pub fn rotate_inv(self, v: Vec3) -> Vec3 {
        self.conj().rotate(v)
    }

    /// The rotation matrix (row-major) of a unit quaternion.
    pub fn to_matrix(self) -> [[f64; 3]; 3] {
        let Quat { w, x, y, z } = self;
        [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ]
    }

    /// The unit quaternion of a proper rotation matrix (row-major), by Shepperd's method.
    pub fn from_matrix(m: [[f64; 3]; 3]) -> Quat {
        let tr = m[0][0] + m[1][1] + m[2][2];
        let q = if tr > 0.0 {
            let s = (tr + 1.0).sqrt() * 2.0;
            Quat::new(
                0.25 * s,
                (m[2][1] - m[1][2]) / s,
                (m[0][2] - m[2][0]) / s,
                (m[1][0] - m[0][1]) / s,
            )
        } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
            let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
            Quat::new(
                (m[2][1] - m[1][2]) / s,
                0.25 * s,
                (m[0][1] + m[1][0]) / s,
                (m[0][2] + m[2][0]) / s,
            )
        } else if m[1][1] > m[2][2] {
            let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
            Quat::new(
                (m[0][2] - m[2][0]) / s,
                (m[0][1] + m[1][0]) / s,
                0.25 * s,
                (m[1][2] + m[2][1]) / s,
            )
        } else {
            let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
            Quat::new(
                (m[1][0] - m[0][1]) / s,
                (m[0][2] + m[2][0]) / s,
                (m[1][2] + m[2][1]) / s,
                0.25 * s,
            )
        };
        q.normalized()
    }

    /// Components as `[w, x, y, z]`.
    #[inline]
    pub fn to_array(self) -> [f64; 4] {
        [self.w, self.x, self.y, self.z]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotate_matches_matrix() {
        let q = Quat::from_axis_angle(Vec3::new(1.0, 2.0, 3.0) / 14f64.sqrt(), 0.7);
        let v = Vec3::new(0.3, -1.0, 2.0);
        let m = q.to_matrix();
        let mv = Vec3::new(
            m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
            m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
            m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z,
        );
        assert!((q.rotate(v) - mv).norm() < 1e-14);
        let back = Quat::from_matrix(m);
        assert!((back.w * q.w + back.x * q.x + back.y * q.y + back.z * q.z).abs() > 1.0 - 1e-14);
        assert!((q.rotate_inv(q.rotate(v)) - v).norm() < 1e-14);
    }

    #[test]
    fn small_rotation_matches_sin_cos() {
        let axis = Vec3::new(0.3, -0.5, 0.8) / (0.98f64).sqrt();
        for &angle in &[0.0, 1e-12, 1e-6, 1e-4, 3e-3, 0.0199, 0.02, 0.5] {
            let v = axis * angle;
            let a = Quat::from_small_rotation_vector(v);
            let b = Quat::from_rotation_vector(v);
            for (x, y) in a.to_array().iter().zip(b.to_array()) {
                assert!((x - y).abs() <= 4e-16, "angle {angle}: {x} vs {y}");
            }
            assert!((a.norm() - 1.0).abs() < 4e-16);
            let r = a.renormalized();
            assert!((r.norm() - 1.0).abs() < 4e-16);
            // Off unit norm by much more than round-off: still unit afterwards.
            for f in [1.0 + 3e-9, 1.0 - 2e-12, 1.5, 1e-3] {
                let q = Quat::new(a.w * f, a.x * f, a.y * f, a.z * f).renormalized();
                assert!((q.norm() - 1.0).abs() < 4e-16, "factor {f}: {}", q.norm());
            }
        }
    }
}
