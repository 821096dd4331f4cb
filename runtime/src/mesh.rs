//! Triangle-mesh walls: STL reading (binary and ASCII), a welded triangle set with flat
//! patches and a uniform-grid index, and the exact sphere–triangle narrow phase.
//!
//! The mesh is kept in its own frame (the file's coordinates times the scale, in metres); a
//! moving wall carries a rigid pose, and queries transform the sphere into the mesh frame, so
//! moving a mesh costs nothing per triangle.
//!
//! # One contact per touching surface
//! A sphere that touches a mesh where several triangles meet (a shared edge or vertex of a
//! flat surface split into triangles, or the ridge of a convex bend) is closest to the *same*
//! surface point through every one of those triangles, and a sphere lying on one triangle
//! near its edge also overlaps the neighbour's edge. Summing one force per triangle would
//! count the surface several times. The rule used here (after Kremmer & Favier 2001 and
//! Hu et al. 2013, "Voronoi regions of the mesh"):
//! 1. A face contact (closest point inside a triangle) always counts.
//! 2. An edge or vertex contact counts only if the sphere centre lies in the Voronoi region
//!    of that edge or vertex *of the whole mesh*: not in front of the interior of any other
//!    triangle that shares the edge, and not ahead of the vertex along any edge that meets it.
//!    Otherwise the neighbouring face (or edge) is the real contact and this one is its
//!    shadow.
//! 3. Contacts that survive and share a contact point (to 1e-6 of the radius) are one
//!    contact; and at most one contact is kept per flat patch (a connected set of coplanar
//!    triangles), the deepest, which also removes any round-off leftovers of 1–2.
//!
//! Concave corners (two faces that are not coplanar, both touched) keep both contacts: the
//! sphere really touches two surfaces there.
//!
//! # History key
//! Contact history is keyed by (sphere, wall, flat patch), not by triangle: a sphere rolling
//! or sliding across the diagonal of a triangulated flat face keeps its tangential spring,
//! which a per-triangle key would reset at every triangle boundary. Moving onto a different
//! plane (across a bend) is a new contact surface and starts a new history.

use std::collections::HashMap;
use std::path::Path;

use crate::error::RuntimeError;
use crate::math::Vec3;

/// Largest number of flat patches of one mesh (the patch id has 20 bits of the history key).
pub const MAX_PATCHES: usize = (1 << 20) - 1;

/// Largest number of triangles read from one STL file (bounds memory on a corrupt header).
pub const MAX_TRIANGLES: usize = 20_000_000;

/// Relative tolerance of the Voronoi-region tests.
const VORONOI_EPS: f64 = 1e-9;

/// Two triangles sharing an edge are coplanar when 1 − |n₁·n₂| is below this.
const COPLANAR_TOL: f64 = 1e-8;

/// The part of a triangle closest to a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Feature {
    /// The interior of the face.
    Face,
    /// Edge k: 0 = v0v1, 1 = v1v2, 2 = v2v0.
    Edge(u8),
    /// Vertex k.
    Vertex(u8),
}

impl Feature {
    fn rank(self) -> u8 {
        match self {
            Feature::Face => 0,
            Feature::Edge(_) => 1,
            Feature::Vertex(_) => 2,
        }
    }
}

/// Whether triangle `t` meets the axis-aligned box `lo`..`hi` (boundaries included): the
/// separating-axis test on the box's three axes, the triangle's normal and the nine cross
/// products of their edges (Akenine-Möller, "Fast 3D triangle-box overlap testing", J.
/// Graphics Tools 6, 2001).
pub fn triangle_meets_box(t: [Vec3; 3], lo: Vec3, hi: Vec3) -> bool {
    let c = (lo + hi) * 0.5;
    let h = (hi - lo) * 0.5;
    let v = [t[0] - c, t[1] - c, t[2] - c];
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    // Apart along `axis` when the triangle's projection lies beyond the box's radius there.
    let apart = |axis: Vec3| {
        let p = [axis.dot(v[0]), axis.dot(v[1]), axis.dot(v[2])];
        let r = h.x * axis.x.abs() + h.y * axis.y.abs() + h.z * axis.z.abs();
        let (mn, mx) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
        mn > r || mx < -r
    };
    let units = [
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    ];
    if units.iter().any(|&u| apart(u)) || apart(e[0].cross(e[1])) {
        return false;
    }
    !units
        .iter()
        .any(|&u| e.iter().any(|&ed| apart(u.cross(ed))))
}

