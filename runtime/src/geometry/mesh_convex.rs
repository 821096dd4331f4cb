//! Contact of a convex body (ellipsoid, superquadric: [`Smooth`]; polyhedron: [`PolyBody`])
//! with a triangle-mesh wall: signed distance, normal and contact point, exact at faces, edges
//! and vertices, one contact per touching surface. The method is described for a smooth
//! body; what a polyhedron changes is at [`PolyBody`] and `best_per_convex_piece`.
//!
//! **Method: the gap maximised feature by feature, each in its cone of the whole mesh.** As in
//! [`super::sq_poly`], the signed distance of the body A and a convex piece of surface is the
//! maximum over unit u (from A towards the surface) of gap(u) = min over the piece of u·x −
//! h_A(u). A mesh need not be convex, so each feature is taken with the cone of directions in
//! which it is the surface's support feature *locally*, given by the triangles around it:
//!
//! - a **face** (triangle, normal n on A's side): u = −n, gap = n·(s_A(−n) − x₀), A's deepest
//!   point against the plane; it is the contact when that point projects into the triangle;
//! - an **edge**: the arc of directions perpendicular to it with u·t_k ≥ 0 for the in-plane
//!   direction t_k from the edge into each triangle that shares it (between the two faces'
//!   normals at a convex bend, a half circle at a boundary edge, empty at a concave bend and a
//!   single direction inside a flat patch, which is skipped). On the arc gap(θ) = u·(p −
//!   s_A(u)) is maximised by the one-angle search of `sq_poly` (bracket from the ends, Newton
//!   safeguarded by bisection); it is the contact when the maximum lies inside the arc and A's
//!   witness projects onto the segment;
//! - a **vertex**: gap(u) = u·v − h_A(u) by the Newton ascent of
//!   [`super::contact_sq::newton_from`] with the point as second body; it is the contact when −u
//!   is not ahead of v along any edge from it.
//!
//! These cones are the Voronoi regions of the sphere rule in [`crate::mesh`], with the
//! centre-to-surface direction replaced by the contact normal (for a sphere the two
//! coincide). Where the surface is locally convex, gap is concave about its maximum for
//! overlaps shallower than A's radius of curvature there, so exactly one feature's
//! sub-problem has its maximiser inside its own cone, and that is the contact: the signed
//! distance of A from the convex surface. A concave bend is two surfaces, each met by its own
//! face. Rule 3 of the sphere rule then keeps one contact per flat patch (faces first, then
//! the deepest) and one per contact point, and the history key is the patch, as for spheres.
//!
//! A triangle whose plane A does not cross cannot be touched, nor can its edges and vertices:
//! one support evaluation per nearby triangle rejects it.
//!
//! **Tested** (`runtime/tests/mesh_convex.rs`): on closed convex meshes (a cube and an
//! icosahedron as STL triangles, flat faces split in two) against the exact body–polyhedron
//! contact of [`super::sq_poly`] for random ellipsoids and superquadrics, and against the
//! separating-axis test for random polyhedra, touching faces, edges and vertices: one contact
//! with its distance and normal; spheres on a bumpy terrain get the sphere rule's contacts;
//! the rim of an open plate against a dense search over directions; a concave groove gives
//! two contacts; random placements at any depth give sane contacts.
//!
//! **Orientation.** A face takes the body's side from the nearby triangle nearest the body's
//! centre, carried to the others by the triangles' winding when they are wound consistently
//! (else each triangle takes the side of the centre); a plane counts as crossed only with
//! parts of the body on both sides. Edges and vertices beyond the bounding sphere are not
//! searched.
//!
//! **Limits.** Overlaps deeper than the body's local radius of curvature can leave gap not
//! concave: a feature may then report its best local maximum, or none. An edge or vertex
//! maximum whose surface point is not ahead of the body's centre along the direction is
//! dropped (`ahead_of_centre`): at an open mesh's free edges and corners it is the gap
//! through the body to the mesh's far side.

use std::cell::RefCell;
use std::f64::consts::FRAC_PI_2;

use super::contact_sq::{newton_from, Convex};
use super::polytope::Polytope;
use super::sq_poly::{Arc, ArcSearch, Point, TOL};
use crate::math::{Quat, Vec3};
use crate::mesh::{closest_point_on_triangle, TriMesh};

/// Relative tolerance of the cone tests (as the sphere rule's).
const CONE_EPS: f64 = 1e-9;

/// The kind of mesh feature a contact is with (ordered: faces first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum MeshFeature {
    /// The interior of a triangle.
    Face,
    /// An edge (shared by one or more triangles).
    Edge,
    /// A vertex.
    Vertex,
}

