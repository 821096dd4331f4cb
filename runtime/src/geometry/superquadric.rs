//! Superquadrics (review eq. 2), with the ellipsoid as blockiness (2, 2).
//!
//! The inside–outside function, in the convention of `scene::ShapeKind::Superquadric`
//! (Podlozhnyuk, Pirker & Kloss 2017, Comp. Part. Mech. 4, eq. 1; Barr 1981 with ε1 = 2/n1,
//! ε2 = 2/n2):
//!
//! ```text
//! f(x, y, z) = ( |x/a|^n2 + |y/b|^n2 )^(n1/n2) + |z/c|^n1 − 1      (f ≤ 0 inside)
//! ```
//!
//! n2 shapes the cross-sections z = const (the "east–west" blockiness), n1 the profile along z;
//! n1 = n2 = 2 is the ellipsoid, n1, n2 → ∞ the box 2a × 2b × 2c. Blockiness ≥ 2 keeps the
//! body convex, which the support map and the contact method rely on.
//!
//! Volume and second moments are closed forms in Beta functions. They are derived here from
//! Dirichlet's integral (the cross-section |X|^n2 + |Y|^n2 ≤ ρ^n2 has area A₁ρ² and second
//! moment S₁ρ⁴; integrating the slices over Z gives one-dimensional Beta integrals) and agree
//! with Jaklič, Leonardis & Solina 2000, "Segmentation and Recovery of Superquadrics", §2.3
//! (tested against both, and against a grid integration).

use super::numerics::{beta, sym2_eigen, tanh_sinh_nodes};
use super::{tangent_basis, GeometryError, MassProperties, Obb, SupportMap};
use crate::math::{Quat, Vec3};
use crate::shapes::{principal_axes, Moments};
use std::f64::consts::FRAC_PI_2;

/// Largest blockiness accepted: beyond it the shape is a box to 1e-6 in volume and the powers
/// lose precision.
pub const MAX_BLOCKINESS: f64 = 1000.0;

/// A superquadric centred at the origin of its frame, axes along the frame axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Superquadric {
    /// Semi-axes (a, b, c), m.
    pub semi_axes: Vec3,
    /// Blockiness n1 (profile along z).
    pub n1: f64,
    /// Blockiness n2 (cross-sections z = const).
    pub n2: f64,
}

/// Principal curvatures at a surface point (κ1 ≤ κ2, 1/m) and their unit directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Curvatures {
    /// Smaller principal curvature, 1/m.
    pub k1: f64,
    /// Larger principal curvature, 1/m.
    pub k2: f64,
    /// Direction of `k1` (tangent), unit.
    pub d1: Vec3,
    /// Direction of `k2` (tangent), unit.
    pub d2: Vec3,
    /// Outward unit normal.
    pub normal: Vec3,
}

impl Curvatures {
    /// Gaussian radius of curvature 1/√(κ1 κ2) (∞ on a flat spot): the local radius a
    /// Hertz-type law uses for a non-spherical body (Podlozhnyuk et al. 2017, §2.4).
    pub fn gaussian_radius(&self) -> f64 {
        1.0 / (self.k1 * self.k2).sqrt()
    }

    /// Mean radius of curvature 2/(κ1 + κ2).
    pub fn mean_radius(&self) -> f64 {
        2.0 / (self.k1 + self.k2)
    }
}

/// `|v|^e` with `0^0 = 1`.
#[inline]
fn apow(v: f64, e: f64) -> f64 {
    v.abs().powf(e)
}

/// `sign(v)·|v|^e`.
#[inline]
fn spow(v: f64, e: f64) -> f64 {
    v.signum() * v.abs().powf(e)
}

