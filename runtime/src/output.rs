//! Outputs: VTK XML frames (`.vtu` per frame plus a `.pvd` series) for ParaView, the walls
//! as VTK PolyData (`.vtp` plus their own `.pvd` series), and CSV time series of recorded
//! quantities.
//!
//! Frames hold their arrays in VTK's inline binary form (base64 of the exact little-endian
//! values) and one VTK_VERTEX point per collision sphere (a clump shows as its spheres), with
//! the owning particle's id, group, radius, velocity, angular velocity, orientation (unit
//! quaternion w, x, y, z of the shape frame as written in the case) and rotation tensor
//! (row-major), and the contact force on the particle; an ellipsoid or superquadric is one
//! point with its semi-axes and blockiness (and its bounding radius as `radius`). The walls file holds every active wall
//! as polygons: a plane clipped to the domain box, a cylinder as 48 quads, a mesh as its
//! triangles, with the wall's index and whether it is a box face as cell data. A new walls
//! file is written only when some wall moved or was removed since the last one; the walls
//! series then points at the latest file for every frame.
//!
//! Every file — frames, series, CSV, checkpoints, `summary.json` — is written to a temporary
//! name and renamed, so a reader (or an interrupted run) never sees half a file. A CSV record
//! is kept in memory and rewritten whole, at most twice a second of wall time and whenever
//! the run ends, stops or checkpoints: appending in place could leave half a row behind.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::engine::Stats;
use crate::error::RuntimeError;
use crate::math::Vec3;
use crate::particles::{Particles, Spheres};
use crate::scene::RECORD_QUANTITIES;
use crate::shapes::ShapeInfo;
use crate::walls::{WallGeom, WallState};

/// Writes `contents` to `path` through a temporary file in the same folder and a rename.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), RuntimeError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    if let Err(e) = std::fs::write(&tmp, contents) {
        let _ = std::fs::remove_file(&tmp);
        return Err(RuntimeError::io("cannot write", &tmp, e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        RuntimeError::io("cannot rename into", path, e)
    })
}

/// Creates the parent folder of `path`.
pub fn ensure_parent(path: &Path) -> Result<(), RuntimeError> {
    if let Some(parent) = path.parent() {
        if !parent.as_os_str().is_empty() {
            std::fs::create_dir_all(parent)
                .map_err(|e| RuntimeError::io("cannot create folder", parent, e))?;
        }
    }
    Ok(())
}

/// The walls as an output sees them.
#[derive(Debug, Clone, Copy)]
pub struct WallsView<'a> {
    /// All walls (box faces first).
    pub walls: &'a [WallState],
    /// How many of them are box faces.
    pub box_walls: usize,
    /// Domain box, lower corner.
    pub min: Vec3,
    /// Domain box, upper corner.
    pub max: Vec3,
    /// Changes whenever a wall moves or is removed.
    pub version: u64,
}

thread_local! {
    /// The text and array bytes of the last frame written on this thread, kept for the next.
    static FRAME: std::cell::RefCell<(String, Vec<u8>)> = const {
        std::cell::RefCell::new((String::new(), Vec::new()))
    };
}

/// A series of VTK frames sharing a path prefix (relative to the output folder), with the
/// walls series beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct VtkSeries {
    /// Path prefix relative to the output folder.
    pub prefix: String,
    /// Frames written: (time, file name).
    pub frames: Vec<(f64, String)>,
    /// Walls series: (time, file name), one entry per frame.
    pub wall_frames: Vec<(f64, String)>,
    /// Number of walls files written.
    pub wall_files: u64,
    /// Wall version of the latest walls file.
    pub walls_version: Option<u64>,
}

fn push_array<F: Fn(&mut String, usize)>(
    s: &mut String,
    ty: &str,
    name: &str,
    comps: usize,
    n: usize,
    f: F,
) {
    let _ = writeln!(
        s,
        "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"ascii\">"
    );
    for i in 0..n {
        f(s, i);
        s.push('\n');
    }
    s.push_str("</DataArray>\n");
}

