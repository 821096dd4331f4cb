//! Outputs: VTK XML frames (`.vtu` per frame plus a `.pvd` series) for ParaView, and CSV
//! time series of recorded quantities.
//!
//! Frames hold one VTK_VERTEX point per collision sphere (a clump shows as its spheres), with
//! the owning particle's id, group, velocity, angular velocity, orientation (unit quaternion
//! w, x, y, z of the shape frame as written in the case) and rotation tensor (row-major), and
//! the contact force on the particle. Every file is written to a temporary name and renamed, so
//! a reader never sees half a frame.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::engine::Stats;
use crate::error::RuntimeError;
use crate::particles::{Particles, Spheres};
use crate::scene::RECORD_QUANTITIES;
use crate::shapes::ShapeInfo;

/// Writes `contents` to `path` through a temporary file in the same folder and a rename.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), RuntimeError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, contents).map_err(|e| RuntimeError::io("cannot write", &tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| RuntimeError::io("cannot rename into", path, e))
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

/// A series of VTK frames sharing a path prefix.
#[derive(Debug, Clone)]
pub struct VtkSeries {
    prefix: PathBuf,
    frames: Vec<(f64, String)>,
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

impl VtkSeries {
    /// A series writing `PREFIX_NNNNNN.vtu` and `PREFIX.pvd`; creates the folder.
    pub fn new(prefix: PathBuf) -> Result<VtkSeries, RuntimeError> {
        ensure_parent(&prefix)?;
        Ok(VtkSeries {
            prefix,
            frames: Vec::new(),
        })
    }

    /// Path of the `.pvd` collection.
    pub fn pvd_path(&self) -> PathBuf {
        let mut p = self.prefix.as_os_str().to_owned();
        p.push(".pvd");
        PathBuf::from(p)
    }

    /// Number of frames written.
    pub fn frames(&self) -> usize {
        self.frames.len()
    }

    /// Writes one frame and rewrites the `.pvd`; returns the frame's path.
    pub fn write_frame(
        &mut self,
        time: f64,
        p: &Particles,
        s: &Spheres,
        shapes: &[ShapeInfo],
    ) -> Result<PathBuf, RuntimeError> {
        let stem = self
            .prefix
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| "frame".to_string());
        let name = format!("{stem}_{:06}.vtu", self.frames.len());
        let path = self.prefix.with_file_name(&name);
        let text = vtu_text(p, s, shapes);
        write_atomic(&path, text.as_bytes())?;
        self.frames.push((time, name));
        let mut pvd = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>\n",
        );
        for (t, f) in &self.frames {
            let _ = writeln!(
                pvd,
                "<DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{}\"/>",
                xml_escape(f)
            );
        }
        pvd.push_str("</Collection>\n</VTKFile>\n");
        write_atomic(&self.pvd_path(), pvd.as_bytes())?;
        Ok(path)
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The text of one `.vtu` frame (ASCII VTK XML UnstructuredGrid).
pub fn vtu_text(p: &Particles, s: &Spheres, shapes: &[ShapeInfo]) -> String {
    let n = s.len();
    let mut t = String::with_capacity(256 + n * 400);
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
    push_array(&mut t, "Int64", "id", 1, n, |t, i| {
        let _ = write!(t, "{}", owner(i));
    });
    push_array(&mut t, "Int32", "group", 1, n, |t, i| {
        let _ = write!(t, "{}", p.group[owner(i)]);
    });
    push_array(&mut t, "Float64", "radius", 1, n, |t, i| {
        let _ = write!(t, "{}", s.radius[i]);
    });
    let vec3 = |t: &mut String, v: crate::math::Vec3| {
        let _ = write!(t, "{} {} {}", v.x, v.y, v.z);
    };
    push_array(&mut t, "Float64", "velocity", 3, n, |t, i| {
        vec3(t, p.vel[owner(i)])
    });
    push_array(&mut t, "Float64", "angular_velocity", 3, n, |t, i| {
        vec3(t, p.omega[owner(i)])
    });
    push_array(&mut t, "Float64", "orientation", 4, n, |t, i| {
        let q = shape_q(i);
        let _ = write!(t, "{} {} {} {}", q.w, q.x, q.y, q.z);
    });
    push_array(&mut t, "Float64", "rotation", 9, n, |t, i| {
        let m = shape_q(i).to_matrix();
        let _ = write!(
            t,
            "{} {} {} {} {} {} {} {} {}",
            m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2]
        );
    });
    push_array(&mut t, "Float64", "force", 3, n, |t, i| {
        vec3(t, p.force[owner(i)])
    });
    t.push_str("</PointData>\n<Points>\n");
    push_array(&mut t, "Float64", "position", 3, n, |t, i| {
        vec3(t, s.pos[i])
    });
    t.push_str("</Points>\n<Cells>\n");
    push_array(&mut t, "Int64", "connectivity", 1, n, |t, i| {
        let _ = write!(t, "{i}");
    });
    push_array(&mut t, "Int64", "offsets", 1, n, |t, i| {
        let _ = write!(t, "{}", i + 1);
    });
    push_array(&mut t, "UInt8", "types", 1, n, |t, _| t.push('1'));
    t.push_str("</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    t
}

/// A CSV time series: a header `time [s],NAME [UNIT],…` and one row per record.
#[derive(Debug)]
pub struct CsvRecord {
    path: PathBuf,
    quantities: Vec<String>,
    file: std::io::BufWriter<std::fs::File>,
}

impl CsvRecord {
    /// Creates (truncates) the file and writes the header. `time` is always the first column.
    pub fn create(path: PathBuf, quantities: &[String]) -> Result<CsvRecord, RuntimeError> {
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
        ensure_parent(&path)?;
        let f = std::fs::File::create(&path)
            .map_err(|e| RuntimeError::io("cannot create", &path, e))?;
        let mut rec = CsvRecord {
            path,
            quantities: q,
            file: std::io::BufWriter::new(f),
        };
        let header: Vec<String> = rec
            .quantities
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
        let line = header.join(",");
        rec.write_line(&line)?;
        Ok(rec)
    }

    fn write_line(&mut self, line: &str) -> Result<(), RuntimeError> {
        writeln!(self.file, "{line}")
            .and_then(|_| self.file.flush())
            .map_err(|e| RuntimeError::io("cannot write", &self.path, e))
    }

    /// Appends one row.
    pub fn write(&mut self, stats: &Stats) -> Result<(), RuntimeError> {
        let row: Vec<String> = self
            .quantities
            .iter()
            .map(|q| format!("{}", stats.quantity(q).unwrap_or(f64::NAN)))
            .collect();
        let line = row.join(",");
        self.write_line(&line)
    }

    /// Path of the file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}