/// One contact of a body with a mesh, in the mesh frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshContact {
    /// Signed distance (negative: overlapping), m.
    pub distance: f64,
    /// Unit normal from the mesh into the body.
    pub normal: Vec3,
    /// Contact point: midway between the witness points, m.
    pub point: Vec3,
    /// The body's witness point (its support point against the normal), m.
    pub witness: Vec3,
    /// The mesh's witness point (on the face, edge or vertex), m.
    pub surface_point: Vec3,
    /// Flat patch of the contact (its history key): the lowest patch among the feature's
    /// triangles.
    pub patch: u32,
    /// The feature.
    pub feature: MeshFeature,
    /// A triangle of the feature (the face itself for a face).
    pub triangle: u32,
}

/// Per-thread buffers of one query.
#[derive(Default)]
struct Scratch {
    tris: Vec<u32>,
    /// Per nearby triangle: whether A crosses its plane.
    crossed: Vec<bool>,
    /// Faces whose plane A crosses with its deepest point above them: (triangle, normal on
    /// A's side, the body against the plane).
    faces: Vec<(u32, Vec3, PlaneHit)>,
    edges: Vec<(u32, u32)>,
    verts: Vec<u32>,
    dirs: Vec<Vec3>,
    patches: Vec<u32>,
    found: Vec<MeshContact>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// The contacts of the smooth body `a` (mesh frame; `outer` the radius of a ball about its
/// centre that holds it) with `mesh`, one per touching surface (see the module comment), in
/// ascending patch order, into `out`. A non-finite body gives one contact with a NaN
/// distance (the engine's monitor then stops the run with the cause).
pub fn convex_mesh_contacts<A: Convex + ?Sized>(
    mesh: &TriMesh,
    a: &A,
    outer: f64,
    out: &mut Vec<MeshContact>,
) {
    let mut found = Vec::new();
    feature_contacts(mesh, &Smooth(a), outer, &mut found);
    one_per_surface(&mut found, outer, out);
}

/// Every feature contact of `a` with `mesh` (faces, edges and vertices whose sub-problem's
/// maximum lies in their cone), appended to `found`, before [`one_per_surface`]: the engine
/// gathers those of a body's periodic images first.
pub fn feature_contacts<B: MeshBody + ?Sized>(
    mesh: &TriMesh,
    a: &B,
    outer: f64,
    found: &mut Vec<MeshContact>,
) {
    SCRATCH.with_borrow_mut(|sc| {
        sc.found.clear();
        search(mesh, a, outer, sc);
        found.extend_from_slice(&sc.found);
    });
}

/// Rule 3 of the sphere rule on the feature contacts `found` (sorted in place) of a body of
/// bounding radius `outer`: one contact per flat patch (faces first, then the deepest) and
/// one per contact point (to 1e-6 of `outer`), into `out` in ascending patch order.
pub fn one_per_surface(found: &mut [MeshContact], outer: f64, out: &mut Vec<MeshContact>) {
    out.clear();
    found.sort_by(|x, y| {
        (x.feature, x.patch)
            .cmp(&(y.feature, y.patch))
            .then(x.distance.total_cmp(&y.distance))
    });
    let merge = 1e-6 * outer;
    for h in found.iter() {
        if out
            .iter()
            .any(|o| o.patch == h.patch || (o.surface_point - h.surface_point).norm() < merge)
        {
            continue;
        }
        out.push(*h);
    }
    out.sort_by_key(|h| h.patch);
}

fn search<B: MeshBody + ?Sized>(mesh: &TriMesh, a: &B, outer: f64, sc: &mut Scratch) {
    let c = a.center();
    mesh.candidates(c, outer, &mut sc.tris);
    sc.crossed.clear();
    sc.faces.clear();
    let side = body_side(mesh, c, &sc.tris);
    // Faces, and which planes A crosses.
    for &t in &sc.tris {
        let [p0, p1, p2] = mesh.corners(t as usize);
        let n0 = mesh.normal(t as usize);
        let n = match side {
            Some(s) => n0 * s,
            None if n0.dot(c - p0) >= 0.0 => n0,
            None => -n0,
        };
        let hit = a.plane(n, p0);
        let dist = hit.distance;
        if dist.is_nan() {
            sc.found.push(face_contact(mesh, t, n, hit));
            return;
        }
        // Crossed: parts of the body on both sides (with the side from the winding, the body
        // may lie wholly behind a far face's plane).
        let crossed = dist < 0.0 && (side.is_none() || a.plane(-n, p0).distance < 0.0);
        sc.crossed.push(crossed);
        if crossed && inside(hit.foot, [p0, p1, p2], outer) {
            sc.faces.push((t, n, hit));
        } else if crossed && a.support_set() {
            // A polyhedron's deepest vertex may tie with others (a face or an edge of it
            // parallel to the plane): any of them over the patch makes the face's contact.
            sc.faces.push((t, n, hit));
        }
    }
    // A face is the contact when A's deepest point projects into it and A truly meets the
    // face there: the projection q lies inside A (then A ∩ plane ∋ q, a point of the face).
    // *Why the second test:* a long body that reaches around a convex edge (its centre
    // beside the patch, an end below its plane) crosses the plane beyond the patch; its
    // deepest point may still project into the face, but A does not touch it there. For a
    // shallow overlap q is always inside: A's inward normal at its deepest point is n, and the
    // chord of A along it from there is longer than the overlap.
    for &(t, n, hit) in &sc.faces {
        let patch = mesh.patch[t as usize];
        let in_patch = |x: Vec3| {
            sc.tris.iter().any(|&o| {
                mesh.patch[o as usize] == patch && inside(x, mesh.corners(o as usize), outer)
            })
        };
        if a.meets(n, hit, &in_patch) {
            let hit = PlaneHit {
                point: a.patch_point(n, hit, &in_patch),
                ..hit
            };
            sc.found.push(face_contact(mesh, t, n, hit));
        }
    }
    // The edges and vertices of the crossed triangles, each once.
    sc.edges.clear();
    sc.verts.clear();
    for (k, &t) in sc.tris.iter().enumerate() {
        if sc.crossed[k] {
            let tri = mesh.triangles[t as usize];
            for e in 0..3 {
                let (i, j) = (tri[e], tri[(e + 1) % 3]);
                sc.edges.push((i.min(j), i.max(j)));
            }
            sc.verts.extend_from_slice(&tri);
        }
    }
    sc.edges.sort_unstable();
    sc.edges.dedup();
    sc.verts.sort_unstable();
    sc.verts.dedup();
    for k in 0..sc.edges.len() {
        let (i, j) = sc.edges[k];
        if let Some(hit) = edge(mesh, a, outer, sc, i, j) {
            sc.found.push(hit);
        }
    }
    for k in 0..sc.verts.len() {
        let v = sc.verts[k];
        if let Some(hit) = vertex(mesh, a, outer, sc, v) {
            sc.found.push(hit);
        }
    }
    if a.support_set() && sc.found.len() > 1 {
        best_per_convex_piece(mesh, sc);
    }
}

/// Keeps, of the feature contacts in `sc.found`, the least deep one per convex piece of the
/// nearby surface: triangles joined across edges that are flat or convex seen from the side
/// the contact's normal points to (the triangles' winding orients them; a side the other way
/// sees the same edges the other way). *Why:* a polyhedron's gap over directions is not
/// concave (it is the least of the sinusoids of its vertices), so several features of one
/// convex piece can hold a local maximum in their cones; the signed distance from the piece
/// is the largest of them, as in the separating-axis test. Across a concave bend each side
/// keeps its own.
fn best_per_convex_piece(mesh: &TriMesh, sc: &mut Scratch) {
    let n = sc.tris.len();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    // Pieces seen from the front (winding) side and from the back.
    let mut front: Vec<usize> = (0..n).collect();
    let mut back: Vec<usize> = (0..n).collect();
    for k1 in 0..n {
        let t1 = sc.tris[k1] as usize;
        let tri1 = mesh.triangles[t1];
        let [p0, ..] = mesh.corners(t1);
        let n1 = mesh.normal(t1);
        for k2 in k1 + 1..n {
            let tri2 = mesh.triangles[sc.tris[k2] as usize];
            if tri2.iter().filter(|v| tri1.contains(v)).count() != 2 {
                continue;
            }
            let Some(&o) = tri2.iter().find(|v| !tri1.contains(v)) else {
                continue;
            };
            let d = mesh.vertices[o as usize] - p0;
            let h = n1.dot(d);
            let tol = 1e-9 * d.norm();
            // Convex seen from the front: the other triangle bends away behind the plane.
            for (parent, joined) in [(&mut front, h <= tol), (&mut back, h >= -tol)] {
                if joined {
                    let (r1, r2) = (root(parent, k1), root(parent, k2));
                    parent[r1.max(r2)] = r1.min(r2);
                }
            }
        }
    }
    let slot = |h: &MeshContact| sc.tris.iter().position(|&x| x == h.triangle);
    let side = |h: &MeshContact| h.normal.dot(mesh.normal(h.triangle as usize)) >= 0.0;
    let m = sc.found.len();
    let pieces: Vec<Option<(bool, usize)>> = sc
        .found
        .iter()
        .map(|h| {
            let k = slot(h)?;
            let seen_from_front = side(h);
            let parent = if seen_from_front {
                &mut front
            } else {
                &mut back
            };
            Some((seen_from_front, root(parent, k)))
        })
        .collect();
    let keep: Vec<bool> = (0..m)
        .map(|i| {
            !(0..m).any(|j| {
                j != i
                    && pieces[j] == pieces[i]
                    && (sc.found[j].distance > sc.found[i].distance
                        || (sc.found[j].distance == sc.found[i].distance && j < i))
            })
        })
        .collect();
    let mut k = 0;
    sc.found.retain(|_| {
        k += 1;
        keep[k - 1]
    });
}

/// A body against a plane: its signed distance (negative: overlapping), its witness (the
/// deepest point), the contact point, and the foot of the contact on the plane (what must lie
/// in the face and in the body).
#[derive(Debug, Clone, Copy)]
pub struct PlaneHit {
    /// Signed distance, m.
    pub distance: f64,
    /// The body's deepest point, m.
    pub witness: Vec3,
    /// Contact point, m.
    pub point: Vec3,
    /// The contact's foot on the plane, m.
    pub foot: Vec3,
}

/// What the mesh search needs of a convex body (mesh frame): the three sub-problems
/// ([`Smooth`] for ellipsoids and superquadrics, [`PolyBody`] for polyhedra).
pub trait MeshBody {
    /// A point inside, m.
    fn center(&self) -> Vec3;
    /// The body against the plane through `p0` with unit normal `n` (towards its centre).
    fn plane(&self, n: Vec3, p0: Vec3) -> PlaneHit;
    /// Whether the body against the plane of `hit` (unit normal `n`) is the face's contact:
    /// its support there lies over the face's patch (`in_patch`, for points of the plane) and
    /// it truly meets the plane there.
    fn meets(&self, n: Vec3, hit: PlaneHit, in_patch: &dyn Fn(Vec3) -> bool) -> bool;
    /// The contact point of a face contact `hit` (see [`MeshBody::meets`]) on the patch
    /// `in_patch` bounds: by default `hit.point`.
    fn patch_point(&self, _n: Vec3, hit: PlaneHit, _in_patch: &dyn Fn(Vec3) -> bool) -> Vec3 {
        hit.point
    }
    /// Whether its support along a direction can be a set (a polyhedron's face or edge).
    fn support_set(&self) -> bool {
        false
    }
    /// The largest gap u·(p − s(u)) over the arc's directions at a point inside it (p the arc's
    /// point, on the edge), if it is larger than at both ends: (gap, u, the body's witness,
    /// the witness on the edge's line).
    fn edge_max(&self, arc: &Arc, scale: f64) -> Option<(f64, Vec3, Vec3, Vec3)>;
    /// The largest gap u·p − h(u) of the point `p` over all directions, if negative with u in
    /// the vertex's cone (`in_cone`; `inward` a direction inside it): (gap, u, the body's
    /// witness).
    fn vertex_max(
        &self,
        p: Vec3,
        inward: Vec3,
        in_cone: &dyn Fn(Vec3) -> bool,
        scale: f64,
    ) -> Option<(f64, Vec3, Vec3)>;
}

/// A smooth body (ellipsoid, superquadric) by its support map and curvature.
pub struct Smooth<'a, A: ?Sized>(pub &'a A);

