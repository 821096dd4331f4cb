//! Lanes: `N` values side by side, and the vector and quaternion arithmetic of
//! [`crate::math`] on them, operation for operation in the same order, so that lane `e` of a
//! result has the bits the scalar code gives for lane `e`'s inputs. Each operation is a loop
//! over the lanes, which LLVM turns into vector instructions (AVX-512 or AVX in the callers'
//! `target_feature` copies).
//!
//! *Why:* the kernels that use them (the anisotropic bodies' free rotation, the Newton
//! ascent of ellipsoid contacts) are long chains of dependent operations; body by body the
//! CPU waits on each result, in lanes it works on `N` bodies per instruction, and with two
//! vectors' worth of lanes it overlaps two chains.

use crate::math::{Quat, Vec3};

/// One value per lane.
#[derive(Clone, Copy, Debug)]
pub struct L<const N: usize>(pub [f64; N]);

/// One truth value per lane.
#[derive(Clone, Copy, Debug)]
pub struct B<const N: usize>(pub [bool; N]);

impl<const N: usize> L<N> {
    /// The same value in every lane.
    #[inline(always)]
    pub fn splat(x: f64) -> Self {
        L([x; N])
    }
    /// Lane `e` is `f(e)`.
    #[inline(always)]
    pub fn load(f: impl Fn(usize) -> f64) -> Self {
        L(std::array::from_fn(f))
    }
    /// `op` lane by lane.
    #[inline(always)]
    pub fn zip(self, o: Self, op: impl Fn(f64, f64) -> f64) -> Self {
        L(std::array::from_fn(|e| op(self.0[e], o.0[e])))
    }
    /// `a + b`.
    #[inline(always)]
    pub fn add(self, o: Self) -> Self {
        self.zip(o, |a, b| a + b)
    }
    /// `a - b`.
    #[inline(always)]
    pub fn sub(self, o: Self) -> Self {
        self.zip(o, |a, b| a - b)
    }
    /// `a * b`.
    #[inline(always)]
    pub fn mul(self, o: Self) -> Self {
        self.zip(o, |a, b| a * b)
    }
    /// `a / b`.
    #[inline(always)]
    pub fn div(self, o: Self) -> Self {
        self.zip(o, |a, b| a / b)
    }
    /// `-a`.
    #[inline(always)]
    pub fn neg(self) -> Self {
        L(self.0.map(|a| -a))
    }
    /// `|a|`.
    #[inline(always)]
    pub fn abs(self) -> Self {
        L(self.0.map(f64::abs))
    }
    /// `√a`.
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        L(self.0.map(f64::sqrt))
    }
    /// `a < x`.
    #[inline(always)]
    pub fn lt(self, x: f64) -> B<N> {
        B(self.0.map(|a| a < x))
    }
    /// `a > b`.
    #[inline(always)]
    pub fn gt(self, o: Self) -> B<N> {
        B(std::array::from_fn(|e| self.0[e] > o.0[e]))
    }
    /// `a >= b`.
    #[inline(always)]
    pub fn ge(self, o: Self) -> B<N> {
        B(std::array::from_fn(|e| self.0[e] >= o.0[e]))
    }
    /// `a <= b`.
    #[inline(always)]
    pub fn le(self, o: Self) -> B<N> {
        B(std::array::from_fn(|e| self.0[e] <= o.0[e]))
    }
}

impl<const N: usize> B<N> {
    /// Every lane `v`.
    #[inline(always)]
    pub fn splat(v: bool) -> Self {
        B([v; N])
    }
    /// `a & b`.
    #[inline(always)]
    pub fn and(self, o: Self) -> Self {
        B(std::array::from_fn(|e| self.0[e] & o.0[e]))
    }
    /// `a | b`.
    #[inline(always)]
    pub fn or(self, o: Self) -> Self {
        B(std::array::from_fn(|e| self.0[e] | o.0[e]))
    }
    /// `!a`.
    #[inline(always)]
    pub fn not(self) -> Self {
        B(self.0.map(|a| !a))
    }
    /// Whether any lane is set.
    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().any(|&a| a)
    }
    /// `if m { a } else { b }` lane by lane.
    #[inline(always)]
    pub fn select(self, a: L<N>, b: L<N>) -> L<N> {
        L(std::array::from_fn(
            |e| if self.0[e] { a.0[e] } else { b.0[e] },
        ))
    }
    /// [`B::select`] on vectors.
    #[inline(always)]
    pub fn select_v(self, a: V<N>, b: V<N>) -> V<N> {
        V {
            x: self.select(a.x, b.x),
            y: self.select(a.y, b.y),
            z: self.select(a.z, b.z),
        }
    }
    /// [`B::select`] on quaternions.
    #[inline(always)]
    pub fn select_q(self, a: Q<N>, b: Q<N>) -> Q<N> {
        Q {
            w: self.select(a.w, b.w),
            x: self.select(a.x, b.x),
            y: self.select(a.y, b.y),
            z: self.select(a.z, b.z),
        }
    }
}

