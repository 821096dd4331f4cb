//! Walls: the faces of the domain box, planes and cylinders (drums), their prescribed motion,
//! and the sphere–wall narrow phase.

use crate::error::RuntimeError;
use crate::math::{Quat, Vec3};
use crate::scene::{Domain, Motion, Wall, WallKind};

/// Current geometry of a wall, in space.
#[derive(Debug, Clone, Copy, PartialEq)]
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
}

/// A sphere–wall contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallHit {
    /// Overlap, m (> 0).
    pub overlap: f64,
    /// Unit normal from the wall to the sphere centre.
    pub normal: Vec3,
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

    /// A scene wall, or an error for geometry the engine does not support.
    pub fn from_scene(wall: &Wall) -> Result<WallState, RuntimeError> {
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
            WallKind::Mesh { .. } => {
                return Err(RuntimeError::Unsupported(format!(
                    "wall `{}`: mesh walls (STL) are not supported by the engine yet",
                    wall.name
                )))
            }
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
                }
            }
            None => {}
        }
    }

    /// Contact of a sphere (centre `x`, radius `r`) with the wall, if they overlap.
    #[inline]
    pub fn contact(&self, x: Vec3, r: f64) -> Option<WallHit> {
        match self.geom {
            WallGeom::Plane { point, normal } => {
                let s = (x - point).dot(normal);
                let overlap = r - s;
                (overlap > 0.0).then_some(WallHit { overlap, normal })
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
                    (overlap > 0.0).then_some(WallHit { overlap, normal })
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
                    })
                }
            }
        }
    }
}