impl<A: Convex + ?Sized> MeshBody for Smooth<'_, A> {
    fn center(&self) -> Vec3 {
        self.0.center()
    }

    fn plane(&self, n: Vec3, p0: Vec3) -> PlaneHit {
        let deep = self.0.support(-n);
        let distance = n.dot(deep - p0);
        let foot = deep - n * distance;
        PlaneHit {
            distance,
            witness: deep,
            point: (deep + foot) * 0.5,
            foot,
        }
    }

    /// The foot of the deepest point over the patch and inside the body (always for an
    /// overlap shallower than the body's chord along its normal there).
    fn meets(&self, _n: Vec3, hit: PlaneHit, in_patch: &dyn Fn(Vec3) -> bool) -> bool {
        in_patch(hit.foot) && self.0.gauge(hit.foot).0 <= 1.0
    }

    fn edge_max(&self, arc: &Arc, scale: f64) -> Option<(f64, Vec3, Vec3, Vec3)> {
        let a = self.0;
        let mut s = ArcSearch {
            a,
            scale,
            iterations: 0,
        };
        // The maximum of f on the arc, piece by piece (at most a quarter circle each, on which
        // f is unimodal where it is concave): a piece holds an interior maximum when f rises
        // into it and falls out of it. *Why pieces:* the arc of a boundary edge is a half
        // circle (both sides of the plate), on which f has a maximum on each side.
        let pieces = ((arc.theta / FRAC_PI_2).ceil() as usize).max(1);
        let (f0, d0, ..) = s.arc_eval(arc, 0.0);
        let mut prev = (0.0, d0);
        let mut f_end = f0;
        let mut best: Option<(f64, Vec3, Vec3)> = None;
        for k in 1..=pieces {
            let th = arc.theta * k as f64 / pieces as f64;
            let (f, d, ..) = s.arc_eval(arc, th);
            if prev.1 > 0.0 && d < 0.0 {
                let (u, _, _) = s.arc_max(arc, prev.0, th);
                let w = a.support(u);
                let g = u.dot(arc.p - w);
                if best.is_none_or(|(bg, ..)| g > bg) {
                    best = Some((g, u, w));
                }
            }
            prev = (th, d);
            f_end = f;
        }
        // The arc's maximum at an end (a face's direction) belongs to that face.
        let (g, u, w) = best.filter(|&(g, ..)| g >= f0.max(f_end))?;
        // At the maximum f' = 0: w + u·g lies on the edge's line.
        Some((g, u, w, w + u * g))
    }

    fn vertex_max(
        &self,
        p: Vec3,
        inward: Vec3,
        in_cone: &dyn Fn(Vec3) -> bool,
        scale: f64,
    ) -> Option<(f64, Vec3, Vec3)> {
        let a = self.0;
        let point = Point(p);
        // From the line of centres, then from inside the cone.
        for start in [p - a.center(), inward] {
            let n = start.norm();
            if !(n > 0.0 && n.is_finite()) {
                continue;
            }
            let u0 = start / n;
            let s0 = a.support(u0);
            let g0 = u0.dot(p - s0);
            // A direction along which the point is outside A proves it outside.
            if g0 > 0.0 {
                return None;
            }
            let c = newton_from(a, &point, (u0, g0, s0, p), scale, TOL);
            if c.distance < 0.0 && in_cone(c.normal) {
                return Some((c.distance, c.normal, c.witness_a));
            }
        }
        None
    }
}