/// A value a binary VTK array holds: its VTK type name and its little-endian bytes.
trait VtkValue: Copy {
    /// The `type` attribute of its arrays.
    const TYPE: &'static str;
    /// Appends its little-endian bytes.
    fn put(self, out: &mut Vec<u8>);
}

macro_rules! vtk_value {
    ($t:ty, $name:literal) => {
        impl VtkValue for $t {
            const TYPE: &'static str = $name;
            #[inline]
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    };
}
vtk_value!(f64, "Float64");
vtk_value!(i64, "Int64");
vtk_value!(i32, "Int32");
vtk_value!(u8, "UInt8");

const BASE64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// The two base64 characters of every 12-bit value: two look-ups encode three bytes.
static BASE64_PAIRS: [[u8; 2]; 4096] = {
    let mut t = [[0u8; 2]; 4096];
    let mut v = 0;
    while v < 4096 {
        t[v] = [BASE64[v >> 6], BASE64[v & 63]];
        v += 1;
    }
    t
};

/// Appends the base64 encoding (RFC 4648, with `=` padding) of `bytes` to `s`. *Why this
/// form:* a frame of S1 is 6.3 MB of base64; six bytes at a time through the 12-bit table
/// into a stack block, pushed as text a block at a time, it takes a fraction of the
/// character-by-character encoding's time (`examples/output_bench`).
fn push_base64(s: &mut String, bytes: &[u8]) {
    // 192 bytes in, 256 characters out per block.
    const IN: usize = 192;
    s.reserve(bytes.len().div_ceil(3) * 4);
    let mut block = [0u8; IN / 3 * 4];
    let mut blocks = bytes.chunks_exact(IN);
    for c in &mut blocks {
        for (six, out) in c.chunks_exact(6).zip(block.chunks_exact_mut(8)) {
            let v = (six[0] as u64) << 40
                | (six[1] as u64) << 32
                | (six[2] as u64) << 24
                | (six[3] as u64) << 16
                | (six[4] as u64) << 8
                | six[5] as u64;
            for (k, pair) in out.chunks_exact_mut(2).enumerate() {
                pair.copy_from_slice(&BASE64_PAIRS[(v >> (36 - 12 * k)) as usize & 4095]);
            }
        }
        // Only base64 characters are in the block.
        s.push_str(std::str::from_utf8(&block).unwrap_or_default());
    }
    let rest = blocks.remainder();
    let mut tail = Vec::with_capacity(rest.len().div_ceil(3) * 4);
    let mut triples = rest.chunks_exact(3);
    let quad = |c: [u8; 3]| {
        let v = (c[0] as u32) << 16 | (c[1] as u32) << 8 | c[2] as u32;
        [18, 12, 6, 0].map(|shift| BASE64[(v >> shift) as usize & 63])
    };
    for c in &mut triples {
        tail.extend_from_slice(&quad([c[0], c[1], c[2]]));
    }
    // The last one or two bytes: zero-padded, and `=` for each character past them.
    let last = triples.remainder();
    if !last.is_empty() {
        let mut c = [0u8; 3];
        c[..last.len()].copy_from_slice(last);
        let mut q = quad(c);
        q[last.len() + 1..].fill(b'=');
        tail.extend_from_slice(&q);
    }
    // Only ASCII bytes were pushed.
    s.push_str(std::str::from_utf8(&tail).unwrap_or_default());
}

/// A `DataArray` in VTK's inline binary form (`format="binary"`) of `n` tuples of `comps`
/// values of type `T`, which `f(i, out)` appends for tuple `i` (through [`VtkValue::put`]):
/// the array's byte count as the file's `UInt64` header, then the values, each base64-encoded
/// on its own (VTK's readers decode the header as a block of its own). *Why binary:* the
/// exact bits of every value in about two thirds of the bytes of the shortest decimal text,
/// and no number formatting, which took most of a frame's time (about 45 ms of 50 for
/// 20 000 spheres).
fn push_binary<T: VtkValue>(
    s: &mut String,
    name: &str,
    comps: usize,
    n: usize,
    bytes: &mut Vec<u8>,
    mut f: impl FnMut(usize, &mut Vec<u8>),
) {
    let _ = writeln!(
        s,
        "<DataArray type=\"{}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"binary\">",
        T::TYPE
    );
    bytes.clear();
    for i in 0..n {
        f(i, bytes);
    }
    push_base64(s, &(bytes.len() as u64).to_le_bytes());
    push_base64(s, bytes);
    s.push_str("\n</DataArray>\n");
}

/// Appends the three components of `v`.
#[inline]
fn put3(v: Vec3, out: &mut Vec<u8>) {
    v.x.put(out);
    v.y.put(out);
    v.z.put(out);
}

/// A simulated time as an output writes it: to 12 significant digits, so that step × dt
/// reads `0.003`, not `0.0029999999999999996` (the last bits are the rounding of the product,
/// not information; a time step of at least 10⁻¹² of the time keeps consecutive frames
/// apart).
pub fn time_text(t: f64) -> String {
    if !t.is_finite() {
        return format!("{t}");
    }
    let r: f64 = format!("{t:.11e}").parse().unwrap_or(t);
    format!("{r}")
}

fn pvd_text(entries: &[(f64, String)]) -> String {
    let mut pvd = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>\n",
    );
    for (t, f) in entries {
        let _ = writeln!(
            pvd,
            "<DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"{}\"/>",
            time_text(*t),
            xml_escape(f)
        );
    }
    pvd.push_str("</Collection>\n</VTKFile>\n");
    pvd
}