impl Superquadric {
    /// A superquadric with semi-axes `semi_axes` (m) and blockiness `[n1, n2]`, each in
    /// [2, `MAX_BLOCKINESS`].
    pub fn new(semi_axes: Vec3, blockiness: [f64; 2]) -> Result<Superquadric, GeometryError> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !(ok(semi_axes.x) && ok(semi_axes.y) && ok(semi_axes.z)) {
            return Err(GeometryError::InvalidParameter(format!(
                "superquadric semi-axes must be positive and finite, got ({}, {}, {})",
                semi_axes.x, semi_axes.y, semi_axes.z
            )));
        }
        for n in blockiness {
            if !(n.is_finite() && (2.0..=MAX_BLOCKINESS).contains(&n)) {
                return Err(GeometryError::InvalidParameter(format!(
                    "superquadric blockiness must lie in [2, {MAX_BLOCKINESS}] (convex), got {n}"
                )));
            }
        }
        Ok(Superquadric {
            semi_axes,
            n1: blockiness[0],
            n2: blockiness[1],
        })
    }

    /// The ellipsoid with semi-axes `semi_axes` (blockiness (2, 2)).
    pub fn ellipsoid(semi_axes: Vec3) -> Result<Superquadric, GeometryError> {
        Superquadric::new(semi_axes, [2.0, 2.0])
    }

    /// Whether this is an ellipsoid (blockiness exactly (2, 2)).
    pub fn is_ellipsoid(&self) -> bool {
        self.n1 == 2.0 && self.n2 == 2.0
    }

    /// The inside–outside function f (negative inside, zero on the surface).
    pub fn inside_outside(&self, p: Vec3) -> f64 {
        if self.is_ellipsoid() {
            // The exponents are 2 and 1: squares by multiplication. *Why:* `powf` cost a
            // quarter of a second at the end of a 5 000-ellipsoid run (the sampled packing
            // fraction of the bodies cut by the walls), and x·x is the correctly rounded
            // square, which `powf(x, 2)` is not always.
            let (x, y, z) = (
                p.x / self.semi_axes.x,
                p.y / self.semi_axes.y,
                p.z / self.semi_axes.z,
            );
            return x * x + y * y + z * z - 1.0;
        }
        let s = apow(p.x / self.semi_axes.x, self.n2) + apow(p.y / self.semi_axes.y, self.n2);
        s.powf(self.n1 / self.n2) + apow(p.z / self.semi_axes.z, self.n1) - 1.0
    }

    /// ∫_{-1}^{1} |Z|^k (1 − |Z|^n1)^(m/n1) dZ = (2/n1) B((k+1)/n1, m/n1 + 1).
    fn profile_integral(&self, k: f64, m: f64) -> f64 {
        2.0 / self.n1 * beta((k + 1.0) / self.n1, m / self.n1 + 1.0)
    }

    /// Area of the unit cross-section |X|^n2 + |Y|^n2 ≤ 1. Dirichlet's integral gives
    /// 4 Γ(1+e)²/Γ(1+2e) with e = 1/n2, which equals 2e B(e, e) (π for n2 = 2).
    fn section_area(&self) -> f64 {
        let e = 1.0 / self.n2;
        2.0 * e * beta(e, e)
    }

    /// ∫ X² over the unit cross-section. Dirichlet: 4 Γ(3e)Γ(e) e²/Γ(1+4e) = e B(3e, e)
    /// (π/4 for n2 = 2).
    fn section_second(&self) -> f64 {
        let e = 1.0 / self.n2;
        e * beta(3.0 * e, e)
    }

    /// Volume and second moments about the centre (unit density). The first moment is zero
    /// by symmetry and the second-moment tensor diagonal.
    pub fn moments(&self) -> Moments {
        let (a, b, c) = (self.semi_axes.x, self.semi_axes.y, self.semi_axes.z);
        let a1 = self.section_area();
        let s1 = self.section_second();
        let volume = a * b * c * a1 * self.profile_integral(0.0, 2.0);
        let j4 = self.profile_integral(0.0, 4.0);
        let sxx = a * a * a * b * c * s1 * j4;
        let syy = a * b * b * b * c * s1 * j4;
        let szz = a * b * c * c * c * a1 * self.profile_integral(2.0, 2.0);
        Moments {
            volume,
            first: Vec3::ZERO,
            second: [[sxx, 0.0, 0.0], [0.0, syy, 0.0], [0.0, 0.0, szz]],
        }
    }

    /// Volume, m³.
    pub fn volume(&self) -> f64 {
        self.moments().volume
    }

    /// Moments of inertia per unit density about the shape axes (I_xx, I_yy, I_zz), m⁵.
    pub fn inertia_diagonal(&self) -> Vec3 {
        let s = self.moments().second;
        Vec3::new(s[1][1] + s[2][2], s[0][0] + s[2][2], s[0][0] + s[1][1])
    }

    /// Mass properties (centroid at the origin; principal axes are the shape axes, reordered
    /// so the moments ascend).
    pub fn mass_properties(&self) -> MassProperties {
        let m = self.moments();
        let (principal, rot) = principal_axes(m.inertia_about_centroid());
        MassProperties {
            volume: m.volume,
            centroid: Vec3::ZERO,
            principal_inertia: principal,
            body_to_shape: rot,
        }
    }

    /// Gradient of the inside–outside function (zero at the centre).
    pub fn gradient(&self, p: Vec3) -> Vec3 {
        let (a, b, c) = (self.semi_axes.x, self.semi_axes.y, self.semi_axes.z);
        let (n1, n2) = (self.n1, self.n2);
        let (x, y, z) = (p.x / a, p.y / b, p.z / c);
        let s = apow(x, n2) + apow(y, n2);
        let pw = n1 / n2;
        let (gx, gy) = if s > 0.0 {
            let k = n1 * s.powf(pw - 1.0);
            (k * spow(x, n2 - 1.0) / a, k * spow(y, n2 - 1.0) / b)
        } else {
            // At the poles the x, y derivatives vanish (n1 > 1).
            (0.0, 0.0)
        };
        Vec3::new(gx, gy, n1 * spow(z, n1 - 1.0) / c)
    }

    /// Outward unit normal at (or near) the surface point `p`.
    pub fn normal(&self, p: Vec3) -> Vec3 {
        let g = self.gradient(p);
        g / g.norm()
    }

    /// Hessian of the inside–outside function (row-major). At a pole of a shape with n1 ≠ n2
    /// the second derivatives have a direction-dependent limit; it is evaluated a relative
    /// 1e-7 off the pole along x.
    pub fn hessian(&self, p: Vec3) -> [[f64; 3]; 3] {
        let (a, b, c) = (self.semi_axes.x, self.semi_axes.y, self.semi_axes.z);
        let (n1, n2) = (self.n1, self.n2);
        let (mut x, y, z) = (p.x / a, p.y / b, p.z / c);
        let pw = n1 / n2;
        let mut s = apow(x, n2) + apow(y, n2);
        if s < 1e-280 && pw != 1.0 {
            x = 1e-7;
            s = apow(x, n2) + apow(y, n2);
        }
        let sx = n2 * spow(x, n2 - 1.0) / a;
        let sy = n2 * spow(y, n2 - 1.0) / b;
        let sxx = n2 * (n2 - 1.0) * apow(x, n2 - 2.0) / (a * a);
        let syy = n2 * (n2 - 1.0) * apow(y, n2 - 2.0) / (b * b);
        let (d1, d2) = if s > 0.0 {
            (pw * s.powf(pw - 1.0), pw * (pw - 1.0) * s.powf(pw - 2.0))
        } else {
            // pw == 1 here: f = s + |Z|^n1 near the pole.
            (1.0, 0.0)
        };
        let fxx = d2 * sx * sx + d1 * sxx;
        let fyy = d2 * sy * sy + d1 * syy;
        let fxy = d2 * sx * sy;
        let fzz = n1 * (n1 - 1.0) * apow(z, n1 - 2.0) / (c * c);
        [[fxx, fxy, 0.0], [fxy, fyy, 0.0], [0.0, 0.0, fzz]]
    }

    /// Principal curvatures and directions at the surface point `p` (shape frame), from the
    /// implicit-surface formula: the second fundamental form is tᵀ H t / |∇f| for tangent t
    /// (Goldman 2005, "Curvature formulas for implicit curves and surfaces", §4).
    pub fn principal_curvatures(&self, p: Vec3) -> Curvatures {
        let g = self.gradient(p);
        let gn = g.norm();
        let n = g / gn;
        let h = self.hessian(p);
        let (t1, t2) = tangent_basis(n);
        let q = |u: Vec3, v: Vec3| {
            let hu = Vec3::new(
                h[0][0] * u.x + h[0][1] * u.y + h[0][2] * u.z,
                h[1][0] * u.x + h[1][1] * u.y + h[1][2] * u.z,
                h[2][0] * u.x + h[2][1] * u.y + h[2][2] * u.z,
            );
            hu.dot(v) / gn
        };
        let ((k1, k2), (co, si)) = sym2_eigen(q(t1, t1), q(t1, t2), q(t2, t2));
        Curvatures {
            k1,
            k2,
            d1: t1 * co + t2 * si,
            d2: t2 * co - t1 * si,
            normal: n,
        }
    }

    /// The surface point at Barr's angles: latitude `eta` ∈ [−π/2, π/2], longitude
    /// `omega` ∈ [−π, π]: (a cos^ε1 η cos^ε2 ω, b cos^ε1 η sin^ε2 ω, c sin^ε1 η) with
    /// signed powers, ε = 2/n.
    pub fn surface_point(&self, eta: f64, omega: f64) -> Vec3 {
        let (e1, e2) = (2.0 / self.n1, 2.0 / self.n2);
        let ce = spow(eta.cos(), e1);
        Vec3::new(
            self.semi_axes.x * ce * spow(omega.cos(), e2),
            self.semi_axes.y * ce * spow(omega.sin(), e2),
            self.semi_axes.z * spow(eta.sin(), e1),
        )
    }

    /// Radius of the smallest sphere about the centre that contains the shape: the largest
    /// |x| on the surface, by a 33 × 33 grid over the first octant's angles and a pattern
    /// search from the best node (symmetry makes one octant enough).
    pub fn bounding_radius(&self) -> f64 {
        if self.is_ellipsoid() {
            return self.semi_axes.max_elem();
        }
        let r2 = |eta: f64, om: f64| self.surface_point(eta, om).norm2();
        let n = 32;
        let mut best = (0.0, 0.0, -1.0);
        for i in 0..=n {
            for j in 0..=n {
                let (e, o) = (
                    FRAC_PI_2 * i as f64 / n as f64,
                    FRAC_PI_2 * j as f64 / n as f64,
                );
                let v = r2(e, o);
                if v > best.2 {
                    best = (e, o, v);
                }
            }
        }
        let (mut e, mut o, mut v) = best;
        let mut step = FRAC_PI_2 / n as f64;
        while step > 1e-13 {
            let mut moved = false;
            for (de, dom) in [(step, 0.0), (-step, 0.0), (0.0, step), (0.0, -step)] {
                let (ne, no) = (
                    (e + de).clamp(0.0, FRAC_PI_2),
                    (o + dom).clamp(0.0, FRAC_PI_2),
                );
                let nv = r2(ne, no);
                if nv > v {
                    (e, o, v, moved) = (ne, no, nv, true);
                }
            }
            if !moved {
                step *= 0.5;
            }
        }
        v.sqrt()
    }

    /// The oriented bounding box in the shape frame: exactly ±(a, b, c) (|x/a| ≤ 1 on the
    /// surface, with equality at the axis tips).
    pub fn obb(&self) -> Obb {
        Obb {
            center: Vec3::ZERO,
            half_extents: self.semi_axes,
            rotation: Quat::IDENTITY,
        }
    }

    /// Surface area by tanh-sinh quadrature (step 1/16) over the radial ("cube-sphere")
    /// parametrisation; relative accuracy about 1e-10 for blockiness up to 8 and 1e-6 up to
    /// 200 (tested by halving the step and against closed forms).
    pub fn surface_area(&self) -> f64 {
        self.surface_area_with_step(1.0 / 16.0)
    }

    /// Surface area with tanh-sinh step `h`.
    ///
    /// f + 1 is homogeneous of degree n1, so the surface point on the ray through v is
    /// λ v with λ = (f(v) + 1)^(−1/n1). Each octant is covered by three patches, the rays
    /// through the faces of the box [0, a] × [0, b] × [0, c] (v = (a, b s, c t) and its two
    /// permutations, s, t ∈ [0, 1]); the area element |p_s × p_t| is smooth inside each patch,
    /// unlike Barr's angular parametrisation, whose area element has end-point singularities
    /// of order ε − 1 that spoil any quadrature for large blockiness.
    pub fn surface_area_with_step(&self, h: f64) -> f64 {
        let (a, b, c) = (self.semi_axes.x, self.semi_axes.y, self.semi_axes.z);
        let nodes = tanh_sinh_nodes(h);
        let mut total = 0.0;
        for patch in 0..3 {
            for ns in &nodes {
                for nt in &nodes {
                    let (s, t) = (ns.x, nt.x);
                    let (v, vs, vt) = match patch {
                        0 => (
                            Vec3::new(a, b * s, c * t),
                            Vec3::new(0.0, b, 0.0),
                            Vec3::new(0.0, 0.0, c),
                        ),
                        1 => (
                            Vec3::new(a * s, b, c * t),
                            Vec3::new(a, 0.0, 0.0),
                            Vec3::new(0.0, 0.0, c),
                        ),
                        _ => (
                            Vec3::new(a * s, b * t, c),
                            Vec3::new(a, 0.0, 0.0),
                            Vec3::new(0.0, b, 0.0),
                        ),
                    };
                    let big_f = self.inside_outside(v) + 1.0;
                    let lam = big_f.powf(-1.0 / self.n1);
                    let grad = self.gradient(v);
                    let k = -lam / (self.n1 * big_f);
                    let ps = vs * lam + v * (k * grad.dot(vs));
                    let pt = vt * lam + v * (k * grad.dot(vt));
                    total += ns.w * nt.w * ps.cross(pt).norm();
                }
            }
        }
        8.0 * total
    }

    /// Area of the shadow on the plane normal to `d` (shape frame). Closed form for the
    /// ellipsoid (π a b c √(dᵀ diag(1/a², 1/b², 1/c²) d), |d| = 1); numerical otherwise (see
    /// [`Superquadric::projected_area_numerical`]).
    pub fn projected_area(&self, d: Vec3) -> f64 {
        if self.is_ellipsoid() {
            let u = d / d.norm();
            let s = self.semi_axes;
            let q = (u.x / s.x).powi(2) + (u.y / s.y).powi(2) + (u.z / s.z).powi(2);
            return std::f64::consts::PI * s.x * s.y * s.z * q.sqrt();
        }
        self.projected_area_numerical(d)
    }

    /// Shadow area normal to `d` from the support map: the support points in the in-plane
    /// directions of a regular 4096- and 8192-gon bound an inscribed polygon of the shadow
    /// (area error O(M⁻²)); Richardson extrapolation of the two removes the leading term.
    pub fn projected_area_numerical(&self, d: Vec3) -> f64 {
        let u = d / d.norm();
        let (e1, e2) = tangent_basis(u);
        let area = |m: usize| {
            let pts: Vec<(f64, f64)> = (0..m)
                .map(|k| {
                    let th = 2.0 * std::f64::consts::PI * k as f64 / m as f64;
                    let s = self.support(e1 * th.cos() + e2 * th.sin());
                    (s.dot(e1), s.dot(e2))
                })
                .collect();
            let mut acc = 0.0;
            for k in 0..m {
                let (p, q) = (pts[k], pts[(k + 1) % m]);
                acc += p.0 * q.1 - q.0 * p.1;
            }
            0.5 * acc
        };
        let (a1, a2) = (area(4096), area(8192));
        (4.0 * a2 - a1) / 3.0
    }

    /// The 3×3 radius-of-curvature tensor Σ dᵢdᵢᵀ/κᵢ at the surface point `p` (the Hessian of
    /// the support function at the normal of `p`), with each κ clamped to at least
    /// `k_min` (flat spots of blocky shapes have κ = 0).
    pub fn radius_tensor(&self, p: Vec3, k_min: f64) -> [[f64; 3]; 3] {
        let cv = self.principal_curvatures(p);
        let (r1, r2) = (1.0 / cv.k1.max(k_min), 1.0 / cv.k2.max(k_min));
        let (d1, d2) = (cv.d1.to_array(), cv.d2.to_array());
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = r1 * d1[i] * d1[j] + r2 * d2[i] * d2[j];
            }
        }
        m
    }
}

