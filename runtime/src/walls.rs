//! Walls: the faces of the domain box, planes, cylinders (drums) and triangle meshes (STL),
//! their prescribed motion, and the sphere–wall narrow phase.

use std::path::Path;
use std::sync::Arc;

use crate::error::RuntimeError;
use crate::math::{Quat, Vec3};
use crate::mesh::{MeshHit, MeshScratch, TriMesh};
use crate::scene::{Domain, Motion, Wall, WallKind};

/// A shared, immutable triangle mesh; equal when it is the same mesh.
#[derive(Debug, Clone)]
pub struct MeshRef(pub Arc<TriMesh>);

impl PartialEq for MeshRef {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// Current geometry of a wall, in space.
#[derive(Debug, Clone, PartialEq)]
pub enum WallGeom {
    /// Plane through `point`, `normal` (unit) pointing to the particle side.
    Plane {
        /// A point on the plane.
        point: Vec3,
        /// Unit normal into the particle side.
        normal: Vec3,
    },
    /// Cylinder around the axis through `center` along the unit `axis`.
    Cylinder {
        /// A point on the axis (the middle of a finite cylinder).
        center: Vec3,
        /// Unit axis.
        axis: Vec3,
        /// Radius, m.
        radius: f64,
        /// Half length along the axis (infinite if `None`).
        half_length: Option<f64>,
        /// Particles live inside.
        inside: bool,
    },
    /// A triangle mesh in its own frame, placed in space by a rigid pose:
    /// x_space = rotation · x_mesh + origin. Moving the wall changes only the pose.
    Mesh {
        /// The triangles, in the mesh frame.
        mesh: MeshRef,
        /// Orientation of the mesh frame in space.
        rotation: Quat,
        /// Position of the mesh frame's origin in space, m.
        origin: Vec3,
    },
}

/// A sphere–wall contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallHit {
    /// Overlap, m (> 0).
    pub overlap: f64,
    /// Unit normal from the wall to the sphere centre.
    pub normal: Vec3,
    /// Sub-contact id within the wall (the flat patch of a mesh; 0 for other walls).
    pub sub: u32,
}

/// A wall during the run.
#[derive(Debug, Clone, PartialEq)]
pub struct WallState {
    /// Name, for messages.
    pub name: String,
    /// Material index.
    pub material: usize,
    /// Geometry now.
    pub geom: WallGeom,
    /// Prescribed motion.
    pub motion: Option<Motion>,
    /// Whether the motion is running.
    pub moving: bool,
    /// Whether the wall is still there.
    pub active: bool,
    /// Removal time, s.
    pub remove_at: Option<f64>,
}

fn unit(v: Vec3, what: &str, name: &str) -> Result<Vec3, RuntimeError> {
    let n = v.norm();
    if !(n.is_finite() && n > 0.0) {
        return Err(RuntimeError::InvalidScene(format!(
            "wall `{name}`: {what} must be a non-zero finite vector"
        )));
    }
    Ok(v / n)
}

impl WallState {
    /// Whether a particle centred at `x` is on the side of this wall where no particle
    /// belongs: behind a plane (against its normal), outside a cylinder whose particles live
    /// inside it (within its length), inside one whose particles live outside. A mesh has no
    /// sides: `false`.
    pub fn behind(&self, x: Vec3) -> bool {
        match self.geom {
            WallGeom::Plane { point, normal } => (x - point).dot(normal) < 0.0,
            WallGeom::Cylinder {
                center,
                axis,
                radius,
                half_length,
                inside,
            } => {
                let r = x - center;
                let along = r.dot(axis);
                if half_length.is_some_and(|h| along.abs() > h) {
                    return false;
                }
                let radial = (r - axis * along).norm();
                if inside {
                    radial > radius
                } else {
                    radial < radius
                }
            }
            WallGeom::Mesh { .. } => false,
        }
    }

