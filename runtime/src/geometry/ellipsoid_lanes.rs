//! The warm-started contact of ellipsoid pairs (spheres included), [`PAIR_LANES`] pairs at a
//! time: [`contact_sq::gap`] along last step's direction, then the Newton ascent of
//! [`contact_sq::newton_from`] on two [`WorldEllipsoid`]s, in lanes (`runtime::lanes`).
//!
//! Lane by lane the result has the bits of the scalar code: every operation is the scalar
//! one in the same order (Rust does not contract a multiply and an add into one rounding).
//! A lane that takes a branch the lanes do not follow (a Hessian that is not positive
//! definite, a Newton step the line search must shorten, more than [`LANE_ITERATIONS`]
//! passes) is solved again by the scalar code from its start, which is then exactly what
//! the scalar path computes. *Why:* the ascent is a chain of dependent operations (support
//! maps, curvature tensors, a 2×2 solve, the next support maps); one pair at a time the CPU
//! waits on each result, and the contacts' Newton ascent was the largest cost of a bed of
//! spheroids.

use super::contact_sq::{self, ContactGeometry, WorldEllipsoid};
use crate::lanes::{B, L, Q, V};
use crate::math::{Quat, Vec3};

/// Pairs per [`LaneQueue`]: two AVX-512 vectors, so that two chains overlap.
pub const PAIR_LANES: usize = 16;

/// Passes of the Newton loop the lanes take (warm starts converge in two or three); a lane
/// that needs more goes to the scalar code.
pub const LANE_ITERATIONS: usize = 6;

type Lf = L<PAIR_LANES>;
type Bf = B<PAIR_LANES>;
type Vf = V<PAIR_LANES>;
type Qf = Q<PAIR_LANES>;

/// What the warm-started ascent found for a pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Warm {
    /// The start direction separates the pair: its (positive) gap.
    Apart(f64),
    /// The Newton ascent's result (the pair may still be apart: distance ≥ 0).
    Found(ContactGeometry),
}

/// An ellipsoid placed in space (a sphere: equal semi-axes, any orientation).
#[derive(Debug, Clone, Copy)]
pub struct Placement {
    /// Centre, m.
    pub center: Vec3,
    /// Orientation (body → space).
    pub orientation: Quat,
    /// Semi-axes along the body axes, m.
    pub semi_axes: Vec3,
}

impl Placement {
    /// Its [`WorldEllipsoid`] (what the lanes form in lanes).
    pub fn world(&self) -> WorldEllipsoid {
        WorldEllipsoid::new(self.semi_axes, self.center, self.orientation)
    }
}

/// One pair: the two ellipsoids, the start direction (unit, from `a` towards `b`) and the
/// sum of the bounding radii.
#[derive(Debug, Clone, Copy)]
pub struct WarmPair {
    /// First body.
    pub a: Placement,
    /// Second body.
    pub b: Placement,
    /// Start direction.
    pub u0: Vec3,
    /// Sum of the bounding radii (the scale of the tolerances).
    pub scale: f64,
}

/// The scalar reference of one lane: the gap along `u0`, then, unless that separates the
/// pair, [`contact_sq::newton_from`] with tolerance `tol`.
pub fn warm_newton(p: &WarmPair, tol: f64) -> Warm {
    let (a, b) = (p.a.world(), p.b.world());
    let (g0, wa, wb) = contact_sq::gap(&a, &b, p.u0);
    if g0 > 0.0 {
        return Warm::Apart(g0);
    }
    Warm::Found(contact_sq::newton_from(
        &a,
        &b,
        (p.u0, g0, wa, wb),
        p.scale,
        tol,
    ))
}

/// Field offsets of a pair in a [`LaneQueue`]: centre, orientation (w, x, y, z) and
/// semi-axes of each body, the start direction and the scale.
const CA: usize = 0;
const QA: usize = 3;
const SA: usize = 7;
const CB: usize = 10;
const QB: usize = 13;
const SB: usize = 17;
const U0: usize = 20;
const SCALE: usize = 23;
const FIELDS: usize = 24;

