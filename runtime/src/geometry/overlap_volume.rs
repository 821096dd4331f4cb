//! The overlap volume of convex polyhedra, spheres and planes: the geometry of Feng's
//! contact-volume-based, energy-conserving normal contact (review §2.3, eq. 15).
//!
//! **The model.** Feng, Han & Owen (2012) and Feng (2021, "An energy-conserving contact
//! theory for discrete element modelling of arbitrarily shaped particles: contact volume
//! based model", CMAME 373) take the contact's energy as a function W(V) of the volume V
//! common to the two bodies. The normal force is then its gradient: translating body B by
//! dx changes V by S_B · dx, where S_B is the vector area of B's boundary inside A, so the
//! force on B is −W′(V) S_B = W′(V) S_A (S_A = −S_B: the intersection's boundary is closed).
//! Its magnitude is W′(V)|S_A| and its direction S_A/|S_A|; for W = k V (the linear model)
//! the force is k times the *contact area* |S_A|, which is what a law reads. Rotating B by dθ
//! about p changes V by dθ · Σ_f (c_f − p) × S_f over B's faces inside A, so the torque is
//! the moment M of those area vectors; a force along S through a point x_c with
//! x_c × S = M gives it, which exists when M · S = 0 and otherwise gives all of it but the
//! twist about the line of action (dropped here: the engine's contact is one point).
//!
//! **The polyhedra.** The intersection of two convex polyhedra is convex; its boundary is
//! each face of A clipped by B's face planes together with each face of B clipped by A's
//! (Sutherland–Hodgman, exact for convex polygons). From those polygons: V by the divergence
//! theorem (V = ⅓ Σ_f A_f n_f · (c_f − o)), its centroid from the cones over the faces
//! (apex o, centroid ¾ of the way to c_f), S_A and M_A from A's faces. The reference point
//! o is the mean of the clipped vertices, inside the intersection, so that the sums do not
//! cancel digits of the bodies' size (a shallow overlap is small against the radius).
//! **A plane** (a wall) meets a polyhedron in its faces clipped by the plane; the face on the
//! plane needs no polygon: o on the plane gives it no volume, and S follows from closure.
//! **Spheres** have closed forms: the lens of two spheres and the cap a plane cuts.

use super::polytope::{Mat3, Polytope};
use crate::math::{Quat, Vec3};

/// The contact-volume quantities of an overlap of body A with body B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VolumeContact {
    /// Volume common to both bodies, m³.
    pub volume: f64,
    /// S_A: the vector area of A's boundary inside B (outward from A, so towards B), m². Its
    /// length is the contact area; the force on B of a law W(V) is W′(V) times it.
    pub area: Vec3,
    /// The point of the line of action nearest the intersection's centroid, m.
    pub point: Vec3,
    /// The area's moment about `point` (∫ (x − point) × dS, m³): along `area`, the twist
    /// that the line of action leaves out (zero for a planar cut). Shares of one contact
    /// summed (the wedges behind a mesh) add it to their moments before the line is found.
    pub couple: Vec3,
}

/// Clips the convex polygon `poly` (in order) to the half-space n · x ≤ off, into `out`.
fn clip(poly: &[Vec3], n: Vec3, off: f64, out: &mut Vec<Vec3>) {
    out.clear();
    let Some(&last) = poly.last() else {
        return;
    };
    let (mut p, mut dp) = (last, n.dot(last) - off);
    for &q in poly {
        let dq = n.dot(q) - off;
        if dp <= 0.0 {
            out.push(p);
        }
        // The edge crosses the plane: its crossing point (strictly between, so no division
        // by zero).
        if (dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0) {
            out.push(p + (q - p) * (dp / (dp - dq)));
        }
        (p, dp) = (q, dq);
    }
}

/// Sums of the clipped faces: volume, its first moment, and the area vector and moment of
/// the first body's faces.
#[derive(Default)]
pub(super) struct Sums {
    /// Volume, m³.
    pub(super) volume: f64,
    /// First moment of the volume about the reference point, m⁴.
    pub(super) moment1: Vec3,
    /// The first body's area vector inside the second, m².
    pub(super) area: Vec3,
    /// That area's moment about the reference point, m³.
    pub(super) torque: Vec3,
}

impl Sums {
    /// Adds the planar polygon `p` of outward unit normal `n` (coordinates relative to the
    /// reference point); `own` if it is part of the first body's boundary.
    fn add(&mut self, p: &[Vec3], n: Vec3, own: bool) {
        if p.len() < 3 {
            return;
        }
        // Fan triangles: signed areas along n and their centroids.
        let (mut a, mut ac) = (0.0, Vec3::ZERO);
        for k in 1..p.len() - 1 {
            let t = 0.5 * (p[k] - p[0]).cross(p[k + 1] - p[0]).dot(n);
            a += t;
            ac += (p[0] + p[k] + p[k + 1]) * (t / 3.0);
        }
        if a <= 0.0 {
            return;
        }
        let c = ac / a;
        let vol = a * n.dot(c) / 3.0;
        self.volume += vol;
        self.moment1 += c * (0.75 * vol);
        if own {
            self.area += n * a;
            self.torque += c.cross(n * a);
        }
    }

