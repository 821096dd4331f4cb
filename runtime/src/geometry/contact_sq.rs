//! Contact geometry of superquadrics (ellipsoids included): against a plane, and pairwise.
//!
//! **Plane.** The deepest point of a convex body below a plane with unit normal n is its
//! support point along −n, so the signed distance is exact and closed-form (for the
//! ellipsoid h(−n) = √(nᵀ R A² Rᵀ n)).
//!
//! **Pairs: separating-axis maximisation on support functions.** For convex A and B and a unit
//! u (from A towards B), gap(u) = min_{b∈B} u·b − max_{a∈A} u·a = u·(s_B(−u) − s_A(u)). Its
//! maximum over u is the signed distance: the distance when the bodies are apart (the
//! separating-hyperplane theorem), minus the penetration depth when they overlap (the
//! minimum translation distance, the distance from the origin to the boundary of the
//! Minkowski difference A − B; see e.g. van den Bergen 2003, "Collision Detection in
//! Interactive 3D Environments", §4.3). The maximiser is the contact normal, and the witness
//! points a = s_A(u), b = s_B(−u) satisfy the common-normal condition b − a ∥ u used by
//! common-normal methods (Lin & Ng 1995; Wellmann, Lillie & Wriggers 2008).
//!
//! The maximisation is Newton's method on the sphere of directions: the gradient of the
//! support function is the support point and its Hessian the radius-of-curvature tensor at
//! that point (Schneider, "Convex Bodies", §2.5), so the tangent gradient is P(b − a) and the
//! Hessian of −gap is R_A + R_B + gap·I on the tangent plane. Steps are safeguarded by a
//! backtracking line search (gap never decreases), with a gradient step where the Hessian is
//! not positive definite (deep penetration); the search starts from the line of centres and
//! the bodies' axes, and the best local maximum is kept. This is exact to the tolerance
//! (no polytope approximation, unlike GJK/EPA on a sampled support map) and needs only the
//! closed-form support map and curvatures.
//!
//! Behaviour (tested for blockiness 2–8, aspect ratio up to 5, random orientations):
//! distances are never below a dense search over 20 000 directions; for separated pairs the
//! witness points certify the distance (|b − a| equals gap(u) to 1e-6 of the size, mostly to
//! round-off). Flat faces of blocky shapes have zero curvature; curvature below 1e-6 of the
//! inverse bounding radius is clamped, which only shortens Newton steps. Where a witness lies
//! on such a flat face (parallel faces), distance and normal converge but the witness points
//! are not unique; `converged` may then be false and the contact point is only one point of
//! the touching patch.

use super::numerics::sym2_eigen;
use super::superquadric::Superquadric;
use super::{tangent_basis, SupportMap};
use crate::math::{Quat, Vec3};

/// A superquadric placed in the world: centre and orientation (body → world).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed<'a> {
    /// The shape (body frame).
    pub shape: &'a Superquadric,
    /// Centre, m.
    pub position: Vec3,
    /// Orientation, body → world.
    pub orientation: Quat,
}