impl VtkSeries {
    /// A series writing `PREFIX_NNNNNN.vtu` and `PREFIX.pvd` (and `PREFIX_walls_NNNNNN.vtp`,
    /// `PREFIX_walls.pvd` when there are walls, and `PREFIX_shapes_NNNNNN.vtp`,
    /// `PREFIX_shapes.pvd` with the faces of polyhedron particles) under the output folder.
    pub fn new(prefix: &str) -> VtkSeries {
        VtkSeries {
            prefix: prefix.to_string(),
            frames: Vec::new(),
            wall_frames: Vec::new(),
            wall_files: 0,
            walls_version: None,
        }
    }

    fn base(&self, dir: &Path) -> (PathBuf, String) {
        let full = dir.join(&self.prefix);
        let stem = full
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| "frame".to_string());
        (full, stem)
    }

    /// Path of the `.pvd` collection of the particle frames under `dir`.
    pub fn pvd_path(&self, dir: &Path) -> PathBuf {
        let (full, stem) = self.base(dir);
        full.with_file_name(format!("{stem}.pvd"))
    }

    /// Number of frames written.
    pub fn frames(&self) -> usize {
        self.frames.len()
    }

    /// Time of the last frame.
    pub fn last_time(&self) -> Option<f64> {
        self.frames.last().map(|f| f.0)
    }

    /// Writes one frame under `dir` and rewrites the `.pvd` series (and the walls file when
    /// the walls changed); returns the number of new files.
    pub fn write_frame(
        &mut self,
        dir: &Path,
        time: f64,
        p: &Particles,
        s: &Spheres,
        shapes: &[ShapeInfo],
        walls: &WallsView<'_>,
    ) -> Result<usize, RuntimeError> {
        let (full, stem) = self.base(dir);
        ensure_parent(&full)?;
        let name = format!("{stem}_{:06}.vtu", self.frames.len());
        FRAME.with(|f| {
            let (t, b) = &mut *f.borrow_mut();
            vtu_text_into(t, b, p, s, shapes);
            write_atomic(&full.with_file_name(&name), t.as_bytes())
        })?;
        let mut files = 1;
        self.frames.push((time, name));
        write_atomic(&self.pvd_path(dir), pvd_text(&self.frames).as_bytes())?;
        if self.frames.len() == 1 {
            files += 1;
        }
        if shapes.iter().any(|sh| sh.poly.is_some()) {
            // One surface file per frame, its series listing the same times.
            let sname = format!("{stem}_shapes_{:06}.vtp", self.frames.len() - 1);
            write_atomic(
                &full.with_file_name(&sname),
                polyhedra_vtp_text(p, shapes).as_bytes(),
            )?;
            let series: Vec<(f64, String)> = self
                .frames
                .iter()
                .enumerate()
                .map(|(k, (t, _))| (*t, format!("{stem}_shapes_{k:06}.vtp")))
                .collect();
            let spvd = full.with_file_name(format!("{stem}_shapes.pvd"));
            write_atomic(&spvd, pvd_text(&series).as_bytes())?;
            files += if self.frames.len() == 1 { 2 } else { 1 };
        }
        if !walls.walls.is_empty() {
            if self.walls_version != Some(walls.version) || self.wall_files == 0 {
                let wname = format!("{stem}_walls_{:06}.vtp", self.wall_files);
                write_atomic(
                    &full.with_file_name(&wname),
                    walls_vtp_text(walls).as_bytes(),
                )?;
                self.wall_files += 1;
                self.walls_version = Some(walls.version);
                files += 1;
            }
            let latest = format!("{stem}_walls_{:06}.vtp", self.wall_files - 1);
            self.wall_frames.push((time, latest));
            let wpvd = full.with_file_name(format!("{stem}_walls.pvd"));
            write_atomic(&wpvd, pvd_text(&self.wall_frames).as_bytes())?;
            if self.wall_frames.len() == 1 {
                files += 1;
            }
        }
        Ok(files)
    }
}

