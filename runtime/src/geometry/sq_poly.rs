//! Contact of a smooth convex body (ellipsoid or superquadric) with a convex polyhedron:
//! signed distance, normal, contact point and witness points, exact.
//!
//! **Method: the separating-axis gap, maximised feature by feature.** For the smooth body A
//! and the polytope P and a unit u from A towards P, gap(u) = u·(s_P(−u) − s_A(u)) =
//! min_{v ∈ vertices} u·v − h_A(u); its maximum over u is the signed distance (the distance
//! when apart, minus the penetration depth when overlapping), the maximiser the contact normal
//! (see [`super::contact_sq`]; van den Bergen 2003, "Collision Detection in Interactive 3D
//! Environments", §4.3). P's support function is piecewise linear: the sphere of directions
//! splits into the (negated) normal cones of P's vertices, edges and faces (its Gauss map;
//! Schneider, "Convex Bodies", §2.2; Gregorius, GDC 2013), and on each piece gap is smooth:
//!
//! - a **face** f is one direction, u = −n_f: gap = −(n_f·x on f) − h_A(−n_f), closed form
//!   through A's support map;
//! - a **vertex** v owns a region in which gap(u) = u·v − h_A(u), the gap of A against the
//!   point v. Its maximiser is found by the Newton ascent of [`super::contact_sq::newton_from`] with
//!   the point as the second body (zero radius of curvature); it counts when it lies in v's
//!   region (v is P's support point along −u);
//! - an **edge** owns an arc (the directions between its two faces' normals, perpendicular to
//!   the edge), on which gap(u) = u·v₁ − h_A(u) =: f(θ) is a function of one angle, with
//!   f' = t·(v₁ − s_A(u)) and f'' = −f − tᵀR_A t (R_A the radius-of-curvature tensor). Its
//!   maximum is interior only if f rises into the arc from an end; the bracket f'(lo) > 0 >
//!   f'(hi) that the ends give (or that a monotone climb from the rising end finds) is
//!   searched by Newton's method safeguarded by bisection (`rtsafe`, Press et al.,
//!   "Numerical Recipes", §9.4).
//!
//! The global maximiser lies in one piece, so it is one of these candidates. Every candidate
//! is scored by evaluating gap at its direction exactly (smooth support map, minimum over all
//! vertices), so the answer is a true lower bound of the signed distance always, and the
//! signed distance itself when the maximiser is among the candidates. That holds whenever gap
//! is concave about the maximiser: when apart (the separating directions form one geodesically
//! convex set on which gap is concave), and when overlapping by less than the smooth body's
//! smallest radius of curvature near the contact (the Hessian of −gap is R_A + gap·I). DEM
//! overlaps are far shallower. Deeper (beyond the local curvature radius: a corner well inside
//! a thin plate, the rounded rim of a blocky superquadric), a vertex's search also starts
//! from inside its normal cone, an arc not concave at its ends is climbed from the rising end,
//! and one not concave where searched is scanned in 16 steps for every rise and fall of f';
//! the result is at worst the best candidate found.
//!
//! **Pruning.** The bounds lose no candidate that could beat the best found so far, G.
//! Faces: gap(−n_f) ≤ n_f·(c_A − c_P) − offset_f − r_A (A holds the ball r_A about its
//! centre), and any positive gap proves the bodies apart (early exit). When G < 0 the
//! overlapping candidates have witness points within |G| of each other, so a vertex (an edge)
//! can carry one only if it lies within |G| of A: not beyond a plane h_A(w) + |G| for any
//! direction w whose support value is known (the warm direction and the tested faces; one bit
//! per plane, as in the edge marks of `polytope::sat`), within R_A + |G| of A's centre, and
//! with gauge (F(v) − 1)·r_A ≤ |G|. An edge is also skipped where the upper bound
//! max_arc u·(v₁ − c_A) − r_A does not beat G, and (the one test that relies on concavity,
//! at the arc's ends) where f falls into the arc from both ends. Candidates with a positive
//! gap are searched only while no common point of the bodies is known (a polytope vertex
//! inside A, A's deepest point along the best direction inside P, or the best candidate's
//! contact point inside both): then every vertex and edge whose distance bounds allow it. A
//! warm direction (last step's normal) that still separates ends the test with one support
//! evaluation, before the polytope is placed in the world.
//!
//! **Tested** (`runtime/tests/sq_poly.rs`): never below a dense search of gap over 20 000
//! directions on 400 random pairs (ellipsoids of aspect 1–5, superquadrics of blockiness 2–8,
//! cubes, icosahedra and random hulls; signed distances from −0.45 to +0.35 of the smaller
//! inscribed radius); measured on 4000 such pairs, short by at most 5e-13 of the size. At
//! random interpenetrations up to full depth (3000 pairs), exact to depths of 0.9 of the
//! size; beyond, 41 pairs short by up to 3 % of the size (the engine's overlap monitor stops
//! a run at half the size). Face, vertex and edge contacts against elementary geometry; a
//! round ellipsoid against `polytope::poly_sphere`.
//!
//! Everything is a pure function of the pair and the warm direction; the per-thread scratch
//! only saves allocation. Iterations are bounded (NaN input gives a NaN distance, no hang).