impl Placed<'_> {
    /// World support point along `d`.
    #[inline]
    pub fn support(&self, d: Vec3) -> Vec3 {
        let db = self.orientation.rotate_inv(d);
        let local = if self.shape.is_ellipsoid() {
            // Closed form A²d/|Ad|, without the general map's powers.
            let e = db.mul_elem(self.shape.semi_axes);
            let h = e.norm();
            if h > 0.0 {
                e.mul_elem(self.shape.semi_axes) / h
            } else {
                Vec3::ZERO
            }
        } else {
            self.shape.support(db)
        };
        self.position + self.orientation.rotate(local)
    }

    /// The radius-of-curvature tensor at the support point `p` along the unit `d`, as the
    /// quadratic form on the tangent vectors (t1, t2): (t1ᵀRt1, t1ᵀRt2, t2ᵀRt2). For an
    /// ellipsoid it is the Hessian of h(d) = |Ad|, (A² − p pᵀ)/h in the body frame; for a
    /// superquadric it comes from the principal curvatures at `p`, each at least `k_min`.
    #[inline]
    pub fn tangent_radius(
        &self,
        d: Vec3,
        p: Vec3,
        t1: Vec3,
        t2: Vec3,
        k_min: f64,
    ) -> (f64, f64, f64) {
        if self.shape.is_ellipsoid() {
            let ax = self.shape.semi_axes;
            let db = self.orientation.rotate_inv(d);
            let e = db.mul_elem(ax);
            let h = e.norm();
            let pb = e.mul_elem(ax) / h;
            let a1 = self.orientation.rotate_inv(t1);
            let a2 = self.orientation.rotate_inv(t2);
            let (e1, e2) = (a1.mul_elem(ax), a2.mul_elem(ax));
            let (p1, p2) = (pb.dot(a1), pb.dot(a2));
            return (
                (e1.dot(e1) - p1 * p1) / h,
                (e1.dot(e2) - p1 * p2) / h,
                (e2.dot(e2) - p2 * p2) / h,
            );
        }
        let r = self.radius_tensor(p, k_min);
        let q = |x: Vec3, y: Vec3| {
            let (xa, ya) = (x.to_array(), y.to_array());
            let mut s = 0.0;
            for i in 0..3 {
                for j in 0..3 {
                    s += xa[i] * r[i][j] * ya[j];
                }
            }
            s
        };
        (q(t1, t1), q(t1, t2), q(t2, t2))
    }

    /// World radius-of-curvature tensor at the world surface point `p`.
    fn radius_tensor(&self, p: Vec3, k_min: f64) -> [[f64; 3]; 3] {
        let local = self.orientation.rotate_inv(p - self.position);
        let rb = self.shape.radius_tensor(local, k_min);
        let r = self.orientation.to_matrix();
        let mut out = [[0.0; 3]; 3];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                let mut s = 0.0;
                for k in 0..3 {
                    for l in 0..3 {
                        s += r[i][k] * rb[k][l] * r[j][l];
                    }
                }
                *v = s;
            }
        }
        out
    }

    /// Local radii of curvature (Gaussian, 1/√(κ1κ2)) at the world surface point `p`.
    pub fn gaussian_radius(&self, p: Vec3) -> f64 {
        let local = self.orientation.rotate_inv(p - self.position);
        if self.shape.is_ellipsoid() {
            // K = 1/(a²b²c² (x²/a⁴ + y²/b⁴ + z²/c⁴)²) on the ellipsoid, so 1/√K in closed form.
            let ax = self.shape.semi_axes;
            let q = local.x * local.x / ax.x.powi(4)
                + local.y * local.y / ax.y.powi(4)
                + local.z * local.z / ax.z.powi(4);
            return ax.x * ax.y * ax.z * q;
        }
        self.shape.principal_curvatures(local).gaussian_radius()
    }
}

/// A convex body placed in the world, as the contact methods need it: the support map, the
/// radius-of-curvature tensor there (on two tangent vectors) and the Gaussian radius.
pub trait Convex {
    /// Centre (a point inside), m.
    fn center(&self) -> Vec3;
    /// The body's three axes in the world (starting directions of a cold search).
    fn axes(&self) -> [Vec3; 3];
    /// World support point along `d` (any non-zero length).
    fn support(&self, d: Vec3) -> Vec3;
    /// The radius-of-curvature tensor at the support point `p` along the unit `d` on the
    /// tangent vectors (t1, t2): (t1ᵀRt1, t1ᵀRt2, t2ᵀRt2), curvatures at least `k_min`.
    fn tangent_radius(&self, d: Vec3, p: Vec3, t1: Vec3, t2: Vec3, k_min: f64) -> (f64, f64, f64);
    /// Gaussian radius of curvature at the support point `p` along the unit `d`.
    fn gaussian_radius_at(&self, d: Vec3, p: Vec3) -> f64;
    /// The gauge (Minkowski functional) of the body about its centre at the world point `p`:
    /// the factor by which the body, scaled about its centre, passes through `p` (below 1
    /// inside, 1 on the surface), and an outward normal of that scaled surface at `p` (any
    /// length; zero at the centre). The gauge is convex and 1/r-Lipschitz for a body that
    /// holds the ball of radius r about its centre, so (F(p) − 1)·r bounds the distance of
    /// an outside point from below (used by [`super::sq_poly`] to prune polytope vertices).
    fn gauge(&self, p: Vec3) -> (f64, Vec3);
}

