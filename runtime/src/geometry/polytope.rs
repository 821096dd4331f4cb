//! Convex polyhedra as contact bodies: planar faces, edges and their adjacency in the body
//! frame, and the contact of a polyhedron with another polyhedron, a sphere or a plane.
//!
//! **Pairs: the separating-axis test.** Two convex polyhedra are disjoint exactly when some
//! face normal of either, or the cross product of an edge of one with an edge of the other,
//! separates them; when they overlap, the axis among these with the largest (least negative)
//! separation gives the penetration depth and its normal (the minimum translational distance:
//! the Minkowski difference is a polytope whose faces come from exactly those axes). Edge
//! pairs that do not make a face of the Minkowski difference are skipped by the Gauss-map test
//! of Gregorius (GDC 2013, "The separating axis test between convex polyhedra"): the arcs of
//! the two edges' face normals (the second body's negated) must cross on the unit sphere.
//!
//! **The contact point.** For a face axis, the most anti-parallel face of the other body (the
//! incident face) is clipped against the side planes of the reference face
//! (Sutherland–Hodgman), and the contact point is the average of the clipped points that lie
//! below the reference face, weighted by their depth and taken half way into the overlap. A
//! flat face resting on another face then has its contact at the middle of the touching area
//! (no spurious torque) and a tilted one at the side that presses deeper (the restoring
//! torque). For an edge–edge axis the point is the middle of the two edges' closest points.
//! One contact per pair keeps the engine's pair-keyed contact history unchanged; the normal
//! law acts on the penetration depth (review eq. 14).
//!
//! **Spheres** (sphere particles, clump spheres) meet a polyhedron at the closest point of its
//! surface to the centre (on a face the centre sees), or, with the centre inside, through the
//! nearest face. **Planes** meet it at its vertices below the plane, averaged by depth as above.

use super::SupportMap;
use crate::math::{Quat, Vec3};

/// A planar face: outward unit normal, offset (`normal · x = offset` on the face) and the
/// vertex loop, counter-clockwise seen from outside.
#[derive(Debug, Clone, PartialEq)]
pub struct PolyFace {
    /// Outward unit normal.
    pub normal: Vec3,
    /// Distance of the face plane from the body origin along the normal, m.
    pub offset: f64,
    /// Vertex indices, counter-clockwise seen from outside.
    pub vertices: Vec<u32>,
}

/// An edge between two faces: its end vertices and the faces on either side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolyEdge {
    /// First vertex.
    pub a: u32,
    /// Second vertex.
    pub b: u32,
    /// The face that runs `a → b` in its loop.
    pub left: u32,
    /// The face that runs `b → a`.
    pub right: u32,
}

/// A convex polyhedron prepared for contact detection, in its body frame (origin at the
/// centroid, axes principal).
#[derive(Debug, Clone, PartialEq)]
pub struct Polytope {
    /// Vertices, m.
    pub vertices: Vec<Vec3>,
    /// Planar faces (coplanar hull triangles merged).
    pub faces: Vec<PolyFace>,
    /// Edges between faces of different planes.
    pub edges: Vec<PolyEdge>,
    /// Largest distance of a vertex from the origin, m.
    pub bounding_radius: f64,
    /// Smallest distance of a face plane from the origin, m.
    pub inradius: f64,
    /// Radius of the sphere of the same volume, m (the Hertz radius the engine gives it).
    pub volume_radius: f64,
    /// Per vertex, a unit direction inside its normal cone (the normalised sum of the normals
    /// of its faces): where a search over the vertex's directions starts.
    pub vertex_normals: Vec<Vec3>,
}

/// Why a triangulated hull could not be turned into faces and edges.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("polyhedron topology: {0}")]
pub struct TopologyError(String);