    /// The contact, in the frame the sums were taken in (reference point `o`).
    pub(super) fn contact(&self, o: Vec3) -> Option<VolumeContact> {
        let s2 = self.area.norm2();
        if !(self.volume > 0.0 && s2 > 0.0) {
            return None;
        }
        let g = self.moment1 / self.volume;
        // x × S = M, twist dropped; then along S to the point nearest the centroid.
        let x0 = self.area.cross(self.torque) / s2;
        let x = x0 + self.area * ((g - x0).dot(self.area) / s2);
        Some(VolumeContact {
            volume: self.volume,
            area: self.area,
            point: o + x,
            couple: self.torque - x.cross(self.area),
        })
    }
}

/// Reused buffers of one thread's volume computations (no allocation per contact).
#[derive(Default)]
struct Scratch {
    /// The planes of a's faces that b reaches through.
    planes_a: Vec<(Vec3, f64)>,
    /// The planes of b's faces that meet the slab (in the order of `active_b`), and b's
    /// vertices, in a's frame.
    planes_b: Vec<(Vec3, f64)>,
    verts_b: Vec<Vec3>,
    /// Vertex projections on the slab's axis.
    proj_a: Vec<f64>,
    proj_b: Vec<f64>,
    /// The faces of a and of b that meet the slab, and whether each of b's is its own (not
    /// in the plane of one of a's with the same normal).
    active_a: Vec<u32>,
    active_b: Vec<u32>,
    own_b: Vec<bool>,
    /// The clipped faces: their vertices, and (start, length, normal, whether a's) per face.
    verts: Vec<Vec3>,
    faces: Vec<(usize, usize, Vec3, bool)>,
    /// Sutherland–Hodgman's two polygons, and one relative to the reference point.
    buf: (Vec<Vec3>, Vec<Vec3>),
    rel: Vec<Vec3>,
}

impl Scratch {
    /// Keeps the clipped polygon in `buf.0` as a face of the intersection (outward unit
    /// normal `n`, `own` if part of the first body's boundary), unless clipped away.
    fn keep(&mut self, n: Vec3, own: bool) {
        if self.buf.0.len() >= 3 {
            self.faces
                .push((self.verts.len(), self.buf.0.len(), n, own));
            self.verts.extend_from_slice(&self.buf.0);
        }
    }