/// The polygon where the plane through `point` with unit `normal` cuts the box, in order
/// around its centre (empty when the plane misses the box).
fn clip_plane_to_box(point: Vec3, normal: Vec3, lo: Vec3, hi: Vec3) -> Vec<Vec3> {
    let corner = |k: usize| {
        Vec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        )
    };
    let scale = (hi - lo).norm();
    let mut pts: Vec<Vec3> = Vec::new();
    let add = |q: Vec3, pts: &mut Vec<Vec3>| {
        if !pts.iter().any(|p| (*p - q).norm() <= 1e-12 * scale) {
            pts.push(q);
        }
    };
    for a in 0..8usize {
        for bit in [1usize, 2, 4] {
            let b = a | bit;
            if b == a {
                continue;
            }
            let (pa, pb) = (corner(a), corner(b));
            let (sa, sb) = ((pa - point).dot(normal), (pb - point).dot(normal));
            let tol = 1e-12 * scale;
            if sa.abs() <= tol {
                add(pa, &mut pts);
            }
            if sb.abs() <= tol {
                add(pb, &mut pts);
            }
            if (sa < -tol && sb > tol) || (sa > tol && sb < -tol) {
                add(pa + (pb - pa) * (sa / (sa - sb)), &mut pts);
            }
        }
    }
    if pts.len() < 3 {
        return Vec::new();
    }
    let n = pts.len() as f64;
    let c = pts.iter().fold(Vec3::ZERO, |acc, p| acc + *p) / n;
    let (u, v) = basis(normal);
    pts.sort_by(|p, q| {
        let ap = (*p - c).dot(v).atan2((*p - c).dot(u));
        let aq = (*q - c).dot(v).atan2((*q - c).dot(u));
        ap.total_cmp(&aq)
    });
    pts
}

/// Two unit vectors that complete the unit `n` to a right-handed orthonormal basis.
fn basis(n: Vec3) -> (Vec3, Vec3) {
    let t = if n.x.abs() < 0.9 {
        Vec3::new(1.0, 0.0, 0.0)
    } else {
        Vec3::new(0.0, 1.0, 0.0)
    };
    let u = n.cross(t);
    let u = u / u.norm();
    (u, n.cross(u))
}