impl Convex for Placed<'_> {
    fn center(&self) -> Vec3 {
        self.position
    }

    fn axes(&self) -> [Vec3; 3] {
        [
            self.orientation.rotate(Vec3::new(1.0, 0.0, 0.0)),
            self.orientation.rotate(Vec3::new(0.0, 1.0, 0.0)),
            self.orientation.rotate(Vec3::new(0.0, 0.0, 1.0)),
        ]
    }

    #[inline]
    fn support(&self, d: Vec3) -> Vec3 {
        Placed::support(self, d)
    }

    #[inline]
    fn tangent_radius(&self, d: Vec3, p: Vec3, t1: Vec3, t2: Vec3, k_min: f64) -> (f64, f64, f64) {
        Placed::tangent_radius(self, d, p, t1, t2, k_min)
    }

    #[inline]
    fn gaussian_radius_at(&self, _d: Vec3, p: Vec3) -> f64 {
        self.gaussian_radius(p)
    }

    fn gauge(&self, p: Vec3) -> (f64, Vec3) {
        let local = self.orientation.rotate_inv(p - self.position);
        let ax = self.shape.semi_axes;
        if self.shape.is_ellipsoid() {
            let e = Vec3::new(local.x / ax.x, local.y / ax.y, local.z / ax.z);
            let g = Vec3::new(e.x / ax.x, e.y / ax.y, e.z / ax.z);
            return (e.norm(), self.orientation.rotate(g));
        }
        // f + 1 is homogeneous of degree n1 in the point (see superquadric.rs), so its
        // n1-th root is the gauge; its gradient is along that of f.
        let f1 = (self.shape.inside_outside(local) + 1.0).max(0.0);
        (
            f1.powf(1.0 / self.shape.n1),
            self.orientation.rotate(self.shape.gradient(local)),
        )
    }
}

/// An ellipsoid placed in the world through its shape matrix M = R A² Rᵀ (symmetric; A the
/// semi-axes, R the orientation): support c + M d/√(dᵀMd), radius tensor (M − ppᵀ)/h. Formed
/// once per contact, it replaces the two quaternion rotations of every support evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldEllipsoid {
    pub(crate) center: Vec3,
    semi_axes: Vec3,
    /// M as (xx, xy, xz, yy, yz, zz).
    pub(crate) m: [f64; 6],
    axes: [Vec3; 3],
}

impl WorldEllipsoid {
    /// The ellipsoid with `semi_axes` along the body axes, centred at `center`, turned by
    /// `orientation` (body → world).
    pub fn new(semi_axes: Vec3, center: Vec3, orientation: Quat) -> WorldEllipsoid {
        let r = orientation.to_matrix();
        let a2 = [
            semi_axes.x * semi_axes.x,
            semi_axes.y * semi_axes.y,
            semi_axes.z * semi_axes.z,
        ];
        // Written out (not an iterator sum) so that the lanes of `ellipsoid_lanes` can
        // repeat it operation for operation.
        let m = |i: usize, j: usize| {
            r[i][0] * a2[0] * r[j][0] + r[i][1] * a2[1] * r[j][1] + r[i][2] * a2[2] * r[j][2]
        };
        WorldEllipsoid {
            center,
            semi_axes,
            m: [m(0, 0), m(0, 1), m(0, 2), m(1, 1), m(1, 2), m(2, 2)],
            axes: [
                Vec3::new(r[0][0], r[1][0], r[2][0]),
                Vec3::new(r[0][1], r[1][1], r[2][1]),
                Vec3::new(r[0][2], r[1][2], r[2][2]),
            ],
        }
    }

    #[inline]
    fn mul(&self, v: Vec3) -> Vec3 {
        let m = &self.m;
        Vec3::new(
            m[0] * v.x + m[1] * v.y + m[2] * v.z,
            m[1] * v.x + m[3] * v.y + m[4] * v.z,
            m[2] * v.x + m[4] * v.y + m[5] * v.z,
        )
    }
}

impl Convex for WorldEllipsoid {
    fn center(&self) -> Vec3 {
        self.center
    }

    fn axes(&self) -> [Vec3; 3] {
        self.axes
    }

    #[inline]
    fn support(&self, d: Vec3) -> Vec3 {
        let md = self.mul(d);
        let h = d.dot(md).sqrt();
        if h > 0.0 {
            // One division, not three: the divider is the slow unit of the Newton ascent.
            self.center + md * (1.0 / h)
        } else {
            self.center
        }
    }