/// A convex polyhedron placed in the mesh frame: vertices, faces (outward normal, offset
/// n·x = offset, counter-clockwise vertex loop) and edges (end vertices) there.
pub struct PolyBody<'p> {
    /// The shape (its face loops and edges index `verts` and `faces`).
    poly: &'p Polytope,
    verts: Vec<Vec3>,
    /// Outward normal and offset of each face.
    faces: Vec<(Vec3, f64)>,
    center: Vec3,
    /// Tolerance of ties and inside tests, m (1e-12 of the bounding radius).
    tol: f64,
}

impl<'p> PolyBody<'p> {
    /// `poly` with its body origin at `center` and orientation `q` (body → mesh frame).
    pub fn new(poly: &'p Polytope, center: Vec3, q: Quat) -> PolyBody<'p> {
        let verts: Vec<Vec3> = poly
            .vertices
            .iter()
            .map(|v| center + q.rotate(*v))
            .collect();
        let faces = poly
            .faces
            .iter()
            .map(|f| {
                let n = q.rotate(f.normal);
                (n, f.offset + n.dot(center))
            })
            .collect();
        PolyBody {
            poly,
            verts,
            faces,
            center,
            tol: 1e-12 * poly.bounding_radius,
        }
    }

    /// Its support value along `u`.
    fn h(&self, u: Vec3) -> f64 {
        self.verts
            .iter()
            .fold(f64::NEG_INFINITY, |m, v| m.max(u.dot(*v)))
    }

    /// Whether `x` (on face `f`'s plane) lies in that face.
    fn in_face(&self, f: usize, x: Vec3) -> bool {
        let (n, lp) = (&self.faces[f].0, &self.poly.faces[f].vertices);
        (0..lp.len()).all(|k| {
            let (a, b) = (
                self.verts[lp[k] as usize],
                self.verts[lp[(k + 1) % lp.len()] as usize],
            );
            (b - a).cross(x - a).dot(*n) >= -self.tol * (b - a).norm()
        })
    }
}

impl MeshBody for PolyBody<'_> {
    fn center(&self) -> Vec3 {
        self.center
    }