/// The text of a walls `.vtp` file (ASCII VTK XML PolyData).
pub fn walls_vtp_text(view: &WallsView<'_>) -> String {
    let mut points: Vec<Vec3> = Vec::new();
    let mut polys: Vec<Vec<usize>> = Vec::new();
    let mut wall_of: Vec<usize> = Vec::new();
    let (lo, hi) = (view.min, view.max);
    for (w, wall) in view.walls.iter().enumerate() {
        if !wall.active {
            continue;
        }
        let mut poly = |pts: &[Vec3]| {
            let first = points.len();
            points.extend_from_slice(pts);
            polys.push((first..first + pts.len()).collect());
            wall_of.push(w);
        };
        match &wall.geom {
            WallGeom::Plane { point, normal } => {
                let pts = clip_plane_to_box(*point, *normal, lo, hi);
                if !pts.is_empty() {
                    poly(&pts);
                }
            }
            WallGeom::Cylinder {
                center,
                axis,
                radius,
                half_length,
                ..
            } => {
                let (a0, a1) = match half_length {
                    Some(h) => (-*h, *h),
                    None => {
                        // An infinite cylinder is drawn across the domain box.
                        let mut r = (f64::INFINITY, f64::NEG_INFINITY);
                        for k in 0..8 {
                            let c = Vec3::new(
                                if k & 1 == 0 { lo.x } else { hi.x },
                                if k & 2 == 0 { lo.y } else { hi.y },
                                if k & 4 == 0 { lo.z } else { hi.z },
                            );
                            let t = (c - *center).dot(*axis);
                            r = (r.0.min(t), r.1.max(t));
                        }
                        r
                    }
                };
                let (u, v) = basis(*axis);
                const SEG: usize = 48;
                let ring = |k: usize, t: f64| {
                    let phi = std::f64::consts::TAU * k as f64 / SEG as f64;
                    *center + *axis * t + (u * phi.cos() + v * phi.sin()) * *radius
                };
                for k in 0..SEG {
                    poly(&[ring(k, a0), ring(k + 1, a0), ring(k + 1, a1), ring(k, a1)]);
                }
            }
            WallGeom::Mesh {
                mesh,
                rotation,
                origin,
            } => {
                for t in 0..mesh.0.triangles.len() {
                    let c = mesh.0.corners(t).map(|x| rotation.rotate(x) + *origin);
                    poly(&c);
                }
            }
        }
    }
    let np = points.len();
    let nc = polys.len();
    let mut t = String::with_capacity(256 + np * 60);
    let _ = writeln!(
        t,
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PolyData>\n<Piece NumberOfPoints=\"{np}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{nc}\">"
    );
    t.push_str("<CellData Scalars=\"wall\">\n");
    push_array(&mut t, "Int32", "wall", 1, nc, |t, i| {
        let _ = write!(t, "{}", wall_of[i]);
    });
    push_array(&mut t, "UInt8", "box_face", 1, nc, |t, i| {
        t.push(if wall_of[i] < view.box_walls {
            '1'
        } else {
            '0'
        });
    });
    t.push_str("</CellData>\n<Points>\n");
    push_array(&mut t, "Float64", "position", 3, np, |t, i| {
        let v = points[i];
        let _ = write!(t, "{} {} {}", v.x, v.y, v.z);
    });
    t.push_str("</Points>\n<Polys>\n");
    let mut offsets = Vec::with_capacity(nc);
    let mut end = 0;
    for p in &polys {
        end += p.len();
        offsets.push(end);
    }
    push_array(&mut t, "Int64", "connectivity", 1, nc, |t, i| {
        let ids: Vec<String> = polys[i].iter().map(|k| k.to_string()).collect();
        t.push_str(&ids.join(" "));
    });
    push_array(&mut t, "Int64", "offsets", 1, nc, |t, i| {
        let _ = write!(t, "{}", offsets[i]);
    });
    t.push_str("</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n");
    t
}

