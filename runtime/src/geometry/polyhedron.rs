//! Convex polyhedra from a point cloud (vertices of a case, or an STL file's vertices).
//!
//! The hull is built here (no parry dependency in the runtime): an incremental hull in the
//! manner of quickhull (Barber, Dobkin & Huhdanpaa 1996) — initial tetrahedron from extreme
//! points, points added farthest first, the faces a point sees found by a search over face
//! adjacency from the face it is farthest above (so the visible region is connected and its
//! boundary, the horizon, is one loop), then the horizon coned to the point. Degenerate input
//! (fewer than four points, coincident, collinear or coplanar points) is an error.
//!
//! Mass properties are exact for the triangulated surface, by the divergence theorem in the
//! form of signed tetrahedra from a reference point (Mirtich 1996 integrates the same surface
//! by projected face integrals; the tetrahedron form is simpler and equally exact). A
//! tetrahedron's second moment follows from the Dirichlet moments of barycentric
//! coordinates, E\[λᵢλⱼ\] = (1 + δᵢⱼ)/20: ∫ x xᵀ dV = V/20 (Σᵢ qᵢqᵢᵀ + s sᵀ), s = Σᵢ qᵢ
//! (Tonon 2005, J. Math. Stat. 1, gives the same in components).

use super::{GeometryError, MassProperties, Obb, SupportMap};
use crate::error::RuntimeError;
use crate::math::Vec3;
use crate::shapes::{principal_axes, Moments};
use std::collections::HashMap;
use std::path::Path;

/// Largest number of input points accepted (the hull is O(n·faces)).
pub const MAX_POINTS: usize = 200_000;

/// A convex polyhedron: its hull vertices and outward-oriented (counter-clockwise seen from
/// outside) triangles.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexPolyhedron {
    vertices: Vec<Vec3>,
    triangles: Vec<[usize; 3]>,
}

#[derive(Debug, Clone)]
struct Face {
    v: [usize; 3],
    n: Vec3,
    off: f64,
    alive: bool,
}

impl Face {
    fn new(pts: &[Vec3], v: [usize; 3]) -> Face {
        let c = (pts[v[1]] - pts[v[0]]).cross(pts[v[2]] - pts[v[0]]);
        let len = c.norm();
        // A sliver with no area gets a zero normal: no point is ever above it.
        let n = if len > 0.0 { c / len } else { Vec3::ZERO };
        Face {
            v,
            n,
            off: n.dot(pts[v[0]]),
            alive: true,
        }
    }

    fn dist(&self, p: Vec3) -> f64 {
        self.n.dot(p) - self.off
    }
}

struct Hull<'a> {
    pts: &'a [Vec3],
    faces: Vec<Face>,
    edges: HashMap<(usize, usize), usize>,
}

impl Hull<'_> {
    fn add_face(&mut self, v: [usize; 3]) {
        let id = self.faces.len();
        self.faces.push(Face::new(self.pts, v));
        for k in 0..3 {
            self.edges.insert((v[k], v[(k + 1) % 3]), id);
        }
    }

    /// Adds point `ip` if it lies more than `eps` outside; errors if the surface is broken.
    fn add_point(&mut self, ip: usize, eps: f64) -> Result<(), GeometryError> {
        let p = self.pts[ip];
        let mut start = None;
        let mut best = eps;
        for (i, f) in self.faces.iter().enumerate() {
            if f.alive {
                let d = f.dist(p);
                if d > best {
                    best = d;
                    start = Some(i);
                }
            }
        }
        let Some(start) = start else {
            return Ok(());
        };
        // Connected visible region by a search over adjacency.
        let mut visible = vec![start];
        let mut seen: HashMap<usize, bool> = HashMap::new();
        seen.insert(start, true);
        let mut k = 0;
        while k < visible.len() {
            let f = visible[k];
            k += 1;
            let v = self.faces[f].v;
            for e in 0..3 {
                let twin = (v[(e + 1) % 3], v[e]);
                let Some(&g) = self.edges.get(&twin) else {
                    return Err(GeometryError::NoConvergence(
                        "convex hull lost a face neighbour (numerically degenerate points)".into(),
                    ));
                };
                if let std::collections::hash_map::Entry::Vacant(slot) = seen.entry(g) {
                    let vis = self.faces[g].dist(p) > eps;
                    slot.insert(vis);
                    if vis {
                        visible.push(g);
                    }
                }
            }
        }
        let mut horizon = Vec::new();
        for &f in &visible {
            let v = self.faces[f].v;
            for e in 0..3 {
                let (a, b) = (v[e], v[(e + 1) % 3]);
                let g = self.edges.get(&(b, a)).copied();
                if !g.is_some_and(|g| seen.get(&g).copied().unwrap_or(false)) {
                    horizon.push((a, b));
                }
            }
        }
        for &f in &visible {
            self.faces[f].alive = false;
            let v = self.faces[f].v;
            for e in 0..3 {
                self.edges.remove(&(v[e], v[(e + 1) % 3]));
            }
        }
        for (a, b) in horizon {
            self.add_face([a, b, ip]);
        }
        Ok(())
    }
}