/// The point of triangle (a, b, c) closest to `p`, and which feature it lies on
/// (Ericson, *Real-Time Collision Detection*, 2005, §5.1.5).
pub fn closest_point_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, Feature) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Feature::Vertex(0));
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, Feature::Edge(0));
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, Feature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, Feature::Edge(1));
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, Feature::Face)
}

/// A sphere–mesh contact, in the mesh frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshHit {
    /// Overlap, m (> 0).
    pub overlap: f64,
    /// Unit normal from the surface to the sphere centre.
    pub normal: Vec3,
    /// Closest surface point.
    pub point: Vec3,
    /// Flat patch of the contact (its history key).
    pub patch: u32,
}

/// Scratch space of one thread for [`TriMesh::sphere_contacts`].
#[derive(Debug, Default, Clone)]
pub struct MeshScratch {
    tris: Vec<u32>,
    cands: Vec<Candidate>,
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    tri: u32,
    point: Vec3,
    feature: Feature,
    dist: f64,
    keep: bool,
}

/// A welded triangle mesh with flat patches and a uniform-grid index.
#[derive(Debug, Clone)]
pub struct TriMesh {
    /// Vertices (welded: equal coordinates are one vertex), mesh frame, m.
    pub vertices: Vec<Vec3>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// Flat patch of each triangle.
    pub patch: Vec<u32>,
    /// Number of flat patches.
    pub patches: usize,
    normals: Vec<Vec3>,
    grid_min: Vec3,
    cell: f64,
    dims: [usize; 3],
    cell_start: Vec<u32>,
    cell_tris: Vec<u32>,
}

fn stl_err(path: &Path, message: impl Into<String>) -> RuntimeError {
    RuntimeError::Stl {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Reads an STL file (binary or ASCII) and scales its coordinates by `scale` (to metres).
pub fn read_stl(path: &Path, scale: f64) -> Result<TriMesh, RuntimeError> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(stl_err(
            path,
            format!("scale must be positive, got {scale}"),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| RuntimeError::io("cannot read", path, e))?;
    let tris = parse_stl(&bytes, path)?;
    TriMesh::new(
        tris.into_iter()
            .map(|t| t.map(|v| Vec3::from_array(v.map(|x| x * scale))))
            .collect(),
    )
    .map_err(|m| stl_err(path, m))
}

/// The triangles of an STL file's bytes (`path` only names the file in messages).
///
/// A file whose size is exactly 84 + 50·n bytes for the triangle count n in its header is
/// binary (binary files may also start with `solid`, so the size decides); otherwise a file
/// that starts with `solid` is ASCII.
pub fn parse_stl(bytes: &[u8], path: &Path) -> Result<Vec<[[f64; 3]; 3]>, RuntimeError> {
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if n.checked_mul(50).and_then(|b| b.checked_add(84)) == Some(bytes.len()) {
            return parse_binary(bytes, n, path);
        }
    }
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    if bytes[start..].starts_with(b"solid") {
        if let Ok(text) = std::str::from_utf8(bytes) {
            return parse_ascii(text, path);
        }
    }
    if bytes.len() < 84 {
        return Err(stl_err(
            path,
            format!(
                "{} bytes: too short for a binary STL (84-byte header) and not an ASCII STL (`solid …`)",
                bytes.len()
            ),
        ));
    }
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
    Err(stl_err(
        path,
        format!(
            "binary STL header announces {n} triangles ({} bytes) but the file has {} bytes",
            84 + 50 * n,
            bytes.len()
        ),
    ))
}

fn parse_binary(bytes: &[u8], n: usize, path: &Path) -> Result<Vec<[[f64; 3]; 3]>, RuntimeError> {
    if n > MAX_TRIANGLES {
        return Err(stl_err(
            path,
            format!("{n} triangles; at most {MAX_TRIANGLES} are supported"),
        ));
    }
    let mut out = Vec::with_capacity(n);
    for t in 0..n {
        let base = 84 + t * 50 + 12;
        let mut tri = [[0.0; 3]; 3];
        for (k, v) in tri.iter_mut().enumerate() {
            for (j, x) in v.iter_mut().enumerate() {
                let o = base + k * 12 + j * 4;
                let raw = [bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]];
                *x = f32::from_le_bytes(raw) as f64;
            }
        }
        if tri.iter().flatten().any(|x| !x.is_finite()) {
            return Err(stl_err(
                path,
                format!("triangle {t} has a non-finite coordinate"),
            ));
        }
        out.push(tri);
    }
    Ok(out)
}