    /// The vertices below the plane, averaged by depth (as against a plane wall,
    /// `polytope::poly_plane`): the contact point half way into the overlap.
    fn plane(&self, n: Vec3, p0: Vec3) -> PlaneHit {
        let (mut deepest, mut witness) = (f64::INFINITY, self.center);
        let (mut sw, mut sp) = (0.0, Vec3::ZERO);
        for v in &self.verts {
            let d = n.dot(*v - p0);
            if d < deepest {
                (deepest, witness) = (d, *v);
            }
            if d < 0.0 {
                sw -= d;
                sp += (*v - n * (0.5 * d)) * -d;
            }
        }
        PlaneHit {
            distance: deepest,
            witness,
            point: if sw > 0.0 { sp / sw } else { witness },
            foot: witness - n * deepest,
        }
    }

    /// Some vertex of its support (those tied with the deepest) over the patch. *Why:* the
    /// face direction is a local maximum of the gap exactly when the support projects onto
    /// the face; a face of the polyhedron larger than the patch is met at the patch's
    /// vertices instead (each inside it, along its face normal).
    fn meets(&self, n: Vec3, hit: PlaneHit, in_patch: &dyn Fn(Vec3) -> bool) -> bool {
        let lo = hit.distance;
        let p0 = hit.foot;
        self.verts.iter().any(|v| {
            let d = n.dot(*v - p0);
            d <= lo + self.tol && in_patch(*v - n * d)
        })
    }