    #[inline]
    fn tangent_radius(&self, d: Vec3, p: Vec3, t1: Vec3, t2: Vec3, _k_min: f64) -> (f64, f64, f64) {
        let h = (p - self.center).dot(d);
        let pr = p - self.center;
        let (m1, m2) = (self.mul(t1), self.mul(t2));
        let (p1, p2) = (pr.dot(t1), pr.dot(t2));
        let r = 1.0 / h;
        (
            (t1.dot(m1) - p1 * p1) * r,
            (t1.dot(m2) - p1 * p2) * r,
            (t2.dot(m2) - p2 * p2) * r,
        )
    }

    /// The ellipsoid's closed form, a b c / (dᵀ M d). *Why it holds:* at the surface point
    /// (x, y, z) of the body frame the Gaussian curvature is K = 1 / (a²b²c² q²) with
    /// q = x²/a⁴ + y²/b⁴ + z²/c⁴ (Weisstein, "Ellipsoid", MathWorld; do Carmo, *Differential
    /// Geometry of Curves and Surfaces*, §3-3), and the support function along that point's
    /// unit normal d is h = 1/√q = √(dᵀ M d); so K = h⁴ / (abc)². *Why this form:* one
    /// product with M and a division, where the tangent curvature tensor took two products,
    /// the tangent basis and a square root, for each body of every contact.
    #[inline]
    fn gaussian_radius_at(&self, d: Vec3, _p: Vec3) -> f64 {
        let s = self.semi_axes;
        s.x * s.y * s.z / d.dot(self.mul(d))
    }

    fn gauge(&self, p: Vec3) -> (f64, Vec3) {
        let x = p - self.center;
        let ax = self.semi_axes;
        let e = Vec3::new(
            self.axes[0].dot(x) / ax.x,
            self.axes[1].dot(x) / ax.y,
            self.axes[2].dot(x) / ax.z,
        );
        let g =
            self.axes[0] * (e.x / ax.x) + self.axes[1] * (e.y / ax.y) + self.axes[2] * (e.z / ax.z);
        (e.norm(), g)
    }
}

/// The geometry of one contact (or near-contact).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactGeometry {
    /// Signed distance: positive apart, negative overlapping (−depth), m.
    pub distance: f64,
    /// Unit normal from the first body towards the second (from the wall into the particle
    /// for a plane).
    pub normal: Vec3,
    /// Contact point: midway between the witness points, m.
    pub point: Vec3,
    /// Witness point on the first body (its support point along the normal), m.
    pub witness_a: Vec3,
    /// Witness point on the second body (its support point against the normal), m.
    pub witness_b: Vec3,
    /// Gaussian radius of curvature of the first body at its witness point (∞ for a plane).
    pub radius_a: f64,
    /// Gaussian radius of curvature of the second body at its witness point.
    pub radius_b: f64,
    /// Newton iterations used (0 for the closed-form plane).
    pub iterations: u32,
    /// Whether the tangent gradient fell below tolerance.
    pub converged: bool,
}

impl ContactGeometry {
    /// Reduced radius 1/(1/R_a + 1/R_b) for a Hertz-type law.
    pub fn reduced_radius(&self) -> f64 {
        1.0 / (1.0 / self.radius_a + 1.0 / self.radius_b)
    }
}

/// A superquadric against the plane through `point` with unit `normal` (pointing from the
/// wall into the half-space the particle lives in). Exact, closed form.
pub fn plane_contact(body: &Placed, point: Vec3, normal: Vec3) -> ContactGeometry {
    let n = normal / normal.norm();
    let deep = body.support(-n);
    let distance = n.dot(deep - point);
    plane_geometry(body, n, deep, distance)
}

/// [`plane_contact`] where the body overlaps the plane (distance < 0, or NaN), else `None`
/// without the curvature (most of a wall's candidates are apart).
pub fn plane_overlap(body: &Placed, point: Vec3, normal: Vec3) -> Option<ContactGeometry> {
    let n = normal / normal.norm();
    let deep = body.support(-n);
    let distance = n.dot(deep - point);
    (distance < 0.0 || distance.is_nan()).then(|| plane_geometry(body, n, deep, distance))
}