/// The surfaces of the polyhedron particles as VTK XML polydata (arrays in inline binary
/// form): one polygon per face, in
/// world coordinates, with the particle's id and group per face (ParaView shows the real
/// shapes; the `.vtu` frame has their centres and orientations).
pub fn polyhedra_vtp_text(p: &Particles, shapes: &[ShapeInfo]) -> String {
    let mut points: Vec<Vec3> = Vec::new();
    let mut polys: Vec<(usize, &[u32])> = Vec::new();
    let mut owner: Vec<usize> = Vec::new();
    for o in 0..p.len() {
        let Some(poly) = shapes[p.shape[o] as usize].poly.as_deref() else {
            continue;
        };
        let first = points.len();
        points.extend(
            poly.vertices
                .iter()
                .map(|v| p.pos[o] + p.quat[o].rotate(*v)),
        );
        for f in &poly.faces {
            polys.push((first, &f.vertices));
            owner.push(o);
        }
    }
    let np = points.len();
    let nc = polys.len();
    let mut t = String::with_capacity(1024 + np * 36 + nc * 60);
    let _ = writeln!(
        t,
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PolyData>\n<Piece NumberOfPoints=\"{np}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{nc}\">"
    );
    let mut b = Vec::with_capacity(np * 24);
    t.push_str("<CellData Scalars=\"id\">\n");
    push_binary::<i64>(&mut t, "id", 1, nc, &mut b, |i, b| {
        (p.id[owner[i]] as i64).put(b)
    });
    push_binary::<i32>(&mut t, "group", 1, nc, &mut b, |i, b| {
        (p.group[owner[i]] as i32).put(b)
    });
    t.push_str("</CellData>\n<Points>\n");
    push_binary::<f64>(&mut t, "position", 3, np, &mut b, |i, b| put3(points[i], b));
    t.push_str("</Points>\n<Polys>\n");
    // The connectivity array lists every polygon's vertices one after the other.
    let nv: usize = polys.iter().map(|(_, lp)| lp.len()).sum();
    let mut flat = polys
        .iter()
        .flat_map(|&(first, lp)| lp.iter().map(move |v| (first + *v as usize) as i64));
    push_binary::<i64>(&mut t, "connectivity", 1, nv, &mut b, |_, b| {
        flat.next().unwrap_or_default().put(b)
    });
    let mut end = 0;
    push_binary::<i64>(&mut t, "offsets", 1, nc, &mut b, |i, b| {
        end += polys[i].1.len();
        (end as i64).put(b)
    });
    t.push_str("</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n");
    t
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The text of one `.vtu` frame (VTK XML UnstructuredGrid, arrays in inline binary form).
pub fn vtu_text(p: &Particles, s: &Spheres, shapes: &[ShapeInfo]) -> String {
    let (mut t, mut b) = (String::new(), Vec::new());
    vtu_text_into(&mut t, &mut b, p, s, shapes);
    t
}

/// [`vtu_text`] into `t` (cleared first), with `b` as the scratch of each array's bytes.
/// *Why:* [`VtkSeries::write_frame`] keeps both between frames; a new 6 MB text a frame
/// went to the kernel's page zeroing as much as to the encoding.
fn vtu_text_into(
    t: &mut String,
    b: &mut Vec<u8>,
    p: &Particles,
    s: &Spheres,
    shapes: &[ShapeInfo],
) {
    let n = s.len();
    t.clear();
    // Base64 of a point's 33 values (8 bytes each) and the XML around them.
    t.reserve(2048 + n * 360);
    let _ = writeln!(
        t,
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">"
    );
    t.push_str("<PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    let owner = |i: usize| s.owner[i] as usize;
    let shape_q = |i: usize| {
        let o = owner(i);
        p.quat[o].compose(shapes[p.shape[o] as usize].body_to_shape.conj())
    };
    b.reserve(n * 72);
    push_binary::<i64>(t, "id", 1, n, b, |i, b| (p.id[owner(i)] as i64).put(b));
    push_binary::<i32>(t, "group", 1, n, b, |i, b| {
        (p.group[owner(i)] as i32).put(b)
    });
    push_binary::<f64>(t, "radius", 1, n, b, |i, b| s.radius[i].put(b));
    push_binary::<f64>(t, "velocity", 3, n, b, |i, b| put3(p.vel[owner(i)], b));
    push_binary::<f64>(t, "angular_velocity", 3, n, b, |i, b| {
        put3(p.omega[owner(i)], b)
    });
    push_binary::<f64>(t, "orientation", 4, n, b, |i, b| {
        let q = shape_q(i);
        [q.w, q.x, q.y, q.z].into_iter().for_each(|v| v.put(b));
    });
    push_binary::<f64>(t, "rotation", 9, n, b, |i, b| {
        let m = shape_q(i).to_matrix();
        m.into_iter().flatten().for_each(|v| v.put(b));
    });
    push_binary::<f64>(t, "force", 3, n, b, |i, b| put3(p.force[owner(i)], b));
    // With ellipsoids or superquadrics, their semi-axes and blockiness (spheres as (r, r, r)
    // and (2, 2)): with `rotation`, what a tensor or superquadric glyph needs.
    if shapes.iter().any(|sh| sh.exact.is_some()) {
        let exact = |i: usize| shapes[p.shape[owner(i)] as usize].exact;
        push_binary::<f64>(t, "semi_axes", 3, n, b, |i, b| match exact(i) {
            Some(sq) => put3(sq.semi_axes, b),
            None => put3(Vec3::new(s.radius[i], s.radius[i], s.radius[i]), b),
        });
        push_binary::<f64>(t, "blockiness", 2, n, b, |i, b| {
            let (n1, n2) = exact(i).map_or((2.0, 2.0), |sq| (sq.n1, sq.n2));
            n1.put(b);
            n2.put(b);
        });
    }
    t.push_str("</PointData>\n<Points>\n");
    push_binary::<f64>(t, "position", 3, n, b, |i, b| put3(s.pos[i], b));
    t.push_str("</Points>\n<Cells>\n");
    push_binary::<i64>(t, "connectivity", 1, n, b, |i, b| (i as i64).put(b));
    push_binary::<i64>(t, "offsets", 1, n, b, |i, b| (i as i64 + 1).put(b));
    push_binary::<u8>(t, "types", 1, n, b, |_, b| 1u8.put(b));
    t.push_str("</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
}

/// A CSV time series: a header `time [s],NAME [UNIT],…` and one row per record. The text is
/// kept in memory and the file rewritten atomically (see the module comment).
#[derive(Debug, Clone)]
pub struct CsvRecord {
    /// Path relative to the output folder.
    pub path: String,
    quantities: Vec<String>,
    /// The whole file's text so far.
    pub text: String,
    flushed_len: Option<usize>,
    last_flush: Option<Instant>,
}

impl CsvRecord {
    /// A record of `quantities` (`time` is always the first column) written to `path` under
    /// the output folder; nothing is written until the first row.
    pub fn create(path: &str, quantities: &[String]) -> Result<CsvRecord, RuntimeError> {
        let mut q: Vec<String> = vec!["time".to_string()];
        for name in quantities {
            if !RECORD_QUANTITIES.iter().any(|(n, _)| n == name) {
                return Err(RuntimeError::InvalidScene(format!(
                    "record: unknown quantity `{name}`"
                )));
            }
            if name != "time" {
                q.push(name.clone());
            }
        }
        let header: Vec<String> = q
            .iter()
            .map(|n| {
                let unit = RECORD_QUANTITIES
                    .iter()
                    .find(|(k, _)| k == n)
                    .map(|(_, u)| *u)
                    .unwrap_or("1");
                format!("{n} [{unit}]")
            })
            .collect();
        Ok(CsvRecord {
            path: path.to_string(),
            quantities: q,
            text: header.join(",") + "\n",
            flushed_len: None,
            last_flush: None,
        })
    }

    /// A record continuing with the saved text of a checkpoint.
    pub fn resume(
        path: &str,
        quantities: &[String],
        text: String,
    ) -> Result<CsvRecord, RuntimeError> {
        let mut rec = CsvRecord::create(path, quantities)?;
        rec.text = text;
        Ok(rec)
    }

    /// Appends one row; rewrites the file if the last rewrite is older than half a second.
    /// Returns whether the file was written for the first time.
    pub fn write(&mut self, dir: &Path, stats: &Stats) -> Result<bool, RuntimeError> {
        let row: Vec<String> = self
            .quantities
            .iter()
            .map(|q| {
                let v = stats.quantity(q).unwrap_or(f64::NAN);
                if q == "time" {
                    time_text(v)
                } else {
                    format!("{v}")
                }
            })
            .collect();
        self.text.push_str(&row.join(","));
        self.text.push('\n');
        let due = self
            .last_flush
            .is_none_or(|t| t.elapsed().as_secs_f64() >= 0.5);
        if due {
            return self.flush(dir);
        }
        Ok(false)
    }

    /// Rewrites the file (atomically) if it lags behind the rows in memory; returns whether
    /// the file was written for the first time.
    pub fn flush(&mut self, dir: &Path) -> Result<bool, RuntimeError> {
        if self.flushed_len == Some(self.text.len()) {
            return Ok(false);
        }
        let path = dir.join(&self.path);
        ensure_parent(&path)?;
        write_atomic(&path, self.text.as_bytes())?;
        let first = self.flushed_len.is_none();
        self.flushed_len = Some(self.text.len());
        self.last_flush = Some(Instant::now());
        Ok(first)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The test vectors of RFC 4648 §10.
    /// Times are written to 12 significant digits: the products of whole steps and a time
    /// step read as the decimals they stand for.
    #[test]
    fn times_read_as_their_decimals() {
        let dt = 10.0 * 1e-6;
        assert_eq!(format!("{}", 300.0 * dt), "0.0029999999999999996");
        assert_eq!(time_text(300.0 * dt), "0.003");
        assert_eq!(time_text(1.0 * dt), "0.00001");
        assert_eq!(time_text(0.0), "0");
        assert_eq!(time_text(123.456789012345), "123.456789012");
        assert_eq!(time_text(f64::NAN), "NaN");
    }

    #[test]
    fn base64_matches_rfc_4648() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            let mut s = String::new();
            push_base64(&mut s, raw.as_bytes());
            assert_eq!(s, enc, "{raw:?}");
        }
        // Every byte value, through the 6-bit alphabet's ends.
        let mut s = String::new();
        push_base64(&mut s, &[0xff, 0xfe, 0x00]);
        assert_eq!(s, "//4A");
    }

    /// The block encoder (six bytes through the 12-bit table) against the three-byte
    /// definition of RFC 4648 §4, on every length from 0 to 600 bytes (blocks of 192 bytes,
    /// the tail and both paddings) of bytes covering every value.
    #[test]
    fn block_base64_matches_the_three_byte_definition() {
        let bytes: Vec<u8> = (0..600u32).map(|k| (k * 97 + k / 7) as u8).collect();
        for len in 0..=600 {
            let raw = &bytes[..len];
            let mut want = String::new();
            for c in raw.chunks(3) {
                let v = c
                    .iter()
                    .enumerate()
                    .fold(0u32, |v, (k, &b)| v | (b as u32) << (16 - 8 * k));
                for k in 0..4 {
                    want.push(if k <= c.len() {
                        BASE64[(v >> (18 - 6 * k)) as usize & 63] as char
                    } else {
                        '='
                    });
                }
            }
            let mut s = String::from("<");
            push_base64(&mut s, raw);
            assert_eq!(&s[1..], want, "{len} bytes");
        }
    }

    /// A binary array: its header is the byte count (8 bytes, UInt64, little-endian) encoded
    /// on its own, then the values' little-endian bytes.
    #[test]
    fn binary_array_has_a_separate_byte_count_header() {
        let (mut s, mut b) = (String::new(), Vec::new());
        push_binary::<f64>(&mut s, "x", 1, 2, &mut b, |i, b| (i as f64 + 1.0).put(b));
        let mut header = String::new();
        push_base64(&mut header, &16u64.to_le_bytes());
        let mut data = String::new();
        push_base64(
            &mut data,
            &[1.0f64.to_le_bytes(), 2.0f64.to_le_bytes()].concat(),
        );
        assert_eq!(
            s,
            format!(
                "<DataArray type=\"Float64\" Name=\"x\" NumberOfComponents=\"1\" format=\"binary\">\n{header}{data}\n</DataArray>\n"
            )
        );
        assert_eq!(header, "EAAAAAAAAAA=");
    }
}