/// A 3-vector per lane.
#[derive(Clone, Copy, Debug)]
pub struct V<const N: usize> {
    /// x components.
    pub x: L<N>,
    /// y components.
    pub y: L<N>,
    /// z components.
    pub z: L<N>,
}

impl<const N: usize> V<N> {
    /// The same vector in every lane.
    #[inline(always)]
    pub fn splat(v: Vec3) -> Self {
        V {
            x: L::splat(v.x),
            y: L::splat(v.y),
            z: L::splat(v.z),
        }
    }
    /// Lane `e` is `s[e]`.
    #[inline(always)]
    pub fn load(s: &[Vec3]) -> Self {
        V {
            x: L::load(|e| s[e].x),
            y: L::load(|e| s[e].y),
            z: L::load(|e| s[e].z),
        }
    }
    /// Lane `e` as a [`Vec3`].
    #[inline(always)]
    pub fn get(&self, e: usize) -> Vec3 {
        Vec3::new(self.x.0[e], self.y.0[e], self.z.0[e])
    }
    /// Writes lane `e` into `s[e]`.
    #[inline(always)]
    pub fn store(self, s: &mut [Vec3]) {
        for (e, d) in s.iter_mut().enumerate().take(N) {
            *d = self.get(e);
        }
    }
    /// `Vec3 + Vec3`.
    #[inline(always)]
    pub fn add(self, o: Self) -> Self {
        V {
            x: self.x.add(o.x),
            y: self.y.add(o.y),
            z: self.z.add(o.z),
        }
    }
    /// `Vec3 - Vec3`.
    #[inline(always)]
    pub fn sub(self, o: Self) -> Self {
        V {
            x: self.x.sub(o.x),
            y: self.y.sub(o.y),
            z: self.z.sub(o.z),
        }
    }
    /// `-Vec3`.
    #[inline(always)]
    pub fn neg(self) -> Self {
        V {
            x: self.x.neg(),
            y: self.y.neg(),
            z: self.z.neg(),
        }
    }
    /// `Vec3 * f64`.
    #[inline(always)]
    pub fn mul_s(self, s: f64) -> Self {
        self.mul_l(L::splat(s))
    }
    /// `Vec3 * f64`, a scalar per lane.
    #[inline(always)]
    pub fn mul_l(self, s: L<N>) -> Self {
        V {
            x: self.x.mul(s),
            y: self.y.mul(s),
            z: self.z.mul(s),
        }
    }
    /// `Vec3 / f64`, a scalar per lane.
    #[inline(always)]
    pub fn div_l(self, s: L<N>) -> Self {
        V {
            x: self.x.div(s),
            y: self.y.div(s),
            z: self.z.div(s),
        }
    }
    /// `Vec3::dot`.
    #[inline(always)]
    pub fn dot(self, o: Self) -> L<N> {
        self.x.mul(o.x).add(self.y.mul(o.y)).add(self.z.mul(o.z))
    }
    /// `Vec3::norm`.
    #[inline(always)]
    pub fn norm(self) -> L<N> {
        self.dot(self).sqrt()
    }
    /// `Vec3::cross`.
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        V {
            x: self.y.mul(o.z).sub(self.z.mul(o.y)),
            y: self.z.mul(o.x).sub(self.x.mul(o.z)),
            z: self.x.mul(o.y).sub(self.y.mul(o.x)),
        }
    }
}

/// A quaternion per lane.
#[derive(Clone, Copy, Debug)]
pub struct Q<const N: usize> {
    /// Scalar parts.
    pub w: L<N>,
    /// i components.
    pub x: L<N>,
    /// j components.
    pub y: L<N>,
    /// k components.
    pub z: L<N>,
}