use super::contact_sq::{newton_from, ContactGeometry, Convex};
use super::polytope::Polytope;
use crate::math::{Quat, Vec3};

/// Tangent-gradient tolerance of the searches, relative to the size (as the engine's
/// warm-started smooth pairs: the gap is then exact to about 1e-16 of the size).
pub const TOL: f64 = 1e-8;

/// What the caller knows of the smooth body's extent about its centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Radii {
    /// Radius of a ball about the centre that holds the body (its bounding radius), m.
    pub outer: f64,
    /// Radius of a ball about the centre inside the body (its smallest semi-axis), m.
    pub inner: f64,
}

/// How far the search goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Search {
    /// Stop at the first direction that separates the bodies (`Err` with it): the engine
    /// only needs overlaps.
    UntilApart,
    /// The signed distance also when the bodies are apart.
    Distance,
}

/// A convex polyhedron placed in the world (its vertices, faces and edges are in its body
/// frame).
#[derive(Debug, Clone, Copy)]
pub struct PlacedPolytope<'a> {
    /// The shape, body frame.
    pub poly: &'a Polytope,
    /// Position of the body-frame origin (the centroid), m.
    pub center: Vec3,
    /// Orientation, body → world.
    pub orientation: Quat,
}

/// The contact of the smooth body `a` (extent `radii`) with the polytope `p`: the normal
/// points from `a` to `p`, `distance` is negative when they overlap. `witness_b` is the point
/// of P's supporting plane nearest to A's witness (P's vertex, or the point of its edge or face);
/// `radius_b` is P's volume-equivalent radius (a polytope has no curvature of its own; the
/// engine's convention for its Hertz radius). `warm` is a direction to try first. With
/// [`Search::UntilApart`], `Err(u)` is a direction with a positive gap.
pub fn sq_poly<A: Convex + ?Sized>(
    a: &A,
    radii: Radii,
    p: &PlacedPolytope,
    warm: Option<Vec3>,
    search: Search,
) -> Result<ContactGeometry, Vec3> {
    // A non-finite orientation of the smooth body shows in its axes (its support map may
    // not propagate the NaN: an ellipsoid's falls back to its centre).
    let ok = a.center().is_finite()
        && a.axes().iter().all(|v| v.is_finite())
        && p.center.is_finite()
        && p.orientation.to_array().iter().all(|x| x.is_finite())
        && radii.outer.is_finite()
        && radii.inner.is_finite();
    if !ok || p.poly.vertices.is_empty() || p.poly.faces.is_empty() {
        return Ok(nan_contact());
    }
    // Most candidate pairs are apart along last step's direction: decide that in P's body
    // frame, before placing P in the world.
    let warm = warm
        .filter(|w| w.is_finite() && w.norm2() > 0.0)
        .map(|w| w / w.norm());
    if let (Some(w), Search::UntilApart) = (warm, search) {
        let wb = p.orientation.rotate_inv(w);
        let lo = p
            .poly
            .vertices
            .iter()
            .fold(f64::INFINITY, |m, v| m.min(wb.dot(*v)));
        if lo + w.dot(p.center) - w.dot(a.support(w)) > 0.0 {
            return Err(w);
        }
    }
    SCRATCH.with_borrow_mut(|sc| {
        sc.load(p);
        let mut run = Run {
            a,
            ca: a.center(),
            radii,
            scale: radii.outer + p.poly.bounding_radius,
            poly: p.poly,
            q: p.orientation,
            sc,
            best: Best {
                g: f64::NEG_INFINITY,
                u: Vec3::ZERO,
                converged: true,
            },
            iterations: 0,
            apart: search == Search::UntilApart,
        };
        run.search(warm)
    })
}