    /// The walls of the domain box's faces (none on periodic axes, none if the box is open),
    /// in the order x_min, x_max, y_min, y_max, z_min, z_max.
    pub fn box_faces(domain: &Domain) -> Vec<WallState> {
        let Some(material) = domain.walls else {
            return Vec::new();
        };
        let names = [["x_min", "x_max"], ["y_min", "y_max"], ["z_min", "z_max"]];
        let mut out = Vec::new();
        for (axis, axis_names) in names.iter().enumerate() {
            if domain.periodic[axis] {
                continue;
            }
            for (side, name) in axis_names.iter().enumerate() {
                let mut normal = Vec3::ZERO;
                normal.set(axis, if side == 0 { 1.0 } else { -1.0 });
                let mut point = Vec3::ZERO;
                point.set(
                    axis,
                    if side == 0 {
                        domain.min[axis]
                    } else {
                        domain.max[axis]
                    },
                );
                out.push(WallState {
                    name: format!("domain {name}"),
                    material,
                    geom: WallGeom::Plane { point, normal },
                    motion: None,
                    moving: false,
                    active: true,
                    remove_at: None,
                });
            }
        }
        out
    }

    /// A scene wall, or an error for geometry the engine does not support. A mesh's STL file
    /// is read here (its path resolved against `base_dir`).
    pub fn from_scene(wall: &Wall, base_dir: &Path) -> Result<WallState, RuntimeError> {
        let geom = match &wall.kind {
            WallKind::Plane { point, normal } => WallGeom::Plane {
                point: Vec3::from_array(*point),
                normal: unit(Vec3::from_array(*normal), "the plane normal", &wall.name)?,
            },
            WallKind::Cylinder {
                center,
                axis,
                radius,
                length,
                inside,
            } => {
                if !(radius.is_finite() && *radius > 0.0) {
                    return Err(RuntimeError::InvalidScene(format!(
                        "wall `{}`: cylinder radius must be positive",
                        wall.name
                    )));
                }
                WallGeom::Cylinder {
                    center: Vec3::from_array(*center),
                    axis: unit(Vec3::from_array(*axis), "the cylinder axis", &wall.name)?,
                    radius: *radius,
                    half_length: length.map(|l| 0.5 * l),
                    inside: *inside,
                }
            }
            WallKind::Mesh { path, scale } => WallGeom::Mesh {
                mesh: MeshRef(Arc::new(crate::mesh::read_stl(
                    &base_dir.join(path),
                    *scale,
                )?)),
                rotation: Quat::IDENTITY,
                origin: Vec3::ZERO,
            },
        };
        if let Some(Motion::Rotate { axis, .. }) = &wall.motion {
            unit(Vec3::from_array(*axis), "the rotation axis", &wall.name)?;
        }
        Ok(WallState {
            name: wall.name.clone(),
            material: wall.material,
            geom,
            motion: wall.motion.clone(),
            moving: wall.motion.is_some() && wall.moving_from_start,
            active: true,
            remove_at: wall.remove_at,
        })
    }

    /// Velocity of the wall's surface at the point `x`, m/s.
    #[inline]
    pub fn velocity_at(&self, x: Vec3) -> Vec3 {
        if !self.moving {
            return Vec3::ZERO;
        }
        match &self.motion {
            Some(Motion::Translate { velocity }) => Vec3::from_array(*velocity),
            Some(Motion::Rotate {
                origin,
                axis,
                omega,
            }) => {
                let a = Vec3::from_array(*axis);
                (a / a.norm() * *omega).cross(x - Vec3::from_array(*origin))
            }
            None => Vec3::ZERO,
        }
    }

    /// Angular velocity of the wall, rad/s.
    #[inline]
    pub fn angular_velocity(&self) -> Vec3 {
        match (&self.motion, self.moving) {
            (Some(Motion::Rotate { axis, omega, .. }), true) => {
                let a = Vec3::from_array(*axis);
                a / a.norm() * *omega
            }
            _ => Vec3::ZERO,
        }
    }

