//! Particle storage as structure of arrays: one `Vec` per field, indexed by particle, plus the
//! flat list of collision spheres (one per sphere particle, several per clump).
//!
//! Particles are appended (lattice, file, random placement, pouring) and removed only when
//! they leave the domain; removal compacts the arrays in order, so indices stay sorted and
//! the contact history (keyed by sphere indices) is remapped monotonically. Every particle
//! keeps its own id ([`Particles::id`]) for outputs.

use crate::math::{Quat, Vec3};

/// All particles of a simulation, one array per field.
#[derive(Debug, Clone, Default)]
pub struct Particles {
    /// Stable id: the order of creation, never reused (the VTK `id` field).
    pub id: Vec<u64>,
    /// Position of the centre of mass, m.
    pub pos: Vec<Vec3>,
    /// Velocity of the centre of mass, m/s.
    pub vel: Vec<Vec3>,
    /// Orientation: unit quaternion rotating the body (principal) frame into space.
    pub quat: Vec<Quat>,
    /// Angular velocity in the space frame, rad/s.
    pub omega: Vec<Vec3>,
    /// Angular momentum in the space frame, kg·m²/s: the integrated rotational variable of a
    /// non-isotropic body. An isotropic body integrates ω itself (L = I ω exactly), and its
    /// entry here is not kept up to date: read [`Particles::angular_momentum`].
    pub angmom: Vec<Vec3>,
    /// Force of the last force evaluation (contacts only; gravity is added by the integrator), N.
    pub force: Vec<Vec3>,
    /// Torque about the centre of mass of the last force evaluation, N·m.
    pub torque: Vec<Vec3>,
    /// Mass, kg.
    pub mass: Vec<f64>,
    /// Principal moments of inertia (body frame), kg·m².
    pub inertia: Vec<Vec3>,
    /// Whether the inertia is isotropic (rotation needs no gyroscopic coupling).
    pub isotropic: Vec<bool>,
    /// Shape index.
    pub shape: Vec<u32>,
    /// Material index.
    pub material: Vec<u32>,
    /// Group index.
    pub group: Vec<u32>,
    /// Index of the particle's first collision sphere in [`Spheres`].
    pub first_sphere: Vec<u32>,
    /// Number of collision spheres of the particle.
    pub sphere_count: Vec<u32>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// The angular momentum of particle `i` in the space frame, kg·m²/s: I ω for an
    /// isotropic body, the integrated momentum of any other.
    #[inline]
    pub fn angular_momentum(&self, i: usize) -> Vec3 {
        momentum_of(
            self.isotropic[i],
            self.omega[i],
            self.inertia[i],
            self.angmom[i],
        )
    }
}

/// [`Particles::angular_momentum`] from a body's fields (`isotropic`, ω, principal moments,
/// the kept momentum `l`), for loops that walk the arrays as slices.
#[inline(always)]
pub fn momentum_of(isotropic: bool, omega: Vec3, inertia: Vec3, l: Vec3) -> Vec3 {
    if isotropic {
        omega * inertia.x
    } else {
        l
    }
}

/// Collision spheres, one array per field.
#[derive(Debug, Clone, Default)]
pub struct Spheres {
    /// Owning particle.
    pub owner: Vec<u32>,
    /// Centre relative to the owner's centre of mass in the owner's body frame, m.
    pub body_offset: Vec<Vec3>,
    /// Centre relative to the owner's centre of mass in space (updated every step), m.
    pub offset: Vec<Vec3>,
    /// Centre in space (owner position + offset; not wrapped into a periodic box), m.
    pub pos: Vec<Vec3>,
    /// Radius, m.
    pub radius: Vec<f64>,
}

impl Spheres {
    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether there are no spheres.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

/// The initial state of one particle to be added.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewParticle {
    /// Centre of mass, m.
    pub pos: Vec3,
    /// Velocity, m/s.
    pub vel: Vec3,
    /// Angular velocity (space frame), rad/s.
    pub omega: Vec3,
    /// Orientation of the *shape* frame (as written in the case), unit quaternion.
    pub orientation: Quat,
}