/// The contact reported for non-finite input: a NaN distance (the engine's monitor then
/// stops the run with the cause).
fn nan_contact() -> ContactGeometry {
    let nan = Vec3::new(f64::NAN, f64::NAN, f64::NAN);
    ContactGeometry {
        distance: f64::NAN,
        normal: nan,
        point: nan,
        witness_a: nan,
        witness_b: nan,
        radius_a: f64::NAN,
        radius_b: f64::NAN,
        iterations: 0,
        converged: false,
    }
}

/// Largest number of planes that mark vertices (one bit each).
const MARK_BITS: usize = 64;

/// Per-thread buffers: the polytope in the world and what the search learns of it.
#[derive(Default)]
struct Scratch {
    verts: Vec<Vec3>,
    normals: Vec<Vec3>,
    /// Face planes n·x = offset, world.
    offsets: Vec<f64>,
    /// A's support point along −n_f, once computed.
    face_support: Vec<Option<Vec3>>,
    /// Planes w·x = h_A(w) with known support value, and per vertex the planes it lies
    /// beyond by more than the prune limit.
    planes: Vec<(Vec3, f64)>,
    marks: Vec<u64>,
    vertex_done: Vec<bool>,
    edge_done: Vec<bool>,
}

impl Scratch {
    fn load(&mut self, p: &PlacedPolytope) {
        let m = p.orientation.to_matrix();
        let rot = |v: Vec3| {
            Vec3::new(
                m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
                m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
                m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z,
            )
        };
        let poly = p.poly;
        self.verts.clear();
        self.verts
            .extend(poly.vertices.iter().map(|v| rot(*v) + p.center));
        self.normals.clear();
        self.normals
            .extend(poly.faces.iter().map(|f| rot(f.normal)));
        self.offsets.clear();
        self.offsets.extend(
            poly.faces
                .iter()
                .zip(&self.normals)
                .map(|(f, n)| f.offset + n.dot(p.center)),
        );
        self.face_support.clear();
        self.face_support.resize(poly.faces.len(), None);
        self.planes.clear();
        self.marks.clear();
        self.marks.resize(poly.vertices.len(), 0);
        self.vertex_done.clear();
        self.vertex_done.resize(poly.vertices.len(), false);
        self.edge_done.clear();
        self.edge_done.resize(poly.edges.len(), false);
    }
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// The best candidate so far: its exact gap and direction.
#[derive(Debug, Clone, Copy)]
struct Best {
    g: f64,
    u: Vec3,
    converged: bool,
}

/// A point body: the vertex sub-problem's second body (support the point, no curvature).
pub(crate) struct Point(pub Vec3);

impl Convex for Point {
    fn center(&self) -> Vec3 {
        self.0
    }
    fn axes(&self) -> [Vec3; 3] {
        [
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        ]
    }
    fn support(&self, _d: Vec3) -> Vec3 {
        self.0
    }
    fn tangent_radius(&self, _: Vec3, _: Vec3, _: Vec3, _: Vec3, _: f64) -> (f64, f64, f64) {
        (0.0, 0.0, 0.0)
    }
    fn gaussian_radius_at(&self, _d: Vec3, _p: Vec3) -> f64 {
        0.0
    }
    fn gauge(&self, p: Vec3) -> (f64, Vec3) {
        let d = p - self.0;
        (if d.norm2() > 0.0 { f64::INFINITY } else { 0.0 }, d)
    }
}

/// One search: the smooth body, the loaded polytope and the best candidate.
struct Run<'r, A: ?Sized> {
    a: &'r A,
    ca: Vec3,
    radii: Radii,
    scale: f64,
    poly: &'r Polytope,
    q: Quat,
    sc: &'r mut Scratch,
    best: Best,
    iterations: u32,
    /// Stop at the first positive gap.
    apart: bool,
}