fn parse_ascii(text: &str, path: &Path) -> Result<Vec<[[f64; 3]; 3]>, RuntimeError> {
    let perr = |line: usize, message: String| RuntimeError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    // Tokens with their line numbers; the first line is `solid [name]`.
    let first = text.lines().position(|l| !l.trim().is_empty()).unwrap_or(0);
    let toks: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .skip(first + 1)
        .flat_map(|(l, s)| s.split_whitespace().map(move |t| (l + 1, t)))
        .collect();
    let mut at = 0usize;
    let last_line = |at: usize| {
        toks.get(at.saturating_sub(1))
            .map(|t| t.0)
            .unwrap_or(first + 1)
    };
    let next = |at: &mut usize, what: &str| -> Result<(usize, &str), RuntimeError> {
        let t = toks.get(*at).copied().ok_or_else(|| {
            perr(
                last_line(*at),
                format!("file ends where {what} is expected"),
            )
        })?;
        *at += 1;
        Ok(t)
    };
    let word = |at: &mut usize, w: &str| -> Result<(), RuntimeError> {
        let (l, t) = next(at, &format!("`{w}`"))?;
        if t == w {
            Ok(())
        } else {
            Err(perr(l, format!("expected `{w}`, found `{t}`")))
        }
    };
    let number = |at: &mut usize, what: &str| -> Result<f64, RuntimeError> {
        let (l, t) = next(at, what)?;
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(perr(
                l,
                format!("expected {what} (a finite number), found `{t}`"),
            )),
        }
    };
    let mut out = Vec::new();
    loop {
        let (l, t) = next(&mut at, "`facet` or `endsolid`")?;
        match t {
            "endsolid" => break,
            "facet" => {}
            other => {
                return Err(perr(
                    l,
                    format!("expected `facet` or `endsolid`, found `{other}`"),
                ))
            }
        }
        word(&mut at, "normal")?;
        // The stored normal is not used (it is recomputed from the vertices).
        for _ in 0..3 {
            number(&mut at, "a normal component")?;
        }
        word(&mut at, "outer")?;
        word(&mut at, "loop")?;
        let mut tri = [[0.0; 3]; 3];
        for v in tri.iter_mut() {
            word(&mut at, "vertex")?;
            for x in v.iter_mut() {
                *x = number(&mut at, "a vertex coordinate")?;
            }
        }
        word(&mut at, "endloop")?;
        word(&mut at, "endfacet")?;
        if out.len() >= MAX_TRIANGLES {
            return Err(perr(
                l,
                format!("more than {MAX_TRIANGLES} triangles are not supported"),
            ));
        }
        out.push(tri);
    }
    Ok(out)
}

/// Union–find root with path halving.
fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let g = parent[parent[i as usize] as usize];
        parent[i as usize] = g;
        i = g;
    }
    i
}