impl ConvexPolyhedron {
    /// The convex hull of `points` (at least four, not all coplanar). Points inside the hull
    /// or within a relative 1e-10 of its surface are dropped.
    pub fn from_points(points: &[Vec3]) -> Result<ConvexPolyhedron, GeometryError> {
        if points.len() < 4 {
            return Err(GeometryError::Degenerate(format!(
                "a polyhedron needs at least 4 vertices, got {}",
                points.len()
            )));
        }
        if points.len() > MAX_POINTS {
            return Err(GeometryError::InvalidParameter(format!(
                "a polyhedron may have at most {MAX_POINTS} vertices, got {}",
                points.len()
            )));
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(GeometryError::InvalidParameter(format!(
                "polyhedron vertex {i} is not finite"
            )));
        }
        let mut lo = points[0];
        let mut hi = points[0];
        for p in points {
            for ax in 0..3 {
                lo.set(ax, lo.get(ax).min(p.get(ax)));
                hi.set(ax, hi.get(ax).max(p.get(ax)));
            }
        }
        let scale = (hi - lo).max_elem();
        if scale <= 0.0 {
            return Err(GeometryError::Degenerate(
                "all polyhedron vertices coincide".into(),
            ));
        }
        let eps = 1e-10 * scale;
        // Initial tetrahedron: the farthest pair among the axis extremes, then the point
        // farthest from their line, then the point farthest from that plane.
        let mut extremes = Vec::new();
        for ax in 0..3 {
            let by = |f: fn(f64, f64) -> bool| {
                let mut best = 0;
                for (i, p) in points.iter().enumerate() {
                    if f(p.get(ax), points[best].get(ax)) {
                        best = i;
                    }
                }
                best
            };
            extremes.push(by(|a, b| a < b));
            extremes.push(by(|a, b| a > b));
        }
        let (mut i0, mut i1, mut dmax) = (0, 0, -1.0);
        for &a in &extremes {
            for &b in &extremes {
                let d = (points[a] - points[b]).norm2();
                if d > dmax {
                    (i0, i1, dmax) = (a, b, d);
                }
            }
        }
        let axis = (points[i1] - points[i0]) / dmax.sqrt();
        let (mut i2, mut d2) = (0, -1.0);
        for (i, p) in points.iter().enumerate() {
            let r = *p - points[i0];
            let d = (r - axis * r.dot(axis)).norm();
            if d > d2 {
                (i2, d2) = (i, d);
            }
        }
        if d2 <= eps {
            return Err(GeometryError::Degenerate(
                "polyhedron vertices are collinear".into(),
            ));
        }
        let pn = (points[i1] - points[i0]).cross(points[i2] - points[i0]);
        let pn = pn / pn.norm();
        let (mut i3, mut d3) = (0, 0.0f64);
        for (i, p) in points.iter().enumerate() {
            let d = pn.dot(*p - points[i0]);
            if d.abs() > d3.abs() {
                (i3, d3) = (i, d);
            }
        }
        if d3.abs() <= eps {
            return Err(GeometryError::Degenerate(
                "polyhedron vertices are coplanar (the solid has no volume)".into(),
            ));
        }
        let mut hull = Hull {
            pts: points,
            faces: Vec::new(),
            edges: HashMap::new(),
        };
        let tet = [i0, i1, i2, i3];
        let inner = (points[i0] + points[i1] + points[i2] + points[i3]) * 0.25;
        for skip in 0..4 {
            let mut v = [0usize; 3];
            let mut k = 0;
            for (j, &t) in tet.iter().enumerate() {
                if j != skip {
                    v[k] = t;
                    k += 1;
                }
            }
            let f = Face::new(points, v);
            // Orient outward: the tetrahedron's centroid must lie below every face.
            if f.dist(inner) > 0.0 {
                v.swap(1, 2);
            }
            hull.add_face(v);
        }
        // Farthest first: fewer intermediate faces and fewer near-coplanar decisions.
        let mut order: Vec<usize> = (0..points.len()).filter(|i| !tet.contains(i)).collect();
        order.sort_by(|&a, &b| {
            (points[b] - inner)
                .norm2()
                .total_cmp(&(points[a] - inner).norm2())
                .then(a.cmp(&b))
        });
        for ip in order {
            hull.add_point(ip, eps)?;
        }
        let alive: Vec<&Face> = hull.faces.iter().filter(|f| f.alive).collect();
        // Every input point must lie inside (within tolerance) of every final face.
        for p in points {
            if alive.iter().any(|f| f.dist(*p) > 10.0 * eps) {
                return Err(GeometryError::NoConvergence(
                    "convex hull check failed (numerically degenerate points)".into(),
                ));
            }
        }
        let mut map = vec![usize::MAX; points.len()];
        let mut vertices = Vec::new();
        let mut triangles = Vec::with_capacity(alive.len());
        for f in alive {
            let mut t = [0usize; 3];
            for (k, &v) in f.v.iter().enumerate() {
                if map[v] == usize::MAX {
                    map[v] = vertices.len();
                    vertices.push(points[v]);
                }
                t[k] = map[v];
            }
            triangles.push(t);
        }
        Ok(ConvexPolyhedron {
            vertices,
            triangles,
        })
    }