/// Up to [`PAIR_LANES`] pairs waiting for their ascent, stored field by field (each field a
/// row of lanes, so that the lanes load it with one vector load), with the caller's record
/// `T` of each.
#[derive(Debug, Clone)]
pub struct LaneQueue<T> {
    len: usize,
    f: [[f64; PAIR_LANES]; FIELDS],
    tags: Vec<T>,
}

impl<T> Default for LaneQueue<T> {
    fn default() -> Self {
        LaneQueue {
            len: 0,
            f: [[0.0; PAIR_LANES]; FIELDS],
            tags: Vec::with_capacity(PAIR_LANES),
        }
    }
}

impl<T> LaneQueue<T> {
    /// Pairs queued.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether none is queued.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether [`PAIR_LANES`] are queued.
    pub fn is_full(&self) -> bool {
        self.len == PAIR_LANES
    }

    /// Queues `p` with its record `tag`; the queue must not be full.
    #[inline]
    pub fn push(&mut self, p: &WarmPair, tag: T) {
        let e = self.len;
        let f = &mut self.f;
        for (v, at) in [
            (p.a.center, CA),
            (p.a.semi_axes, SA),
            (p.b.center, CB),
            (p.b.semi_axes, SB),
            (p.u0, U0),
        ] {
            f[at][e] = v.x;
            f[at + 1][e] = v.y;
            f[at + 2][e] = v.z;
        }
        for (q, at) in [(p.a.orientation, QA), (p.b.orientation, QB)] {
            f[at][e] = q.w;
            f[at + 1][e] = q.x;
            f[at + 2][e] = q.y;
            f[at + 3][e] = q.z;
        }
        f[SCALE][e] = p.scale;
        self.tags.push(tag);
        self.len += 1;
    }

    /// Pair `e` as queued.
    pub fn pair(&self, e: usize) -> WarmPair {
        let f = &self.f;
        let v = |at: usize| Vec3::new(f[at][e], f[at + 1][e], f[at + 2][e]);
        let q = |at: usize| Quat::new(f[at][e], f[at + 1][e], f[at + 2][e], f[at + 3][e]);
        WarmPair {
            a: Placement {
                center: v(CA),
                orientation: q(QA),
                semi_axes: v(SA),
            },
            b: Placement {
                center: v(CB),
                orientation: q(QB),
                semi_axes: v(SB),
            },
            u0: v(U0),
            scale: f[SCALE][e],
        }
    }

    /// Pair `e`'s start direction.
    pub fn u0(&self, e: usize) -> Vec3 {
        let f = &self.f;
        Vec3::new(f[U0][e], f[U0 + 1][e], f[U0 + 2][e])
    }

    /// Pair `e`'s centres.
    pub fn centres(&self, e: usize) -> (Vec3, Vec3) {
        let f = &self.f;
        (
            Vec3::new(f[CA][e], f[CA + 1][e], f[CA + 2][e]),
            Vec3::new(f[CB][e], f[CB + 1][e], f[CB + 2][e]),
        )
    }

    /// The records, in queue order.
    pub fn tags(&self) -> &[T] {
        &self.tags
    }

    /// Empties the queue.
    pub fn clear(&mut self) {
        self.len = 0;
        self.tags.clear();
    }

    /// [`warm_newton`] of every queued pair, in queue order, into `out` (the queue stays).
    pub fn solve(&mut self, tol: f64, out: &mut Vec<Warm>) {
        out.clear();
        let n = self.len;
        if n == 0 {
            return;
        }
        // A short group repeats its last pair in the unused lanes.
        for row in self.f.iter_mut() {
            let last = row[n - 1];
            row[n..].fill(last);
        }
        match crate::lanes::simd() {
            // SAFETY: the CPU supports AVX-512F (`simd` checked).
            #[cfg(target_arch = "x86_64")]
            crate::lanes::Simd::Avx512 => unsafe { lanes_avx512(self, tol, out) },
            // SAFETY: the CPU supports AVX (`simd` checked).
            #[cfg(target_arch = "x86_64")]
            crate::lanes::Simd::Avx => unsafe { lanes_avx(self, tol, out) },
            _ => lanes_body(self, tol, out),
        }
    }
}