    /// The vertices below the plane that lie over the patch, averaged by depth; all those
    /// below it when none does. *Why:* a polyhedron reaching past the patch's rim (a cube
    /// hanging over a mesh's edge) is held only where it lies over the patch; the mean of
    /// every vertex below the plane put the contact under its centre, so it never tipped.
    fn patch_point(&self, n: Vec3, hit: PlaneHit, in_patch: &dyn Fn(Vec3) -> bool) -> Vec3 {
        let p0 = hit.foot;
        let (mut sw, mut sp) = (0.0, Vec3::ZERO);
        for v in &self.verts {
            let d = n.dot(*v - p0);
            if d < 0.0 && in_patch(*v - n * d) {
                sw -= d;
                sp += (*v - n * (0.5 * d)) * -d;
            }
        }
        if sw > 0.0 {
            sp / sw
        } else {
            hit.point
        }
    }

    fn support_set(&self) -> bool {
        true
    }

    /// On the arc the gap is the least over the vertices of a sinusoid, and where the bodies
    /// overlap its maxima are at kinks: directions perpendicular to the mesh edge and to an
    /// edge of the polyhedron along which the polyhedron's support is that edge (the
    /// edge–edge axes of the separating-axis test), where the gap rises into the kink from one
    /// side and falls from it on the other, and where the closest points of the two edges'
    /// lines lie on the polyhedron's edge (the edges' Minkowski face holds the contact).
    fn edge_max(&self, arc: &Arc, _scale: f64) -> Option<(f64, Vec3, Vec3, Vec3)> {
        let e = arc.u0.cross(arc.w);
        let mut best: Option<(f64, Vec3, Vec3, Vec3)> = None;
        for pe in &self.poly.edges {
            let (va, vb) = (self.verts[pe.a as usize], self.verts[pe.b as usize]);
            let d = vb - va;
            let c = e.cross(d);
            let len = c.norm();
            if len.is_nan() || len <= 1e-9 * d.norm() {
                continue;
            }
            for u in [c / len, -c / len] {
                let th = u.dot(arc.w).atan2(u.dot(arc.u0));
                if !(th > 0.0 && th < arc.theta) {
                    continue;
                }
                let hu = u.dot(va);
                if self.h(u) > hu + self.tol {
                    continue;
                }
                let g = u.dot(arc.p) - hu;
                // The two pieces meeting at the kink: a maximum when one rises into it and
                // the other falls from it.
                let t = e.cross(u);
                let (da, db) = (t.dot(arc.p - va), t.dot(arc.p - vb));
                if !(da.max(db) > 0.0 && da.min(db) < 0.0) {
                    continue;
                }
                // The closest points of the lines: on the polyhedron's edge, and the mesh
                // edge's line point (where it lies along the mesh edge is checked by the
                // caller).
                let r = arc.p - va;
                let (b, dd) = (e.dot(d), d.norm2());
                let s = (r.dot(d) - b * e.dot(r)) / (dd - b * b);
                if !(-1e-12..=1.0 + 1e-12).contains(&s) {
                    continue;
                }
                let on_poly = va + d * s;
                let line = arc.p + e * e.dot(on_poly - arc.p);
                if best.is_none_or(|(bg, ..)| g > bg) {
                    best = Some((g, u, on_poly, line));
                }
            }
        }
        best
    }