impl TriMesh {
    /// A mesh from triangles (m). Degenerate (zero-area) triangles are dropped; an empty
    /// result is an error.
    pub fn new(tris: Vec<[Vec3; 3]>) -> Result<TriMesh, String> {
        // Weld vertices with identical coordinates (STL repeats them per facet).
        let mut index: HashMap<[u64; 3], u32> = HashMap::new();
        let mut vertices: Vec<Vec3> = Vec::new();
        let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(tris.len());
        let mut normals = Vec::with_capacity(tris.len());
        for t in &tris {
            if t.iter().any(|v| !v.is_finite()) {
                return Err("a triangle has a non-finite coordinate".into());
            }
            let n = (t[1] - t[0]).cross(t[2] - t[0]);
            let len = n.norm();
            let scale = (t[1] - t[0]).norm2().max((t[2] - t[0]).norm2());
            if !(len > 1e-12 * scale && len > 0.0) {
                continue;
            }
            let ids = t.map(|v| {
                // +0.0 turns −0.0 into 0.0 so that both weld.
                let key = [v.x + 0.0, v.y + 0.0, v.z + 0.0].map(f64::to_bits);
                *index.entry(key).or_insert_with(|| {
                    vertices.push(v);
                    (vertices.len() - 1) as u32
                })
            });
            if ids[0] == ids[1] || ids[1] == ids[2] || ids[0] == ids[2] {
                continue;
            }
            triangles.push(ids);
            normals.push(n / len);
        }
        if triangles.is_empty() {
            return Err("the mesh has no triangle of positive area".into());
        }
        let patch = flat_patches(&vertices, &triangles, &normals);
        let patches = patch.iter().map(|&p| p as usize + 1).max().unwrap_or(0);
        if patches > MAX_PATCHES {
            return Err(format!(
                "the mesh has {patches} flat patches; at most {MAX_PATCHES} are supported"
            ));
        }
        let mut mesh = TriMesh {
            vertices,
            triangles,
            patch,
            patches,
            normals,
            grid_min: Vec3::ZERO,
            cell: 1.0,
            dims: [1, 1, 1],
            cell_start: Vec::new(),
            cell_tris: Vec::new(),
        };
        mesh.build_grid();
        Ok(mesh)
    }

    /// The corners of triangle `t`.
    #[inline]
    pub fn corners(&self, t: usize) -> [Vec3; 3] {
        self.triangles[t].map(|i| self.vertices[i as usize])
    }

    /// Unit normal of triangle `t` (by the right-hand rule of its vertex order).
    pub fn normal(&self, t: usize) -> Vec3 {
        self.normals[t]
    }