/// The contact of `body` (of bounding radius `bound` about its centre) with the surface of
/// the infinite cylinder of unit `axis` through `center` and radius `radius`, the body inside
/// it (a drum, `inside`) or outside it (a pillar), where they overlap (distance < 0, or NaN),
/// else `None`. Exact: the distance is that of the body's projection across the axis from
/// the circle.
///
/// Both sides are a maximisation over one angle θ of the radial direction u(θ) across the
/// axis. Inside, the body's largest radial reach F(θ) = u·(s(u) − c) (the support point s
/// along u, c on the axis): distance R − max F. Outside, F(θ) = u·(s(−u) − c), the body's
/// nearest radial extent: distance max F − R, the separating-axis maximum (an infinite
/// cylinder separates from a convex body only along directions across its axis, so the
/// maximum is the signed distance, or minus the depth). With t = du/dθ, F′ = t·(s − c) (the
/// support point is the support function's gradient) and F″ = −F ± tᵀRt (R the body's
/// radius-of-curvature tensor at s, + inside, − outside).
///
/// F is concave where F″ < 0: outside always (F ≈ R > 0 near a contact), inside wherever the
/// body's radii of curvature stay below its reach, as an ellipsoid's largest, a²/c, does in a
/// drum of radius well above it. There Newton's method from the radial direction of the
/// body's centre (where the tangent plane of the earlier method touched, off by about
/// L²/(2R) for a body of size L) converges in two or three steps. A blocky superquadric's
/// flat faces (unbounded radii) give F a maximum at each corner inside a drum, so there the
/// best of 17 directions across the body's angular width starts the search. Every search
/// keeps a bracket on the sign of F′ and bisects it where a Newton step would leave it or
/// would not halve the step before.
pub fn cylinder_overlap(
    body: &Placed,
    bound: f64,
    (center, axis, radius): (Vec3, Vec3, f64),
    inside: bool,
) -> Option<ContactGeometry> {
    let a = axis / axis.norm();
    let w = body.position - center;
    let radial = w - a * w.dot(a);
    let rho = radial.norm();
    if rho.is_nan() || rho <= 1e-300 {
        return None;
    }
    // Every point of the body is within `bound` of its centre, so its reach is within
    // `bound` of ρ: most candidates of a wall's list are clear of it by that test.
    if (inside && rho + bound < radius) || (!inside && rho - bound > radius) {
        return None;
    }
    let e1 = radial / rho;
    let e2 = a.cross(e1);
    let sign = if inside { 1.0 } else { -1.0 };
    let sq = body.shape;
    if sq.is_ellipsoid() {
        return ellipsoid_cylinder(body, (e1, e2, rho), radius, inside);
    }
    // Curvatures at least 1e-3 of the body's smallest: a flat face's unbounded radius only
    // makes F″ non-negative, where the search bisects.
    let k_min = 1e-3 / sq.semi_axes.max_elem();
    let at = |theta: f64| {
        let (sn, cs) = theta.sin_cos();
        let u = e1 * cs + e2 * sn;
        let s = body.support(u * sign);
        (u.dot(s - center), e2 * cs - e1 * sn, u, s)
    };
    // The directions of the body's points from the axis lie within α of the centre's.
    let alpha = if rho > bound {
        (bound / rho).asin()
    } else {
        std::f64::consts::PI
    };
    // Outside, F is concave near its maximum; inside, a superquadric (the ellipsoids took
    // their closed form above) may have one at each corner: scanned first.
    let (mut lo, mut hi, mut theta) = (-alpha, alpha, 0.0);
    if inside {
        const N: usize = 16;
        let h = 2.0 * alpha / N as f64;
        let mut best = (f64::NEG_INFINITY, 0.0);
        for k in 0..=N {
            let th = -alpha + h * k as f64;
            let f = at(th).0;
            if f > best.0 {
                best = (f, th);
            }
        }
        theta = best.1;
        (lo, hi) = ((theta - h).max(-alpha), (theta + h).min(alpha));
    }
    // F, F′ = t·(s − c), F″ = −F ± tᵀRt at θ.
    let eval = |theta: f64| {
        let (f, t, u, s) = at(theta);
        let (rt, _, _) = body.tangent_radius(u * sign, s, t, a, k_min);
        (f, t.dot(s - center), -f + sign * rt)
    };
    let (theta, f) = bracketed_max(theta, (lo, hi), eval);
    let (_, _, u, s) = at(theta);
    let distance = if inside { radius - f } else { f - radius };
    let n = u * -sign;
    (distance < 0.0 || distance.is_nan()).then(|| plane_geometry(body, n, s, distance))
}