/// Distance of `x` from the segment p0–p1.
fn segment_distance(x: Vec3, p0: Vec3, p1: Vec3) -> f64 {
    let d = p1 - p0;
    let l2 = d.norm2();
    let t = if l2 > 0.0 {
        ((x - p0).dot(d) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (x - (p0 + d * t)).norm()
}

impl<A: Convex + ?Sized> Run<'_, A> {
    /// gap(u) exactly, with A's support point.
    fn exact(&self, u: Vec3) -> (f64, Vec3) {
        let s = self.a.support(u);
        let lo = self
            .sc
            .verts
            .iter()
            .fold(f64::INFINITY, |m, v| m.min(u.dot(*v)));
        (lo - u.dot(s), s)
    }

    /// Takes the exact gap `g` at the unit `u`; true when it proves the bodies apart and the
    /// search is to stop there.
    fn offer(&mut self, u: Vec3, g: f64, converged: bool) -> bool {
        if g > self.best.g {
            self.best = Best { g, u, converged };
        }
        g > 0.0 && self.apart
    }

    /// A's support point along −n_f (computed once).
    fn face_support(&mut self, k: usize) -> Vec3 {
        if let Some(s) = self.sc.face_support[k] {
            return s;
        }
        let s = self.a.support(-self.sc.normals[k]);
        self.sc.face_support[k] = Some(s);
        s
    }

    /// Whether `x` lies inside P (on every face plane's inner side).
    fn inside_poly(&self, x: Vec3) -> bool {
        self.sc
            .normals
            .iter()
            .zip(&self.sc.offsets)
            .all(|(n, off)| n.dot(x) <= *off)
    }

    /// The whole search; `Err(u)` as soon as a separating u is found (if asked to stop).
    fn search(&mut self, warm: Option<Vec3>) -> Result<ContactGeometry, Vec3> {
        // The warm direction: one support evaluation decides most separated pairs.
        if let Some(w) = warm {
            let (g, s) = self.exact(w);
            if self.offer(w, g, true) {
                return Err(w);
            }
            self.sc.planes.push((w, w.dot(s)));
        }
        // Faces, the one with the largest bound first.
        let r_in = self.radii.inner;
        let nf = self.poly.faces.len();
        let ca = self.ca;
        let bound = move |k: usize, sc: &Scratch| sc.normals[k].dot(ca) - sc.offsets[k] - r_in;
        let mut first = (0, f64::NEG_INFINITY);
        for k in 0..nf {
            let b = bound(k, self.sc);
            if b > first.1 {
                first = (k, b);
            }
        }
        for k in std::iter::once(first.0).chain((0..nf).filter(|&k| k != first.0)) {
            if k != first.0 && bound(k, self.sc) <= self.best.g {
                continue;
            }
            let u = -self.sc.normals[k];
            let s = self.face_support(k);
            let g = -self.sc.offsets[k] - u.dot(s);
            if self.offer(u, g, true) {
                return Err(u);
            }
            if self.sc.planes.len() < MARK_BITS {
                self.sc.planes.push((u, u.dot(s)));
            }
        }
        if !self.best.g.is_finite() {
            return Ok(nan_contact());
        }
        let mut proven = false;
        if self.best.g < 0.0 {
            // A's deepest point along the best direction inside P: the bodies share it.
            let s = self.a.support(self.best.u);
            proven = self.inside_poly(s);
            if let Some(u) = self.overlapping(&mut proven) {
                return Err(u);
            }
        }
        if self.best.g > 0.0 || !proven {
            if let Some(u) = self.apart_candidates() {
                return Err(u);
            }
        }
        let u = self.best.u;
        let (g, s) = self.exact(u);
        if g > 0.0 && self.apart {
            return Err(u);
        }
        Ok(ContactGeometry {
            distance: g,
            normal: u,
            point: s + u * (0.5 * g),
            witness_a: s,
            witness_b: s + u * g,
            radius_a: self.a.gaussian_radius_at(u, s),
            radius_b: self.poly.volume_radius,
            iterations: self.iterations,
            converged: self.best.converged,
        })
    }

    /// Vertices and edges that can carry an overlapping candidate (gap in [G, 0)); sets
    /// `proven` when a common point of the bodies turns up. `Some(u)`: a separating u.
    fn overlapping(&mut self, proven: &mut bool) -> Option<Vec3> {
        let lim = -self.best.g;
        // Marks: vertices farther than lim beyond a plane of known support value.
        for (v, m) in self.sc.verts.iter().zip(self.sc.marks.iter_mut()) {
            for (k, (w, h)) in self.sc.planes.iter().enumerate() {
                if w.dot(*v) - h > lim {
                    *m |= 1 << k;
                }
            }
        }
        let (r_out, r_in) = (self.radii.outer, self.radii.inner);
        for i in 0..self.sc.verts.len() {
            let v = self.sc.verts[i];
            if self.sc.marks[i] != 0 || (v - self.ca).norm() > r_out + lim {
                continue;
            }
            let (f, dir) = self.a.gauge(v);
            if f <= 1.0 {
                *proven = true;
            } else if (f - 1.0) * r_in > lim {
                continue;
            }
            self.sc.vertex_done[i] = true;
            if self.vertex(i, dir) {
                return Some(self.best.u);
            }
        }
        for k in 0..self.poly.edges.len() {
            let e = self.poly.edges[k];
            let (ia, ib) = (e.a as usize, e.b as usize);
            if self.sc.marks[ia] & self.sc.marks[ib] != 0 {
                continue;
            }
            // The segment is no farther than its nearer end point: the exact distance only
            // when both lie beyond the ball.
            let (p0, p1) = (self.sc.verts[ia], self.sc.verts[ib]);
            let reach = r_out + lim;
            if (p0 - self.ca).norm2().min((p1 - self.ca).norm2()) > reach * reach
                && segment_distance(self.ca, p0, p1) > reach
            {
                continue;
            }
            self.sc.edge_done[k] = true;
            let floor = self.best.g;
            if self.edge(k, floor) {
                return Some(self.best.u);
            }
        }
        if !*proven && self.best.g < 0.0 {
            // The best candidate's contact point inside both bodies.
            let u = self.best.u;
            let (g, s) = self.exact(u);
            let m = s + u * (0.5 * g);
            *proven = self.inside_poly(m) && self.a.gauge(m).0 <= 1.0;
        }
        None
    }

    /// Vertices and edges that can carry a positive gap (the bodies apart), where no common
    /// point is known or the distance is wanted. `Some(u)`: a separating u (search stops).
    fn apart_candidates(&mut self) -> Option<Vec3> {
        let (r_out, r_in) = (self.radii.outer, self.radii.inner);
        // The distance is at most any vertex's distance from A: |v − c_A| − r_A.
        let upper = self
            .sc
            .verts
            .iter()
            .fold(f64::INFINITY, |m, v| m.min((*v - self.ca).norm() - r_in));
        for i in 0..self.sc.verts.len() {
            let floor = self.best.g.max(0.0);
            let d = (self.sc.verts[i] - self.ca).norm();
            if self.sc.vertex_done[i] || d - r_in <= floor || d - r_out > upper {
                continue;
            }
            let (f, dir) = self.a.gauge(self.sc.verts[i]);
            if f <= 1.0 {
                if self.best.g <= 0.0 {
                    // A vertex inside A: the bodies overlap, no positive gap exists.
                    return None;
                }
                continue;
            }
            self.sc.vertex_done[i] = true;
            if self.vertex(i, dir) {
                return Some(self.best.u);
            }
        }
        for k in 0..self.poly.edges.len() {
            let floor = self.best.g.max(0.0);
            let e = self.poly.edges[k];
            let (p0, p1) = (self.sc.verts[e.a as usize], self.sc.verts[e.b as usize]);
            let far = (p0 - self.ca).norm().max((p1 - self.ca).norm());
            if self.sc.edge_done[k]
                || far - r_in <= floor
                || segment_distance(self.ca, p0, p1) - r_out > upper
            {
                continue;
            }
            self.sc.edge_done[k] = true;
            if self.edge(k, floor) {
                return Some(self.best.u);
            }
        }
        None
    }

    /// The vertex sub-problem of vertex `i` from the direction `dir` (its gauge normal):
    /// Newton on u·v − h_A(u); if the maximiser is not in the vertex's region, once more from
    /// inside the region. True: stop (apart).
    fn vertex(&mut self, i: usize, dir: Vec3) -> bool {
        let v = self.sc.verts[i];
        let point = Point(v);
        let inside_cone = -self.q.rotate(self.poly.vertex_normals[i]);
        let starts = [dir, inside_cone];
        for (k, &d) in starts.iter().enumerate() {
            let n = d.norm();
            if !(n > 0.0 && n.is_finite()) {
                continue;
            }
            let u0 = d / n;
            let s0 = self.a.support(u0);
            let c = newton_from(self.a, &point, (u0, u0.dot(v - s0), s0, v), self.scale, TOL);
            self.iterations += c.iterations;
            let (g, _) = self.exact(c.normal);
            if self.offer(c.normal, g, c.converged) {
                return true;
            }
            // In the region (v is P's support point there): the sub-problem's answer stands.
            if k == 0 && g >= c.distance - 1e-12 * self.scale {
                break;
            }
        }
        false
    }

    /// The edge sub-problem of edge `k`: the maximum of u·v₁ − h_A(u) on the arc between its
    /// faces' directions, searched only where its upper bound exceeds `floor` and the arc
    /// rises from one of its ends. True: stop (apart).
    fn edge(&mut self, k: usize, floor: f64) -> bool {
        let e = self.poly.edges[k];
        let p = self.sc.verts[e.a as usize];
        let u0 = -self.sc.normals[e.left as usize];
        let u1 = -self.sc.normals[e.right as usize];
        let c = u0.dot(u1);
        let w = u1 - u0 * c;
        let sw = w.norm();
        // Two faces of one plane make no edge (coplanar faces are merged); NaN is no edge.
        if sw.is_nan() || sw <= 1e-12 {
            return false;
        }
        // cos Θ and sin Θ of the arc's angle Θ are c and sw: the bounds below need no angle.
        let (cos_t, sin_t) = (c, sw);
        let w = w / sw;
        // Upper bound: A holds the ball r_A about its centre, so gap ≤ u·(p − c_A) − r_A,
        // a sinusoid in the angle whose maximum on the arc is closed-form.
        let q = p - self.ca;
        let (al, be) = (u0.dot(q), w.dot(q));
        let top = if be >= 0.0 && cos_t * be - sin_t * al <= 0.0 {
            (al * al + be * be).sqrt()
        } else {
            al.max(u1.dot(q))
        };
        if top - self.radii.inner <= floor {
            return false;
        }
        // f'(θ) = t·(p − s_A(u)) at the ends, from the faces' support points.
        let s0 = self.face_support(e.left as usize);
        let s1 = self.face_support(e.right as usize);
        let (t0, t1) = (w, w * cos_t - u0 * sin_t);
        let (f0, d0) = (u0.dot(p - s0), t0.dot(p - s0));
        let (f1, d1) = (u1.dot(p - s1), t1.dot(p - s1));
        let k_min = 1e-6 / self.scale;
        // Concave at an end (−f'' = f + tᵀR_A t > 0): an end derivative that points out of the
        // arc there says the maximum is at that face. Deeper, the arc may rise again inside.
        let concave = |f: f64, u: Vec3, s: Vec3, t: Vec3| {
            f + self.a.tangent_radius(u, s, t, u.cross(t), k_min).0 > 0.0
        };
        let from = match (d0 > 0.0, d1 < 0.0) {
            (true, true) => None,
            (true, false) if !concave(f1, u1, s1, t1) => Some(false),
            (false, true) if !concave(f0, u0, s0, t0) => Some(true),
            _ => return false,
        };
        let arc = Arc {
            p,
            u0,
            w,
            theta: sin_t.atan2(cos_t),
        };
        let bracket = match from {
            None => Some((0.0, arc.theta)),
            Some(false) => self.climb(&arc, 0.0, d0),
            Some(true) => self.climb(&arc, arc.theta, d1),
        };
        let Some((lo, hi)) = bracket else {
            return false;
        };
        let (u, converged, concave_seen) = self.arc_max(&arc, lo, hi);
        let (g, _) = self.exact(u);
        if self.offer(u, g, converged) {
            return true;
        }
        if concave_seen && concave(f0, u0, s0, t0) && concave(f1, u1, s1, t1) {
            return false;
        }
        // Not concave somewhere (an overlap deeper than the local radius of curvature): the
        // arc may hold several maxima. Every rise-and-fall of f' over 16 steps is searched.
        let n = 16;
        let mut prev = (0.0, d0);
        for i in 1..=n {
            let th = arc.theta * i as f64 / n as f64;
            let d = if i == n {
                d1
            } else {
                self.arc_eval(&arc, th).1
            };
            self.iterations += 1;
            if prev.1 > 0.0 && d < 0.0 {
                let (u, converged, _) = self.arc_max(&arc, prev.0, th);
                let (g, _) = self.exact(u);
                if self.offer(u, g, converged) {
                    return true;
                }
            }
            prev = (th, d);
        }
        false
    }

    /// [`ArcSearch::arc_eval`].
    fn arc_eval(&self, arc: &Arc, th: f64) -> (f64, f64, Vec3, Vec3, Vec3) {
        self.arcs().arc_eval(arc, th)
    }

    /// [`ArcSearch::climb`], counting its evaluations.
    fn climb(&mut self, arc: &Arc, start: f64, d: f64) -> Option<(f64, f64)> {
        let mut s = self.arcs();
        let r = s.climb(arc, start, d);
        self.iterations += s.iterations;
        r
    }

    /// [`ArcSearch::arc_max`], counting its evaluations.
    fn arc_max(&mut self, arc: &Arc, lo: f64, hi: f64) -> (Vec3, bool, bool) {
        let mut s = self.arcs();
        let r = s.arc_max(arc, lo, hi);
        self.iterations += s.iterations;
        r
    }

    fn arcs(&self) -> ArcSearch<'_, A> {
        ArcSearch {
            a: self.a,
            scale: self.scale,
            iterations: 0,
        }
    }
}