/// [`lanes_body`] compiled for AVX-512F.
///
/// # Safety
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn lanes_avx512<T>(q: &LaneQueue<T>, tol: f64, out: &mut Vec<Warm>) {
    lanes_body(q, tol, out)
}

/// [`lanes_body`] compiled for AVX.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn lanes_avx<T>(q: &LaneQueue<T>, tol: f64, out: &mut Vec<Warm>) {
    lanes_body(q, tol, out)
}

/// An ellipsoid per lane: centre, shape matrix M (xx, xy, xz, yy, yz, zz) and the product
/// of the semi-axes.
#[derive(Clone, Copy)]
struct E {
    c: Vf,
    m: [Lf; 6],
    abc: Lf,
}

/// The vector of rows `at`, `at + 1`, `at + 2` of the queue's fields.
#[inline(always)]
fn row3(f: &[[f64; PAIR_LANES]; FIELDS], at: usize) -> Vf {
    Vf {
        x: L(f[at]),
        y: L(f[at + 1]),
        z: L(f[at + 2]),
    }
}

impl E {
    /// `WorldEllipsoid::new` of the body whose centre, orientation and semi-axes are the
    /// queue's rows from `c`, `q`, `s`, lane by lane.
    #[inline(always)]
    fn load(f: &[[f64; PAIR_LANES]; FIELDS], c: usize, q: usize, s: usize) -> E {
        let q = Qf {
            w: L(f[q]),
            x: L(f[q + 1]),
            y: L(f[q + 2]),
            z: L(f[q + 3]),
        };
        let ax = row3(f, s);
        let r = rotation_matrix(q);
        let a2 = [ax.x.mul(ax.x), ax.y.mul(ax.y), ax.z.mul(ax.z)];
        E {
            c: row3(f, c),
            abc: ax.x.mul(ax.y).mul(ax.z),
            m: [
                shape_entry(&r, &a2, 0, 0),
                shape_entry(&r, &a2, 0, 1),
                shape_entry(&r, &a2, 0, 2),
                shape_entry(&r, &a2, 1, 1),
                shape_entry(&r, &a2, 1, 2),
                shape_entry(&r, &a2, 2, 2),
            ],
        }
    }

    /// `WorldEllipsoid::mul`.
    #[inline(always)]
    fn mul(&self, v: Vf) -> Vf {
        let m = &self.m;
        Vf {
            x: m[0].mul(v.x).add(m[1].mul(v.y)).add(m[2].mul(v.z)),
            y: m[1].mul(v.x).add(m[3].mul(v.y)).add(m[4].mul(v.z)),
            z: m[2].mul(v.x).add(m[4].mul(v.y)).add(m[5].mul(v.z)),
        }
    }

    /// `WorldEllipsoid::support`.
    #[inline(always)]
    fn support(&self, d: Vf) -> Vf {
        let md = self.mul(d);
        let h = d.dot(md).sqrt();
        h.gt(Lf::splat(0.0))
            .select_v(self.c.add(md.mul_l(Lf::splat(1.0).div(h))), self.c)
    }