    /// The contact of the faces kept, about the mean of their vertices (inside the
    /// intersection, so that the sums do not cancel digits of the bodies' size), in the frame
    /// they were kept in.
    fn contact(&mut self) -> Option<VolumeContact> {
        let o = self.verts.iter().fold(Vec3::ZERO, |s, &v| s + v) / self.verts.len() as f64;
        let mut sums = Sums::default();
        for &(at, len, n, own) in &self.faces {
            self.rel.clear();
            self.rel
                .extend(self.verts[at..at + len].iter().map(|&v| v - o));
            sums.add(&self.rel, n, own);
        }
        sums.contact(o)
    }
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// The polygon in `buf.0` clipped by every plane of `planes`; the result is left in `buf.0`.
fn clip_all(planes: impl Iterator<Item = (Vec3, f64)>, buf: &mut (Vec<Vec3>, Vec<Vec3>)) {
    for (n, off) in planes {
        if buf.0.len() < 3 {
            break;
        }
        // A plane the whole polygon is inside of leaves it as it is.
        if buf.0.iter().all(|&v| n.dot(v) <= off) {
            continue;
        }
        clip(&buf.0, n, off, &mut buf.1);
        std::mem::swap(&mut buf.0, &mut buf.1);
    }
}

/// The overlap of polyhedron `a` (centre `ca`, orientation `qa`) with polyhedron `b`: `None`
/// when they share no volume. `axis` is any unit direction (world): the work is confined to
/// the slab between b's lowest and a's highest point along it, so the separating-axis
/// normal, along which that slab is as thin as the overlap is deep, makes it least.
#[allow(clippy::too_many_arguments)]
pub fn poly_poly_volume(
    a: &Polytope,
    ca: Vec3,
    qa: Quat,
    b: &Polytope,
    cb: Vec3,
    qb: Quat,
    axis: Vec3,
) -> Option<VolumeContact> {
    SCRATCH.with_borrow_mut(|sc| poly_poly_in(sc, a, ca, qa, b, cb, qb, axis))
}

#[allow(clippy::too_many_arguments)]
fn poly_poly_in(
    sc: &mut Scratch,
    a: &Polytope,
    ca: Vec3,
    qa: Quat,
    b: &Polytope,
    cb: Vec3,
    qb: Quat,
    axis: Vec3,
) -> Option<VolumeContact> {
    // Everything in a's frame.
    let t = qa.rotate_inv(cb - ca);
    // b's frame to a's: one matrix (9 products per vector, not two quaternion turns).
    let m = Mat3::from_quat(qa).t_mul(&Mat3::from_quat(qb));
    let turn = |v: Vec3| m.mul(v);
    sc.verts_b.clear();
    sc.verts_b.extend(b.vertices.iter().map(|&v| turn(v) + t));
    sc.verts.clear();
    sc.faces.clear();
    // The slab lo ≤ n · x ≤ hi between b's lowest and a's highest point holds the whole
    // intersection. Only faces that meet it bound it, and within it only the faces of b
    // that meet it (with n · x ≥ lo, which all of b keeps) define b: a point of the slab
    // outside b leaves b, on the segment from a point of b ∩ slab, through a face that meets
    // the slab. The same holds for a with n · x ≤ hi. A shallow contact has a few such faces.
    let n = qa.rotate_inv(axis);
    sc.proj_a.clear();
    sc.proj_a.extend(a.vertices.iter().map(|&v| n.dot(v)));
    sc.proj_b.clear();
    sc.proj_b.extend(sc.verts_b.iter().map(|&v| n.dot(v)));
    let hi = sc.proj_a.iter().fold(f64::NEG_INFINITY, |m, &p| m.max(p));
    let lo = sc.proj_b.iter().fold(f64::INFINITY, |m, &p| m.min(p));
    if lo > hi {
        return None;
    }
    sc.active_a.clear();
    for (f, face) in a.faces.iter().enumerate() {
        let top = face
            .vertices
            .iter()
            .fold(f64::NEG_INFINITY, |m, &v| m.max(sc.proj_a[v as usize]));
        if top >= lo {
            sc.active_a.push(f as u32);
        }
    }
    // A face of b in the plane of a face of a with the same outward normal bounds the same
    // part of the intersection: counted once, as a's (its plane still clips a's faces).
    let tol = 1e-12 * a.bounding_radius.max(b.bounding_radius);
    sc.active_b.clear();
    sc.own_b.clear();
    sc.planes_b.clear();
    for (g, face) in b.faces.iter().enumerate() {
        let bottom = face
            .vertices
            .iter()
            .fold(f64::INFINITY, |m, &v| m.min(sc.proj_b[v as usize]));
        if bottom <= hi {
            let nf = turn(face.normal);
            let of = face.offset + nf.dot(t);
            sc.planes_b.push((nf, of));
            let coplanar = a
                .faces
                .iter()
                .any(|fa| fa.normal.dot(nf) > 1.0 - 1e-12 && (fa.offset - of).abs() <= tol);
            sc.active_b.push(g as u32);
            sc.own_b.push(!coplanar);
        }
    }
    sc.planes_a.clear();
    sc.planes_a.extend(sc.active_a.iter().map(|&f| {
        let face = &a.faces[f as usize];
        (face.normal, face.offset)
    }));
    for i in 0..sc.active_a.len() {
        let face = &a.faces[sc.active_a[i] as usize];
        sc.buf.0.clear();
        sc.buf
            .0
            .extend(face.vertices.iter().map(|&v| a.vertices[v as usize]));
        let pb = sc.planes_b.iter().copied();
        clip_all(pb.chain(std::iter::once((-n, -lo))), &mut sc.buf);
        sc.keep(face.normal, true);
    }
    if sc.faces.is_empty() {
        return None;
    }
    sc.planes_a.push((n, hi));
    for k in 0..sc.active_b.len() {
        let g = sc.active_b[k];
        if !sc.own_b[k] {
            continue;
        }
        let nf = sc.planes_b[k].0;
        sc.buf.0.clear();
        sc.buf.0.extend(
            b.faces[g as usize]
                .vertices
                .iter()
                .map(|&v| sc.verts_b[v as usize]),
        );
        clip_all(sc.planes_a.iter().copied(), &mut sc.buf);
        sc.keep(nf, false);
    }
    let c = sc.contact()?;
    Some(VolumeContact {
        volume: c.volume,
        area: qa.rotate(c.area),
        point: ca + qa.rotate(c.point),
        couple: qa.rotate(c.couple),
    })
}

/// The overlap of polyhedron `a` with the half-space behind the plane through `point` of unit
/// normal `normal` (pointing to the side the body belongs to): `None` when no volume is
/// below the plane. `area` points into the plane (−normal).
pub fn poly_plane_volume(
    a: &Polytope,
    ca: Vec3,
    qa: Quat,
    point: Vec3,
    normal: Vec3,
) -> Option<VolumeContact> {
    let nb = qa.rotate_inv(normal);
    // The plane in a's frame: the part below is n · x ≤ n · p.
    let pb = qa.rotate_inv(point - ca);
    let plane = (nb, nb.dot(pb));
    // Reference point on the plane: the plane's own face then adds no volume, and a's faces'
    // area vectors sum to minus the cut's (+n A), so S_A is along −n.
    let o = pb;
    let sums = SCRATCH.with_borrow_mut(|sc| {
        let mut sums = Sums::default();
        for face in &a.faces {
            let above = |v: &u32| nb.dot(a.vertices[*v as usize]) > plane.1;
            if face.vertices.iter().all(above) {
                continue;
            }
            sc.buf.0.clear();
            sc.buf
                .0
                .extend(face.vertices.iter().map(|&v| a.vertices[v as usize]));
            clip_all(std::iter::once(plane), &mut sc.buf);
            sc.rel.clear();
            sc.rel.extend(sc.buf.0.iter().map(|&v| v - o));
            sums.add(&sc.rel, face.normal, true);
        }
        sums
    });
    let c = sums.contact(o)?;
    Some(VolumeContact {
        volume: c.volume,
        area: qa.rotate(c.area),
        point: ca + qa.rotate(c.point),
        couple: qa.rotate(c.couple),
    })
}

/// The overlap of polyhedron `a` (centre `ca`, orientation `qa`) with the convex region
/// where n · x ≤ off for every `(n, off)` of `region` (unit outward normals, world frame; the
/// region may be unbounded, e.g. a wedge behind a mesh triangle): `None` when they share no
/// volume. The intersection's boundary is a's faces clipped by the region's planes (a's
/// own, whose area vector S_A and moment the law reads) and, on each plane, a's section
/// clipped by the other planes: a square on the plane larger than a, clipped by a's face
/// planes and the others (Sutherland–Hodgman, exact for convex polygons). With it, the
/// depth of the intersection behind the first plane (its farthest vertex's distance, m).
pub fn poly_region_volume(
    a: &Polytope,
    ca: Vec3,
    qa: Quat,
    region: &[(Vec3, f64)],
) -> Option<(VolumeContact, f64)> {
    SCRATCH.with_borrow_mut(|sc| {
        // The region in a's frame.
        sc.planes_b.clear();
        sc.planes_b.extend(region.iter().map(|&(n, off)| {
            let nb = qa.rotate_inv(n);
            (nb, off - n.dot(ca))
        }));
        // A plane that leaves all of a outside: nothing shared.
        if sc
            .planes_b
            .iter()
            .any(|&(n, off)| a.vertices.iter().all(|&v| n.dot(v) > off))
        {
            return None;
        }
        sc.verts.clear();
        sc.faces.clear();
        for face in &a.faces {
            sc.buf.0.clear();
            sc.buf
                .0
                .extend(face.vertices.iter().map(|&v| a.vertices[v as usize]));
            clip_all(sc.planes_b.iter().copied(), &mut sc.buf);
            sc.keep(face.normal, true);
        }
        if sc.faces.is_empty() {
            return None;
        }
        let size = 4.0 * a.bounding_radius;
        for k in 0..sc.planes_b.len() {
            let (n, off) = sc.planes_b[k];
            // A square of side 2 size on the plane about the point nearest a's centre,
            // counter-clockwise seen along n.
            let t = if n.x.abs() < 0.9 {
                Vec3::new(1.0, 0.0, 0.0)
            } else {
                Vec3::new(0.0, 1.0, 0.0)
            };
            let u = (t - n * t.dot(n)) / (t - n * t.dot(n)).norm();
            let v = n.cross(u);
            let p0 = n * off;
            sc.buf.0.clear();
            for (i, j) in [(1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                sc.buf.0.push(p0 + u * (i * size) + v * (j * size));
            }
            let own = a.faces.iter().map(|f| (f.normal, f.offset));
            let others = sc
                .planes_b
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != k)
                .map(|(_, &p)| p);
            clip_all(own.chain(others), &mut sc.buf);
            sc.keep(n, false);
        }
        let c = sc.contact()?;
        let depth = sc.planes_b.first().map_or(0.0, |&(n, off)| {
            sc.verts.iter().fold(0.0f64, |d, &v| d.max(off - n.dot(v)))
        });
        Some((
            VolumeContact {
                volume: c.volume,
                area: qa.rotate(c.area),
                point: ca + qa.rotate(c.point),
                couple: qa.rotate(c.couple),
            },
            depth,
        ))
    })
}

/// The lens two spheres of radii `r1`, `r2` share with their centres `d` apart: its volume
/// and the area of the circle where their surfaces meet (both 0 when they do not overlap;
/// the smaller sphere's volume and its great circle's area when one holds the other).
pub fn sphere_lens(r1: f64, r2: f64, d: f64) -> (f64, f64) {
    let rs = r1 + r2;
    if d >= rs {
        return (0.0, 0.0);
    }
    let rmin = r1.min(r2);
    if d <= (r1 - r2).abs() {
        return (
            4.0 / 3.0 * std::f64::consts::PI * rmin.powi(3),
            std::f64::consts::PI * rmin * rmin,
        );
    }
    let h = rs - d;
    // Volume: π h² (d² + 2 d (r1 + r2) − 3 (r1 − r2)²) / (12 d) (two caps); the circle's
    // radius a² = (4 d² r1² − (d² − r2² + r1²)²) / (4 d²).
    let dr = r1 - r2;
    let v = std::f64::consts::PI * h * h * (d * d + 2.0 * d * rs - 3.0 * dr * dr) / (12.0 * d);
    let x = (d * d - r2 * r2 + r1 * r1) / (2.0 * d);
    let a2 = (r1 * r1 - x * x).max(0.0);
    (v.max(0.0), std::f64::consts::PI * a2)
}

/// The cap a plane cuts from a sphere of radius `r` at depth `h` (0 < h ≤ 2r): its volume
/// π h² (3r − h)/3 and the area π (2 r h − h²) of the cut.
pub fn sphere_cap(r: f64, h: f64) -> (f64, f64) {
    if h <= 0.0 {
        return (0.0, 0.0);
    }
    let h = h.min(2.0 * r);
    (
        std::f64::consts::PI * h * h * (3.0 * r - h) / 3.0,
        std::f64::consts::PI * (2.0 * r * h - h * h),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const X: Vec3 = Vec3::new(1.0, 0.0, 0.0);
    const Z: Vec3 = Vec3::new(0.0, 0.0, 1.0);

    fn cube(half: f64) -> Polytope {
        let v: Vec<Vec3> = (0..8)
            .map(|k| {
                let s = |b: usize| if k >> b & 1 == 1 { half } else { -half };
                Vec3::new(s(0), s(1), s(2))
            })
            .collect();
        let hull = super::super::polyhedron::ConvexPolyhedron::from_points(&v).expect("cube hull");
        Polytope::from_hull(&hull, hull.centroid(), Quat::IDENTITY).expect("cube faces")
    }

    /// Two unit cubes face to face, overlapping by δ along x and offset across it: the
    /// common volume is a 1 × 0.8 × 0.9 slab of thickness δ, and A's boundary inside B is its
    /// face (area 0.72 along +x) and two strips of its sides (δ × 0.9 along +y, δ × 0.8
    /// along −z: sliding B that way shrinks the overlap). Exact: elementary geometry.
    #[test]
    fn face_to_face_cubes_are_a_slab() {
        let c = cube(0.5);
        let delta = 0.013;
        let q = Quat::IDENTITY;
        let cb = Vec3::new(1.0 - delta, 0.2, -0.1);
        let v = poly_poly_volume(&c, Vec3::ZERO, q, &c, cb, q, X).expect("overlap");
        assert!((v.volume - delta * 0.8 * 0.9).abs() < 1e-14, "{v:?}");
        let s = Vec3::new(0.72, delta * 0.9, -delta * 0.8);
        assert!((v.area - s).norm() < 1e-14, "{v:?}");
        // Turned around: the same volume, the area vector reversed.
        let w = poly_poly_volume(&c, cb, q, &c, Vec3::ZERO, q, -X).expect("overlap");
        assert!((w.volume - v.volume).abs() < 1e-15);
        assert!((w.area + v.area).norm() < 1e-14);
        // Aligned (side faces coplanar: counted once): V = δ, S = (1, 0, 0), the line of
        // action through the middle of the slab.
        let cb = Vec3::new(1.0 - delta, 0.0, 0.0);
        let v = poly_poly_volume(&c, Vec3::ZERO, q, &c, cb, q, X).expect("overlap");
        assert!((v.volume - delta).abs() < 1e-14, "{v:?}");
        assert!((v.area - Vec3::new(1.0, 0.0, 0.0)).norm() < 1e-14, "{v:?}");
        assert!(v.point.y.abs() < 1e-13 && v.point.z.abs() < 1e-13, "{v:?}");
        assert!((v.point.x - (0.5 - delta / 2.0)).abs() < 1e-13, "{v:?}");
    }

    /// A cube's vertex pressed along its diagonal by h into a plane: the corner cut off is a
    /// tetrahedron of legs √3 h, volume (√3 h)³/6, cross-section an equilateral triangle of
    /// area (3√3/2) h² (and dV/dh = area, as Feng's model needs).
    #[test]
    fn cube_corner_into_a_plane_is_a_tetrahedron() {
        let c = cube(0.5);
        // Turn the (1, 1, 1) diagonal to −z.
        let d = Vec3::new(1.0, 1.0, 1.0) / 3f64.sqrt();
        let target = Vec3::new(0.0, 0.0, -1.0);
        let axis = d.cross(target);
        let angle = d.dot(target).acos();
        let q = Quat::from_axis_angle(axis / axis.norm(), angle);
        let half_diag = 0.5 * 3f64.sqrt();
        for h in [1e-3, 0.02, 0.2] {
            let ca = Vec3::new(0.3, -0.2, half_diag - h);
            let v = poly_plane_volume(&c, ca, q, Vec3::ZERO, Vec3::new(0.0, 0.0, 1.0))
                .expect("overlap");
            let leg = 3f64.sqrt() * h;
            let vol = leg.powi(3) / 6.0;
            let area = 1.5 * 3f64.sqrt() * h * h;
            assert!(
                (v.volume / vol - 1.0).abs() < 1e-9,
                "h {h}: {v:?} against {vol}"
            );
            assert!(
                (v.area.z / -area - 1.0).abs() < 1e-9,
                "h {h}: {v:?} against {area}"
            );
            assert!(v.area.x.abs() < 1e-12 * area && v.area.y.abs() < 1e-12 * area);
            // The line of action passes through the vertex's foot (by symmetry).
            assert!((v.point.x - 0.3).abs() < 1e-9 && (v.point.y + 0.2).abs() < 1e-9);
        }
    }

    /// The same corner against a big cube's face gives the same tetrahedron (a face plane of
    /// a polyhedron acts as a plane where the corner lies inside it).
    #[test]
    fn cube_corner_into_a_cube_face_is_the_same_tetrahedron() {
        let small = cube(0.5);
        let big = cube(5.0);
        let d = Vec3::new(1.0, 1.0, 1.0) / 3f64.sqrt();
        let target = Vec3::new(0.0, 0.0, -1.0);
        let axis = d.cross(target);
        let q = Quat::from_axis_angle(axis / axis.norm(), d.dot(target).acos());
        let h = 0.05;
        let ca = Vec3::new(0.1, 0.4, 5.0 + 0.5 * 3f64.sqrt() - h);
        let v =
            poly_poly_volume(&small, ca, q, &big, Vec3::ZERO, Quat::IDENTITY, -Z).expect("overlap");
        let leg = 3f64.sqrt() * h;
        assert!((v.volume / (leg.powi(3) / 6.0) - 1.0).abs() < 1e-9, "{v:?}");
        assert!(
            (v.area.z / -(1.5 * 3f64.sqrt() * h * h) - 1.0).abs() < 1e-9,
            "{v:?}"
        );
        // Swapped: the big cube's face inside the small one is the cross-section.
        let w =
            poly_poly_volume(&big, Vec3::ZERO, Quat::IDENTITY, &small, ca, q, Z).expect("overlap");
        assert!((w.volume / v.volume - 1.0).abs() < 1e-12);
        assert!((w.area + v.area).norm() < 1e-12 * v.area.norm());
    }

    /// Random overlapping placements of a cube and an icosahedron (edges and vertices
    /// crossing): the volume against a quasi-random sample of the bounding box (2 % at 200 000
    /// points, ≥ 2 000 inside), the same volume and the opposite area vector with the
    /// bodies swapped (1e-12: the two boundaries' area vectors cancel), and dV along the
    /// translation of b equal to −S_A · dx (central difference, 1e-5 relative to |S|·dx).
    #[test]
    fn random_polyhedron_pairs_agree_with_sampling_and_closure() {
        let cube_p = cube(0.5);
        let phi = (1.0 + 5f64.sqrt()) / 2.0;
        let mut iv = vec![];
        for s1 in [-1.0, 1.0] {
            for s2 in [-1.0, 1.0] {
                iv.push(Vec3::new(0.0, s1, s2 * phi));
                iv.push(Vec3::new(s1, s2 * phi, 0.0));
                iv.push(Vec3::new(s2 * phi, 0.0, s1));
            }
        }
        let iv: Vec<Vec3> = iv.iter().map(|&v| v * (0.6 / v.norm())).collect();
        let hull = super::super::polyhedron::ConvexPolyhedron::from_points(&iv).expect("hull");
        let ico = Polytope::from_hull(&hull, hull.centroid(), Quat::IDENTITY).expect("faces");
        let inside = |p: &Polytope, c: Vec3, q: Quat, x: Vec3| {
            let l = q.rotate_inv(x - c);
            p.faces.iter().all(|f| f.normal.dot(l) <= f.offset)
        };
        let mut seed = 0x2545_F491_4F6C_DD1Du64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut checked = 0;
        for _ in 0..40 {
            let axis = |r: &mut dyn FnMut() -> f64| {
                let v = Vec3::new(r() - 0.5, r() - 0.5, r() - 0.5);
                v / v.norm()
            };
            let qa = Quat::from_axis_angle(axis(&mut rnd), 6.0 * rnd());
            let qb = Quat::from_axis_angle(axis(&mut rnd), 6.0 * rnd());
            let cb = axis(&mut rnd) * (0.75 + 0.3 * rnd());
            // Any axis gives the same answer: the line of centres, and a random one.
            let line = cb / cb.norm();
            let Some(v) = poly_poly_volume(&cube_p, Vec3::ZERO, qa, &ico, cb, qb, line) else {
                continue;
            };
            let other = axis(&mut rnd);
            let w =
                poly_poly_volume(&ico, cb, qb, &cube_p, Vec3::ZERO, qa, other).expect("swapped");
            assert!((w.volume / v.volume - 1.0).abs() < 1e-12, "{v:?} {w:?}");
            assert!(
                (w.area + v.area).norm() < 1e-12 * v.area.norm(),
                "{v:?} {w:?}"
            );
            // Sampling: a 3-D Halton sequence over the box that holds the intersection.
            let halton = |mut i: usize, b: usize| {
                let (mut f, mut r) = (1.0, 0.0);
                while i > 0 {
                    f /= b as f64;
                    r += f * (i % b) as f64;
                    i /= b;
                }
                r
            };
            let (lo, span) = (Vec3::new(-0.9, -0.9, -0.9), 1.8);
            let n = 200_000;
            let hits = (1..=n)
                .filter(|&i| {
                    let x = lo + Vec3::new(halton(i, 2), halton(i, 3), halton(i, 5)) * span;
                    inside(&cube_p, Vec3::ZERO, qa, x) && inside(&ico, cb, qb, x)
                })
                .count();
            let sampled = hits as f64 / n as f64 * span.powi(3);
            if hits < 2000 {
                continue;
            }
            assert!(
                (v.volume / sampled - 1.0).abs() < 0.02,
                "{v:?} against {sampled}"
            );
            let e = 1e-6;
            let dx = axis(&mut rnd) * e;
            let vp = poly_poly_volume(&cube_p, Vec3::ZERO, qa, &ico, cb + dx, qb, line).expect("+");
            let vm = poly_poly_volume(&cube_p, Vec3::ZERO, qa, &ico, cb - dx, qb, line).expect("-");
            let dv = (vp.volume - vm.volume) / 2.0;
            assert!(
                (dv + v.area.dot(dx)).abs() < 1e-5 * v.area.norm() * e,
                "dV {dv} against {}",
                -v.area.dot(dx)
            );
            checked += 1;
        }
        assert!(checked >= 15, "{checked} configurations checked");
    }

    /// Disjoint and merely touching cubes share no volume.
    /// A region of one plane is the plane's cut (`poly_plane_volume`, whose reference point
    /// on the plane leaves out the cut face); a slab of two parallel planes is the first cut
    /// less the part beyond the second; a wedge of two planes through an edge of a cube's
    /// face is what the convex polyhedron of that wedge shares with it (`poly_poly_volume`):
    /// three independent routes, to 1e-14.
    /// A unit cube turned about a skew axis, its centre, and a tilted plane (unit normal and
    /// a point) a quarter of the side below the centre: the cut of the region tests.
    fn tilted_cube_and_plane() -> (Polytope, Quat, Vec3, Vec3, Vec3) {
        let q = Quat::from_axis_angle(Vec3::new(0.3, 0.4, 0.86), 0.7);
        let q = Quat::new(q.w, q.x, q.y, q.z).normalized();
        let ca = Vec3::new(0.1, -0.2, 0.3);
        let n = Vec3::new(0.2, -0.3, 1.0) / Vec3::new(0.2, -0.3, 1.0).norm();
        (cube(0.5), q, ca, n, ca - n * 0.25)
    }

    #[test]
    fn a_region_of_planes_shares_what_the_other_kernels_say() {
        let (c, q, ca, n, p) = tilted_cube_and_plane();
        // The plane's region is below it: n · x ≤ n · p.
        let (one, depth) = poly_region_volume(&c, ca, q, &[(n, n.dot(p))]).expect("cut");
        // The deepest vertex below the plane: the cube's lowest corner.
        let lowest = (0..8)
            .map(|k| {
                let s = |b: usize| if k >> b & 1 == 1 { 0.5 } else { -0.5 };
                n.dot(ca + q.rotate(Vec3::new(s(0), s(1), s(2))))
            })
            .fold(f64::INFINITY, f64::min);
        assert!((depth - (n.dot(p) - lowest)).abs() < 1e-14, "{depth}");
        let plane = poly_plane_volume(&c, ca, q, p, n).expect("cut");
        assert!(
            (one.volume - plane.volume).abs() < 1e-14,
            "{one:?} {plane:?}"
        );
        assert!((one.area - plane.area).norm() < 1e-14, "{one:?} {plane:?}");
        assert!(
            (one.point - plane.point).norm() < 1e-13,
            "{one:?} {plane:?}"
        );
        // A slab: below the plane and above one 0.1 lower.
        let (slab, _) =
            poly_region_volume(&c, ca, q, &[(n, n.dot(p)), (-n, -n.dot(p) + 0.1)]).expect("slab");
        let lower = poly_plane_volume(&c, ca, q, p - n * 0.1, n).expect("cut");
        assert!((slab.volume - (plane.volume - lower.volume)).abs() < 1e-14);
        // A wedge: the convex polyhedron of the wedge, truncated far away.
        let e = Vec3::new(1.0, 0.0, 0.0);
        let (n1, n2) = (
            Vec3::new(0.0, -0.3, 1.0) / Vec3::new(0.0, -0.3, 1.0).norm(),
            Vec3::new(0.0, 1.0, 0.4) / Vec3::new(0.0, 1.0, 0.4).norm(),
        );
        let apex = ca + Vec3::new(0.0, 0.2, 0.1);
        let region = [(n1, n1.dot(apex)), (n2, n2.dot(apex))];
        let (wedge_v, _) = poly_region_volume(&c, ca, q, &region).expect("wedge");
        // The wedge's cross-section: the apex and a point 9 away along each plane, on the
        // side where the other plane keeps it; as a prism along e.
        let along = |n: Vec3, m: Vec3| {
            let d = e.cross(n);
            if m.dot(d) > 0.0 {
                -d
            } else {
                d
            }
        };
        let (a1, a2) = (apex + along(n1, n2) * 9.0, apex + along(n2, n1) * 9.0);
        let mut pts = Vec::new();
        for s in [-5.0, 5.0] {
            for v in [apex, a1, a2] {
                pts.push(v + e * s);
            }
        }
        let hull = super::super::polyhedron::ConvexPolyhedron::from_points(&pts).expect("wedge");
        let wp = Polytope::from_hull(&hull, hull.centroid(), Quat::IDENTITY).expect("faces");
        let by_poly =
            poly_poly_volume(&c, ca, q, &wp, hull.centroid(), Quat::IDENTITY, n1).expect("shared");
        assert!(
            (wedge_v.volume - by_poly.volume).abs() < 1e-14,
            "{wedge_v:?} {by_poly:?}"
        );
        assert!(
            (wedge_v.area - by_poly.area).norm() < 1e-14,
            "{wedge_v:?} {by_poly:?}"
        );
        assert!(
            (wedge_v.point - by_poly.point).norm() < 1e-13,
            "{wedge_v:?} {by_poly:?}"
        );
        // Beyond the region: nothing.
        assert!(poly_region_volume(&c, ca, q, &[(n, n.dot(ca) - 2.0)]).is_none());
    }

    /// A plane cut split in two by a second plane: the two shares add up to the whole cut
    /// in volume, area vector and moment, once each share's couple is counted. The split's
    /// faces are not parallel to the cut's area, so without the couples the moment is off
    /// (asserted, so that the test can tell). Tolerances: round-off of sums of ~10 terms of
    /// size 1 (1e-14).
    #[test]
    fn shares_of_a_cut_add_up_with_their_couples() {
        let (c, q, ca, n, p) = tilted_cube_and_plane();
        let whole = poly_plane_volume(&c, ca, q, p, n).expect("cut");
        let m = Vec3::new(1.0, 0.3, 0.1) / Vec3::new(1.0, 0.3, 0.1).norm();
        let off = m.dot(ca) + 0.05;
        let (s1, _) = poly_region_volume(&c, ca, q, &[(n, n.dot(p)), (m, off)]).expect("one");
        let (s2, _) = poly_region_volume(&c, ca, q, &[(n, n.dot(p)), (-m, -off)]).expect("two");
        assert!((s1.volume + s2.volume - whole.volume).abs() < 1e-14);
        assert!((s1.area + s2.area - whole.area).norm() < 1e-14);
        assert!(whole.couple.norm() < 1e-14, "{whole:?}");
        let moment = |v: &VolumeContact| v.point.cross(v.area) + v.couple;
        let sum = moment(&s1) + moment(&s2);
        assert!((sum - moment(&whole)).norm() < 1e-14, "{sum:?} {whole:?}");
        let without = s1.point.cross(s1.area) + s2.point.cross(s2.area);
        assert!((without - moment(&whole)).norm() > 1e-6, "{without:?}");
    }

    #[test]
    fn apart_cubes_share_nothing() {
        let c = cube(0.5);
        let q = Quat::IDENTITY;
        assert!(poly_poly_volume(&c, Vec3::ZERO, q, &c, Vec3::new(1.2, 0.0, 0.0), q, X).is_none());
        assert!(poly_plane_volume(
            &c,
            Vec3::new(0.0, 0.0, 0.7),
            q,
            Vec3::ZERO,
            Vec3::new(0.0, 0.0, 1.0)
        )
        .is_none());
    }

    /// The lens volume against a numerical integral of the two caps' cross-sections, and the
    /// derivative dV/dd = −area that makes the sphere case energy-conserving too.
    #[test]
    fn sphere_lens_matches_integration_and_its_derivative() {
        for (r1, r2, d) in [(1.0, 1.0, 1.9), (1.0, 0.5, 1.3), (2.0, 0.7, 2.5)] {
            let (v, a) = sphere_lens(r1, r2, d);
            // Slices along the axis: the disc radius is the smaller of the two spheres'.
            let n = 200_000;
            let (lo, hi) = (d - r2, r1);
            let dx = (hi - lo) / n as f64;
            let mut num = 0.0;
            for k in 0..n {
                let x = lo + (k as f64 + 0.5) * dx;
                let s1 = r1 * r1 - x * x;
                let s2 = r2 * r2 - (x - d) * (x - d);
                num += std::f64::consts::PI * s1.min(s2).max(0.0) * dx;
            }
            assert!(
                (v / num - 1.0).abs() < 1e-6,
                "{r1} {r2} {d}: {v} against {num}"
            );
            let e = 1e-6;
            let dv = (sphere_lens(r1, r2, d + e).0 - sphere_lens(r1, r2, d - e).0) / (2.0 * e);
            assert!((-dv / a - 1.0).abs() < 1e-6, "{dv} against {a}");
        }
        let (v, a) = sphere_cap(1.0, 0.1);
        let e = 1e-7;
        let dv = (sphere_cap(1.0, 0.1 + e).0 - sphere_cap(1.0, 0.1 - e).0) / (2.0 * e);
        assert!((dv / a - 1.0).abs() < 1e-6 && v > 0.0);
    }
}