/// The one-angle searches on an edge's arc of directions, for the smooth body `a`: shared by
/// the polytope's edges here and the mesh edges of [`super::mesh_convex`].
pub(crate) struct ArcSearch<'r, A: ?Sized> {
    /// The smooth body.
    pub a: &'r A,
    /// Size scale of the tolerances, m.
    pub scale: f64,
    /// Evaluations made.
    pub iterations: u32,
}

impl<A: Convex + ?Sized> ArcSearch<'_, A> {
    /// f and f' on the arc at `th`, with A's support point and the arc's tangent.
    pub(crate) fn arc_eval(&self, arc: &Arc, th: f64) -> (f64, f64, Vec3, Vec3, Vec3) {
        let u = arc.u(th);
        let t = arc.t(th);
        let s = self.a.support(u);
        let diff = arc.p - s;
        (u.dot(diff), t.dot(diff), s, u, t)
    }

    /// −f'' = f + tᵀR_A t at a point of the arc.
    pub(crate) fn arc_curvature(&self, f: f64, u: Vec3, s: Vec3, t: Vec3) -> f64 {
        f + self
            .a
            .tangent_radius(u, s, t, u.cross(t), 1e-6 / self.scale)
            .0
    }

    /// From the end `start` of the arc, where f' = `d` points inwards, uphill until f' turns:
    /// the bracket (lo, hi) with f'(lo) > 0 > f'(hi), or `None` if f rises to the other end.
    /// Each step is Newton's (a fixed eighth of the arc where f is not concave), halved until
    /// f rises or f' turns, so the climb cannot jump over a maximum to the far end.
    fn climb(&mut self, arc: &Arc, start: f64, d: f64) -> Option<(f64, f64)> {
        let sign = if d > 0.0 { 1.0 } else { -1.0 };
        let goal = if sign > 0.0 { arc.theta } else { 0.0 };
        let (mut th, mut dd) = (start, d);
        let (mut f, _, mut s, mut u, mut t) = self.arc_eval(arc, start);
        for _ in 0..40 {
            let h = self.arc_curvature(f, u, s, t);
            let mut step = if h > 1e-3 * self.scale {
                dd / h
            } else {
                sign * arc.theta / 8.0
            };
            let mut moved = false;
            for _ in 0..30 {
                self.iterations += 1;
                let next = if sign > 0.0 {
                    (th + step).min(goal)
                } else {
                    (th + step).max(goal)
                };
                let (fn_, dn, sn, un, tn) = self.arc_eval(arc, next);
                if sign * dn < 0.0 {
                    return Some(if sign > 0.0 { (th, next) } else { (next, th) });
                }
                if fn_ > f {
                    if next == goal {
                        return None;
                    }
                    (th, dd, f, s, u, t) = (next, dn, fn_, sn, un, tn);
                    moved = true;
                    break;
                }
                step *= 0.5;
            }
            if !moved {
                return None;
            }
        }
        None
    }

    /// A maximum of f on the bracket (lo, hi), f'(lo) > 0 > f'(hi): Newton where −f'' is
    /// safely positive and the step at most half the one before, bisection otherwise (the
    /// safeguard of `rtsafe`, Press et al., "Numerical Recipes", §9.4: the local curvature of
    /// a blocky superquadric changes fast near its flat faces, and a Newton step from a
    /// stiff spot only crawls); the bracket always holds a local maximum. Also whether f was
    /// concave at every point visited.
    pub(crate) fn arc_max(&mut self, arc: &Arc, mut lo: f64, mut hi: f64) -> (Vec3, bool, bool) {
        let tol = TOL * self.scale;
        let mut th = 0.5 * (lo + hi);
        let mut concave = true;
        let (mut step, mut step_old) = (hi - lo, hi - lo);
        for _ in 0..60 {
            self.iterations += 1;
            let (f, d, s, u, t) = self.arc_eval(arc, th);
            if d.abs() <= tol {
                return (u, true, concave);
            }
            if d > 0.0 {
                lo = th;
            } else {
                hi = th;
            }
            if hi - lo <= 1e-15 {
                break;
            }
            let h = self.arc_curvature(f, u, s, t);
            concave &= h > 0.0;
            let newton = d / h;
            let next = th + newton;
            let fast = newton.abs() <= 0.5 * step_old.abs();
            step_old = step;
            if h > 1e-3 * self.scale && next > lo && next < hi && fast {
                (step, th) = (newton, next);
            } else {
                step = 0.5 * (hi - lo);
                th = lo + step;
            }
        }
        (arc.u(th), false, concave)
    }
}

/// The arc of directions of an edge: u(θ) = cos θ u0 + sin θ w for θ in [0, theta]; on it the
/// polytope's support point along −u is the edge, through `p`.
pub struct Arc {
    /// A point of the edge.
    pub p: Vec3,
    /// The direction at θ = 0.
    pub u0: Vec3,
    /// The unit direction perpendicular to `u0` towards the other end.
    pub w: Vec3,
    /// The arc's angle.
    pub theta: f64,
}

impl Arc {
    /// The direction at `th`.
    pub fn u(&self, th: f64) -> Vec3 {
        let (s, c) = th.sin_cos();
        self.u0 * c + self.w * s
    }

    /// du/dθ.
    pub fn t(&self, th: f64) -> Vec3 {
        let (s, c) = th.sin_cos();
        self.w * c - self.u0 * s
    }
}