    /// A point inside the polyhedron against a face plane whose foot lies in the face (the
    /// local maxima of u·p − h(u) over directions), the highest with its normal in the cone.
    fn vertex_max(
        &self,
        p: Vec3,
        _inward: Vec3,
        in_cone: &dyn Fn(Vec3) -> bool,
        _scale: f64,
    ) -> Option<(f64, Vec3, Vec3)> {
        let mut best: Option<(f64, Vec3, Vec3)> = None;
        for (f, (n, off)) in self.faces.iter().enumerate() {
            let g = n.dot(p) - off;
            if best.is_some_and(|(bg, ..)| g <= bg) || !in_cone(*n) {
                continue;
            }
            let foot = p - *n * g;
            if self.in_face(f, foot) {
                best = Some((g, *n, foot));
            }
        }
        best.filter(|&(g, ..)| g < 0.0)
    }
}

/// The side of the nearby surface the body is on, as a sign of the triangles' winding
/// normals: that of the triangle nearest its centre (the sphere rule's side), carried to the
/// others by their winding, when the nearby triangles are wound consistently (each shared
/// edge run both ways); `None` otherwise (each triangle then takes the side of the centre).
/// *Why:* a long body beside a closed mesh's edge can have its centre behind the plane of
/// the face next to the one it touches, and would meet that face "from inside".
fn body_side(mesh: &TriMesh, c: Vec3, tris: &[u32]) -> Option<f64> {
    let mut best = (f64::INFINITY, 1.0);
    for &t in tris {
        let [p0, p1, p2] = mesh.corners(t as usize);
        let (q, _) = closest_point_on_triangle(c, p0, p1, p2);
        let d = (c - q).norm2();
        if d < best.0 {
            let n0 = mesh.normal(t as usize);
            best = (d, if n0.dot(c - q) >= 0.0 { 1.0 } else { -1.0 });
        }
    }
    for (k, &t1) in tris.iter().enumerate() {
        let a = mesh.triangles[t1 as usize];
        for &t2 in &tris[k + 1..] {
            let b = mesh.triangles[t2 as usize];
            for e in 0..3 {
                let (i, j) = (a[e], a[(e + 1) % 3]);
                // The same directed edge in both: wound against each other.
                if (0..3).any(|f| b[f] == i && b[(f + 1) % 3] == j) {
                    return None;
                }
            }
        }
    }
    best.0.is_finite().then_some(best.1)
}

/// The face contact of triangle `t` (normal `n` on the body's side) from the body against its
/// plane.
fn face_contact(mesh: &TriMesh, t: u32, n: Vec3, hit: PlaneHit) -> MeshContact {
    MeshContact {
        distance: hit.distance,
        normal: n,
        point: hit.point,
        witness: hit.witness,
        surface_point: hit.foot,
        patch: mesh.patch[t as usize],
        feature: MeshFeature::Face,
        triangle: t,
    }
}

/// Whether the point `q` of a triangle's plane lies in it (to 1e-12 of `size`).
fn inside(q: Vec3, [p0, p1, p2]: [Vec3; 3], size: f64) -> bool {
    let (cp, _) = closest_point_on_triangle(q, p0, p1, p2);
    (cp - q).norm() <= 1e-12 * size
}