impl Polytope {
    /// Faces and edges of the closed, outward-oriented triangle surface `triangles` over
    /// `vertices`; triangles in one plane (normals within 1e-9, offsets within 1e-9 of the
    /// size) that share an edge become one face.
    pub fn new(vertices: Vec<Vec3>, triangles: &[[usize; 3]]) -> Result<Polytope, TopologyError> {
        let err = |m: &str| TopologyError(m.to_string());
        let nv = vertices.len();
        if triangles.len() < 4 || triangles.iter().flatten().any(|&v| v >= nv) {
            return Err(err(
                "fewer than four triangles or a vertex index out of range",
            ));
        }
        let size = vertices.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let plane = |t: &[usize; 3]| {
            let [a, b, c] = t.map(|i| vertices[i]);
            let n = (b - a).cross(c - a);
            let n = n / n.norm();
            (n, n.dot(a))
        };
        let planes: Vec<(Vec3, f64)> = triangles.iter().map(plane).collect();
        // Directed edge → triangle that has it.
        let mut owner = std::collections::HashMap::new();
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                if owner.insert((tri[k], tri[(k + 1) % 3]), t).is_some() {
                    return Err(err("a directed edge appears twice (surface not closed)"));
                }
            }
        }
        // Union of coplanar neighbours.
        let mut parent: Vec<usize> = (0..triangles.len()).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        let same = |s: usize, t: usize| {
            let (n1, o1) = planes[s];
            let (n2, o2) = planes[t];
            (n1 - n2).norm() < 1e-9 && (o1 - o2).abs() <= 1e-9 * size
        };
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let Some(&u) = owner.get(&(tri[(k + 1) % 3], tri[k])) else {
                    return Err(err("an edge has no twin (surface not closed)"));
                };
                if same(t, u) {
                    let (a, b) = (find(&mut parent, t), find(&mut parent, u));
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
        let mut face_of_root = vec![u32::MAX; triangles.len()];
        let mut face_of = vec![0u32; triangles.len()];
        let mut count = 0u32;
        for (t, face) in face_of.iter_mut().enumerate() {
            let r = find(&mut parent, t);
            if face_of_root[r] == u32::MAX {
                face_of_root[r] = count;
                count += 1;
            }
            *face = face_of_root[r];
        }
        // Boundary loops: directed edges whose twin lies in another face.
        let mut next: Vec<std::collections::HashMap<usize, usize>> =
            vec![Default::default(); count as usize];
        let mut area_normal = vec![Vec3::ZERO; count as usize];
        let mut edges = Vec::new();
        for (t, tri) in triangles.iter().enumerate() {
            let f = face_of[t] as usize;
            let [a, b, c] = tri.map(|i| vertices[i]);
            area_normal[f] += (b - a).cross(c - a);
            for k in 0..3 {
                let (u, v) = (tri[k], tri[(k + 1) % 3]);
                let g = face_of[owner[&(v, u)]];
                if g as usize != f {
                    next[f].insert(u, v);
                    if u < v {
                        edges.push(PolyEdge {
                            a: u as u32,
                            b: v as u32,
                            left: f as u32,
                            right: g,
                        });
                    }
                }
            }
        }
        let mut faces = Vec::with_capacity(count as usize);
        for (f, nx) in next.iter().enumerate() {
            let Some(&start) = nx.keys().min() else {
                return Err(err("a face without boundary"));
            };
            let mut lp = vec![start as u32];
            let mut v = start;
            loop {
                v = *nx
                    .get(&v)
                    .ok_or_else(|| err("a face boundary is not one loop"))?;
                if v == start {
                    break;
                }
                if lp.len() > nx.len() {
                    return Err(err("a face boundary is not one loop"));
                }
                lp.push(v as u32);
            }
            if lp.len() != nx.len() {
                return Err(err("a face boundary is not one loop"));
            }
            let n = area_normal[f] / area_normal[f].norm();
            let offset = lp
                .iter()
                .map(|&i| n.dot(vertices[i as usize]))
                .fold(f64::NEG_INFINITY, f64::max);
            faces.push(PolyFace {
                normal: n,
                offset,
                vertices: lp,
            });
        }
        // A hull point inside a merged face (coplanar with it) is on no loop: drop it, so that
        // the vertices are the polyhedron's corners.
        let mut index = vec![u32::MAX; nv];
        for f in &faces {
            for &v in &f.vertices {
                index[v as usize] = 0;
            }
        }
        let mut kept = Vec::with_capacity(nv);
        for (i, slot) in index.iter_mut().enumerate() {
            if *slot == 0 {
                *slot = kept.len() as u32;
                kept.push(vertices[i]);
            }
        }
        for f in &mut faces {
            for v in &mut f.vertices {
                *v = index[*v as usize];
            }
        }
        for e in &mut edges {
            e.a = index[e.a as usize];
            e.b = index[e.b as usize];
        }
        let inradius = faces.iter().map(|f| f.offset).fold(f64::INFINITY, f64::min);
        // Volume by the divergence theorem: tetrahedra from the origin to the triangles.
        let volume: f64 = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| vertices[i]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum();
        let volume_radius = (3.0 * volume / (4.0 * std::f64::consts::PI)).cbrt();
        if inradius.is_nan() || inradius <= 0.0 {
            return Err(err("the body origin is not inside the polyhedron"));
        }
        let mut vertex_normals = vec![Vec3::ZERO; kept.len()];
        for f in &faces {
            for &v in &f.vertices {
                vertex_normals[v as usize] += f.normal;
            }
        }
        for n in &mut vertex_normals {
            *n = *n / n.norm();
        }
        Ok(Polytope {
            bounding_radius: size,
            inradius,
            volume_radius,
            vertex_normals,
            vertices: kept,
            faces,
            edges,
        })
    }

    /// The polyhedron `poly` moved to its body frame: centroid at the origin, axes rotated by
    /// `body_to_shape⁻¹`.
    pub fn from_hull(
        poly: &super::polyhedron::ConvexPolyhedron,
        centroid: Vec3,
        body_to_shape: Quat,
    ) -> Result<Polytope, TopologyError> {
        let v: Vec<Vec3> = poly
            .vertices()
            .iter()
            .map(|p| body_to_shape.rotate_inv(*p - centroid))
            .collect();
        Polytope::new(v, poly.triangles())
    }

    /// Index and value of the vertex farthest along `d`.
    #[inline]
    fn support_index(&self, d: Vec3) -> (usize, f64) {
        let mut best = (0, f64::NEG_INFINITY);
        for (i, v) in self.vertices.iter().enumerate() {
            let h = v.dot(d);
            if h > best.1 {
                best = (i, h);
            }
        }
        best
    }

    /// Support function h(d) = max over vertices of v · d.
    #[inline]
    pub fn support_value(&self, d: Vec3) -> f64 {
        self.support_index(d).1
    }
}