impl SupportMap for Superquadric {
    /// Closed-form support point: with e = (a dx, b dy, c dz), the inner maximisation over the
    /// cross-section |X|^n2 + |Y|^n2 = ρ^n2 is Hölder's equality case for the dual exponent
    /// q2 = n2/(n2 − 1), and the outer one over ρ^n1 + |Z|^n1 = 1 the same with q1.
    fn support(&self, d: Vec3) -> Vec3 {
        let (a, b, c) = (self.semi_axes.x, self.semi_axes.y, self.semi_axes.z);
        let mut e = Vec3::new(a * d.x, b * d.y, c * d.z);
        let scale = e.x.abs().max(e.y.abs()).max(e.z.abs());
        if !(scale > 0.0 && scale.is_finite()) {
            return Vec3::ZERO;
        }
        // Scale to O(1) so the powers neither overflow nor underflow.
        e = e / scale;
        let q2 = self.n2 / (self.n2 - 1.0);
        let q1 = self.n1 / (self.n1 - 1.0);
        let g = (apow(e.x, q2) + apow(e.y, q2)).powf(1.0 / q2);
        let big = (apow(g, q1) + apow(e.z, q1)).powf(1.0 / q1);
        let rho = (g / big).powf(q1 - 1.0);
        let z = spow(e.z / big, q1 - 1.0);
        let (x, y) = if g > 0.0 {
            (rho * spow(e.x / g, q2 - 1.0), rho * spow(e.y / g, q2 - 1.0))
        } else {
            (0.0, 0.0)
        };
        Vec3::new(a * x, b * y, c * z)
    }
}