    /// The convex hull of the vertices of an STL file (binary or ASCII), coordinates scaled by
    /// `scale` (to metres).
    pub fn from_stl(path: &Path, scale: f64) -> Result<ConvexPolyhedron, RuntimeError> {
        let stl = |message: String| RuntimeError::Stl {
            path: path.to_path_buf(),
            message,
        };
        if !(scale.is_finite() && scale > 0.0) {
            return Err(stl(format!("scale must be positive, got {scale}")));
        }
        let bytes = std::fs::read(path).map_err(|e| RuntimeError::io("cannot read", path, e))?;
        let tris = crate::mesh::parse_stl(&bytes, path)?;
        let pts: Vec<Vec3> = tris
            .iter()
            .flat_map(|t| t.iter().map(|v| Vec3::from_array(*v) * scale))
            .collect();
        ConvexPolyhedron::from_points(&pts).map_err(|e| stl(e.to_string()))
    }

    /// Hull vertices (a subset of the input points).
    pub fn vertices(&self) -> &[Vec3] {
        &self.vertices
    }

    /// Outward-oriented triangles as indices into [`ConvexPolyhedron::vertices`].
    pub fn triangles(&self) -> &[[usize; 3]] {
        &self.triangles
    }

    /// The corners of triangle `t`.
    pub fn triangle(&self, t: usize) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[t];
        [self.vertices[a], self.vertices[b], self.vertices[c]]
    }

    /// Number of planar faces (triangles with the same plane, to a relative 1e-9, merged).
    pub fn face_count(&self) -> usize {
        let scale = self.bounding_radius().max(f64::MIN_POSITIVE);
        let mut planes: Vec<(Vec3, f64)> = Vec::new();
        for t in 0..self.triangles.len() {
            let [a, b, c] = self.triangle(t);
            let n = (b - a).cross(c - a);
            let n = n / n.norm();
            let off = n.dot(a);
            if !planes
                .iter()
                .any(|(m, o)| (*m - n).norm() < 1e-9 && (o - off).abs() < 1e-9 * scale)
            {
                planes.push((n, off));
            }
        }
        planes.len()
    }

    /// Volume, first and second moments (unit density) about the shape-frame origin.
    pub fn moments(&self) -> Moments {
        // Reference point inside the hull keeps the tetrahedra small and the sums well
        // conditioned far from the origin.
        let mut r = Vec3::ZERO;
        for v in &self.vertices {
            r += *v;
        }
        r = r / self.vertices.len() as f64;
        let mut m = Moments::default();
        for t in 0..self.triangles.len() {
            let q = [
                r,
                self.vertices[self.triangles[t][0]],
                self.vertices[self.triangles[t][1]],
                self.vertices[self.triangles[t][2]],
            ];
            let v = (q[1] - r).dot((q[2] - r).cross(q[3] - r)) / 6.0;
            let s = q[0] + q[1] + q[2] + q[3];
            m.volume += v;
            m.first += s * (v / 4.0);
            let sa = s.to_array();
            let qa = q.map(|p| p.to_array());
            for i in 0..3 {
                for j in 0..3 {
                    let qq: f64 = qa.iter().map(|p| p[i] * p[j]).sum();
                    m.second[i][j] += v / 20.0 * (qq + sa[i] * sa[j]);
                }
            }
        }
        m
    }

    /// Volume, m³.
    pub fn volume(&self) -> f64 {
        self.moments().volume
    }

    /// Centroid in the shape frame, m.
    pub fn centroid(&self) -> Vec3 {
        self.moments().centroid()
    }

    /// Inertia tensor per unit density about the centroid (row-major), m⁵.
    pub fn inertia_tensor(&self) -> [[f64; 3]; 3] {
        self.moments().inertia_about_centroid()
    }

    /// Volume, centroid, principal moments and principal frame (`shapes::principal_axes`).
    pub fn mass_properties(&self) -> MassProperties {
        let m = self.moments();
        let (principal, rot) = principal_axes(m.inertia_about_centroid());
        MassProperties {
            volume: m.volume,
            centroid: m.centroid(),
            principal_inertia: principal,
            body_to_shape: rot,
        }
    }

    /// Surface area, m² (exact: the sum of the triangle areas).
    pub fn surface_area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.triangle(t);
                0.5 * (b - a).cross(c - a).norm()
            })
            .sum()
    }

    /// Radius of the smallest sphere about the centroid that contains the polyhedron, m.
    pub fn bounding_radius(&self) -> f64 {
        let c = self.centroid();
        self.vertices
            .iter()
            .map(|v| (*v - c).norm())
            .fold(0.0, f64::max)
    }

    /// Bounding box aligned with the principal axes (shape frame): `rotation` is the
    /// principal frame's `body_to_shape`, `center` in the shape frame.
    pub fn obb(&self) -> Obb {
        let mp = self.mass_properties();
        let mut lo = Vec3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut hi = -lo;
        for v in &self.vertices {
            let b = mp.body_to_shape.rotate_inv(*v - mp.centroid);
            for ax in 0..3 {
                lo.set(ax, lo.get(ax).min(b.get(ax)));
                hi.set(ax, hi.get(ax).max(b.get(ax)));
            }
        }
        Obb {
            center: mp.centroid + mp.body_to_shape.rotate((lo + hi) * 0.5),
            half_extents: (hi - lo) * 0.5,
            rotation: mp.body_to_shape,
        }
    }

    /// Area of the shadow on the plane normal to `d`: the area of the 2-D convex hull of the
    /// projected vertices (Andrew's monotone chain, then the shoelace formula).
    pub fn projected_area(&self, d: Vec3) -> f64 {
        let u = d / d.norm();
        let (e1, e2) = super::tangent_basis(u);
        let mut p: Vec<(f64, f64)> = self
            .vertices
            .iter()
            .map(|v| (v.dot(e1), v.dot(e2)))
            .collect();
        p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
            (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
        };
        let mut hull: Vec<(f64, f64)> = Vec::with_capacity(2 * p.len());
        for pass in 0..2 {
            let start = hull.len();
            let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
                Box::new(p.iter())
            } else {
                Box::new(p.iter().rev())
            };
            for &q in iter {
                while hull.len() >= start + 2
                    && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
                {
                    hull.pop();
                }
                hull.push(q);
            }
            // The last point of each chain is the first of the other.
            hull.pop();
        }
        let m = hull.len();
        let mut acc = 0.0;
        for k in 0..m {
            let (a, b) = (hull[k], hull[(k + 1) % m]);
            acc += a.0 * b.1 - b.0 * a.1;
        }
        0.5 * acc.abs()
    }
}

/// The twelve vertices (0, ±1, ±φ), (±1, ±φ, 0), (±φ, 0, ±1) of a regular icosahedron, φ the
/// golden ratio, times `scale` (so the circumradius is scale·√(1 + φ²)), in a fixed order.
pub fn icosahedron_vertices(scale: f64) -> Vec<Vec3> {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v = Vec::with_capacity(12);
    for &(a, b) in &[(1.0, g), (-1.0, g), (1.0, -g), (-1.0, -g)] {
        v.push(Vec3::new(0.0, a, b) * scale);
        v.push(Vec3::new(a, b, 0.0) * scale);
        v.push(Vec3::new(b, 0.0, a) * scale);
    }
    v
}

impl SupportMap for ConvexPolyhedron {
    /// The vertex farthest along `d` (linear scan).
    fn support(&self, d: Vec3) -> Vec3 {
        let mut best = self.vertices[0];
        let mut bd = best.dot(d);
        for v in &self.vertices[1..] {
            let x = v.dot(d);
            if x > bd {
                bd = x;
                best = *v;
            }
        }
        best
    }
}