impl SupportMap for Polytope {
    fn support(&self, d: Vec3) -> Vec3 {
        self.vertices[self.support_index(d).0]
    }
}

/// A rotation as a row-major matrix (cheaper than quaternions when applied many times).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Mat3([Vec3; 3]);

impl Mat3 {
    /// The rotation of `q`.
    pub(crate) fn from_quat(q: Quat) -> Mat3 {
        let m = q.to_matrix();
        Mat3(m.map(Vec3::from_array))
    }
    #[inline]
    /// M v.
    pub(crate) fn mul(&self, v: Vec3) -> Vec3 {
        Vec3::new(self.0[0].dot(v), self.0[1].dot(v), self.0[2].dot(v))
    }
    #[inline]
    fn mul_t(&self, v: Vec3) -> Vec3 {
        self.0[0] * v.x + self.0[1] * v.y + self.0[2] * v.z
    }
    /// selfᵀ · o.
    pub(crate) fn t_mul(&self, o: &Mat3) -> Mat3 {
        let c = |k: usize| Vec3::new(o.0[0].get(k), o.0[1].get(k), o.0[2].get(k));
        let cols = [c(0), c(1), c(2)];
        let r = |i: usize| {
            let ri = Vec3::new(self.0[0].get(i), self.0[1].get(i), self.0[2].get(i));
            Vec3::new(ri.dot(cols[0]), ri.dot(cols[1]), ri.dot(cols[2]))
        };
        Mat3([r(0), r(1), r(2)])
    }
}

/// A polyhedral contact: overlap depth, unit normal from the first body towards the second,
/// and the contact point, all in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolyContact {
    /// Penetration depth, m (positive: overlap).
    pub depth: f64,
    /// Unit normal from the first body towards the second.
    pub normal: Vec3,
    /// Contact point, m.
    pub point: Vec3,
}

/// Largest number of tested faces of one body whose planes mark the other's vertices (one
/// bit each; the faces tested are the few that face the other body).
const MARK_BITS: usize = 64;

/// Which axis gave the largest separation.
#[derive(Debug, Clone, Copy)]
enum Axis {
    FaceA(usize),
    FaceB(usize),
    Edges(usize, usize, Vec3),
}

/// Relative tolerance by which an edge axis (or a face of the second body) must beat the best
/// face of the first body to be chosen: nearly equal axes then resolve the same way every
/// step instead of flickering (Gregorius 2013 does the same with an absolute slop).
const AXIS_PREFERENCE: f64 = 0.02;

/// Arcs a→b and c→d of great circles cross on the unit sphere (Gregorius 2013): c and d on
/// opposite sides of the plane of a, b; a and b on opposite sides of that of c, d; and in the
/// same hemisphere. `bxa` = b × a, `dxc` = d × c.
#[inline]
fn arcs_cross(a: Vec3, b: Vec3, bxa: Vec3, c: Vec3, d: Vec3, dxc: Vec3) -> bool {
    let cba = c.dot(bxa);
    let dba = d.dot(bxa);
    let adc = a.dot(dxc);
    let bdc = b.dot(dxc);
    cba * dba < 0.0 && adc * bdc < 0.0 && cba * bdc > 0.0
}

/// Whether every face and edge pair is tested (no culling or pruning): for tests of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgePairs {
    /// Only pairs that form a face of the Minkowski difference.
    Pruned,
    /// All pairs (slow; the reference for the pruned test).
    All,
}

/// The contact of polyhedra `a` (centre `ca`, orientation `qa`) and `b`, or `Err(u)` with a
/// world direction `u` that separates them. `warm` is a direction to try first (last step's
/// normal or separating axis): if it separates the bodies the test ends there.
#[allow(clippy::too_many_arguments)]
pub fn poly_poly(
    a: &Polytope,
    ca: Vec3,
    qa: Quat,
    b: &Polytope,
    cb: Vec3,
    qb: Quat,
    warm: Option<Vec3>,
    edge_pairs: EdgePairs,
) -> Result<PolyContact, Vec3> {
    poly_poly_gap(a, ca, qa, b, cb, qb, warm, edge_pairs).map_err(|(u, _)| u)
}

/// [`poly_poly`], with the separating direction's gap (the support functions' u·(c_b − c_a)
/// − h_a(u) − h_b(−u), positive) where the warm direction separated the bodies, else 0.
#[allow(clippy::too_many_arguments)]
pub fn poly_poly_gap(
    a: &Polytope,
    ca: Vec3,
    qa: Quat,
    b: &Polytope,
    cb: Vec3,
    qb: Quat,
    warm: Option<Vec3>,
    edge_pairs: EdgePairs,
) -> Result<PolyContact, (Vec3, f64)> {
    let ra = Mat3::from_quat(qa);
    let rb = Mat3::from_quat(qb);
    let d = cb - ca;
    if let Some(u) = warm {
        let gap = u.dot(d) - a.support_value(ra.mul_t(u)) - b.support_value(-rb.mul_t(u));
        if gap > 0.0 {
            return Err((u, gap));
        }
    }
    // Everything in a's frame: x_a = r · x_b + t.
    let r = ra.t_mul(&rb);
    let t = ra.mul_t(d);
    let found = SCRATCH.with_borrow_mut(|sc| sat(sc, a, b, &r, t, edge_pairs));
    match found {
        Ok((depth, normal, point)) => Ok(PolyContact {
            depth,
            normal: ra.mul(normal),
            point: ca + ra.mul(point),
        }),
        Err(u) => Err((ra.mul(u), 0.0)),
    }
}