/// [`cylinder_overlap`] of an ellipsoid, in closed form but for one scalar Newton search.
/// With the body-frame images of the radial basis (e1, e2) and A the semi-axes, its support
/// function across the axis is h(θ) = √q, q = P cos²θ + 2S cosθ sinθ + Q sin²θ (P = |A e1|²,
/// Q = |A e2|², S = (A e1)·(A e2)), and the centre's reach ρ cos θ, so F = ρ cos θ ± h:
/// three numbers and a sine and cosine a step, no rotation. F is concave wherever ρ exceeds
/// the largest radius of curvature a²/c; the search brackets and bisects as the general one.
fn ellipsoid_cylinder(
    body: &Placed,
    (e1, e2, rho): (Vec3, Vec3, f64),
    radius: f64,
    inside: bool,
) -> Option<ContactGeometry> {
    let ax = body.shape.semi_axes;
    let b1 = body.orientation.rotate_inv(e1).mul_elem(ax);
    let b2 = body.orientation.rotate_inv(e2).mul_elem(ax);
    let (p, q, sx) = (b1.dot(b1), b2.dot(b2), b1.dot(b2));
    // Apart for sure: inside, the reach is at most ρ plus the largest extent across the axis
    // (the larger eigenvalue's root); outside, at least the nearest reach along e1.
    if inside {
        let big = 0.5 * (p + q) + (0.25 * (p - q) * (p - q) + sx * sx).sqrt();
        if rho + big.sqrt() < radius {
            return None;
        }
    } else if rho - p.sqrt() > radius {
        return None;
    }
    let sign = if inside { 1.0 } else { -1.0 };
    // F, F′, F″ at θ.
    let eval = |theta: f64| {
        let (sn, cs) = theta.sin_cos();
        let qq = p * cs * cs + 2.0 * sx * cs * sn + q * sn * sn;
        let d1 = 2.0 * ((q - p) * cs * sn + sx * (cs * cs - sn * sn));
        let d2 = 2.0 * ((q - p) * (cs * cs - sn * sn) - 4.0 * sx * cs * sn);
        let h = qq.sqrt();
        let (h1, h2) = (d1 / (2.0 * h), d2 / (2.0 * h) - d1 * d1 / (4.0 * h * qq));
        (
            rho * cs + sign * h,
            -rho * sn + sign * h1,
            -rho * cs + sign * h2,
        )
    };
    let bound = ax.max_elem();
    let alpha = if rho > bound {
        (bound / rho).asin()
    } else {
        std::f64::consts::PI
    };
    let (theta, f) = bracketed_max(0.0, (-alpha, alpha), eval);
    let distance = if inside { radius - f } else { f - radius };
    if !(distance < 0.0 || distance.is_nan()) {
        return None;
    }
    let (sn, cs) = theta.sin_cos();
    let u = e1 * cs + e2 * sn;
    let deep = body.support(u * sign);
    Some(plane_geometry(body, u * -sign, deep, distance))
}

/// The maximum of F(θ) over [lo, hi] from `theta`, `eval` giving (F, F′, F″) at θ: Newton's
/// method kept in a bracket on the sign of F′, which it bisects where a Newton step would
/// leave it or would not halve the step before, so that a wrong F″ cannot make it cycle (as
/// in Numerical Recipes' `rtsafe`). Returns θ and F there.
fn bracketed_max(
    mut theta: f64,
    (mut lo, mut hi): (f64, f64),
    mut eval: impl FnMut(f64) -> (f64, f64, f64),
) -> (f64, f64) {
    let mut before = hi - lo;
    let (mut f, mut df, mut d2f) = eval(theta);
    for _ in 0..MAX_CYLINDER_STEPS {
        // The bracket closes on the maximum from the side of the slope.
        if df > 0.0 {
            lo = theta;
        } else {
            hi = theta;
        }
        let newton = theta - df / d2f;
        let take = d2f < 0.0 && newton > lo && newton < hi && (newton - theta).abs() < 0.5 * before;
        let next = if take { newton } else { 0.5 * (lo + hi) };
        let step = next - theta;
        before = step.abs();
        theta = next;
        (f, df, d2f) = eval(theta);
        if step.is_nan() || step.abs() <= if take { NEWTON_DONE } else { 1e-13 } {
            break;
        }
    }
    (theta, f)
}

/// Steps of [`cylinder_overlap`]'s search at most (Newton's, or bisections of its bracket;
/// it stops after a Newton step below [`NEWTON_DONE`] or a bisection below 1e-13 rad).
const MAX_CYLINDER_STEPS: usize = 60;

/// A Newton step of [`cylinder_overlap`] below this (rad) ends the search: the angle is then
/// off by about its square times F‴/F″, and the reach by F″ times that squared, far below
/// round-off.
const NEWTON_DONE: f64 = 1e-8;