    /// `WorldEllipsoid::tangent_radius`.
    #[inline(always)]
    fn tangent_radius(&self, d: Vf, p: Vf, t1: Vf, t2: Vf) -> (Lf, Lf, Lf) {
        let h = p.sub(self.c).dot(d);
        let pr = p.sub(self.c);
        let (m1, m2) = (self.mul(t1), self.mul(t2));
        let (p1, p2) = (pr.dot(t1), pr.dot(t2));
        let r = Lf::splat(1.0).div(h);
        (
            t1.dot(m1).sub(p1.mul(p1)).mul(r),
            t1.dot(m2).sub(p1.mul(p2)).mul(r),
            t2.dot(m2).sub(p2.mul(p2)).mul(r),
        )
    }

    /// `WorldEllipsoid::gaussian_radius_at`: a b c / (dᵀ M d).
    #[inline(always)]
    fn gaussian_radius(&self, d: Vf) -> Lf {
        self.abc.div(d.dot(self.mul(d)))
    }
}

/// Entry (i, j) of the shape matrix R diag(a²) Rᵀ, as `WorldEllipsoid::new` sums it. *Why
/// a function:* as a closure it was not inlined, and each of the six calls went through
/// memory for its sixteen lanes.
#[inline(always)]
fn shape_entry(r: &[[Lf; 3]; 3], a2: &[Lf; 3], i: usize, j: usize) -> Lf {
    r[i][0]
        .mul(a2[0])
        .mul(r[j][0])
        .add(r[i][1].mul(a2[1]).mul(r[j][1]))
        .add(r[i][2].mul(a2[2]).mul(r[j][2]))
}

/// `Quat::to_matrix`.
#[inline(always)]
fn rotation_matrix(q: Qf) -> [[Lf; 3]; 3] {
    let Qf { w, x, y, z } = q;
    let (one, two) = (Lf::splat(1.0), Lf::splat(2.0));
    [
        [
            one.sub(two.mul(y.mul(y).add(z.mul(z)))),
            two.mul(x.mul(y).sub(w.mul(z))),
            two.mul(x.mul(z).add(w.mul(y))),
        ],
        [
            two.mul(x.mul(y).add(w.mul(z))),
            one.sub(two.mul(x.mul(x).add(z.mul(z)))),
            two.mul(y.mul(z).sub(w.mul(x))),
        ],
        [
            two.mul(x.mul(z).sub(w.mul(y))),
            two.mul(y.mul(z).add(w.mul(x))),
            one.sub(two.mul(x.mul(x).add(y.mul(y)))),
        ],
    ]
}

/// `tangent_basis`.
#[inline(always)]
fn basis(n: Vf) -> (Vf, Vf) {
    let s =
        n.z.ge(Lf::splat(0.0))
            .select(Lf::splat(1.0), Lf::splat(-1.0));
    let a = Lf::splat(-1.0).div(s.add(n.z));
    let b = n.x.mul(n.y).mul(a);
    (
        Vf {
            x: Lf::splat(1.0).add(s.mul(n.x).mul(n.x).mul(a)),
            y: s.mul(b),
            z: s.neg().mul(n.x),
        },
        Vf {
            x: b,
            y: s.add(n.y.mul(n.y).mul(a)),
            z: n.y.neg(),
        },
    )
}

/// `contact_sq::gap`.
#[inline(always)]
fn gap(a: &E, b: &E, u: Vf) -> (Lf, Vf, Vf) {
    let wa = a.support(u);
    let wb = b.support(u.neg());
    (u.dot(wb.sub(wa)), wa, wb)
}

/// The tangent gradient's components and its squared norm.
#[inline(always)]
fn gradient(t1: Vf, t2: Vf, wa: Vf, wb: Vf) -> (Lf, Lf, Lf) {
    let diff = wb.sub(wa);
    let (g1, g2) = (t1.dot(diff), t2.dot(diff));
    (g1, g2, g1.mul(g1).add(g2.mul(g2)))
}