/// Index of the largest value (0 for none).
fn argmax(values: impl Iterator<Item = f64>) -> usize {
    let mut best = (0, f64::NEG_INFINITY);
    for (k, v) in values.enumerate() {
        if v > best.1 {
            best = (k, v);
        }
    }
    best.0
}

/// Sets bit k of `marks[i]` for each vertex i of `verts` farther than `lim` outside the k-th
/// plane (normal, offset) of `planes` (at most [`MARK_BITS`] of them).
fn mark_beyond(
    marks: &mut Vec<u64>,
    verts: &[Vec3],
    planes: impl Iterator<Item = (Vec3, f64)>,
    lim: f64,
) {
    marks.clear();
    marks.resize(verts.len(), 0);
    for (k, (n, off)) in planes.take(MARK_BITS).enumerate() {
        for (v, m) in verts.iter().zip(marks.iter_mut()) {
            if n.dot(*v) - off > lim {
                *m |= 1 << k;
            }
        }
    }
}

/// The separating-axis test in a's frame (b's points x ↦ r·x + t): depth, normal and point,
/// or a separating direction, both in a's frame.
fn sat(
    sc: &mut Scratch,
    a: &Polytope,
    b: &Polytope,
    r: &Mat3,
    t: Vec3,
    edge_pairs: EdgePairs,
) -> Result<(f64, Vec3, Vec3), Vec3> {
    let prune = edge_pairs == EdgePairs::Pruned;
    // b's vertices and face normals in a's frame, once per pair.
    sc.vb.clear();
    sc.vb.extend(b.vertices.iter().map(|v| r.mul(*v) + t));
    sc.nb.clear();
    sc.nb.extend(b.faces.iter().map(|f| r.mul(f.normal)));
    let (vb, nb) = (&sc.vb, &sc.nb);
    // Edge pruning by face planes. An edge pair's axis u with separation s has witness points
    // p_b = p_a + s·u with p_a in a, so p_b lies within |s| of every face plane of a (and
    // likewise p_a of b's planes). An edge both of whose end points lie farther than T outside
    // one face plane of the other body therefore has |s| > T. With T at least the best face
    // depth (no axis with s < −T can win) and at least the largest separation the bodies can
    // have (s ≤ |d| − r_a − r_b, the inscribed radii), no winning or separating axis is lost.
    // The marks (per vertex, the faces it is beyond) are taken after the face tests, from the
    // faces they tested.
    let s_bound = t.norm() - a.inradius - b.inradius;
    let (mask_a, mask_b) = (prune, prune);
    // Face culling: b contains the ball of its inradius about its centre t, so the
    // separation of a's face f is at most n_f · t − offset_f − r_b; a face whose bound is
    // below the best separation found cannot win (and likewise for b's faces against a's
    // centre, the origin). The face with the largest bound goes first.
    // (The unpruned reference mode tests every face.)
    let bound_a = |f: &PolyFace| {
        if prune {
            f.normal.dot(t) - f.offset - b.inradius
        } else {
            f64::INFINITY
        }
    };
    let bound_b = |k: usize, f: &PolyFace| {
        if prune {
            -(f.offset + nb[k].dot(t)) - a.inradius
        } else {
            f64::INFINITY
        }
    };
    let first_a = argmax(a.faces.iter().map(bound_a));
    let first_b = argmax(b.faces.iter().enumerate().map(|(k, f)| bound_b(k, f)));
    // Faces whose full test ran (bit 63 also for any beyond it): the marks below come from
    // their planes only, which face the other body (the others mark few vertices).
    sc.visit_a.clear();
    sc.visit_b.clear();
    let mut best_a = (f64::NEG_INFINITY, 0);
    let order_a = std::iter::once(first_a).chain((0..a.faces.len()).filter(|&k| k != first_a));
    for k in order_a {
        let f = &a.faces[k];
        if bound_a(f) <= best_a.0 {
            continue;
        }
        sc.visit_a.push(k as u32);
        let mut lo = f64::INFINITY;
        for v in vb.iter() {
            let h = f.normal.dot(*v) - f.offset;
            if h < lo {
                lo = h;
            }
        }
        if lo > 0.0 {
            return Err(f.normal);
        }
        if lo > best_a.0 {
            best_a = (lo, k);
        }
    }
    let mut best_b = (f64::NEG_INFINITY, 0);
    let order_b = std::iter::once(first_b).chain((0..b.faces.len()).filter(|&k| k != first_b));
    for k in order_b {
        let f = &b.faces[k];
        if bound_b(k, f) <= best_a.0.max(best_b.0) {
            continue;
        }
        let n = nb[k];
        let off = f.offset + n.dot(t);
        sc.visit_b.push(k as u32);
        let mut lo = f64::INFINITY;
        for v in a.vertices.iter() {
            let h = n.dot(*v) - off;
            if h < lo {
                lo = h;
            }
        }
        if lo > 0.0 {
            return Err(-n);
        }
        if lo > best_b.0 {
            best_b = (lo, k);
        }
    }
    let face_a = best_a.0;
    let mut best = (face_a, Axis::FaceA(best_a.1));
    if best_b.0 > face_a + AXIS_PREFERENCE * face_a.abs() {
        best = (best_b.0, Axis::FaceB(best_b.1));
    }
    let face_best = best.0;
    // Two passes over the edges. If the bodies overlap, no axis separates them, so marks
    // taken at the face depth alone lose nothing; the first pass assumes that, and its
    // result stands when its contact point lies inside both bodies (which proves the
    // overlap). Otherwise the second pass takes the marks with the separation bound as well.
    let face_depth = -face_a.max(best_b.0);
    let passes: &[f64] = if s_bound > face_depth {
        &[face_depth, s_bound]
    } else {
        &[face_depth]
    };
    let mut found = None;
    for (pass, &lim) in passes.iter().enumerate() {
        let (vb, nb) = (&sc.vb, &sc.nb);
        if mask_a {
            let planes = sc.visit_b.iter().map(|&k| {
                let k = k as usize;
                (nb[k], b.faces[k].offset + nb[k].dot(t))
            });
            mark_beyond(&mut sc.beyond_a, &a.vertices, planes, lim);
        }
        if mask_b {
            let planes = sc.visit_a.iter().map(|&k| {
                let f = &a.faces[k as usize];
                (f.normal, f.offset)
            });
            mark_beyond(&mut sc.beyond_b, vb, planes, lim);
        }
        let (beyond_a, beyond_b) = (&sc.beyond_a, &sc.beyond_b);
        // a's edges that survive the marks, with what the Gauss-map test needs, once per pair.
        sc.ea.clear();
        for (ka, ea) in a.edges.iter().enumerate() {
            if mask_a && beyond_a[ea.a as usize] & beyond_a[ea.b as usize] != 0 {
                continue;
            }
            let na = a.faces[ea.left as usize].normal;
            let nbb = a.faces[ea.right as usize].normal;
            let pa = a.vertices[ea.a as usize];
            sc.ea.push(EdgeA {
                index: ka,
                na,
                nb: nbb,
                bxa: nbb.cross(na),
                pa,
                da: a.vertices[ea.b as usize] - pa,
            });
        }
        let (vb, nb) = (&sc.vb, &sc.nb);
        let mut best_e = (f64::NEG_INFINITY, 0, 0, Vec3::ZERO);
        let mut best = best;
        for (kb, eb) in b.edges.iter().enumerate() {
            if mask_b && beyond_b[eb.a as usize] & beyond_b[eb.b as usize] != 0 {
                continue;
            }
            let pb = vb[eb.a as usize];
            let db = vb[eb.b as usize] - pb;
            // The second body's normals negated: the Gauss map of −b.
            let c = -nb[eb.left as usize];
            let dd = -nb[eb.right as usize];
            let dxc = dd.cross(c);
            for e in &sc.ea {
                if prune && !arcs_cross(e.na, e.nb, e.bxa, c, dd, dxc) {
                    continue;
                }
                let (ka, pa, da) = (e.index, e.pa, e.da);
                let axis = da.cross(db);
                let l2 = axis.norm2();
                if l2 <= 1e-18 * da.norm2() * db.norm2() {
                    continue;
                }
                let mut axis = axis / l2.sqrt();
                let sep = if prune {
                    if axis.dot(pa) < 0.0 {
                        axis = -axis;
                    }
                    axis.dot(pb - pa)
                } else {
                    // Unpruned, the edges need not be the supporting features: measure the
                    // bodies along both orientations of the axis.
                    let along =
                        |u: Vec3| -b.support_value(-r.mul_t(u)) + u.dot(t) - a.support_value(u);
                    let (s1, s2) = (along(axis), along(-axis));
                    if s2 > s1 {
                        axis = -axis;
                    }
                    s1.max(s2)
                };
                if sep > 0.0 {
                    return Err(axis);
                }
                if sep > best_e.0 {
                    best_e = (sep, ka, kb, axis);
                }
            }
        }
        if best_e.0 > face_best + AXIS_PREFERENCE * face_best.abs() {
            best = (best_e.0, Axis::Edges(best_e.1, best_e.2, best_e.3));
        }
        let depth = -best.0;
        let (normal, point) = match best.1 {
            Axis::FaceA(k) => {
                let f = &a.faces[k];
                let inc = incident(b, -r.mul_t(f.normal));
                sc.inc.clear();
                sc.inc.extend(inc.iter().map(|&v| sc.vb[v as usize]));
                sc.reference.clear();
                sc.reference
                    .extend(f.vertices.iter().map(|&v| a.vertices[v as usize]));
                let p = clip_point(sc, f.normal, f.offset)
                    .unwrap_or_else(|| fallback_point(a, b, r, t, f.normal));
                (f.normal, p)
            }
            Axis::FaceB(k) => {
                let f = &b.faces[k];
                let n = sc.nb[k];
                let off = f.offset + n.dot(t);
                let inc = incident(a, -n);
                sc.inc.clear();
                sc.inc.extend(inc.iter().map(|&v| a.vertices[v as usize]));
                sc.reference.clear();
                sc.reference
                    .extend(f.vertices.iter().map(|&v| sc.vb[v as usize]));
                let p = clip_point(sc, n, off).unwrap_or_else(|| fallback_point(a, b, r, t, -n));
                (-n, p)
            }
            Axis::Edges(ka, kb, axis) => {
                let ea = a.edges[ka];
                let eb = b.edges[kb];
                let (x, y) = segment_closest(
                    a.vertices[ea.a as usize],
                    a.vertices[ea.b as usize],
                    sc.vb[eb.a as usize],
                    sc.vb[eb.b as usize],
                );
                (axis, (x + y) * 0.5)
            }
        };
        let last = pass + 1 == passes.len();
        if last || inside(a, b, &sc.nb, t, point) {
            found = Some((depth, normal, point));
            break;
        }
    }
    found.ok_or(Vec3::ZERO)
}