/// The plane contact of `body` with its deepest point `deep` at `distance` along `n`.
fn plane_geometry(body: &Placed, n: Vec3, deep: Vec3, distance: f64) -> ContactGeometry {
    let on_plane = deep - n * distance;
    ContactGeometry {
        distance,
        normal: n,
        point: (deep + on_plane) * 0.5,
        witness_a: on_plane,
        witness_b: deep,
        radius_a: f64::INFINITY,
        radius_b: body.gaussian_radius(deep),
        iterations: 0,
        converged: true,
    }
}

/// Exact ellipsoid–plane signed distance by the closed form n·(x − q) − √(nᵀ R A² Rᵀ n)
/// (used to test [`plane_contact`]); `semi_axes` along the body axes.
pub fn ellipsoid_plane_distance(
    semi_axes: Vec3,
    position: Vec3,
    orientation: Quat,
    point: Vec3,
    normal: Vec3,
) -> f64 {
    let n = normal / normal.norm();
    let nb = orientation.rotate_inv(n);
    let h = (nb.x * nb.x * semi_axes.x * semi_axes.x
        + nb.y * nb.y * semi_axes.y * semi_axes.y
        + nb.z * nb.z * semi_axes.z * semi_axes.z)
        .sqrt();
    n.dot(position - point) - h
}

/// gap(u) and the witness points: u·(s_B(−u) − s_A(u)), positive when u separates.
pub fn gap<A: Convex + ?Sized, B: Convex + ?Sized>(a: &A, b: &B, u: Vec3) -> (f64, Vec3, Vec3) {
    let wa = a.support(u);
    let wb = b.support(-u);
    (u.dot(wb - wa), wa, wb)
}

/// Signed distance, normal and contact point of two superquadrics (see the module comment):
/// Newton's method on the sphere of directions from several starts.
pub fn pair_contact(a: &Placed, b: &Placed) -> ContactGeometry {
    let scale = a.shape.bounding_radius() + b.shape.bounding_radius();
    pair_contact_scaled(a, b, scale)
}

/// [`pair_contact`] with the sum of the bounding radii given (a superquadric's takes a
/// search to compute; the engine keeps it per shape).
pub fn pair_contact_scaled<A: Convex + ?Sized, B: Convex + ?Sized>(
    a: &A,
    b: &B,
    scale: f64,
) -> ContactGeometry {
    let mut starts = Vec::with_capacity(7);
    let d = b.center() - a.center();
    if d.norm() > 0.0 {
        starts.push(d / d.norm());
    }
    for axes in [a.axes(), b.axes()] {
        for w in axes {
            // The sign that points from A towards B.
            starts.push(if w.dot(d) >= 0.0 { w } else { -w });
        }
    }
    // Newton from the three best starts; keep the best local maximum.
    let mut ranked: Vec<(f64, Vec3)> = starts.iter().map(|&u| (gap(a, b, u).0, u)).collect();
    ranked.sort_by(|x, y| y.0.total_cmp(&x.0));
    let mut best: Option<ContactGeometry> = None;
    for &(_, u0) in ranked.iter().take(3) {
        let c = newton(a, b, u0, scale);
        if best.is_none_or(|b| c.distance > b.distance) {
            best = Some(c);
        }
    }
    // `starts` is never empty (six axes), so `best` is set; fall back to the first start.
    best.unwrap_or_else(|| newton(a, b, ranked[0].1, scale))
}

/// Newton ascent of gap(u) from `u0`; `scale` is the sum of the bounding radii.
pub fn newton<A: Convex + ?Sized, B: Convex + ?Sized>(
    a: &A,
    b: &B,
    u0: Vec3,
    scale: f64,
) -> ContactGeometry {
    let u = u0 / u0.norm();
    let (g, wa, wb) = gap(a, b, u);
    newton_from(a, b, (u, g, wa, wb), scale, 1e-11)
}