    /// Moves the wall by its motion over `dt`.
    pub fn advance(&mut self, dt: f64) {
        if !self.moving {
            return;
        }
        match &self.motion {
            Some(Motion::Translate { velocity }) => {
                let d = Vec3::from_array(*velocity) * dt;
                match &mut self.geom {
                    WallGeom::Plane { point, .. } => *point += d,
                    WallGeom::Cylinder { center, .. } => *center += d,
                    WallGeom::Mesh { origin, .. } => *origin += d,
                }
            }
            Some(Motion::Rotate {
                origin,
                axis,
                omega,
            }) => {
                let a = Vec3::from_array(*axis);
                let q = Quat::from_axis_angle(a / a.norm(), omega * dt);
                let o = Vec3::from_array(*origin);
                match &mut self.geom {
                    WallGeom::Plane { point, normal } => {
                        *point = o + q.rotate(*point - o);
                        let n = q.rotate(*normal);
                        *normal = n / n.norm();
                    }
                    WallGeom::Cylinder { center, axis, .. } => {
                        *center = o + q.rotate(*center - o);
                        let n = q.rotate(*axis);
                        *axis = n / n.norm();
                    }
                    WallGeom::Mesh {
                        rotation, origin, ..
                    } => {
                        *origin = o + q.rotate(*origin - o);
                        *rotation = q.compose(*rotation).normalized();
                    }
                }
            }
            None => {}
        }
    }

    /// Whether a sphere (centre `x`, radius `r`) overlaps the wall.
    pub fn touches(&self, x: Vec3, r: f64) -> bool {
        let mut scratch = MeshScratch::default();
        let mut hits = Vec::new();
        self.hits(x, r, &mut scratch, &mut hits);
        !hits.is_empty()
    }

    /// All contacts of a sphere (centre `x`, radius `r`) with the wall, in ascending
    /// [`WallHit::sub`] order: at most one for a plane or cylinder, one per touching surface
    /// for a mesh (see [`crate::mesh`]).
    pub fn hits(&self, x: Vec3, r: f64, scratch: &mut MeshScratch, out: &mut Vec<WallHit>) {
        out.clear();
        match &self.geom {
            WallGeom::Mesh {
                mesh,
                rotation,
                origin,
            } => {
                let local = rotation.rotate_inv(x - *origin);
                let mut found: Vec<MeshHit> = Vec::new();
                mesh.0.sphere_contacts(local, r, scratch, &mut found);
                out.extend(found.iter().map(|h| WallHit {
                    overlap: h.overlap,
                    normal: rotation.rotate(h.normal),
                    sub: h.patch,
                }));
            }
            _ => out.extend(self.contact(x, r)),
        }
    }

    /// Contact of a sphere (centre `x`, radius `r`) with a plane or cylinder wall, if they
    /// overlap (`None` for a mesh: see [`WallState::hits`]).
    #[inline]
    pub fn contact(&self, x: Vec3, r: f64) -> Option<WallHit> {
        match self.geom {
            WallGeom::Mesh { .. } => None,
            WallGeom::Plane { point, normal } => {
                let s = (x - point).dot(normal);
                let overlap = r - s;
                (overlap > 0.0).then_some(WallHit {
                    overlap,
                    normal,
                    sub: 0,
                })
            }
            WallGeom::Cylinder {
                center,
                axis,
                radius,
                half_length,
                inside,
            } => {
                let w = x - center;
                let h = w.dot(axis);
                let radial = w - axis * h;
                let rho = radial.norm();
                let within = half_length.is_none_or(|hl| h.abs() <= hl);
                if within {
                    if rho < 1e-300 {
                        return None;
                    }
                    let rhat = radial / rho;
                    let (overlap, normal) = if inside {
                        (r - (radius - rho), -rhat)
                    } else {
                        (r - (rho - radius), rhat)
                    };
                    (overlap > 0.0).then_some(WallHit {
                        overlap,
                        normal,
                        sub: 0,
                    })
                } else {
                    // Beyond an open end: contact with the rim circle.
                    let hl = half_length.unwrap_or(0.0);
                    if rho < 1e-300 {
                        return None;
                    }
                    let rim = center + axis * (hl * h.signum()) + radial / rho * radius;
                    let d = x - rim;
                    let dist = d.norm();
                    let overlap = r - dist;
                    (overlap > 0.0 && dist > 1e-300).then_some(WallHit {
                        overlap,
                        normal: d / dist,
                        sub: 0,
                    })
                }
            }
        }
    }
}