/// Whether `p` (a's frame) lies inside both a and b (b's face normals `nb` in a's frame,
/// b's origin at `t`).
fn inside(a: &Polytope, b: &Polytope, nb: &[Vec3], t: Vec3, p: Vec3) -> bool {
    a.faces.iter().all(|f| f.normal.dot(p) <= f.offset)
        && b.faces
            .iter()
            .zip(nb)
            .all(|(f, n)| n.dot(p - t) <= f.offset)
}

/// The vertex loop of the face of `p` most aligned with `n` (the incident face for a reference
/// normal −n).
fn incident(p: &Polytope, n: Vec3) -> &[u32] {
    let mut best = (f64::NEG_INFINITY, 0);
    for (k, f) in p.faces.iter().enumerate() {
        let c = f.normal.dot(n);
        if c > best.0 {
            best = (c, k);
        }
    }
    &p.faces[best.1].vertices
}

/// An edge of the first body as the edge–edge test reads it.
#[derive(Debug, Clone, Copy)]
struct EdgeA {
    index: usize,
    /// Normals of its two faces, and their cross product (right × left).
    na: Vec3,
    nb: Vec3,
    bxa: Vec3,
    /// First end point and the vector to the second.
    pa: Vec3,
    da: Vec3,
}

/// Polygons of the clipping, kept per thread so that a contact allocates nothing.
#[derive(Default)]
struct Scratch {
    /// Faces of each body whose full test ran (they face the other body).
    visit_a: Vec<u32>,
    visit_b: Vec<u32>,
    /// Per vertex of each body, the tested faces of the other that it lies beyond.
    beyond_a: Vec<u64>,
    beyond_b: Vec<u64>,
    /// The first body's edges that may carry the axis.
    ea: Vec<EdgeA>,
    /// The second body's vertices in the first body's frame.
    vb: Vec<Vec3>,
    /// The second body's face normals in the first body's frame.
    nb: Vec<Vec3>,
    inc: Vec<Vec3>,
    reference: Vec<Vec3>,
    out: Vec<Vec3>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// The depth-weighted contact point of the polygon `sc.inc` clipped to the prism over the
/// reference loop `sc.reference` (normal `n`, plane `n · x = off`), half way into the
/// overlap; `None` when nothing of it lies below the reference plane.
fn clip_point(sc: &mut Scratch, n: Vec3, off: f64) -> Option<Vec3> {
    let Scratch {
        inc: poly,
        reference: lp,
        out,
        ..
    } = sc;
    for k in 0..lp.len() {
        let p0 = lp[k];
        let p1 = lp[(k + 1) % lp.len()];
        let s = (p1 - p0).cross(n);
        let h = s.dot(p0);
        out.clear();
        for i in 0..poly.len() {
            let x = poly[i];
            let y = poly[(i + 1) % poly.len()];
            let (dx, dy) = (s.dot(x) - h, s.dot(y) - h);
            if dx <= 0.0 {
                out.push(x);
            }
            if (dx <= 0.0) != (dy <= 0.0) {
                let w = dx / (dx - dy);
                out.push(x + (y - x) * w);
            }
        }
        std::mem::swap(poly, out);
        if poly.is_empty() {
            return None;
        }
    }
    let (mut sw, mut sp) = (0.0, Vec3::ZERO);
    for &x in poly.iter() {
        let depth = off - n.dot(x);
        if depth > 0.0 {
            sw += depth;
            sp += (x + n * (0.5 * depth)) * depth;
        }
    }
    (sw > 0.0).then(|| sp / sw)
}

/// Half way between the deepest points of the two bodies along `n` (a's frame): the contact
/// point when clipping leaves nothing (a grazing, numerically degenerate touch).
fn fallback_point(a: &Polytope, b: &Polytope, r: &Mat3, t: Vec3, n: Vec3) -> Vec3 {
    let pa = a.vertices[a.support_index(n).0];
    let pb = r.mul(b.vertices[b.support_index(-r.mul_t(n)).0]) + t;
    (pa + pb) * 0.5
}

/// Closest points of segments p0–p1 and q0–q1.
pub fn segment_closest(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> (Vec3, Vec3) {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.norm2();
    let e = d2.norm2();
    let f = d2.dot(r);
    let c = d1.dot(r);
    let b = d1.dot(d2);
    let denom = a * e - b * b;
    let mut s = if denom > 1e-300 {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut u = if e > 0.0 { (b * s + f) / e } else { 0.0 };
    if u < 0.0 {
        u = 0.0;
        s = if a > 0.0 {
            (-c / a).clamp(0.0, 1.0)
        } else {
            0.0
        };
    } else if u > 1.0 {
        u = 1.0;
        s = if a > 0.0 {
            ((b - c) / a).clamp(0.0, 1.0)
        } else {
            0.0
        };
    }
    (p0 + d1 * s, q0 + d2 * u)
}

/// Closest point to `x` of the convex polygon `lp` (normal `n`, counter-clockwise about it).
fn polygon_closest(lp: &[u32], verts: &[Vec3], n: Vec3, x: Vec3, sep: f64) -> Vec3 {
    let q = x - n * sep;
    let mut inside = true;
    for k in 0..lp.len() {
        let p0 = verts[lp[k] as usize];
        let p1 = verts[lp[(k + 1) % lp.len()] as usize];
        if (p1 - p0).cross(n).dot(q - p0) > 0.0 {
            inside = false;
            break;
        }
    }
    if inside {
        return q;
    }
    let mut best = (f64::INFINITY, q);
    for k in 0..lp.len() {
        let p0 = verts[lp[k] as usize];
        let p1 = verts[lp[(k + 1) % lp.len()] as usize];
        let e = p1 - p0;
        let w = ((x - p0).dot(e) / e.norm2()).clamp(0.0, 1.0);
        let c = p0 + e * w;
        let d2 = (x - c).norm2();
        if d2 < best.0 {
            best = (d2, c);
        }
    }
    best.1
}

/// The contact of polyhedron `a` (centre `ca`, orientation `qa`) with the sphere of centre
/// `x` and radius `radius`, if they overlap. The normal points from the polyhedron to the
/// sphere.
pub fn poly_sphere(a: &Polytope, ca: Vec3, qa: Quat, x: Vec3, radius: f64) -> Option<PolyContact> {
    let c = qa.rotate_inv(x - ca);
    let mut best = (f64::NEG_INFINITY, 0);
    for (k, f) in a.faces.iter().enumerate() {
        let s = f.normal.dot(c) - f.offset;
        if s > best.0 {
            best = (s, k);
        }
    }
    if best.0 >= radius {
        return None;
    }
    let (n, dist, q) = if best.0 <= 0.0 {
        let n = a.faces[best.1].normal;
        (n, best.0, c - n * best.0)
    } else {
        // Outside: the closest point lies on a face the centre sees.
        let mut cl = (f64::INFINITY, c);
        for f in &a.faces {
            let s = f.normal.dot(c) - f.offset;
            if s > 0.0 {
                let p = polygon_closest(&f.vertices, &a.vertices, f.normal, c, s);
                let d2 = (c - p).norm2();
                if d2 < cl.0 {
                    cl = (d2, p);
                }
            }
        }
        let dist = cl.0.sqrt();
        if dist >= radius {
            return None;
        }
        if dist <= 0.0 {
            return Some(PolyContact {
                depth: radius,
                normal: qa.rotate(a.faces[best.1].normal),
                point: x,
            });
        }
        ((c - cl.1) / dist, dist, cl.1)
    };
    let point = (q + c - n * radius) * 0.5;
    Some(PolyContact {
        depth: radius - dist,
        normal: qa.rotate(n),
        point: ca + qa.rotate(point),
    })
}

/// The contact of polyhedron `a` (centre `ca`, orientation `qa`) with the surface of the
/// infinite cylinder of unit `axis` through `center` and radius `radius`, the body inside it
/// (a drum, `inside`) or outside it (a pillar), if they overlap. Exact on both sides:
/// - inside, the distance from the axis is convex, so its maximum over the body is at a
///   vertex: the depth is the deepest vertex's radial excess over R, the normal its radial
///   direction;
/// - outside, an infinite cylinder separates from a convex body only across its axis, so
///   the gap is the distance of the body's projection across the axis (the 2-D hull of its
///   vertices) from the axis, less R: the nearest point of the hull gives the normal (if the
///   axis passes through the hull, the nearest edge, the depth then R plus its distance).
///
/// The contact point is, as for a plane, the weighted mean of the vertices past the surface
/// by their depth along the normal, half way into the overlap. The normal returned points
/// from the body towards the wall.
pub fn poly_cylinder(
    a: &Polytope,
    ca: Vec3,
    qa: Quat,
    (center, axis, radius): (Vec3, Vec3, f64),
    inside: bool,
) -> Option<PolyContact> {
    let ax = axis / axis.norm();
    let across = |w: Vec3| {
        let r = w - center;
        r - ax * r.dot(ax)
    };
    let world: Vec<Vec3> = a.vertices.iter().map(|v| ca + qa.rotate(*v)).collect();
    // The normal into the particle's side and the depth.
    let (n, depth) = if inside {
        let mut best = (f64::NEG_INFINITY, Vec3::ZERO);
        for w in &world {
            let r = across(*w);
            let rho = r.norm();
            if rho - radius > best.0 && rho > 0.0 {
                best = (rho - radius, r / rho);
            }
        }
        (-best.1, best.0)
    } else {
        // The projection in the plane across the axis, in the basis (e1, e2).
        let c0 = across(ca);
        let e1 = if c0.norm() > 0.0 {
            c0 / c0.norm()
        } else {
            let t = if ax.x.abs() < 0.9 {
                Vec3::new(1.0, 0.0, 0.0)
            } else {
                Vec3::new(0.0, 1.0, 0.0)
            };
            let p = t - ax * t.dot(ax);
            p / p.norm()
        };
        let e2 = ax.cross(e1);
        let pts: Vec<[f64; 2]> = world
            .iter()
            .map(|w| {
                let r = across(*w);
                [r.dot(e1), r.dot(e2)]
            })
            .collect();
        let hull = hull_2d(&pts);
        let (d, u) = origin_to_hull(&hull)?;
        (e1 * u[0] + e2 * u[1], radius - d)
    };
    if depth.is_nan() || depth <= 0.0 {
        return None;
    }
    // Each vertex's depth past the surface along n, measured from the deepest point's plane.
    let reach = |w: Vec3| -n.dot(across(w));
    let deepest = world
        .iter()
        .map(|w| reach(*w))
        .fold(f64::NEG_INFINITY, f64::max);
    let (mut sw, mut sp) = (0.0, Vec3::ZERO);
    for w in &world {
        let dv = depth - (deepest - reach(*w));
        if dv > 0.0 {
            sw += dv;
            sp += (*w + n * (0.5 * dv)) * dv;
        }
    }
    (sw > 0.0).then(|| PolyContact {
        depth,
        normal: -n,
        point: sp / sw,
    })
}

/// The convex hull of 2-D points, counter-clockwise (Andrew's monotone chain), without
/// collinear points.
fn hull_2d(pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = pts.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut h: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = h.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    h
}

/// The distance of the origin from a convex polygon (counter-clockwise, as [`hull_2d`]
/// gives it) and the unit direction from the origin towards the polygon along which it is
/// separated (the nearest point's); where the origin is inside, minus its distance from the
/// nearest edge and that edge's inward normal. `None` for an empty polygon.
fn origin_to_hull(h: &[[f64; 2]]) -> Option<(f64, [f64; 2])> {
    let n = h.len();
    let unit = |v: [f64; 2]| {
        let l = (v[0] * v[0] + v[1] * v[1]).sqrt();
        (l > 0.0).then(|| [v[0] / l, v[1] / l])
    };
    match n {
        0 => return None,
        1 => {
            let l = (h[0][0] * h[0][0] + h[0][1] * h[0][1]).sqrt();
            return unit(h[0]).map(|u| (l, u));
        }
        _ => {}
    }
    let mut inside = n >= 3;
    let (mut best, mut dir) = (f64::INFINITY, [0.0, 0.0]);
    let (mut edge, mut edge_dir) = (f64::INFINITY, [0.0, 0.0]);
    for k in 0..n {
        let (a, b) = (h[k], h[(k + 1) % n]);
        let e = [b[0] - a[0], b[1] - a[1]];
        let len2 = e[0] * e[0] + e[1] * e[1];
        if len2 <= 0.0 {
            continue;
        }
        // Outward normal of a counter-clockwise edge, and the origin's distance inside it.
        let len = len2.sqrt();
        let out = [e[1] / len, -e[0] / len];
        let h_in = out[0] * a[0] + out[1] * a[1];
        if h_in < 0.0 {
            inside = false;
        }
        if h_in < edge {
            (edge, edge_dir) = (h_in, [-out[0], -out[1]]);
        }
        // The nearest point of the segment.
        let t = (-(a[0] * e[0] + a[1] * e[1]) / len2).clamp(0.0, 1.0);
        let c = [a[0] + t * e[0], a[1] + t * e[1]];
        let d = (c[0] * c[0] + c[1] * c[1]).sqrt();
        if d < best {
            if let Some(u) = unit(c) {
                (best, dir) = (d, u);
            }
        }
    }
    if inside {
        // Pushed out through the nearest edge: the gap is minus its distance, and the body
        // moves away from the axis across that edge, along its inward normal.
        Some((-edge, edge_dir))
    } else {
        best.is_finite().then_some((best, dir))
    }
}

/// The contact of polyhedron `a` with the plane through `point` of unit normal `normal`
/// (pointing to the side the body belongs to), if a vertex lies below it. The point is the
/// depth-weighted average of the vertices below the plane, half way into the overlap.
pub fn poly_plane(
    a: &Polytope,
    ca: Vec3,
    qa: Quat,
    point: Vec3,
    normal: Vec3,
) -> Option<PolyContact> {
    let nb = qa.rotate_inv(normal);
    let h0 = normal.dot(ca - point);
    let mut deepest = 0.0f64;
    let (mut sw, mut sp) = (0.0, Vec3::ZERO);
    for v in &a.vertices {
        let depth = -(nb.dot(*v) + h0);
        if depth > 0.0 {
            deepest = deepest.max(depth);
            sw += depth;
            sp += (*v + nb * (0.5 * depth)) * depth;
        }
    }
    (sw > 0.0).then(|| PolyContact {
        depth: deepest,
        normal: -normal,
        point: ca + qa.rotate(sp / sw),
    })
}