    /// Lower and upper corner of the mesh's bounding box.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut hi = -lo;
        for v in &self.vertices {
            for a in 0..3 {
                lo.set(a, lo.get(a).min(v.get(a)));
                hi.set(a, hi.get(a).max(v.get(a)));
            }
        }
        (lo, hi)
    }

    fn build_grid(&mut self) {
        let (lo, hi) = self.bounds();
        let ext = hi - lo;
        let nt = self.triangles.len();
        // Cells about the size of a typical triangle, but never more than ~8 per triangle.
        let mean = self
            .triangles
            .iter()
            .enumerate()
            .map(|(t, _)| {
                let [a, b, c] = self.corners(t);
                (b - a).norm().max((c - b).norm()).max((a - c).norm())
            })
            .sum::<f64>()
            / nt as f64;
        let mut cell = mean.max(1e-9 * ext.max_elem()).max(1e-12);
        let dims = loop {
            let d = [0, 1, 2].map(|a| ((ext.get(a) / cell).floor() as usize + 1).max(1));
            if d[0].saturating_mul(d[1]).saturating_mul(d[2]) <= 8 * nt + 64 {
                break d;
            }
            cell *= 1.26;
        };
        let ncell = dims[0] * dims[1] * dims[2];
        let cells_of = |t: usize| {
            let [a, b, c] = self.corners(t);
            let r = |ax: usize| {
                let mn = a.get(ax).min(b.get(ax)).min(c.get(ax));
                let mx = a.get(ax).max(b.get(ax)).max(c.get(ax));
                let i0 = (((mn - lo.get(ax)) / cell).floor().max(0.0) as usize).min(dims[ax] - 1);
                let i1 = (((mx - lo.get(ax)) / cell).floor().max(0.0) as usize).min(dims[ax] - 1);
                (i0, i1)
            };
            [r(0), r(1), r(2)]
        };
        let flat = |x: usize, y: usize, z: usize| (z * dims[1] + y) * dims[0] + x;
        let mut start = vec![0u32; ncell + 1];
        for t in 0..nt {
            let [(x0, x1), (y0, y1), (z0, z1)] = cells_of(t);
            for z in z0..=z1 {
                for y in y0..=y1 {
                    for x in x0..=x1 {
                        start[flat(x, y, z) + 1] += 1;
                    }
                }
            }
        }
        for k in 0..ncell {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut tris = vec![0u32; start[ncell] as usize];
        for t in 0..nt {
            let [(x0, x1), (y0, y1), (z0, z1)] = cells_of(t);
            for z in z0..=z1 {
                for y in y0..=y1 {
                    for x in x0..=x1 {
                        let f = flat(x, y, z);
                        tris[fill[f] as usize] = t as u32;
                        fill[f] += 1;
                    }
                }
            }
        }
        self.grid_min = lo;
        self.cell = cell;
        self.dims = dims;
        self.cell_start = start;
        self.cell_tris = tris;
    }

    /// Triangles whose grid cells meet the box `c ± r` (sorted, without repeats).
    pub(crate) fn candidates(&self, c: Vec3, r: f64, out: &mut Vec<u32>) {
        out.clear();
        let mut range = [(0usize, 0usize); 3];
        for (ax, rg) in range.iter_mut().enumerate() {
            let lo = (c.get(ax) - r - self.grid_min.get(ax)) / self.cell;
            let hi = (c.get(ax) + r - self.grid_min.get(ax)) / self.cell;
            let d = self.dims[ax] as f64;
            // Cell k covers [k, k+1) in cell units; the last cell also takes the upper face.
            if hi < 0.0 || lo >= d + 1e-9 || !(lo.is_finite() && hi.is_finite()) {
                return;
            }
            *rg = (
                (lo.floor().max(0.0) as usize).min(self.dims[ax] - 1),
                (hi.floor().max(0.0) as usize).min(self.dims[ax] - 1),
            );
        }
        for z in range[2].0..=range[2].1 {
            for y in range[1].0..=range[1].1 {
                for x in range[0].0..=range[0].1 {
                    let f = (z * self.dims[1] + y) * self.dims[0] + x;
                    let s = self.cell_start[f] as usize;
                    let e = self.cell_start[f + 1] as usize;
                    out.extend_from_slice(&self.cell_tris[s..e]);
                }
            }
        }
        out.sort_unstable();
        out.dedup();
    }

    /// The contacts of a sphere (centre `c`, radius `r`, mesh frame) with the mesh, one per
    /// touching surface (see the module comment), in ascending patch order.
    pub fn sphere_contacts(
        &self,
        c: Vec3,
        r: f64,
        scratch: &mut MeshScratch,
        out: &mut Vec<MeshHit>,
    ) {
        out.clear();
        self.candidates(c, r, &mut scratch.tris);
        let cands = &mut scratch.cands;
        cands.clear();
        for &t in &scratch.tris {
            let [a, b, cc] = self.corners(t as usize);
            let (q, feature) = closest_point_on_triangle(c, a, b, cc);
            let d2 = (c - q).norm2();
            if d2 < r * r {
                cands.push(Candidate {
                    tri: t,
                    point: q,
                    feature,
                    dist: d2.sqrt(),
                    keep: true,
                });
            }
        }
        if cands.is_empty() {
            return;
        }
        // Rule 2: edge and vertex contacts only in their mesh Voronoi region. Every triangle
        // that holds the contact point is within r, so it is among the candidates.
        for k in 0..cands.len() {
            let cand = cands[k];
            let tri = self.triangles[cand.tri as usize];
            let w = c - cand.point;
            let wn = w.norm();
            let shadowed = match cand.feature {
                Feature::Face => false,
                Feature::Edge(e) => {
                    let (i, j) = (tri[e as usize], tri[(e as usize + 1) % 3]);
                    cands.iter().any(|o| {
                        let ot = self.triangles[o.tri as usize];
                        if o.tri == cand.tri || !(ot.contains(&i) && ot.contains(&j)) {
                            return false;
                        }
                        let Some(&kk) = ot.iter().find(|&&v| v != i && v != j) else {
                            return false;
                        };
                        let (vi, vj, vk) = (
                            self.vertices[i as usize],
                            self.vertices[j as usize],
                            self.vertices[kk as usize],
                        );
                        let e = vj - vi;
                        let u = vk - vi;
                        // In-plane direction from the edge into the other triangle.
                        let t = u - e * (e.dot(u) / e.norm2());
                        w.dot(t) > VORONOI_EPS * wn * t.norm()
                    })
                }
                Feature::Vertex(vk) => {
                    let v = tri[vk as usize];
                    let pv = self.vertices[v as usize];
                    cands.iter().any(|o| {
                        let ot = self.triangles[o.tri as usize];
                        ot.contains(&v)
                            && ot.iter().any(|&u| {
                                if u == v {
                                    return false;
                                }
                                let d = self.vertices[u as usize] - pv;
                                w.dot(d) > VORONOI_EPS * wn * d.norm()
                            })
                    })
                }
            };
            cands[k].keep = !shadowed;
        }
        cands.retain(|c| c.keep);
        // Rule 3: one contact per contact point and per flat patch, the deepest.
        cands.sort_by(|x, y| {
            (x.feature.rank(), self.patch[x.tri as usize])
                .cmp(&(y.feature.rank(), self.patch[y.tri as usize]))
                .then(x.dist.total_cmp(&y.dist))
                .then(x.tri.cmp(&y.tri))
        });
        let merge = 1e-6 * r;
        for cand in cands.iter() {
            let patch = self.patch[cand.tri as usize];
            if out
                .iter()
                .any(|h| h.patch == patch || (h.point - cand.point).norm() < merge)
            {
                continue;
            }
            let face_n = self.normals[cand.tri as usize];
            let w = c - cand.point;
            let normal = if cand.feature == Feature::Face || cand.dist <= 1e-12 * r {
                // Exact face normal (no loss of precision for small distances), on the
                // sphere's side.
                if w.dot(face_n) >= 0.0 {
                    face_n
                } else {
                    -face_n
                }
            } else {
                w / cand.dist
            };
            out.push(MeshHit {
                overlap: r - cand.dist,
                normal,
                point: cand.point,
                patch,
            });
        }
        out.sort_by_key(|h| h.patch);
    }
}