#[inline(always)]
fn lanes_body<T>(queue: &LaneQueue<T>, tol: f64, out: &mut Vec<Warm>) {
    let (n, f) = (queue.len, &queue.f);
    let (a, b) = (E::load(f, CA, QA, SA), E::load(f, CB, QB, SB));
    let scale = L(f[SCALE]);
    let mut u = row3(f, U0);
    let (g0, wa0, wb0) = gap(&a, &b, u);
    let (mut g, mut wa, mut wb) = (g0, wa0, wb0);
    let k = Lf::splat;
    let (tol_s, floor) = (k(tol).mul(scale), k(1e-3).mul(scale));
    let tol_s2 = tol_s.mul(tol_s);
    let (gain_tol, flat_tol) = (k(1e-14).mul(scale), k(1e-15).mul(scale));
    let apart = g0.gt(k(0.0));
    let mut active = apart.not();
    let mut scalar = Bf::splat(false);
    let mut iterations = [0u32; PAIR_LANES];
    // The tangent basis and gradient at `u`: a pass takes them from the one before, which
    // formed them at the direction it accepted (the same operations on the same values).
    let (mut t1, mut t2) = basis(u);
    let (mut g1, mut g2, mut gnorm2) = gradient(t1, t2, wa, wb);
    for _ in 0..LANE_ITERATIONS {
        if !active.any() {
            break;
        }
        for (it, &on) in iterations.iter_mut().zip(&active.0) {
            *it += on as u32;
        }
        active = active.and(gnorm2.le(tol_s2).not());
        // Warm starts mostly converge together on the second pass: it then ends here,
        // without the curvatures and the trial step nobody takes.
        if !active.any() {
            break;
        }
        let (a11, a12, a22) = a.tangent_radius(u, wa, t1, t2);
        let (b11, b12, b22) = b.tangent_radius(u.neg(), wb, t1, t2);
        let (h11, h12, h22) = (a11.add(b11).add(g), a12.add(b12), a22.add(b22).add(g));
        let mean = k(0.5).mul(h11.add(h22));
        let half = k(0.5).mul(h11.sub(h22));
        let lmin = mean.sub(half.mul(half).add(h12.mul(h12)).sqrt());
        let definite = lmin.ge(floor);
        scalar = scalar.or(active.and(definite.not()));
        active = active.and(definite);
        let r = k(1.0).div(h11.mul(h22).sub(h12.mul(h12)));
        let w1 = h22.mul(g1).sub(h12.mul(g2)).mul(r);
        let w2 = h11.mul(g2).sub(h12.mul(g1)).mul(r);
        let gain = k(0.5).mul(g1.mul(w1).add(g2.mul(w2)));
        active = active.and(gain.le(gain_tol).not());
        let un = u.add(t1.mul_l(w1)).add(t2.mul_l(w2));
        let un = un.mul_l(k(1.0).div(un.norm()));
        let (gn, na, nb) = gap(&a, &b, un);
        let (s1, s2) = basis(un);
        let (n1, n2, nnorm2) = gradient(s1, s2, na, nb);
        let flat = gn.ge(g.sub(flat_tol)).and(gnorm2.gt(nnorm2));
        let accept = gn.gt(g).or(flat);
        scalar = scalar.or(active.and(accept.not()));
        active = active.and(accept);
        u = active.select_v(un, u);
        g = active.select(gn, g);
        wa = active.select_v(na, wa);
        wb = active.select_v(nb, wb);
        t1 = active.select_v(s1, t1);
        t2 = active.select_v(s2, t2);
        g1 = active.select(n1, g1);
        g2 = active.select(n2, g2);
        gnorm2 = active.select(nnorm2, gnorm2);
    }
    // Lanes still going after the passes the lanes take.
    scalar = scalar.or(active);
    let ra = a.gaussian_radius(u);
    let rb = b.gaussian_radius(u.neg());
    let point = wa.add(wb).mul_s(0.5);
    for (e, &passes) in iterations.iter().enumerate().take(n) {
        out.push(if apart.0[e] {
            Warm::Apart(g0.0[e])
        } else if scalar.0[e] {
            let p = queue.pair(e);
            Warm::Found(contact_sq::newton_from(
                &p.a.world(),
                &p.b.world(),
                (p.u0, g0.0[e], wa0.get(e), wb0.get(e)),
                p.scale,
                tol,
            ))
        } else {
            Warm::Found(ContactGeometry {
                distance: g.0[e],
                normal: u.get(e),
                point: point.get(e),
                witness_a: wa.get(e),
                witness_b: wb.get(e),
                radius_a: ra.0[e],
                radius_b: rb.0[e],
                iterations: passes,
                converged: true,
            })
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn bits(w: &Warm) -> Vec<u64> {
        match w {
            Warm::Apart(g) => vec![g.to_bits()],
            Warm::Found(c) => {
                let v = |v: Vec3| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
                let mut out = vec![c.distance.to_bits(), c.radius_a.to_bits()];
                out.push(c.radius_b.to_bits());
                out.extend(v(c.normal));
                out.extend(v(c.point));
                out.extend(v(c.witness_a));
                out.extend(v(c.witness_b));
                out.extend([c.iterations as u64, c.converged as u64]);
                out
            }
        }
    }

    /// Random pairs of ellipsoids and spheres around contact, with start directions from
    /// near the contact normal (the usual warm start) to far off it (which the lanes hand to
    /// the scalar code), and pairs the start separates: every lane has the scalar result's
    /// bits, in full groups and in short ones.
    #[test]
    fn lanes_give_the_bits_of_the_scalar_ascent() {
        let mut rng = Rng::new(11);
        let unit = |rng: &mut Rng| loop {
            let v = Vec3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            );
            let n = v.norm();
            if n > 0.1 && n <= 1.0 {
                return v / n;
            }
        };
        let mut pairs = Vec::new();
        for k in 0..203 {
            let body = |rng: &mut Rng, center: Vec3| {
                let r = rng.uniform(0.5e-3, 1e-3);
                let semi_axes = if k % 5 == 0 {
                    Vec3::new(r, r, r)
                } else {
                    Vec3::new(r * rng.uniform(1.0, 3.0), r, r * rng.uniform(0.4, 1.0))
                };
                Placement {
                    center,
                    orientation: Quat::from_axis_angle(unit(rng), rng.uniform(0.0, 3.0)),
                    semi_axes,
                }
            };
            let a = body(&mut rng, Vec3::new(0.01, -0.02, 0.03));
            let dir = unit(&mut rng);
            let reach = a.semi_axes.x.max(a.semi_axes.z);
            let gap = rng.uniform(0.6, 1.7);
            let b = body(&mut rng, a.center + dir * reach * gap);
            // The start: the converged normal of a cold search, turned by a small or a
            // large angle.
            let (wa, wb) = (a.world(), b.world());
            let scale = 2.0 * reach.max(b.semi_axes.x);
            let c = contact_sq::pair_contact_scaled(&wa, &wb, scale);
            let tilt = [1e-5, 1e-3, 0.05, 0.6][k % 4];
            let u0 = c.normal + unit(&mut rng) * tilt;
            pairs.push(WarmPair {
                a,
                b,
                u0: u0 / u0.norm(),
                scale,
            });
        }
        let (mut apart, mut found) = (0, 0);
        let mut out = Vec::new();
        for group in pairs.chunks(PAIR_LANES) {
            let mut queue = LaneQueue::default();
            for p in group {
                queue.push(p, ());
            }
            queue.solve(1e-8, &mut out);
            assert_eq!(out.len(), group.len());
            for (p, w) in group.iter().zip(&out) {
                let scalar = warm_newton(p, 1e-8);
                assert_eq!(bits(w), bits(&scalar), "{w:?} against {scalar:?}");
                match w {
                    Warm::Apart(_) => apart += 1,
                    Warm::Found(_) => found += 1,
                }
            }
        }
        assert!(apart > 10 && found > 100, "apart {apart}, found {found}");
    }
}