/// Newton ascent from the unit `u` whose gap and witness points are known (`start` =
/// (u, gap, witness a, witness b)), stopping when the tangent gradient is below
/// `tol × scale`. [`newton`] asks for 1e-11; a time step needs far less: the gap's error is
/// about |∇|²/(2H) with H ≳ scale, so `tol` = 1e-8 leaves an error of 1e-16 of the size.
pub fn newton_from<A: Convex + ?Sized, B: Convex + ?Sized>(
    a: &A,
    b: &B,
    start: (Vec3, f64, Vec3, Vec3),
    scale: f64,
    tol: f64,
) -> ContactGeometry {
    let k_min = 1e-6 / scale;
    let (mut u, mut g, mut wa, mut wb) = start;
    let mut iterations = 0;
    let mut converged = false;
    let tangent_gradient = |u: Vec3, wa: Vec3, wb: Vec3| {
        let (t1, t2) = tangent_basis(u);
        let diff = wb - wa;
        (t1, t2, t1.dot(diff), t2.dot(diff))
    };
    for _ in 0..200 {
        iterations += 1;
        let (t1, t2, g1, g2) = tangent_gradient(u, wa, wb);
        // |∇|², compared squared (no square root on the ascent's path).
        let gnorm2 = g1 * g1 + g2 * g2;
        // The gap is flat at its maximum: rounding of the gap (1e-16 of the positions) allows
        // |∇| down to about 1e-8 of the size from values alone; the Newton step, computed from
        // the gradient itself, gets below 1e-11.
        let tol_s = tol * scale;
        if gnorm2 <= tol_s * tol_s {
            converged = true;
            break;
        }
        let (a11, a12, a22) = a.tangent_radius(u, wa, t1, t2, k_min);
        let (b11, b12, b22) = b.tangent_radius(-u, wb, t1, t2, k_min);
        // −Hess gap on the tangent plane; where it is not positive definite (far from the
        // maximum of a deep overlap) its eigenvalues are replaced by their magnitudes, floored
        // at 1e-3 of the size (a modified Newton step).
        let (h11, h12, h22) = (a11 + b11 + g, a12 + b12, a22 + b22 + g);
        let floor = 1e-3 * scale;
        let mean = 0.5 * (h11 + h22);
        let half = 0.5 * (h11 - h22);
        let lmin = mean - (half * half + h12 * h12).sqrt();
        let (mut w1, mut w2, gain) = if lmin >= floor {
            // Positive definite (the usual case near the maximum): the Newton step H⁻¹∇
            // directly, without the eigenvectors.
            let r = 1.0 / (h11 * h22 - h12 * h12);
            let (w1, w2) = ((h22 * g1 - h12 * g2) * r, (h11 * g2 - h12 * g1) * r);
            (w1, w2, 0.5 * (g1 * w1 + g2 * w2))
        } else {
            let ((l1, l2), (c, s)) = sym2_eigen(h11, h12, h22);
            let (l1, l2) = (l1.abs().max(floor), l2.abs().max(floor));
            // Components of the gradient along the eigenvectors (c, s) and (−s, c).
            let (p1, p2) = (c * g1 + s * g2, -s * g1 + c * g2);
            let (z1, z2) = (p1 / l1, p2 / l2);
            (c * z1 - s * z2, s * z1 + c * z2, 0.5 * (p1 * z1 + p2 * z2))
        };
        // Predicted gain ½ gᵀH⁻¹g below rounding of the gap: converged in u and in the
        // distance even where the witness points are ill-conditioned (parallel flat faces of
        // blocky shapes, whose support point moves far for a tiny change of u).
        if gain <= 1e-14 * scale {
            converged = true;
            break;
        }
        let mut accepted = false;
        for _ in 0..60 {
            let un = u + t1 * w1 + t2 * w2;
            let un = un * (1.0 / un.norm());
            let (gn, na, nb) = gap(a, b, un);
            // Accept an ascent, or (within rounding of the gap) a smaller gradient.
            let flat = gn >= g - 1e-15 * scale && {
                let (_, _, n1, n2) = tangent_gradient(un, na, nb);
                n1 * n1 + n2 * n2 < gnorm2
            };
            if gn > g || flat {
                (u, g, wa, wb) = (un, gn, na, nb);
                accepted = true;
                break;
            }
            w1 *= 0.5;
            w2 *= 0.5;
        }
        if !accepted {
            // No progress within rounding: a maximum to the precision of the support map.
            let loose = 1e-7 * scale;
            converged = gnorm2 <= loose * loose;
            break;
        }
    }
    ContactGeometry {
        distance: g,
        normal: u,
        point: (wa + wb) * 0.5,
        witness_a: wa,
        witness_b: wb,
        radius_a: a.gaussian_radius_at(u, wa),
        radius_b: b.gaussian_radius_at(-u, wb),
        iterations,
        converged,
    }
}