/// Flat patches: connected components of triangles joined across shared edges where the
/// two are coplanar and continue each other (third vertices on opposite sides of the edge).
fn flat_patches(vertices: &[Vec3], triangles: &[[u32; 3]], normals: &[Vec3]) -> Vec<u32> {
    let mut edges: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            edges
                .entry((a.min(b), a.max(b)))
                .or_default()
                .push(t as u32);
        }
    }
    let mut parent: Vec<u32> = (0..triangles.len() as u32).collect();
    let mut keys: Vec<&(u32, u32)> = edges.keys().collect();
    keys.sort_unstable();
    for key in keys {
        let ts = &edges[key];
        let (i, j) = *key;
        for x in 0..ts.len() {
            for y in x + 1..ts.len() {
                let (ta, tb) = (ts[x] as usize, ts[y] as usize);
                if 1.0 - normals[ta].dot(normals[tb]).abs() > COPLANAR_TOL {
                    continue;
                }
                let third = |t: usize| {
                    triangles[t]
                        .iter()
                        .copied()
                        .find(|&v| v != i && v != j)
                        .map(|v| vertices[v as usize])
                };
                let (Some(ka), Some(kb)) = (third(ta), third(tb)) else {
                    continue;
                };
                let (vi, vj) = (vertices[i as usize], vertices[j as usize]);
                let e = vj - vi;
                let side = e.cross(ka - vi).dot(e.cross(kb - vi));
                if side < 0.0 {
                    let (ra, rb) = (find(&mut parent, ta as u32), find(&mut parent, tb as u32));
                    if ra != rb {
                        parent[ra.max(rb) as usize] = ra.min(rb);
                    }
                }
            }
        }
    }
    // Number the patches 0.. in order of their first triangle.
    let mut ids: HashMap<u32, u32> = HashMap::new();
    (0..triangles.len() as u32)
        .map(|t| {
            let root = find(&mut parent, t);
            let next = ids.len() as u32;
            *ids.entry(root).or_insert(next)
        })
        .collect()
}

#[cfg(test)]
mod tests {