/// The contact at edge (i, j), if its sub-problem's maximum lies in its cone.
fn edge<B: MeshBody + ?Sized>(
    mesh: &TriMesh,
    a: &B,
    outer: f64,
    sc: &mut Scratch,
    i: u32,
    j: u32,
) -> Option<MeshContact> {
    let (pi, pj) = (mesh.vertices[i as usize], mesh.vertices[j as usize]);
    // Beyond the body's reach no contact, and its triangles need not all be nearby (the cone
    // below would be too wide).
    let e = pj - pi;
    let len2 = e.norm2();
    let c = a.center();
    let near = pi + e * ((c - pi).dot(e) / len2).clamp(0.0, 1.0);
    if (c - near).norm() > outer {
        return None;
    }
    let eh = e / len2.sqrt();
    // In-plane directions from the edge into each triangle that shares it; every such
    // triangle within reach of A is among the nearby ones, and A must cross each one's plane.
    sc.dirs.clear();
    sc.patches.clear();
    let mut first = u32::MAX;
    for (k, &t) in sc.tris.iter().enumerate() {
        let tri = mesh.triangles[t as usize];
        if !(tri.contains(&i) && tri.contains(&j)) {
            continue;
        }
        if !sc.crossed[k] {
            return None;
        }
        let other = tri.iter().copied().find(|&v| v != i && v != j)?;
        let d = mesh.vertices[other as usize] - pi;
        let tk = d - eh * eh.dot(d);
        sc.dirs.push(tk / tk.norm());
        sc.patches.push(mesh.patch[t as usize]);
        first = first.min(t);
    }
    let patch = sc.patches.iter().copied().min()?;
    // An edge inside a flat patch has only the face's direction.
    sc.patches.sort_unstable();
    if sc.patches.windows(2).any(|w| w[0] == w[1]) {
        return None;
    }
    // The cone: half circles u·t_k ≥ 0, as angles about t_1 in the plane normal to the edge.
    let (x, y) = (sc.dirs[0], eh.cross(sc.dirs[0]));
    let (mut lo, mut hi) = (-FRAC_PI_2, FRAC_PI_2);
    for tk in &sc.dirs {
        let phi = tk.dot(y).atan2(tk.dot(x));
        lo = lo.max(phi - FRAC_PI_2);
        hi = hi.min(phi + FRAC_PI_2);
    }
    if (hi - lo).is_nan() || hi - lo <= 1e-9 {
        return None;
    }
    let dir = |th: f64| x * th.cos() + y * th.sin();
    let arc = Arc {
        p: pi,
        u0: dir(lo),
        w: dir(lo + FRAC_PI_2),
        theta: hi - lo,
    };
    let (g, u, w, on) = a.edge_max(&arc, outer)?;
    if g.is_nan() || g >= 0.0 {
        return None;
    }
    // The contact beyond an end of the segment: the vertex there is the contact.
    let tau = e.dot(on - pi) / len2;
    if !(-1e-12..=1.0 + 1e-12).contains(&tau) {
        return None;
    }
    if !ahead_of_centre(c, u, on) {
        return None;
    }
    Some(MeshContact {
        distance: g,
        normal: -u,
        point: (w + on) * 0.5,
        witness: w,
        surface_point: on,
        patch,
        feature: MeshFeature::Edge,
        triangle: first,
    })
}

/// Whether the surface point `on` of a contact along `u` (from the body towards the surface)
/// lies ahead of the body's centre `c` along `u`. *Why:* for an overlap shallower than the
/// body's inradius it always does (the body's support along `u` is beyond its centre by at
/// least the inradius); a maximum found behind the centre is the gap through the body to the
/// far side of an open mesh: at a plate's free edge or corner the cone of an edge or vertex
/// holds directions on both sides of the plate, and a cube over a plate's corner once took
/// the one through its own top (an overlap of twice its radius, the normal pointing down).
fn ahead_of_centre(c: Vec3, u: Vec3, on: Vec3) -> bool {
    u.dot(on - c) > 0.0
}

/// The contact at vertex `v`, if its sub-problem's maximum lies in its cone.
fn vertex<B: MeshBody + ?Sized>(
    mesh: &TriMesh,
    a: &B,
    outer: f64,
    sc: &mut Scratch,
    v: u32,
) -> Option<MeshContact> {
    let pv = mesh.vertices[v as usize];
    if (pv - a.center()).norm() > outer {
        return None;
    }
    // The edges from v (once per triangle side; repeats do not change the test).
    sc.dirs.clear();
    let (mut patch, mut first) = (u32::MAX, u32::MAX);
    for (k, &t) in sc.tris.iter().enumerate() {
        let tri = mesh.triangles[t as usize];
        if !tri.contains(&v) {
            continue;
        }
        if !sc.crossed[k] {
            return None;
        }
        patch = patch.min(mesh.patch[t as usize]);
        first = first.min(t);
        for &o in tri.iter().filter(|&&o| o != v) {
            sc.dirs.push(mesh.vertices[o as usize] - pv);
        }
    }
    if sc.dirs.is_empty() {
        return None;
    }
    let in_cone = |u: Vec3| sc.dirs.iter().all(|d| -u.dot(*d) <= CONE_EPS * d.norm());
    // Inside the cone, away from every edge.
    let inward = sc.dirs.iter().fold(Vec3::ZERO, |s, d| s + *d / d.norm());
    let (g, u, w) = a.vertex_max(pv, inward, &in_cone, outer)?;
    if !ahead_of_centre(a.center(), u, pv) {
        return None;
    }
    Some(MeshContact {
        distance: g,
        normal: -u,
        point: (w + pv) * 0.5,
        witness: w,
        surface_point: pv,
        patch,
        feature: MeshFeature::Vertex,
        triangle: first,
    })
}