impl<const N: usize> Q<N> {
    /// Lane `e` is `s[e]`.
    #[inline(always)]
    pub fn load(s: &[Quat]) -> Self {
        Q {
            w: L::load(|e| s[e].w),
            x: L::load(|e| s[e].x),
            y: L::load(|e| s[e].y),
            z: L::load(|e| s[e].z),
        }
    }
    /// Writes lane `e` into `s[e]`.
    #[inline(always)]
    pub fn store(self, s: &mut [Quat]) {
        for (e, d) in s.iter_mut().enumerate().take(N) {
            *d = Quat::new(self.w.0[e], self.x.0[e], self.y.0[e], self.z.0[e]);
        }
    }
    /// `Quat::conj`.
    #[inline(always)]
    pub fn conj(self) -> Self {
        Q {
            w: self.w,
            x: self.x.neg(),
            y: self.y.neg(),
            z: self.z.neg(),
        }
    }
    /// `Quat::rotate`.
    #[inline(always)]
    pub fn rotate(self, v: V<N>) -> V<N> {
        let u = V {
            x: self.x,
            y: self.y,
            z: self.z,
        };
        let t = u.cross(v).mul_s(2.0);
        v.add(t.mul_l(self.w)).add(u.cross(t))
    }
    /// `Quat::rotate_inv`.
    #[inline(always)]
    pub fn rotate_inv(self, v: V<N>) -> V<N> {
        self.conj().rotate(v)
    }
    /// `Quat::compose`.
    #[inline(always)]
    pub fn compose(self, o: Self) -> Self {
        let s = self;
        Q {
            w: s.w
                .mul(o.w)
                .sub(s.x.mul(o.x))
                .sub(s.y.mul(o.y))
                .sub(s.z.mul(o.z)),
            x: s.w
                .mul(o.x)
                .add(s.x.mul(o.w))
                .add(s.y.mul(o.z))
                .sub(s.z.mul(o.y)),
            y: s.w
                .mul(o.y)
                .sub(s.x.mul(o.z))
                .add(s.y.mul(o.w))
                .add(s.z.mul(o.x)),
            z: s.w
                .mul(o.z)
                .add(s.x.mul(o.y))
                .sub(s.y.mul(o.x))
                .add(s.z.mul(o.w)),
        }
    }
    /// `Quat::renormalized`, its one Newton step, and whether that applies
    /// (|n² − 1| < 10⁻⁸; a NaN does not).
    #[inline(always)]
    pub fn renormalized_step(self) -> (Self, B<N>) {
        let n2 = self
            .w
            .mul(self.w)
            .add(self.x.mul(self.x))
            .add(self.y.mul(self.y))
            .add(self.z.mul(self.z));
        let e = n2.sub(L::splat(1.0));
        let r = L::splat(1.0).sub(L::splat(0.5).mul(e));
        let q = Q {
            w: self.w.mul(r),
            x: self.x.mul(r),
            y: self.y.mul(r),
            z: self.z.mul(r),
        };
        (q, e.abs().lt(1e-8))
    }
}

/// The vector instructions the lane kernels may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Simd {
    /// AVX-512F.
    Avx512,
    /// AVX.
    Avx,
    /// The baseline of the build target (SSE2 on x86-64).
    Baseline,
}

/// What this CPU offers the lane kernels, unless the environment variable `DEM_SIMD` says
/// `avx` or `off` (then at most that: for tools such as valgrind, which do not decode every
/// AVX-512 or AVX instruction; the results have the same bits at every level). Read once.
pub fn simd() -> Simd {
    static LEVEL: std::sync::OnceLock<Simd> = std::sync::OnceLock::new();
    *LEVEL.get_or_init(|| {
        let cap = std::env::var("DEM_SIMD").ok();
        let detected = detect();
        match cap.as_deref() {
            Some("off") => Simd::Baseline,
            Some("avx") if detected == Simd::Avx512 => Simd::Avx,
            _ => detected,
        }
    })
}

fn detect() -> Simd {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return Simd::Avx512;
        }
        if std::arch::is_x86_feature_detected!("avx") {
            return Simd::Avx;
        }
    }
    Simd::Baseline
}