    /// A triangle and a unit box: apart along a box axis and along the triangle's normal
    /// (cutting past a corner, passing beside an edge), and meeting across a corner, through
    /// the box and with a vertex inside.
    #[test]
    fn triangle_box_overlap_cases() {
        let (lo, hi) = (Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 1.0));
        let v = Vec3::new;
        let meets = |t: [Vec3; 3]| triangle_meets_box(t, lo, hi);
        assert!(!meets([
            v(2.0, 0.0, 0.0),
            v(3.0, 0.0, 0.0),
            v(2.0, 1.0, 0.0)
        ]));
        // The plane x + y + z = 3.2 misses the box (its corner reaches 3), though the
        // triangle's bounding box covers it.
        assert!(!meets([
            v(3.2, 0.0, 0.0),
            v(0.0, 3.2, 0.0),
            v(0.0, 0.0, 3.2)
        ]));
        assert!(meets([
            v(2.9, 0.0, 0.0),
            v(0.0, 2.9, 0.0),
            v(0.0, 0.0, 2.9)
        ]));
        // A long thin triangle in the plane x + y = 2.2 passing beside the edge x = y = 1,
        // and in x + y = 1.8, through the box.
        assert!(!meets([
            v(-1.0, 3.2, 0.5),
            v(3.2, -1.0, 0.5),
            v(3.2, -1.0, 0.6)
        ]));
        assert!(meets([
            v(-1.0, 2.8, 0.5),
            v(2.8, -1.0, 0.5),
            v(2.8, -1.0, 0.6)
        ]));

        assert!(meets([
            v(0.5, 0.5, 0.5),
            v(5.0, 0.0, 0.0),
            v(0.0, 5.0, 9.0)
        ]));
        assert!(meets([
            v(-1.0, -1.0, 0.5),
            v(2.0, -1.0, 0.5),
            v(0.5, 3.0, 0.5)
        ]));
    }

    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3::new(x, y, z)
    }

    #[test]
    fn closest_point_regions() {
        let (a, b, c) = (v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0));
        let (q, f) = closest_point_on_triangle(v(0.2, 0.2, 1.0), a, b, c);
        assert_eq!(f, Feature::Face);
        assert!((q - v(0.2, 0.2, 0.0)).norm() < 1e-15);
        let (q, f) = closest_point_on_triangle(v(0.5, -1.0, 0.3), a, b, c);
        assert_eq!(f, Feature::Edge(0));
        assert!((q - v(0.5, 0.0, 0.0)).norm() < 1e-15);
        let (q, f) = closest_point_on_triangle(v(1.0, 1.0, 0.0), a, b, c);
        assert_eq!(f, Feature::Edge(1));
        assert!((q - v(0.5, 0.5, 0.0)).norm() < 1e-15);
        let (q, f) = closest_point_on_triangle(v(-1.0, 0.5, 0.0), a, b, c);
        assert_eq!(f, Feature::Edge(2));
        assert!((q - v(0.0, 0.5, 0.0)).norm() < 1e-15);
        assert_eq!(
            closest_point_on_triangle(v(-1.0, -1.0, 2.0), a, b, c).1,
            Feature::Vertex(0)
        );
        assert_eq!(
            closest_point_on_triangle(v(2.0, -0.5, 0.0), a, b, c).1,
            Feature::Vertex(1)
        );
        assert_eq!(
            closest_point_on_triangle(v(-0.5, 3.0, 0.0), a, b, c).1,
            Feature::Vertex(2)
        );
    }

    #[test]
    fn closest_point_matches_brute_force() {
        // Dense sampling of the triangle: the analytic point is never farther than the best
        // sample (to the sampling resolution).
        let mut rng = crate::rng::Rng::new(5);
        for _ in 0..200 {
            let mut p = || {
                v(
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                )
            };
            let (a, b, c, x) = (p(), p(), p(), p());
            let (q, _) = closest_point_on_triangle(x, a, b, c);
            let mut best = f64::INFINITY;
            let n = 120;
            for i in 0..=n {
                for j in 0..=(n - i) {
                    let (s, t) = (i as f64 / n as f64, j as f64 / n as f64);
                    let y = a + (b - a) * s + (c - a) * t;
                    best = best.min((x - y).norm());
                }
            }
            let d = (x - q).norm();
            assert!(d <= best + 1e-12, "{d} > {best}");
            let side = (b - a).norm().max((c - a).norm());
            assert!(best - d < side * 2.0 / n as f64);
        }
    }
}
